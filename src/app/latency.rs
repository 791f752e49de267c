//! The loop's capture-to-write latency: from a frame's arrival (the camera call returned) to
//! the return of the write of the batch decided on that frame (DESIGN.md §8: p99 ≤ 1 ms).
//!
//! Owns: the histogram of those latencies (`hdrhistogram`, allocated once before the loop
//! with a fixed range, so recording never allocates) and its summary for the `loop:` line.
//! Never: allocates while recording (a value above the range is clamped to it and counted),
//! measures frames that wrote nothing (they have no write to time), or counts the operator's
//! pause in `--step` (taken off the frame's time: [`Latency::host_paused`]).
use std::time::Instant;

use hdrhistogram::Histogram;

/// Largest latency the histogram holds, ns (10 s: anything longer is clamped and counted).
const HIGHEST_NS: u64 = 10_000_000_000;

pub struct Latency {
    histogram: Histogram<u64>,
    arrived: Option<Instant>,
    clamped: u64,
}

/// p50 / p99 / max in µs, over `samples` frames that wrote a batch.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LatencySummary {
    pub samples: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    /// Samples above the histogram's range (recorded as its maximum).
    pub clamped: u64,
}

impl Latency {
    /// 3 significant digits from 1 ns to 10 s: a fixed bucket array, allocated here.
    pub fn new() -> Result<Latency, String> {
        let histogram = Histogram::new_with_bounds(1, HIGHEST_NS, 3)
            .map_err(|e| format!("latency histogram: {e}"))?;
        Ok(Latency {
            histogram,
            arrived: None,
            clamped: 0,
        })
    }

    /// The frame arrived now.
    pub fn arrived(&mut self) {
        self.arrived_at(Instant::now());
    }

    fn arrived_at(&mut self, t: Instant) {
        self.arrived = Some(t);
    }

    /// The host held the frame's batch (the operator's confirmation in `--step`) from `from`
    /// until now: that wait is the operator's, not the loop's, and is taken off the frame's
    /// latency.
    pub fn host_paused(&mut self, from: Instant) {
        self.host_paused_until(from, Instant::now());
    }

    fn host_paused_until(&mut self, from: Instant, until: Instant) {
        if let Some(t0) = self.arrived.as_mut() {
            *t0 += until.saturating_duration_since(from);
        }
    }

    /// The frame's batch has been written now.
    pub fn written(&mut self) {
        self.written_at(Instant::now());
    }

    fn written_at(&mut self, now: Instant) {
        let Some(t0) = self.arrived.take() else {
            return;
        };
        let ns = u64::try_from(now.saturating_duration_since(t0).as_nanos()).unwrap_or(u64::MAX);
        let v = ns.clamp(1, HIGHEST_NS);
        if v != ns.max(1) {
            self.clamped += 1;
        }
        // Within the fixed bounds `record` never resizes, so it cannot fail or allocate.
        let _ = self.histogram.record(v);
    }

    pub fn summary(&self) -> LatencySummary {
        let h = &self.histogram;
        let us = |ns: u64| ns as f64 / 1000.0;
        LatencySummary {
            samples: h.len(),
            p50_us: us(h.value_at_quantile(0.5)),
            p99_us: us(h.value_at_quantile(0.99)),
            max_us: us(h.max()),
            clamped: self.clamped,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_frames_that_wrote_are_measured() {
        let mut l = Latency::new().unwrap();
        l.written(); // nothing arrived: not a sample
        l.arrived();
        l.written();
        l.arrived(); // arrived, wrote nothing: not a sample
        l.arrived();
        l.written();
        let s = l.summary();
        assert_eq!(s.samples, 2);
        assert!(s.p50_us <= s.p99_us && s.p99_us <= s.max_us, "{s:?}");
        assert!(s.max_us < 1_000_000.0, "{s:?}");
    }

    /// `--step`: a frame arrives, the operator takes 10 s to press Enter, the write takes
    /// 300 µs after that: the sample is 300 µs (the loop's work), not 10 s.
    #[test]
    fn an_operators_pause_is_not_latency() {
        use std::time::Duration;
        let t0 = Instant::now();
        let asked = t0 + Duration::from_micros(200);
        let confirmed = asked + Duration::from_secs(10);
        let mut l = Latency::new().unwrap();
        l.arrived_at(t0);
        l.host_paused_until(asked, confirmed);
        l.written_at(confirmed + Duration::from_micros(100));
        let s = l.summary();
        assert_eq!(s.samples, 1);
        assert!((299.0..=301.0).contains(&s.max_us), "{s:?}");

        // Without the pause taken off, the same times are a 10 s sample.
        let mut l = Latency::new().unwrap();
        l.arrived_at(t0);
        l.written_at(confirmed + Duration::from_micros(100));
        assert!(l.summary().max_us > 9_000_000.0);
    }
}
