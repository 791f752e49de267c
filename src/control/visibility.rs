//! Keeping the effector in the image while joint 1 turns (issue 14, DESIGN.md §2
//! "Visibility"), from the image alone.
//!
//! Owns: [`PlaneMotion`], an online estimate of the effector's image motion per degree of
//! joint 1 (measured from the previous pure joint-1 move: no kinematics, no camera model),
//! and the shortening of the next joint-1 step so that the predicted image position keeps
//! `border_margin_px` from the border ([`PlaneMotion::allowed_step`]).
//! Never: sends anything (the controller does, through the guards), or guesses a motion it
//! has not measured: before the first measurement a step is at most `plane_first_step_deg`,
//! and a later step at most doubles the one it was measured on.

use super::settings::ReachSettings;

/// How much faster than measured the image may move on the next step: the image motion per
/// degree grows as the arm turns towards the camera (nearer = larger), so the prediction is
/// pessimistic by this factor.
const GROWTH: f32 = 1.5;
/// Below this joint-1 travel (degrees) a measured motion is too small to divide by.
const MIN_MEASURED_DEG: f32 = 0.05;

/// The effector's image motion per degree of joint 1, learned from the plane moves.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlaneMotion {
    /// px per degree (u, v), from the last measured joint-1 move.
    rate: Option<[f32; 2]>,
    /// |d1| of the move the rate was measured on (a quarter of an undone one), degrees; the
    /// next step is at most twice it.
    last_step_deg: Option<f32>,
    /// A joint-1 move is out: the effector's position on its decision frame, and its d1.
    pending: Option<([f32; 2], f32)>,
}

impl PlaneMotion {
    /// A pure joint-1 move of `d1` degrees was released on a frame where the effector was at
    /// `effector_px`.
    pub fn sent(&mut self, effector_px: [f32; 2], d1: f32) {
        self.pending = Some((effector_px, d1));
    }

    /// Any other move went out: the next motion is not joint 1's alone.
    pub fn forget_pending(&mut self) {
        self.pending = None;
    }

    /// A decision frame after the move: measure the motion it caused.
    pub fn observe(&mut self, effector_px: [f32; 2]) {
        if let Some((before, d1)) = self.pending.take() {
            if d1.abs() >= MIN_MEASURED_DEG {
                let rate = [
                    (effector_px[0] - before[0]) / d1,
                    (effector_px[1] - before[1]) / d1,
                ];
                if rate.iter().all(|r| r.is_finite()) {
                    self.rate = Some(rate);
                    self.last_step_deg = Some(d1.abs());
                }
            }
        }
    }

    /// The joint-1 move of `d1` degrees that took the effector out of the image was undone:
    /// what was measured before underestimated it. From now on predict twice the motion, and
    /// step at most half as far.
    pub fn undone(&mut self, d1: f32) {
        self.pending = None;
        self.rate = self.rate.map(|r| [r[0] * 2.0, r[1] * 2.0]);
        self.last_step_deg = Some(d1.abs() / 4.0);
    }

    /// The largest part of the wanted step `d1` (same sign, degrees) that keeps the
    /// effector's predicted position `border_margin_px` inside the image. With no measurement
    /// yet: at most `plane_first_step_deg`; then at most twice the measured step.
    pub fn allowed_step(&self, effector_px: [f32; 2], d1: f32, reach: &ReachSettings) -> f32 {
        let cap = match self.last_step_deg {
            Some(last) => 2.0 * last,
            None => reach.plane_first_step_deg,
        };
        let d1 = clamp_mag(d1, cap);
        let Some(rate) = self.rate else {
            return d1;
        };
        let m = reach.border_margin_px;
        let size = [reach.image_size_px[0] as f32, reach.image_size_px[1] as f32];
        // Largest fraction s in [0, 1] of d1 with g + s·GROWTH·rate·d1 inside [m, size − m].
        let mut s: f32 = 1.0;
        for axis in 0..2 {
            let (g, r, hi) = match axis {
                0 => (effector_px[0], rate[0], size[0] - m),
                _ => (effector_px[1], rate[1], size[1] - m),
            };
            let motion = GROWTH * r * d1;
            let room = if motion > 0.0 {
                hi - g
            } else if motion < 0.0 {
                g - m
            } else {
                continue;
            };
            let frac = (room / motion.abs()).max(0.0);
            if frac < s {
                s = frac;
            }
        }
        d1 * s
    }
}

fn clamp_mag(v: f32, bound: f32) -> f32 {
    if v > bound {
        bound
    } else if v < -bound {
        -bound
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_is_small_then_predicted_from_the_measured_motion() {
        let r = ReachSettings::PROGRAM;
        let mut m = PlaneMotion::default();
        assert_eq!(m.allowed_step([300.0, 300.0], 15.0, &r), 2.0);
        assert_eq!(m.allowed_step([300.0, 300.0], -15.0, &r), -2.0);
        m.sent([300.0, 300.0], 2.0);
        // 2° moved the effector 10 px down: 5 px/°, predicted 7.5 px/°.
        m.observe([300.0, 310.0]);
        // Up to twice the measured step, and well inside the border.
        assert_eq!(m.allowed_step([300.0, 310.0], 15.0, &r), 4.0);
        // Near the bottom border: 480 − 25 − 440 = 15 px of room → 2°.
        let s = m.allowed_step([300.0, 440.0], 15.0, &r);
        assert!((s - 2.0).abs() < 1e-4, "{s}");
        // Turning the other way moves it up, away from that border.
        assert_eq!(m.allowed_step([300.0, 440.0], -3.0, &r), -3.0);
        // Already at the margin: nothing.
        assert_eq!(m.allowed_step([300.0, 460.0], 1.0, &r), 0.0);
        m.undone(2.0);
        let s = m.allowed_step([300.0, 440.0], 15.0, &r);
        assert!((s - 1.0).abs() < 1e-4, "{s}");
        // Without a measurement, an undo halves the step.
        let mut m = PlaneMotion::default();
        m.undone(2.0);
        assert_eq!(m.allowed_step([300.0, 300.0], 15.0, &r), 1.0);
    }

    #[test]
    fn only_pure_joint_one_moves_are_measured() {
        let r = ReachSettings::PROGRAM;
        let mut m = PlaneMotion::default();
        m.sent([300.0, 300.0], 2.0);
        m.forget_pending();
        m.observe([300.0, 400.0]);
        assert_eq!(m.allowed_step([300.0, 300.0], 15.0, &r), 2.0);
        // A step too small to divide by measures nothing either.
        m.sent([300.0, 300.0], 0.01);
        m.observe([300.0, 400.0]);
        assert_eq!(m.allowed_step([300.0, 300.0], 15.0, &r), 2.0);
    }
}
