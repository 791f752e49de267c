//! The rig camera's webcam habits: what a real USB camera does to its images and its stream
//! by itself, as pure functions of the seed, the frame and simulated time.
//!
//! Owns: the image habits' math (auto-exposure drift as a brightness factor, white-balance
//! drift as a colour temperature and the RGB gains it casts, radial lens distortion as a
//! pixel map, sensor noise that grows with gain, the exposure window of motion blur) and the
//! stream habits' decisions (which frames are dropped — sequence gaps —, which buffers come
//! flagged bad, where the frame rate halves). The settings live where the rig's other
//! settings do: image habits in `[render]` (`RenderSettings`), stream habits in
//! `[faults.camera]` (`CameraFaults`).
//! Never: reads a clock or a random source (same seed, frame and time → same answer on every
//! run and machine), allocates except when a distortion map is built (once per renderer), or
//! touches pixels other than through the map it returns.
//!
//! Models (choices; DESIGN.md leaves them open):
//! - Auto exposure: `1 + drift · sin(2π t / period + φ)`, φ from the seed: a slow swing of
//!   ±`drift` (0.3 = ±30 %) around the configured brightness.
//! - White balance: the camera's white balance sits at the middle (in mired, 10⁶/K) of the
//!   configured range while the light's temperature swings over the range, `mired(t) = mid +
//!   half · sin(2π t / period + φ')`. The cast is the ratio of the blackbody colour at that
//!   temperature to the one at the middle (Tanner Helland's fit of the Planckian locus in
//!   sRGB), normalised to keep BT.601 luma: 3000 K in a 3000–6500 K range gives RGB gains
//!   (1.15, 0.98, 0.74), 6500 K gives (0.85, 1.03, 1.24).
//! - Lens distortion: OpenCV's radial model about the principal point, `x_d = x_u · (1 + k1
//!   r_u² + k2 r_u⁴)` in normalised coordinates (x = (u − cx)/fx). Each output pixel takes the
//!   undistorted image's pixel at the inverse (Newton on r); where the model has no inverse
//!   (beyond the barrel's fold) the pixel is the background.
//! - Noise with gain: the amplitude is `noise · gain` grey levels (rounded, at most 64): a
//!   camera that raises its gain in the dark gets grainier.
//! - Motion blur: a frame at t is exposed over [t − exposure, t]; the renderer averages the
//!   scene drawn at [`BLUR_SAMPLES`] arm poses evenly spread over that window.
//! - Dropped frames: each frame is dropped with `drop_probability` (a hash of seed and frame);
//!   a dropped frame advances simulated time but is never delivered (the next one's `seq`
//!   jumps). Flagged buffers: with `flag_probability`, or every frame of a `flagged` range;
//!   delivered with the protocol's error flag (the runner skips it).
//! - Half frame rate: inside a `half_rate` range each frame takes two periods (as a webcam
//!   with `exposure_auto_priority` does in the dark); `seq` still counts one per frame.
//! - Slow frames: a `slow_frames` entry makes one frame take that many periods (a webcam
//!   settling its exposure and bandwidth after STREAMON: its second frame may come 367 ms
//!   after the first); `seq` still counts one.
//! - The camera's own clock: with `timestamp_us_per_frame`, a frame's timestamp is its `seq`
//!   times that, whatever simulated time did (a clock that crawls, e.g. 1 µs per 33 ms
//!   frame); the scene and the controller still follow simulated time.

use std::{format, vec::Vec};

use crate::sim::camera::Camera;
use crate::sim::invalid_field::InvalidField;

/// Arm poses averaged for one motion-blurred frame.
pub const BLUR_SAMPLES: usize = 5;

/// splitmix64's finaliser: a good 64-bit mix of a counter (also the renderer's noise key).
#[inline]
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

