//! The camera's clock against the PC's: a camera whose timestamps fall behind the monotonic
//! clock is a camera fault.
//!
//! Owns: [`ClockWatch`] (how far the frames' timestamps have fallen behind the PC's monotonic
//! clock since the last frame on which they were level or ahead) and [`ClockedCamera`], the
//! camera seam that applies it to every frame it hands on: a frame beyond the bound is
//! refused as a camera error ([`ClockedError::Clock`], Fault `camera`), never passed on.
//! Why at the camera seam: the core keeps every deadline on frame time (it never reads a
//! clock), so a clock that crawls — timestamps advancing 1 µs per 33 ms frame — would stretch
//! the 4 s reply deadline to ~37 hours of real time. Bounding the lag bounds every frame-time
//! deadline D: it is reached within D + the lag bound of PC time whenever frames come (and
//! the camera watchdog ends the run when they do not). Refusing the frame at the seam keeps
//! the run deterministic for replay: the refusal is the recorded outcome of that pull.
//! A camera whose timestamps run ahead of the PC's clock only makes the deadlines come
//! sooner (the lockstep rig does that by design): not judged.
//! Never: reads the clock for anything but a frame's receive time, allocates, or touches
//! pixels.

use std::fmt;
use std::time::Instant;

use servo_hal::link::{Frame, FrameSource};

use super::recorder::RetainsFrame;

/// How far a camera's timestamps fell behind the PC's monotonic clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClockLag {
    /// The camera's time since the reference frame (µs of its timestamps).
    pub camera_us: u64,
    /// The PC's monotonic time since that frame was received (µs).
    pub pc_us: u64,
    /// The bound it passed (µs).
    pub max_lag_us: u64,
}

impl fmt::Display for ClockLag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the camera's clock falls behind the PC's: its timestamps advanced {:.1} ms while \
             the monotonic clock advanced {:.1} ms ({:.1} ms behind, more than \
             camera.max_clock_lag_ms = {})",
            self.camera_us as f64 / 1000.0,
            self.pc_us as f64 / 1000.0,
            self.pc_us.saturating_sub(self.camera_us) as f64 / 1000.0,
            self.max_lag_us / 1000
        )
    }
}

/// The lag of a camera's timestamps behind the PC's monotonic clock (see the module doc).
#[derive(Clone, Copy, Debug)]
pub struct ClockWatch {
    max_lag_us: Option<u64>,
    /// The reference: a frame's timestamp and when it was received.
    anchor: Option<(u64, Instant)>,
}

impl ClockWatch {
    /// A watch with this bound (`None`: nothing is judged).
    pub fn new(max_lag_us: Option<u64>) -> Self {
        ClockWatch {
            max_lag_us,
            anchor: None,
        }
    }

    /// A frame stamped `t_us` was received at `received`. The first frame (and every frame
    /// on which the camera's time is level with the PC's or ahead) becomes the reference;
    /// a frame whose camera time since the reference is more than the bound short of the PC's
    /// is refused.
    pub fn frame(&mut self, t_us: u64, received: Instant) -> Result<(), ClockLag> {
        let Some(max_lag_us) = self.max_lag_us else {
            return Ok(());
        };
        let Some((t0, at0)) = self.anchor else {
            self.anchor = Some((t_us, received));
            return Ok(());
        };
        // A timestamp going back (a restarted stream) has advanced nothing; the controller
        // faults `frame_order` on it anyway.
        let camera_us = t_us.saturating_sub(t0);
        let pc_us =
            u64::try_from(received.saturating_duration_since(at0).as_micros()).unwrap_or(u64::MAX);
        if camera_us >= pc_us {
            self.anchor = Some((t_us, received));
            return Ok(());
        }
        if pc_us - camera_us > max_lag_us {
            return Err(ClockLag {
                camera_us,
                pc_us,
                max_lag_us,
            });
        }
        Ok(())
    }

    /// The host was away (an operator's confirmation): frames queued meanwhile are late by
    /// the host's doing, not the camera's. The next frame is the new reference.
    pub fn host_paused(&mut self) {
        self.anchor = None;
    }
}

/// A camera seam with the clock check applied to each frame (see the module doc).
pub struct ClockedCamera<F> {
    inner: F,
    watch: ClockWatch,
}

