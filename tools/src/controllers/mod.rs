//! The approach controllers compared by `servo-tools eval` and run by `servo-tools sim`.
//!
//! Owns: the controller names ([`ControllerName`]), the one interface they share (each is a
//! `servo::control::ApproachPolicy` driving joints 2–4 after the core's joint-1 plane step,
//! boxed as [`BoxedApproach`]), what building them needs ([`Resources`]), and the small 2×3
//! linear algebra they have in common (pseudo-inverse, step scaling).
//! Never: sends anything or bypasses the core's guards: every increment goes through the same
//! `Controller` (step bound, joint limits minus margin, re-parse) as the firmware's own nets.

pub mod broyden;
pub mod hybrid;
pub mod ibvs;
pub mod learned;

use servo::control::{ApproachContext, ApproachPolicy, ControlSettings};
use servo_hal::sim::camera::Camera;
use servo_models::ServoModel;
use std::sync::Arc;

/// Every controller, in the order of the tables.
pub const ALL: [ControllerName; 5] = [
    ControllerName::LearnedThesis,
    ControllerName::Learned,
    ControllerName::Ibvs,
    ControllerName::Broyden,
    ControllerName::Hybrid,
];

/// The controllers by name (`--controller NAME`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum ControllerName {
    /// The model compiled into the firmware: the thesis's 4-3-1 nets per joint and zone, run
    /// by the firmware's own approach code.
    LearnedThesis,
    /// Nets trained at start-up on more babbling data with more hidden units (host-side).
    Learned,
    /// Classic IBVS with the true image×arm Jacobian of the simulator (the calibrated ideal).
    Ibvs,
    /// Uncalibrated: Jacobian from exploratory moves, refined by Broyden's rank-one update.
    Broyden,
    /// The learned nets' Jacobian as the initial estimate, refined by Broyden.
    Hybrid,
}

impl ControllerName {
    pub fn as_str(&self) -> &'static str {
        match self {
            ControllerName::LearnedThesis => "learned-thesis",
            ControllerName::Learned => "learned",
            ControllerName::Ibvs => "ibvs",
            ControllerName::Broyden => "broyden",
            ControllerName::Hybrid => "hybrid",
        }
    }

    /// Whether the controller needs the nets trained at start-up.
    pub fn needs_learned_nets(&self) -> bool {
        matches!(self, ControllerName::Learned | ControllerName::Hybrid)
    }
}

/// What building a controller may need.
#[derive(Clone)]
pub struct Resources {
    /// The nets of `learned` (and `hybrid`); `None` when neither is asked for.
    pub learned: Option<Arc<learned::LearnedNets>>,
    /// The simulator's camera (for `ibvs` only).
    pub camera: Camera,
    /// The model of `learned-thesis` and of the core's joint-1 plane step: the compiled-in
    /// `servo_models::DEFAULT`, or the one re-learned for a camera placement (`eval
    /// --camera`, `--cameras`).
    pub model: ServoModel,
}

/// Any approach policy, behind one type (the core's `Controller` is generic over it).
pub struct BoxedApproach(pub Box<dyn ApproachPolicy + Send>);

impl ApproachPolicy for BoxedApproach {
    fn displacement_range(&self, zone: usize) -> [(f32, f32); 2] {
        self.0.displacement_range(zone)
    }
    fn increments(&mut self, ctx: &ApproachContext) -> [f32; 3] {
        self.0.increments(ctx)
    }
    fn expected_motion(&self, ctx: &ApproachContext, increments: &[f32; 3]) -> Option<[f32; 2]> {
        self.0.expected_motion(ctx, increments)
    }
}

/// Builds controller `name` for one episode (fresh state: Broyden estimates start over).
pub fn build(
    name: ControllerName,
    res: &Resources,
    settings: &ControlSettings,
) -> Result<BoxedApproach, String> {
    let bound = step_bound_deg(settings);
    let policy: Box<dyn ApproachPolicy + Send> = match name {
        ControllerName::LearnedThesis => Box::new(
            servo::control::LearnedApproach::new(&res.model)
                .map_err(|e| format!("learned-thesis model: {e}"))?,
        ),
        ControllerName::Learned => Box::new(learned::LearnedPolicy::new(nets(res, name)?)),
        ControllerName::Ibvs => Box::new(ibvs::Ibvs::new(res.camera, bound)),
        ControllerName::Broyden => Box::new(broyden::BroydenPolicy::new(bound)),
        ControllerName::Hybrid => Box::new(hybrid::Hybrid::new(nets(res, name)?, bound)),
    };
    Ok(BoxedApproach(policy))
}

fn nets(res: &Resources, name: ControllerName) -> Result<Arc<learned::LearnedNets>, String> {
    res.learned
        .clone()
        .ok_or_else(|| format!("{}: the learned nets were not trained", name.as_str()))
}

/// The per-step bound of joints 2..4 (the smallest of the three), degrees.
pub fn step_bound_deg(settings: &ControlSettings) -> f64 {
    let b = &settings.step_bound_deg;
    f64::from(b[1].min(b[2]).min(b[3]))
}