pub(crate) const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// A number in [0, 1) from (seed, salt, k): the same on every run.
pub fn unit(seed: u64, salt: u64, k: u64) -> f64 {
    let h = mix64(seed ^ mix64(salt.wrapping_mul(GOLDEN) ^ k.wrapping_add(1).wrapping_mul(GOLDEN)));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

const SALT_EXPOSURE: u64 = 1;
const SALT_WHITE_BALANCE: u64 = 2;
const SALT_DROP: u64 = 3;
const SALT_FLAG: u64 = 4;

/// The auto-exposure factor at `t_us` (1 when `drift` is 0).
pub fn exposure_factor(drift: f64, period_s: f64, seed: u64, t_us: u64) -> f64 {
    if drift == 0.0 {
        return 1.0;
    }
    let phase = 2.0 * core::f64::consts::PI * unit(seed, SALT_EXPOSURE, 0);
    let t = t_us as f64 * 1e-6;
    1.0 + drift * (2.0 * core::f64::consts::PI * t / period_s + phase).sin()
}

/// The light's colour temperature (K) at `t_us` for a drift over `range_k`.
pub fn colour_temperature(range_k: [f64; 2], period_s: f64, seed: u64, t_us: u64) -> f64 {
    let (m0, m1) = (1e6 / range_k[0], 1e6 / range_k[1]);
    let (mid, half) = ((m0 + m1) / 2.0, (m0 - m1).abs() / 2.0);
    let phase = 2.0 * core::f64::consts::PI * unit(seed, SALT_WHITE_BALANCE, 0);
    let t = t_us as f64 * 1e-6;
    1e6 / (mid + half * (2.0 * core::f64::consts::PI * t / period_s + phase).sin())
}

/// The white balance's reference temperature for `range_k`: the range's middle in mired.
pub fn reference_temperature(range_k: [f64; 2]) -> f64 {
    2e6 / (1e6 / range_k[0] + 1e6 / range_k[1])
}

/// sRGB of a blackbody at `kelvin` (Tanner Helland's fit, 0..=255 per channel, unclamped
/// above; valid for 1000–40000 K).
pub fn blackbody_rgb(kelvin: f64) -> [f64; 3] {
    let t = kelvin / 100.0;
    let r = if t <= 66.0 {
        255.0
    } else {
        329.698_727_446 * (t - 60.0).powf(-0.133_204_759_2)
    };
    let g = if t <= 66.0 {
        99.470_802_586_1 * t.ln() - 161.119_568_166_1
    } else {
        288.122_169_528_3 * (t - 60.0).powf(-0.075_514_849_2)
    };
    let b = if t >= 66.0 {
        255.0
    } else if t <= 19.0 {
        0.0
    } else {
        138.517_731_223_1 * (t - 10.0).ln() - 305.044_792_730_7
    };
    [r, g, b].map(|c| c.max(0.0))
}

/// RGB gains of light at `kelvin` seen by a camera balanced for `reference_k`, normalised to
/// keep BT.601 luma (0.299 R + 0.587 G + 0.114 B) of white.
pub fn white_balance_gains(kelvin: f64, reference_k: f64) -> [f32; 3] {
    let (a, b) = (blackbody_rgb(kelvin), blackbody_rgb(reference_k));
    let g = [a[0] / b[0], a[1] / b[1], a[2] / b[2]];
    let luma = 0.299 * g[0] + 0.587 * g[1] + 0.114 * g[2];
    g.map(|x| (x / luma) as f32)
}

/// The noise amplitude (grey levels) for `noise` at `gain`.
pub fn noise_amplitude(noise: u8, gain: f64) -> u8 {
    (f64::from(noise) * gain).round().clamp(0.0, 64.0) as u8
}

/// What happens to one frame of the stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameFate {
    /// Delivered as it is.
    Deliver,
    /// Never delivered (simulated time passes; the next frame's `seq` jumps).
    Drop,
    /// Delivered flagged bad.
    Flag,
}

/// A range of frames, `to_frame` inclusive (`None`: for the rest of the run).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameRange {
    /// First frame (sequence number) of the range.
    pub from_frame: u32,
    /// Last frame of the range (inclusive); `None` = for the rest of the run.
    #[serde(default)]
    pub to_frame: Option<u32>,
}

impl FrameRange {
    /// True when `frame` is in the range.
    pub fn contains(&self, frame: u32) -> bool {
        frame >= self.from_frame && self.to_frame.is_none_or(|t| frame <= t)
    }
}

/// One frame that comes late: frame `frame` takes `periods` frame periods (≥ 1), i.e. comes
/// that long after the frame before it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlowFrame {
    /// The frame (sequence number).
    pub frame: u32,
    /// Frame periods it takes.
    pub periods: u32,
}

/// The stream habits of `[faults.camera]` in one place (borrowed from `CameraFaults`).
#[derive(Clone, Copy, Debug)]
pub struct StreamHabits<'a> {
    /// Probability that a frame is dropped, 0..1.
    pub drop_probability: f64,
    /// Probability that a frame is flagged, 0..1.
    pub flag_probability: f64,
    /// Ranges of frames all flagged.
    pub flagged: &'a [FrameRange],
    /// Ranges of frames taken at half the frame rate.
    pub half_rate: &'a [FrameRange],
    /// Single frames that take several periods (the first entry for a frame counts).
    pub slow_frames: &'a [SlowFrame],
    /// The rig's seed.
    pub seed: u64,
}

