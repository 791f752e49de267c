//! The control core of the vision-guided arm firmware.
//!
//! Owns: perception (frame → marker features), the learned-Jacobian look-and-move
//! controller, the safety guards and watchdogs, the per-frame telemetry record, and the
//! runner: the one per-frame sequence over the camera and serial seams that every host (the
//! firmware, `collect`, `sim`/`eval`) drives.
//! Never: allocates, or touches std, files, threads or clocks. All time is the frame
//! timestamp; only the runner calls the seams (`FrameSource`, `ByteLink`), and it writes only
//! the guarded bytes the controller releases.
//! With the `std` feature (the default, for the Linux hosts) also [`config`]: the `servo`
//! TOML file, shared by the binary and `servo-tools`; the core never uses it.
#![no_std]

// The config file's loader (the `servo` binary's and `servo-tools arm`'s) needs std; the core
// modules never see it.
#[cfg(feature = "std")]
extern crate std;

#[cfg(feature = "std")]
pub mod config;
// Reading the files a user names: regular files only, size-capped (std).
#[cfg(feature = "std")]
pub mod files;
// A bad command line: one line and exit 2, in both binaries (std).
#[cfg(feature = "std")]
pub mod usage;
// The fault latch file (std): `servo` and `servo-tools arm jog` set it.
pub mod control;
#[cfg(feature = "std")]
pub mod latch;
// The console feed a running `servo` publishes for `servo-tools console` (std: sockets, JSON).
#[cfg(feature = "std")]
pub mod feed;
pub mod perception;
// The recording format of `servo --record` / `servo-tools replay` (std: files, JSON, LZ4).
#[cfg(feature = "std")]
pub mod record;
pub mod runner;
