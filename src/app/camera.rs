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

    /// The camera watchdog (no frame within the timeout: reason `frame_timeout`) as opposed
    /// to other camera failures (reason `camera`).
    fn is_timeout(error: &CameraError) -> bool {
        match error {
            CameraError::Sim(e) => CameraLinkClient::is_timeout(e),
            #[cfg(feature = "v4l")]
            CameraError::V4l(e) => servo_hal::v4l_camera::V4lCamera::is_timeout(e),
        }
    }

    /// One bad frame (a flagged or short buffer, from either backend): skipped and counted by
    /// the runner, as opposed to a broken camera.
    fn is_bad_frame(error: &CameraError) -> bool {
        match error {
            CameraError::Sim(e) => CameraLinkClient::is_bad_frame(e),
            #[cfg(feature = "v4l")]
            CameraError::V4l(e) => servo_hal::v4l_camera::V4lCamera::is_bad_frame(e),
        }
    }
}
