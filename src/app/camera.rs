//! The camera backend chosen by the config, behind one `FrameSource`.
//!
//! Owns: dispatch between the sim camera link (built-in or standalone rig) and V4L2
//! (feature `v4l`), with one error type that names the backend.
//! Never: copies or allocates per frame; frames are borrowed from the backend's buffers.
use std::fmt;

use servo_hal::camera_link::{CameraLinkClient, CameraLinkError};
use servo_hal::link::{Frame, FrameSource};

pub enum Camera {
    Sim(CameraLinkClient),
    #[cfg(feature = "v4l")]
    V4l(servo_hal::v4l_camera::V4lCamera),
}

#[derive(Debug)]
pub enum CameraError {
    Sim(CameraLinkError),
    #[cfg(feature = "v4l")]
    V4l(servo_hal::v4l_camera::V4lError),
}

/// Tells the camera watchdog (no frame within the timeout: reason `frame_timeout`) from
/// other camera failures (reason `camera`).
pub trait CameraTimeout {
    fn is_timeout(&self) -> bool;
}

impl CameraTimeout for CameraError {
    fn is_timeout(&self) -> bool {
        match self {
            CameraError::Sim(e) => matches!(e, CameraLinkError::Timeout { .. }),
            #[cfg(feature = "v4l")]
            CameraError::V4l(e) => matches!(e, servo_hal::v4l_camera::V4lError::Timeout { .. }),
        }
    }
}

impl fmt::Display for CameraError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CameraError::Sim(e) => write!(f, "sim camera link: {e}"),
            #[cfg(feature = "v4l")]
            CameraError::V4l(e) => write!(f, "v4l camera: {e}"),
        }
    }
}

impl FrameSource for Camera {
    type Error = CameraError;

    fn next_frame(&mut self, timeout_us: u32) -> Result<Frame<'_>, CameraError> {
        match self {
            Camera::Sim(c) => c.next_frame(timeout_us).map_err(CameraError::Sim),
            #[cfg(feature = "v4l")]
            Camera::V4l(c) => c.next_frame(timeout_us).map_err(CameraError::V4l),
        }
    }
}