impl StreamHabits<'_> {
    /// The fate of frame `frame` (its would-be sequence number). A frame 1 is never dropped
    /// (the stream's first frame is its warm-up reference).
    pub fn fate(&self, frame: u32) -> FrameFate {
        let k = u64::from(frame);
        if frame > 1 && unit(self.seed, SALT_DROP, k) < self.drop_probability {
            FrameFate::Drop
        } else if self.flagged.iter().any(|r| r.contains(frame))
            || unit(self.seed, SALT_FLAG, k) < self.flag_probability
        {
            FrameFate::Flag
        } else {
            FrameFate::Deliver
        }
    }

    /// How many frame periods frame `frame` takes (a slow frame's own count, 2 inside a
    /// half-rate range, else 1).
    pub fn periods(&self, frame: u32) -> u64 {
        if let Some(s) = self.slow_frames.iter().find(|s| s.frame == frame) {
            u64::from(s.periods.max(1))
        } else if self.half_rate.iter().any(|r| r.contains(frame)) {
            2
        } else {
            1
        }
    }

    /// The frames of a lockstep stream from its start: (seq, t_us of simulated time, fate)
    /// of world frames 1..=`frames` with a base period of `period_us`. What the rig serves,
    /// for a harness that must know which frames were delivered.
    pub fn schedule(&self, period_us: u64, frames: u32) -> Vec<(u32, u64, FrameFate)> {
        let mut t = 0u64;
        (1..=frames)
            .map(|k| {
                t += period_us * self.periods(k);
                (k, t, self.fate(k))
            })
            .collect()
    }
}

/// Checks a probability (0..=1); `field` names it.
pub fn validate_probability(field: &'static str, p: f64) -> Result<(), InvalidField> {
    if p.is_finite() && (0.0..=1.0).contains(&p) {
        Ok(())
    } else {
        Err(InvalidField {
            field,
            problem: format!("must be a probability in 0..=1, got {p}"),
        })
    }
}

