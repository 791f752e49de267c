//! The seams through which the firmware sees its hardware: a camera ([`FrameSource`]) and a
//! serial byte link ([`ByteLink`]).
//!
//! Owns: the borrowed [`Frame`] view and the two small fallible traits, in the spirit of
//! embedded-io: one error type per driver, no allocation, no hidden blocking.
//! Never: allocates, owns frame memory, or knows which driver (V4L2, sim socket, script) is
//! behind a trait.

use core::fmt;

/// Pixel layout of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelFormat {
    /// YUYV 4:2:2 packed: Y0 U Y1 V per two pixels, 2 bytes per pixel.
    Yuyv,
}

impl PixelFormat {
    /// The V4L2 / sim-link fourcc.
    pub const fn fourcc(self) -> [u8; 4] {
        match self {
            PixelFormat::Yuyv => *b"YUYV",
        }
    }

    /// The format for a fourcc, if known.
    pub fn from_fourcc(fourcc: [u8; 4]) -> Option<PixelFormat> {
        match &fourcc {
            b"YUYV" => Some(PixelFormat::Yuyv),
            _ => None,
        }
    }

    /// Bytes per pixel (averaged over a macro-pixel).
    pub const fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Yuyv => 2,
        }
    }
}

impl fmt::Display for PixelFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PixelFormat::Yuyv => f.write_str("YUYV"),
        }
    }
}

/// One camera frame, borrowed from the source until the next call to `next_frame`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame<'a> {
    /// Sequence number from the source (one more per frame captured: a jump means frames the
    /// source dropped; the runner counts the gaps).
    pub seq: u32,
    /// Capture timestamp, microseconds (the source's clock: simulated time in the rig).
    pub t_us: u64,
    /// Width in pixels.
    pub width: u16,
    /// Height in pixels.
    pub height: u16,
    /// Pixel layout of `data`.
    pub format: PixelFormat,
    /// The pixels, row-major, `width * height * bytes_per_pixel` bytes.
    pub data: &'a [u8],
}

impl Frame<'_> {
    /// The number of payload bytes this frame's header implies.
    pub fn expected_len(&self) -> usize {
        usize::from(self.width) * usize::from(self.height) * self.format.bytes_per_pixel()
    }

    /// True when `data` has exactly the length the header implies.
    pub fn is_consistent(&self) -> bool {
        self.data.len() == self.expected_len()
    }
}

/// A camera: blocks up to `timeout_us` for the next frame.
pub trait FrameSource {
    /// The driver's error (closed, timeout, malformed, …).
    type Error: fmt::Debug + fmt::Display;
    /// The next frame; the borrow lasts until the next call.
    fn next_frame(&mut self, timeout_us: u32) -> Result<Frame<'_>, Self::Error>;
    /// True when `error` means "no frame within the timeout" (the camera watchdog), as
    /// opposed to a broken camera. Sources that cannot time out keep the default.
    fn is_timeout(error: &Self::Error) -> bool {
        let _ = error;
        false
    }
    /// True when `error` means "this one frame is bad" (a buffer the driver flagged as
    /// corrupted, a short buffer): the runner skips the frame and counts it; a camera that
    /// keeps sending bad frames ends the run. Sources whose every error is fatal keep the
    /// default.
    fn is_bad_frame(error: &Self::Error) -> bool {
        let _ = error;
        false
    }
}

impl<T: FrameSource + ?Sized> FrameSource for &mut T {
    type Error = T::Error;
    fn next_frame(&mut self, timeout_us: u32) -> Result<Frame<'_>, Self::Error> {
        (**self).next_frame(timeout_us)
    }
    fn is_timeout(error: &Self::Error) -> bool {
        T::is_timeout(error)
    }
    fn is_bad_frame(error: &Self::Error) -> bool {
        T::is_bad_frame(error)
    }
}

/// A serial byte link to the arm controller.
pub trait ByteLink {
    /// The driver's error (I/O, disconnected, …).
    type Error: fmt::Debug + fmt::Display;
    /// Write every byte (may block until the driver accepted them all).
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), Self::Error>;
    /// Copy the bytes already received into `buf`; never blocks; `Ok(0)` when none.
    fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error>;
    /// Wait up to `timeout_us` for at least one byte, then copy what is available;
    /// `Ok(0)` on timeout.
    fn read_timeout(&mut self, buf: &mut [u8], timeout_us: u32) -> Result<usize, Self::Error>;
}

impl<T: ByteLink + ?Sized> ByteLink for &mut T {
    type Error = T::Error;
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), Self::Error> {
        (**self).write_all(bytes)
    }
    fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        (**self).read_available(buf)
    }
    fn read_timeout(&mut self, buf: &mut [u8], timeout_us: u32) -> Result<usize, Self::Error> {
        (**self).read_timeout(buf, timeout_us)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fourcc_round_trip() {
        assert_eq!(
            PixelFormat::from_fourcc(PixelFormat::Yuyv.fourcc()),
            Some(PixelFormat::Yuyv)
        );
        assert_eq!(PixelFormat::from_fourcc(*b"MJPG"), None);
    }

    #[test]
    fn frame_consistency() {
        let data = [0u8; 2 * 4 * 3];
        let f = Frame {
            seq: 1,
            t_us: 0,
            width: 4,
            height: 3,
            format: PixelFormat::Yuyv,
            data: &data,
        };
        assert!(f.is_consistent());
        let g = Frame { width: 5, ..f };
        assert!(!g.is_consistent());
    }
}
