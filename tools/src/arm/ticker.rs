//! A camera-less frame source for the workbench: empty frames at a fixed period, stamped
//! with a monotonic clock.
//!
//! Owns: [`Ticker`], a [`FrameSource`] that blocks until the next period boundary and
//! returns a 0×0 frame whose `t_us` is the monotonic time since the ticker was made. It
//! exists so that the runner's frame-paced request (`Seams::request`: reply deadline and
//! settle frames counted in frames) can run on the real arm without a camera: its deadlines
//! are then wall-clock time.
//! Never: returns image data (no perception may run on these frames), or a timestamp that
//! does not increase.

use servo_hal::link::{Frame, FrameSource, PixelFormat};
use std::convert::Infallible;
use std::time::{Duration, Instant};

/// Empty frames every `period`, timestamped from a monotonic clock (see the module doc).
pub struct Ticker {
    epoch: Instant,
    period: Duration,
    seq: u32,
    last_t_us: u64,
}

impl Ticker {
    pub fn new(period: Duration) -> Ticker {
        Ticker {
            epoch: Instant::now(),
            period: period.max(Duration::from_millis(1)),
            seq: 0,
            last_t_us: 0,
        }
    }
}

impl FrameSource for Ticker {
    type Error = Infallible;

    /// Waits for the next period boundary (never longer than one period; the timeout does
    /// not apply: a clock cannot stall).
    fn next_frame(&mut self, _timeout_us: u32) -> Result<Frame<'_>, Infallible> {
        let elapsed = self.epoch.elapsed();
        let periods = elapsed.as_nanos() / self.period.as_nanos() + 1;
        let due = self.epoch + self.period * u32::try_from(periods).unwrap_or(u32::MAX);
        // Pacing by the clock is this source's whole job (it stands in for a camera).
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
        let t_us = u64::try_from(self.epoch.elapsed().as_micros()).unwrap_or(u64::MAX);
        self.last_t_us = t_us.max(self.last_t_us + 1);
        self.seq = self.seq.wrapping_add(1);
        Ok(Frame {
            seq: self.seq,
            t_us: self.last_t_us,
            width: 0,
            height: 0,
            format: PixelFormat::Yuyv,
            data: &[],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_empty_and_numbered_and_their_time_increases() {
        let mut t = Ticker::new(Duration::from_millis(2));
        let mut last = None;
        for k in 1..=5u32 {
            let f = t.next_frame(0).unwrap_or_else(|e| match e {});
            assert_eq!((f.seq, f.width, f.height, f.data.len()), (k, 0, 0, 0));
            if let Some(l) = last {
                // Never backwards, never the same (how far apart depends on the scheduler).
                assert!(f.t_us > l, "{l} then {}", f.t_us);
            }
            last = Some(f.t_us);
        }
    }
}