/// The undistorted pixel each output pixel shows: `map[j·W + i]` = the source pixel's index,
/// or `u32::MAX` where the model has no inverse (the output there is the background).
pub fn distortion_map(camera: &Camera, k: [f64; 2]) -> Vec<u32> {
    let (w, h) = (usize::from(camera.width), usize::from(camera.height));
    let mut map = std::vec![u32::MAX; w * h];
    // The largest undistorted radius the model maps monotonically (d r_d / d r_u > 0).
    let r_max = {
        let mut r = 0.0f64;
        let step = 1e-3;
        while r < 4.0 {
            let next = r + step;
            let d = 1.0 + 3.0 * k[0] * next * next + 5.0 * k[1] * next.powi(4);
            if d <= 0.0 {
                break;
            }
            r = next;
        }
        r
    };
    for j in 0..h {
        for i in 0..w {
            let xd = (i as f64 - camera.cx) / camera.fx;
            let yd = (j as f64 - camera.cy) / camera.fy;
            let rd = (xd * xd + yd * yd).sqrt();
            // Newton on f(r) = r (1 + k1 r² + k2 r⁴) − r_d, from r = r_d.
            let mut r = rd;
            let mut ok = false;
            for _ in 0..20 {
                let (r2, r4) = (r * r, r * r * r * r);
                let f = r * (1.0 + k[0] * r2 + k[1] * r4) - rd;
                let df = 1.0 + 3.0 * k[0] * r2 + 5.0 * k[1] * r4;
                if df <= 0.0 {
                    break;
                }
                let next = r - f / df;
                if (next - r).abs() < 1e-9 {
                    r = next;
                    ok = true;
                    break;
                }
                r = next;
            }
            if !ok || !(0.0..=r_max).contains(&r) {
                continue;
            }
            let s = if rd > 0.0 { r / rd } else { 1.0 };
            let u = (xd * s * camera.fx + camera.cx).round();
            let v = (yd * s * camera.fy + camera.cy).round();
            if u >= 0.0 && v >= 0.0 && u < w as f64 && v < h as f64 {
                map[j * w + i] = (v as usize * w + u as usize) as u32;
            }
        }
    }
    map
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exposure_swings_by_its_drift_and_is_the_same_for_the_same_seed() {
        let f = |t| exposure_factor(0.3, 40.0, 7, t);
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for k in 0..4000u64 {
            let x = f(k * 10_000);
            lo = lo.min(x);
            hi = hi.max(x);
        }
        assert!(
            (lo - 0.7).abs() < 1e-3 && (hi - 1.3).abs() < 1e-3,
            "{lo} {hi}"
        );
        assert_eq!(f(123_456), exposure_factor(0.3, 40.0, 7, 123_456));
        assert_ne!(
            f(0),
            exposure_factor(0.3, 40.0, 8, 0),
            "the seed sets the phase"
        );
        assert_eq!(exposure_factor(0.0, 40.0, 7, 99), 1.0);
    }

    #[test]
    fn white_balance_covers_its_range_and_keeps_luma() {
        let range = [3000.0, 6500.0];
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for k in 0..6000u64 {
            let t = colour_temperature(range, 60.0, 3, k * 10_000);
            lo = lo.min(t);
            hi = hi.max(t);
        }
        assert!(
            (lo - 3000.0).abs() < 2.0 && (hi - 6500.0).abs() < 5.0,
            "{lo} {hi}"
        );
        let r = reference_temperature(range);
        assert!((r - 4105.0).abs() < 2.0, "{r}");
        let warm = white_balance_gains(3000.0, r);
        let cool = white_balance_gains(6500.0, r);
        assert!(warm[0] > 1.1 && warm[2] < 0.8, "{warm:?}");
        assert!(cool[0] < 0.9 && cool[2] > 1.2, "{cool:?}");
        for g in [warm, cool, white_balance_gains(r, r)] {
            let luma = 0.299 * g[0] + 0.587 * g[1] + 0.114 * g[2];
            assert!((luma - 1.0).abs() < 1e-5, "{g:?}");
        }
        assert_eq!(white_balance_gains(r, r), [1.0; 3]);
    }

    #[test]
    fn drops_and_flags_follow_their_probabilities_and_the_seed() {
        let habits = StreamHabits {
            drop_probability: 0.05,
            flag_probability: 0.02,
            flagged: &[FrameRange {
                from_frame: 100,
                to_frame: Some(104),
            }],
            half_rate: &[FrameRange {
                from_frame: 10,
                to_frame: Some(19),
            }],
            slow_frames: &[SlowFrame {
                frame: 2,
                periods: 11,
            }],
            seed: 1,
        };
        let fates: Vec<FrameFate> = (1..=10_000).map(|k| habits.fate(k)).collect();
        let drops = fates.iter().filter(|f| **f == FrameFate::Drop).count();
        let flags = fates.iter().filter(|f| **f == FrameFate::Flag).count();
        assert!((400..600).contains(&drops), "{drops}");
        assert!((150..260).contains(&flags), "{flags}");
        assert_eq!(habits.fate(1), FrameFate::Deliver);
        for k in 100..=104 {
            assert_ne!(habits.fate(k), FrameFate::Deliver, "frame {k}");
        }
        let s = habits.schedule(1000, 20);
        assert_eq!(s[1].1, 12_000, "frame 2 takes eleven periods");
        assert_eq!(s[8].1, 19_000);
        assert_eq!(s[9].1, 21_000, "frame 10 takes two periods");
        assert_eq!(s[19].1, 40_000);
        assert_eq!(s, habits.schedule(1000, 20));
    }

    #[test]
    fn the_distortion_map_is_the_identity_without_distortion_and_pulls_in_with_barrel() {
        let cam = Camera::thesis();
        let id = distortion_map(&cam, [0.0, 0.0]);
        assert!(id.iter().enumerate().all(|(p, &m)| m as usize == p));
        let barrel = distortion_map(&cam, [-0.25, 0.0]);
        // The output pixel at normalised (0.5, 0) shows the undistorted point at r_u with
        // r_u (1 − 0.25 r_u²) = 0.5: r_u = 0.5375.
        let (i, j) = (320 + 200, 240);
        let src = barrel[j * 640 + i] as usize;
        let (su, sv) = (src % 640, src / 640);
        assert_eq!(sv, 240);
        assert!((su as f64 - (320.0 + 400.0 * 0.5375)).abs() <= 1.0, "{su}");
        // The corners (r_d = 1) are beyond the fold at r_d = 0.77: background.
        assert_eq!(barrel[0], u32::MAX);
        assert_eq!(barrel[240 * 640 + 320], (240 * 640 + 320) as u32);
    }
}