/// The camera's own error, or a frame refused by the clock check.
#[derive(Debug)]
pub enum ClockedError<E> {
    Camera(E),
    Clock(ClockLag),
}

impl<E: fmt::Display> fmt::Display for ClockedError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ClockedError::Camera(e) => write!(f, "{e}"),
            ClockedError::Clock(lag) => write!(f, "{lag}"),
        }
    }
}

impl<F> ClockedCamera<F> {
    pub fn new(inner: F, max_lag_us: Option<u64>) -> Self {
        ClockedCamera {
            inner,
            watch: ClockWatch::new(max_lag_us),
        }
    }

    /// See [`ClockWatch::host_paused`].
    pub fn host_paused(&mut self) {
        self.watch.host_paused();
    }
}

impl<F: FrameSource> FrameSource for ClockedCamera<F> {
    type Error = ClockedError<F::Error>;

    fn next_frame(&mut self, timeout_us: u32) -> Result<Frame<'_>, Self::Error> {
        let frame = self
            .inner
            .next_frame(timeout_us)
            .map_err(ClockedError::Camera)?;
        self.watch
            .frame(frame.t_us, Instant::now())
            .map_err(ClockedError::Clock)?;
        Ok(frame)
    }

    fn is_timeout(error: &Self::Error) -> bool {
        matches!(error, ClockedError::Camera(e) if F::is_timeout(e))
    }

    fn is_bad_frame(error: &Self::Error) -> bool {
        matches!(error, ClockedError::Camera(e) if F::is_bad_frame(e))
    }
}

impl<F: RetainsFrame> RetainsFrame for ClockedCamera<F> {
    fn retained(&self) -> Option<Frame<'_>> {
        self.inner.retained()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    const FRAME_US: u64 = 33_333;

    /// A camera stamping 1 µs per frame against a PC receiving one every 33.3 ms: refused
    /// once its lag passes the bound (500 ms: on the 17th frame), with the numbers.
    #[test]
    fn a_crawling_clock_is_refused_once_it_lags_the_bound() {
        let mut w = ClockWatch::new(Some(500_000));
        let t0 = Instant::now();
        let at = |k: u64| t0 + Duration::from_micros(k * FRAME_US);
        let mut refused = None;
        for k in 0..100u64 {
            if let Err(lag) = w.frame(k, at(k)) {
                refused = Some((k, lag));
                break;
            }
        }
        let (k, lag) = refused.expect("refused");
        assert_eq!(k, 16, "the first frame more than 500 ms behind");
        assert_eq!((lag.camera_us, lag.pc_us), (16, 16 * FRAME_US));
        assert!(lag.to_string().contains("533.3 ms"), "{lag}");
        assert!(
            lag.to_string().contains("camera.max_clock_lag_ms = 500"),
            "{lag}"
        );
    }

    /// A camera level with the PC, or late by a few queued frames (jitter), or ahead of it
    /// (the lockstep rig), is never refused; a host pause is forgiven.
    #[test]
    fn a_camera_level_late_by_jitter_or_ahead_is_not_refused() {
        let mut w = ClockWatch::new(Some(100_000));
        let t0 = Instant::now();
        for k in 0..1_000u64 {
            // Received up to 3 frames late, varying.
            let jitter = (k * 7919 % 4) * FRAME_US;
            let received = t0 + Duration::from_micros(k * FRAME_US + jitter);
            assert_eq!(w.frame(k * FRAME_US, received), Ok(()), "frame {k}");
        }
        let mut ahead = ClockWatch::new(Some(1));
        for k in 0..100u64 {
            let received = t0 + Duration::from_micros(k * 1_000);
            assert_eq!(ahead.frame(k * FRAME_US, received), Ok(()));
        }
        // A 5 s pause of the host, then frames queued during it: forgiven.
        let mut paused = ClockWatch::new(Some(100_000));
        assert_eq!(paused.frame(0, t0), Ok(()));
        paused.host_paused();
        let later = t0 + Duration::from_secs(5);
        assert_eq!(paused.frame(FRAME_US, later), Ok(()));
        assert_eq!(
            paused.frame(2 * FRAME_US, later + Duration::from_millis(1)),
            Ok(())
        );
        // Without a bound nothing is judged.
        let mut off = ClockWatch::new(None);
        assert_eq!(off.frame(0, t0), Ok(()));
        assert_eq!(off.frame(1, later), Ok(()));
    }
}
