//! The control core of the vision-guided arm firmware.
//!
//! Owns: perception (frame → marker features), the learned-Jacobian look-and-move
//! controller, the safety guards and watchdogs, and the per-frame telemetry record.
//! Never: allocates, touches std, files, threads or clocks. All time is the frame timestamp;
//! it consumes frames, link replies and time stamps and produces guarded command bytes.
#![no_std]

pub mod control;
pub mod perception;
