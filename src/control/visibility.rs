//! Keeping the effector in the image while joint 1 turns (issue 14, DESIGN.md §2
//! "Visibility"), from the image alone.
//!
//! Owns: [`PlaneMotion`], an online estimate of the effector's image motion per degree of
//! joint 1 (measured from the previous pure joint-1 move: no kinematics, no camera model),
//! and the shortening of the next joint-1 step so that the predicted image position keeps
//! `border_margin_px` from the border ([`PlaneMotion::allowed_step`]).
//! Also [`ObjectMemory`]: the effector disc is drawn over the cube when it passes in front
//! of it, so near the goal the cube's blob loses the covered part (or splits, or vanishes)
//! and its centroid jumps by several px; the object is taken as last seen clear of the
//! effector while their boxes overlap.
//! Never: sends anything (the controller does, through the guards), or guesses a motion it
//! has not measured: before the first measurement a step is at most `plane_first_step_deg`,
//! and a later step at most doubles the one it was measured on.

use super::settings::ReachSettings;
use crate::perception::Blob;

/// Boxes closer than this (px) count as overlapping (the blobs' edges are noisy).
const OVERLAP_MARGIN_PX: i32 = 2;

fn overlaps(a: &Blob, b: &Blob) -> bool {
    let m = OVERLAP_MARGIN_PX;
    i32::from(a.x_min) <= i32::from(b.x_max) + m
        && i32::from(b.x_min) <= i32::from(a.x_max) + m
        && i32::from(a.y_min) <= i32::from(b.y_max) + m
        && i32::from(b.y_min) <= i32::from(a.y_max) + m
}

/// The object's blob as last seen clear of the effector. The object does not move during an
/// approach (an object that moves while covered is seen again once uncovered).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObjectMemory {
    clear: Option<Blob>,
}

impl ObjectMemory {
    /// The object as last seen clear of the effector (its whole blob), if ever.
    pub fn clear(&self) -> Option<Blob> {
        self.clear
    }

    /// The object to servo to on this frame: as seen when the effector does not touch it;
    /// the remembered one while the effector's box overlaps it (or hides it entirely: the
    /// object unseen while the effector covers where it was).
    pub fn object(&mut self, seen: Option<&Blob>, effector: Option<&Blob>) -> Option<Blob> {
        let covering = |o: &Blob| effector.is_some_and(|g| overlaps(g, o));
        match (seen, self.clear) {
            (Some(o), _) if !covering(o) => {
                self.clear = Some(*o);
                Some(*o)
            }
            (Some(o), remembered) => Some(remembered.unwrap_or(*o)),
            (None, Some(r)) if covering(&r) => Some(r),
            (None, _) => None,
        }
    }
}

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
    /// A border margin learned from where the effector vanished (px; 0 = none): a webcam
    /// may lose the disc before its edge reaches the border (vignetting, distortion, light).
    lost_margin_px: f32,
}

impl PlaneMotion {
    /// The effector's measured image motion per degree of joint 1 (u, v), if measured.
    pub fn rate(&self) -> Option<[f32; 2]> {
        self.rate
    }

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

    /// The effector vanished with `distance_px` (its last seen centroid) left to the nearest
    /// border: from now on keep it 10 px further inside than that.
    pub fn lost_at(&mut self, distance_px: f32) {
        if distance_px.is_finite() {
            self.lost_margin_px = self.lost_margin_px.max(distance_px + 10.0);
        }
    }

    /// The largest part of the wanted step `d1` (same sign, degrees) that keeps the
    /// effector's predicted position `border_margin_px` inside the image. With no measurement
    /// yet: at most `plane_first_step_deg`; then at most twice the measured step.
    pub fn allowed_step(&self, effector_px: [f32; 2], d1: f32, reach: &ReachSettings) -> f32 {
        let cap = match self.last_step_deg {
            Some(last) => 2.0 * last,
            None => reach.plane_first_step_deg,
        };
        self.keep_inside(effector_px, clamp_mag(d1, cap), reach)
    }

    /// The largest part of `d1` that keeps the effector's predicted position
    /// `border_margin_px` inside the image (no cap on the step: the depth stage's joint-1
    /// part, bounded by `depth_step_bound_deg`, near the object, which is in view). With no
    /// measured motion: `d1`.
    pub fn keep_inside(&self, effector_px: [f32; 2], d1: f32, reach: &ReachSettings) -> f32 {
        let Some(rate) = self.rate else {
            return d1;
        };
        let m = reach.border_margin_px.max(self.lost_margin_px);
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

    fn blob(cx: f32, cy: f32, half: u16, area: u32) -> Blob {
        Blob {
            area,
            cx,
            cy,
            x_min: cx as u16 - half,
            y_min: cy as u16 - half,
            x_max: cx as u16 + half,
            y_max: cy as u16 + half,
        }
    }

    #[test]
    fn the_object_covered_by_the_effector_is_taken_as_last_seen_clear() {
        let mut m = ObjectMemory::default();
        let cube = blob(300.0, 200.0, 10, 400);
        let far = blob(400.0, 300.0, 7, 150);
        assert_eq!(m.object(Some(&cube), Some(&far)), Some(cube));
        // The disc over the cube: the cube's blob shrinks and its centroid jumps.
        let near = blob(302.0, 203.0, 7, 150);
        let bitten = blob(295.0, 196.0, 10, 120);
        assert_eq!(m.object(Some(&bitten), Some(&near)), Some(cube));
        // Hidden entirely behind the disc: still the remembered cube.
        assert_eq!(m.object(None, Some(&near)), Some(cube));
        // Not seen and not covered: missing.
        assert_eq!(m.object(None, Some(&far)), None);
        // Clear again: the new view is taken (the object may have moved).
        let moved = blob(250.0, 180.0, 10, 390);
        assert_eq!(m.object(Some(&moved), Some(&far)), Some(moved));
        // Never seen clear: what is seen.
        let mut fresh = ObjectMemory::default();
        assert_eq!(fresh.object(Some(&bitten), Some(&near)), Some(bitten));
    }

    #[test]
    fn first_step_is_small_then_predicted_from_the_measured_motion() {
        // A first step of 2° (the program's is 8°: the arithmetic below is in 2° units).
        let r = ReachSettings {
            plane_first_step_deg: 2.0,
            ..ReachSettings::PROGRAM
        };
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
        // Lost with 40 px left to the border: the margin grows from 25 to 50 px. At v = 415,
        // 7.5 px/° predicted: 4° fit inside 25 px (30 px of motion, 40 px of room), only 2°
        // inside 50 px (15 px of room).
        let mut m2 = PlaneMotion::default();
        m2.sent([300.0, 300.0], 2.0);
        m2.observe([300.0, 310.0]);
        assert_eq!(m2.allowed_step([300.0, 415.0], 15.0, &r), 4.0);
        m2.lost_at(40.0);
        let s = m2.allowed_step([300.0, 415.0], 15.0, &r);
        assert!((s - 2.0).abs() < 1e-4, "{s}");
        // Without a measurement, an undo halves the step.
        let mut m = PlaneMotion::default();
        m.undone(2.0);
        assert_eq!(m.allowed_step([300.0, 300.0], 15.0, &r), 1.0);
    }

    #[test]
    fn only_pure_joint_one_moves_are_measured() {
        let r = ReachSettings {
            plane_first_step_deg: 2.0,
            ..ReachSettings::PROGRAM
        };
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