/// Largest wanted image displacement (px, each axis) the Jacobian controllers accept: gain·e
/// is clamped to it, as the nets' trained range clamps theirs.
pub const JACOBIAN_DISPLACEMENT_PX: f32 = 60.0;

/// An image Jacobian of the effector w.r.t. joints 2, 3, 4: rows u, v; px per degree.
pub type Jacobian = [[f64; 3]; 2];

/// Damped pseudo-inverse solve: dθ = Jᵀ (J Jᵀ + μ² I)⁻¹ d (the minimum-norm joint move for
/// a full-rank J; μ keeps it bounded near singularities). `None` when J is degenerate.
pub fn pinv_solve(j: &Jacobian, d: [f64; 2], mu: f64) -> Option<[f64; 3]> {
    let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let a = dot(&j[0], &j[0]) + mu * mu;
    let b = dot(&j[0], &j[1]);
    let c = dot(&j[1], &j[1]) + mu * mu;
    let det = a * c - b * b;
    if !(det.is_finite() && det.abs() > 1e-12) {
        return None;
    }
    // y = (J Jᵀ + μ² I)⁻¹ d
    let y = [(c * d[0] - b * d[1]) / det, (a * d[1] - b * d[0]) / det];
    let x = [0, 1, 2].map(|k| j[0][k] * y[0] + j[1][k] * y[1]);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Scales `d` so that no component exceeds `bound` in magnitude (direction kept).
pub fn scale_to_bound(d: [f64; 3], bound: f64) -> [f64; 3] {
    let m = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if m > bound && m.is_finite() {
        d.map(|v| v * bound / m)
    } else {
        d
    }
}

/// The pseudo-inverse of a 3×2 matrix `m` (columns = joint moves per px of u and of v):
/// the 2×3 forward Jacobian consistent with it (`pinv(m) · m = I`). `None` if degenerate.
pub fn pinv_3x2(m: &[[f64; 2]; 3]) -> Option<Jacobian> {
    // (mᵀ m)⁻¹ mᵀ
    let col = |k: usize| [m[0][k], m[1][k], m[2][k]];
    let (c0, c1) = (col(0), col(1));
    let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (a, b, c) = (dot(&c0, &c0), dot(&c0, &c1), dot(&c1, &c1));
    let det = a * c - b * b;
    if !(det.is_finite() && det.abs() > 1e-12) {
        return None;
    }
    let inv = [[c / det, -b / det], [-b / det, a / det]];
    let mut j = [[0.0; 3]; 2];
    for (r, row) in j.iter_mut().enumerate() {
        for (k, cell) in row.iter_mut().enumerate() {
            *cell = inv[r][0] * c0[k] + inv[r][1] * c1[k];
        }
    }
    j.iter().flatten().all(|v| v.is_finite()).then_some(j)
}

/// To f32 for the core; a non-finite value stays non-finite (the guards refuse it).
pub fn to_f32(d: [f64; 3]) -> [f32; 3] {
    d.map(|v| v as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinv_solve_reaches_the_wanted_displacement_with_the_smallest_move() {
        let j: Jacobian = [[2.0, 1.0, 0.5], [-1.0, 3.0, 1.0]];
        let d = [4.0, -2.0];
        let x = pinv_solve(&j, d, 0.0).unwrap();
        for r in 0..2 {
            let got: f64 = (0..3).map(|k| j[r][k] * x[k]).sum();
            assert!((got - d[r]).abs() < 1e-9);
        }
        // Minimum norm: x lies in the row space of J (orthogonal to its null space).
        let n = [
            j[0][1] * j[1][2] - j[0][2] * j[1][1],
            j[0][2] * j[1][0] - j[0][0] * j[1][2],
            j[0][0] * j[1][1] - j[0][1] * j[1][0],
        ];
        let along: f64 = (0..3).map(|k| n[k] * x[k]).sum();
        assert!(along.abs() < 1e-9);
        assert!(pinv_solve(&[[0.0; 3]; 2], d, 0.0).is_none());
    }

    #[test]
    fn pinv_3x2_inverts_a_right_inverse() {
        let j: Jacobian = [[2.0, 1.0, 0.5], [-1.0, 3.0, 1.0]];
        let m0 = pinv_solve(&j, [1.0, 0.0], 0.0).unwrap();
        let m1 = pinv_solve(&j, [0.0, 1.0], 0.0).unwrap();
        let m = [[m0[0], m1[0]], [m0[1], m1[1]], [m0[2], m1[2]]];
        let back = pinv_3x2(&m).unwrap();
        for r in 0..2 {
            for k in 0..3 {
                assert!((back[r][k] - j[r][k]).abs() < 1e-9, "{back:?}");
            }
        }
    }

    #[test]
    fn scaling_keeps_direction() {
        let d = scale_to_bound([10.0, -2.5, 5.0], 5.0);
        assert_eq!(d, [5.0, -1.25, 2.5]);
        assert_eq!(scale_to_bound([1.0, 2.0, 3.0], 5.0), [1.0, 2.0, 3.0]);
    }
}
