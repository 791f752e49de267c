//! The recorder's taps on the two seams: what the core pulled, read and wrote in one step.
//!
//! Owns: [`TapCamera`] and [`TapLink`], transparent wrappers (they `Deref` to the driver)
//! that note each call's outcome in a fixed-size tap the recorder takes after the step, and
//! [`RetainsFrame`], the camera's last frame borrowed again after the write (so the frame is
//! copied after the serial write, never before it).
//! Never: allocates, copies a frame, or changes what a call returns.
use std::ops::{Deref, DerefMut};

use servo::control::Batch;
use servo::record::{Pull, ReadOutcome, WriteOutcome};
use servo::runner::seams::RX_CHUNK;
use servo_hal::link::{ByteLink, Frame, FrameSource};

use crate::app::camera::Camera;

/// A camera that can lend its last good frame again, until its next `next_frame`.
pub trait RetainsFrame {
    fn retained(&self) -> Option<Frame<'_>>;
}

impl RetainsFrame for Camera {
    fn retained(&self) -> Option<Frame<'_>> {
        match self {
            Camera::Sim(c) => c.last_frame(),
            // The buffer the stream holds dequeued until the next frame.
            #[cfg(feature = "v4l")]
            Camera::V4l(c) => c.last_frame(),
        }
    }
}

/// The camera calls of one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CameraTap {
    pub bad_pulls: u16,
    pub pull: Pull,
}

impl Default for CameraTap {
    fn default() -> Self {
        CameraTap {
            bad_pulls: 0,
            pull: Pull::None,
        }
    }
}

pub struct TapCamera<F> {
    inner: F,
    tap: CameraTap,
}

impl<F> TapCamera<F> {
    pub fn new(inner: F) -> Self {
        TapCamera {
            inner,
            tap: CameraTap::default(),
        }
    }
    /// The step's calls; the tap starts again.
    pub fn take_tap(&mut self) -> CameraTap {
        std::mem::take(&mut self.tap)
    }
}

impl<F: RetainsFrame> TapCamera<F> {
    pub fn retained(&self) -> Option<Frame<'_>> {
        self.inner.retained()
    }
}

impl<F> Deref for TapCamera<F> {
    type Target = F;
    fn deref(&self) -> &F {
        &self.inner
    }
}

impl<F> DerefMut for TapCamera<F> {
    fn deref_mut(&mut self) -> &mut F {
        &mut self.inner
    }
}

impl<F: FrameSource> FrameSource for TapCamera<F> {
    type Error = F::Error;
    fn next_frame(&mut self, timeout_us: u32) -> Result<Frame<'_>, F::Error> {
        let tap = &mut self.tap;
        match self.inner.next_frame(timeout_us) {
            Ok(frame) => {
                tap.pull = Pull::Frame {
                    seq: frame.seq,
                    t_us: frame.t_us,
                    width: frame.width,
                    height: frame.height,
                };
                Ok(frame)
            }
            Err(e) => {
                if F::is_bad_frame(&e) {
                    tap.bad_pulls = tap.bad_pulls.saturating_add(1);
                } else if F::is_timeout(&e) {
                    tap.pull = Pull::Timeout;
                } else {
                    tap.pull = Pull::Error;
                }
                Err(e)
            }
        }
    }
    fn is_timeout(error: &F::Error) -> bool {
        F::is_timeout(error)
    }
    fn is_bad_frame(error: &F::Error) -> bool {
        F::is_bad_frame(error)
    }
}

/// The link calls of one step (the runner reads once and writes at most once per step; a
/// second call of either is counted in `extra`, and marks the step as not replayable).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinkTap {
    pub read: Option<ReadOutcome>,
    pub rx: heapless::Vec<u8, RX_CHUNK>,
    pub write: Option<WriteOutcome>,
    pub tx: Batch,
    pub extra: u16,
}

pub struct TapLink<L> {
    inner: L,
    tap: LinkTap,
}

impl<L> TapLink<L> {
    pub fn new(inner: L) -> Self {
        TapLink {
            inner,
            tap: LinkTap::default(),
        }
    }
    pub fn take_tap(&mut self) -> LinkTap {
        std::mem::take(&mut self.tap)
    }
    fn note_read(&mut self, r: &Result<usize, impl Sized>, buf: &[u8]) {
        if self.tap.read.is_some() {
            self.tap.extra = self.tap.extra.saturating_add(1);
            return;
        }
        self.tap.rx.clear();
        self.tap.read = Some(match r {
            Ok(n) => {
                let got = &buf[..(*n).min(buf.len()).min(RX_CHUNK)];
                // Fits: RX_CHUNK bytes at most.
                let _ = self.tap.rx.extend_from_slice(got);
                ReadOutcome::Bytes
            }
            Err(_) => ReadOutcome::Error,
        });
    }
}

impl<L> Deref for TapLink<L> {
    type Target = L;
    fn deref(&self) -> &L {
        &self.inner
    }
}

impl<L> DerefMut for TapLink<L> {
    fn deref_mut(&mut self) -> &mut L {
        &mut self.inner
    }
}

impl<L: ByteLink> ByteLink for TapLink<L> {
    type Error = L::Error;
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), L::Error> {
        let r = self.inner.write_all(bytes);
        if self.tap.write.is_some() || bytes.len() > self.tap.tx.capacity() {
            self.tap.extra = self.tap.extra.saturating_add(1);
        } else {
            self.tap.tx.clear();
            let _ = self.tap.tx.extend_from_slice(bytes);
            self.tap.write = Some(if r.is_ok() {
                WriteOutcome::Ok
            } else {
                WriteOutcome::Error
            });
        }
        r
    }
    fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, L::Error> {
        let r = self.inner.read_available(buf);
        self.note_read(&r, buf);
        r
    }
    fn read_timeout(&mut self, buf: &mut [u8], timeout_us: u32) -> Result<usize, L::Error> {
        let r = self.inner.read_timeout(buf, timeout_us);
        self.note_read(&r, buf);
        r
    }
}
