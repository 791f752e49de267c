//! The floor guard (DESIGN.md §4 invariant 11, issue 23): no move is released whose end pose,
//! or a pose along its way, puts the gripper's lowest point below the taught floor plus its
//! margin.
//!
//! Owns: the check of one joint move against the floor with the arm's published kinematics
//! and the gripper's box (`servo_hal::arm_geometry`); the shrinking of a move that does not
//! clear it to the largest share of itself that does, and its sliding along the floor (the
//! part that lowers the gripper taken out, in joint space) when at the floor no share does.
//! Never: is used by the control law to choose a move (the controller stays uncalibrated: this
//! only refuses), holds state beyond its settings, allocates, or panics (a non-finite height
//! never clears).
//!
//! The path of an `MJ` is joint-interpolated on the Movemaster family (every joint moves at
//! once), so the poses between start and end are `θ + t·Δθ`. Besides the end (t = 1) the
//! guard checks t = ¼, ½, ¾: with the per-step bound of a few degrees the height between two
//! samples differs from their chord by far less than the margin.

use servo_hal::arm_geometry::{GripperGeometry, Joints};

use super::settings::FloorSettings;

/// The shares of a move checked besides its end.
const PATH_SAMPLES: [f64; 4] = [0.25, 0.5, 0.75, 1.0];
/// A move that does not clear is tried at `k / SHRINK_STEPS` of itself, largest first.
const SHRINK_STEPS: i32 = 8;

/// The floor guard of one run.
#[derive(Clone, Copy, Debug)]
pub struct FloorGuard {
    lowest_allowed_mm: f64,
    gripper: GripperGeometry,
}

fn pose_deg(from_cd: &[i32; 5], inc_cd: &[i32; 5], t: f64) -> Joints {
    let mut j = [0.0; 5];
    for (k, v) in j.iter_mut().enumerate() {
        *v = (f64::from(from_cd[k]) + t * f64::from(inc_cd[k])) / 100.0;
    }
    j
}

impl FloorGuard {
    pub fn new(settings: &FloorSettings) -> Self {
        Self {
            lowest_allowed_mm: settings.lowest_allowed_mm(),
            gripper: settings.gripper,
        }
    }

    /// The gripper's lowest point (mm, base frame) at joint angles `theta_cd` (centidegrees).
    pub fn lowest_mm(&self, theta_cd: &[i32; 5]) -> f64 {
        self.gripper.lowest_z(&pose_deg(theta_cd, &[0; 5], 0.0))
    }

    /// True when the move `inc_cd` from `from_cd` (centidegrees) keeps the gripper above the
    /// floor plus margin at its end and along its way.
    pub fn clears(&self, from_cd: &[i32; 5], inc_cd: &[i32; 5]) -> bool {
        PATH_SAMPLES.iter().all(|&t| {
            let low = self.gripper.lowest_z(&pose_deg(from_cd, inc_cd, t));
            low >= self.lowest_allowed_mm // false for NaN
        })
    }

    /// The largest share `k/8` (k from `ks`, largest first) of `inc_cd`, each joint rounded
    /// towards zero to a multiple of `res_cd`, that clears the floor.
    pub fn shrink(
        &self,
        from_cd: &[i32; 5],
        inc_cd: &[i32; 5],
        res_cd: i32,
        ks: core::ops::RangeInclusive<i32>,
    ) -> Option<[i32; 5]> {
        ks.rev().find_map(|k| {
            let part = inc_cd.map(|c| {
                let scaled = c * k / SHRINK_STEPS; // |c| ≤ 99,999: no overflow
                scaled - scaled % res_cd
            });
            (part.iter().any(|&c| c != 0) && self.clears(from_cd, &part)).then_some(part)
        })
    }

    /// The largest share `k/8` (k = 7 … 1) of `inc_cd` that clears the floor (see
    /// [`FloorGuard::shrink`]); `None` when none does.
    pub fn fit(&self, from_cd: &[i32; 5], inc_cd: &[i32; 5], res_cd: i32) -> Option<[i32; 5]> {
        self.shrink(from_cd, inc_cd, res_cd, 1..=SHRINK_STEPS - 1)
    }

