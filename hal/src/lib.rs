//! The hardware seams of the servo firmware.
//!
//! Owns: the Movemaster command language (`command`, `reply`), the arm's published geometry
//! (`arm_geometry`: kinematics and gripper box, for the floor guard), the small fallible traits
//! through which the firmware sees a camera and a serial link (`link`), the real Linux drivers
//! (feature `std`, `v4l`), their simulated twins (feature `sim`) and scripted mocks of the two
//! traits for tests (`mock`, feature `std`).
//! Never: depends on the firmware's own crates, or allocates in the `no_std` part.
#![no_std]

#[cfg(feature = "std")]
extern crate std;

pub mod arm_geometry;
pub mod command;
pub mod link;
pub mod reply;

#[cfg(feature = "std")]
pub mod boxed;
#[cfg(feature = "std")]
pub mod camera_controls;
#[cfg(feature = "std")]
pub mod camera_link;
#[cfg(feature = "std")]
pub mod mock;
#[cfg(feature = "std")]
pub mod serial;
#[cfg(feature = "sim")]
pub mod sim;
// The configuration files' TOML parser (the toml dependency comes with `sim`).
#[cfg(feature = "sim")]
pub mod strict_toml;
#[cfg(feature = "v4l")]
pub mod v4l_camera;
