//! The simulated rig (feature `sim`): arm kinematics, camera and renderer, fake Movemaster
//! controller on a pseudo-terminal, the camera link server, the rig that wires them, and its
//! in-process lockstep twin for the tools.
//!
//! Owns: nothing itself; it only declares the sim modules.
//! Never: compiled into the firmware's hardware build paths unless the `sim` feature is on.

pub mod camera;
pub mod camera_server;
pub mod config;
pub mod contact;
pub mod controller;
pub mod invalid_field;
pub mod kinematics;
pub mod lockstep;
pub mod render;
pub mod rig;
pub mod scene;
pub mod scene_events;
pub mod serial_server;
pub mod solid;
pub mod webcam;
pub mod world;