    /// The move slid along the floor: `inc_cd` without its part that lowers the gripper (along
    /// the gradient of its lowest point in joint space), plus a rise of [`SLIDE_RISE_MM`], on
    /// the resolution. `None` when the move does not lower the gripper (sliding cannot help)
    /// or the gradient vanishes. Not checked against anything: the guards bound it and check
    /// it (the step bound, the windows, the floor) before they release it.
    pub fn slide(&self, from_cd: &[i32; 5], inc_cd: &[i32; 5], res_cd: i32) -> Option<[i32; 5]> {
        // Central differences over ±0.1° per joint (the height is smooth there but where the
        // lowest corner changes: then one side's corner, which is as safe).
        let h = 10i32;
        let mut g = [0.0f64; 5];
        for (j, gj) in g.iter_mut().enumerate() {
            let (mut up, mut down) = (*from_cd, *from_cd);
            up[j] += h;
            down[j] -= h;
            *gj = (self.lowest_mm(&up) - self.lowest_mm(&down)) / f64::from(2 * h);
        }
        let g2: f64 = g.iter().map(|v| v * v).sum();
        let d: f64 = g.iter().zip(inc_cd).map(|(a, &b)| a * f64::from(b)).sum();
        if g2 <= 1e-12 || g2.is_nan() || d >= 0.0 || d.is_nan() {
            return None;
        }
        let k = (d - SLIDE_RISE_MM) / g2;
        let mut out = [0i32; 5];
        for j in 0..5 {
            let v = f64::from(inc_cd[j]) - k * g[j];
            let r = f64::from(res_cd);
            out[j] = (libm::round(v / r) * r) as i32; // |v| stays far below i32's range
        }
        out.iter().any(|&c| c != 0).then_some(out)
    }
}

/// What a slid move raises the gripper's lowest point by, to first order (mm).
pub const SLIDE_RISE_MM: f64 = 0.5;

#[cfg(test)]
mod tests {
    use super::*;

    /// W,S,E,P,R = 0,30,90,60,0 points the approach axis straight down; the tool point is at
    /// z = 340.2 − 208·… (see arm_geometry's tests); the floor is set a little below it.
    const DOWN_CD: [i32; 5] = [0, 3000, 9000, 6000, 0];

    fn guard_with_floor_below_by(mm: f64) -> FloorGuard {
        let g = GripperGeometry::DEFAULT;
        let low = g.lowest_z(&[0.0, 30.0, 90.0, 60.0, 0.0]);
        FloorGuard::new(&FloorSettings {
            floor_mm: (low - mm) as f32,
            floor_margin_mm: 0.0,
            gripper: g,
        })
    }

    #[test]
    fn a_move_that_keeps_the_gripper_up_clears() {
        let f = guard_with_floor_below_by(50.0);
        assert!(f.clears(&DOWN_CD, &[0, -200, 0, 0, 0])); // shoulder back: up
        assert!(f.clears(&DOWN_CD, &[300, 0, 0, 0, 0])); // waist: same height
    }

    #[test]
    fn a_move_down_through_the_floor_does_not_clear() {
        let f = guard_with_floor_below_by(5.0);
        // Shoulder forward 5°: the tool point sinks by far more than 5 mm.
        assert!(!f.clears(&DOWN_CD, &[0, 500, 0, 0, 0]));
    }

    #[test]
    fn fit_shrinks_the_move_to_what_clears_and_keeps_its_direction() {
        let f = guard_with_floor_below_by(5.0);
        let inc = [0, 500, 0, 0, 0];
        let part = f.fit(&DOWN_CD, &inc, 10).expect("a part of it clears");
        assert!(part[1] > 0 && part[1] < 500, "{part:?}");
        assert_eq!(part[1] % 10, 0);
        assert!(f.clears(&DOWN_CD, &part));
        // One more eighth would not clear.
        let next = (part[1] + 500 / 8).min(500);
        assert!(!f.clears(&DOWN_CD, &[0, next, 0, 0, 0]));
    }

    #[test]
    fn fit_gives_nothing_when_the_gripper_is_on_the_floor() {
        let f = guard_with_floor_below_by(0.0);
        assert_eq!(f.fit(&DOWN_CD, &[0, 500, 0, 0, 0], 10), None);
    }

    #[test]
    fn a_path_that_dips_between_two_clear_poses_does_not_clear() {
        // The wrist pitch swung from 30° to 90° through 60°, where the approach axis points
        // straight down: the tool swings on its 208 mm arc and is lowest in the middle.
        let g = GripperGeometry::DEFAULT;
        let from = [0, 3000, 9000, 3000, 0];
        let swing = [0, 0, 0, 6000, 0];
        let end_low = g.lowest_z(&pose_deg(&from, &swing, 1.0));
        let mid_low = g.lowest_z(&pose_deg(&from, &swing, 0.5));
        assert!(mid_low < end_low - 1.0, "{mid_low} {end_low}");
        let f = FloorGuard::new(&FloorSettings {
            floor_mm: ((mid_low + end_low) / 2.0) as f32,
            floor_margin_mm: 0.0,
            gripper: g,
        });
        assert!(f.lowest_mm(&from) > f.lowest_allowed_mm);
        assert!(
            !f.clears(&from, &swing),
            "the end clears, its middle does not"
        );
    }

    #[test]
    fn non_finite_geometry_never_clears() {
        let f = FloorGuard {
            lowest_allowed_mm: f64::NAN,
            gripper: GripperGeometry::DEFAULT,
        };
        assert!(!f.clears(&DOWN_CD, &[0, 100, 0, 0, 0]));
    }
}
