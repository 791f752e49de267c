//! `broyden`: uncalibrated visual servoing with the image Jacobian estimated online by
//! Broyden's rank-one update (Jägersand, Fuentes & Nelson 1997).
//!
//! Owns: [`BroydenEstimate`] (the 2×3 estimate of ∂(u, v)/∂(θ2, θ3, θ4), its update from the
//! observed effector motion and the released move, and the step it asks for), and
//! [`BroydenPolicy`], which starts the estimate from exploratory moves — one move of
//! [`EXPLORE_DEG`] per joint, each giving one column Δs/Δθ_j — and then servoes with
//! dθ = J⁺ (λ e) (λe from the core, scaled to the step bound), updating after every move:
//! J ← J + ((Δs − J Δθ) Δθᵀ) / (Δθᵀ Δθ).
//! Never: uses the camera model or the kinematics; its only inputs are the image positions
//! and the moves the guards actually released (`last_sent_deg`, so a clamped move updates
//! the estimate with what the arm really did).

use super::{pinv_solve, scale_to_bound, to_f32, Jacobian, JACOBIAN_DISPLACEMENT_PX};
use servo::control::{ApproachContext, ApproachPolicy};

/// Size of each exploratory move, degrees.
pub const EXPLORE_DEG: f64 = 2.0;
/// Moves smaller than this (norm, degrees) do not update the estimate (noise would dominate).
const MIN_UPDATE_DEG: f64 = 0.05;
/// Damping of the pseudo-inverse (px/deg).
const DAMPING: f64 = 0.05;

/// The online Jacobian estimate and what the last step was taken from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BroydenEstimate {
    pub jacobian: Jacobian,
    /// Effector position (px) on the decision frame of the last move.
    last_position: Option<[f64; 2]>,
    /// Rank-one updates applied.
    pub updates: u32,
}

impl BroydenEstimate {
    pub fn new(jacobian: Jacobian) -> BroydenEstimate {
        BroydenEstimate {
            jacobian,
            last_position: None,
            updates: 0,
        }
    }

    /// The observed motion since the last step, if the last move is known.
    fn observed(&self, ctx: &ApproachContext) -> Option<([f64; 2], [f64; 3])> {
        let s0 = self.last_position?;
        let sent = ctx.last_sent_deg?;
        let s = ctx.effector_px.map(f64::from);
        Some(([s[0] - s0[0], s[1] - s0[1]], sent.map(f64::from)))
    }

    /// Broyden's update with the motion observed since the last step (if any).
    pub fn update(&mut self, ctx: &ApproachContext) {
        let Some((ds, dq)) = self.observed(ctx) else {
            return;
        };
        let n2: f64 = dq.iter().map(|v| v * v).sum();
        if !(n2.is_finite() && n2 >= MIN_UPDATE_DEG * MIN_UPDATE_DEG) {
            return;
        }
        let j = &mut self.jacobian;
        for (r, row) in j.iter_mut().enumerate() {
            let predicted: f64 = (0..3).map(|k| row[k] * dq[k]).sum();
            let residual = ds[r] - predicted;
            for (k, cell) in row.iter_mut().enumerate() {
                *cell += residual * dq[k] / n2;
            }
        }
        self.updates += 1;
    }

    /// Remembers the decision frame's position for the next update.
    pub fn mark(&mut self, ctx: &ApproachContext) {
        self.last_position = Some(ctx.effector_px.map(f64::from));
    }

    /// The image motion the estimate expects of `dq` (px).
    pub fn predict(&self, dq: &[f32; 3]) -> [f32; 2] {
        self.jacobian
            .map(|row| (0..3).map(|k| row[k] * f64::from(dq[k])).sum::<f64>() as f32)
    }

    /// dθ = J⁺ d, scaled to `bound_deg`.
    pub fn step(&self, d: [f32; 2], bound_deg: f64) -> [f32; 3] {
        match pinv_solve(&self.jacobian, d.map(f64::from), DAMPING) {
            Some(x) => to_f32(scale_to_bound(x, bound_deg)),
            None => [f32::NAN; 3],
        }
    }
}

/// Exploration, then Broyden servoing.
pub struct BroydenPolicy {
    bound_deg: f64,
    /// Columns measured so far by the exploratory moves.
    explored: Vec<[f64; 2]>,
    last_position: Option<[f64; 2]>,
    estimate: Option<BroydenEstimate>,
}

impl BroydenPolicy {
    pub fn new(bound_deg: f64) -> BroydenPolicy {
        BroydenPolicy {
            bound_deg,
            explored: Vec::new(),
            last_position: None,
            estimate: None,
        }
    }

    #[cfg(test)]
    pub fn estimate(&self) -> Option<&BroydenEstimate> {
        self.estimate.as_ref()
    }
}

impl ApproachPolicy for BroydenPolicy {
    fn displacement_range(&self, _zone: usize) -> [(f32, f32); 2] {
        let c = JACOBIAN_DISPLACEMENT_PX;
        [(-c, c), (-c, c)]
    }

    fn increments(&mut self, ctx: &ApproachContext) -> [f32; 3] {
        if let Some(est) = &mut self.estimate {
            est.update(ctx);
            est.mark(ctx);
            return est.step(ctx.displacement_px, self.bound_deg);
        }
        let s = ctx.effector_px.map(f64::from);
        // The column of the joint explored by the previous move (what was really sent).
        if let (Some(s0), Some(sent)) = (self.last_position, ctx.last_sent_deg) {
            let k = self.explored.len();
            let dq = f64::from(sent[k]);
            if dq.abs() >= MIN_UPDATE_DEG {
                self.explored
                    .push([(s[0] - s0[0]) / dq, (s[1] - s0[1]) / dq]);
            } else {
                // Clamped away at a joint limit: that joint contributes nothing here.
                self.explored.push([0.0, 0.0]);
            }
        }
        self.last_position = Some(s);
        let k = self.explored.len();
        if k < 3 {
            let mut m = [0.0f32; 3];
            m[k] = EXPLORE_DEG as f32;
            return m;
        }
        let c = &self.explored;
        let jac = [[c[0][0], c[1][0], c[2][0]], [c[0][1], c[1][1], c[2][1]]];
        let mut est = BroydenEstimate::new(jac);
        est.mark(ctx);
        let step = est.step(ctx.displacement_px, self.bound_deg);
        self.estimate = Some(est);
        step
    }

    /// The estimate's prediction (the step is scaled to the bound, not `d`); none for an
    /// exploratory move.
    fn expected_motion(&self, _ctx: &ApproachContext, increments: &[f32; 3]) -> Option<[f32; 2]> {
        self.estimate.as_ref().map(|e| e.predict(increments))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx(s: [f32; 2], sent: Option<[f32; 3]>, d: [f32; 2]) -> ApproachContext {
        ApproachContext {
            zone: 1,
            theta_deg: [0.0; 5],
            effector_px: s,
            object_px: [0.0; 2],
            error_px: d,
            displacement_px: d,
            last_sent_deg: sent,
            iteration: 0,
            seq: 0,
            t_us: 0,
        }
    }

    /// A linear "arm": s = s0 + J θ.
    fn image(j: &Jacobian, q: [f64; 3]) -> [f32; 2] {
        [0, 1].map(|r| (300.0 + (0..3).map(|k| j[r][k] * q[k]).sum::<f64>()) as f32)
    }

    #[test]
    fn exploration_measures_the_jacobian_of_a_linear_arm_and_then_converges() {
        let truth: Jacobian = [[4.0, -2.0, 1.0], [1.5, 3.0, -6.0]];
        let mut p = BroydenPolicy::new(5.0);
        let mut q = [0.0f64; 3];
        let target = [330.0f32, 280.0f32];
        let mut last = None;
        for _ in 0..20 {
            let s = image(&truth, q);
            let e = [target[0] - s[0], target[1] - s[1]];
            let d = [0.5 * e[0], 0.5 * e[1]];
            let m = p.increments(&ctx(s, last, d));
            for k in 0..3 {
                q[k] += f64::from(m[k]);
            }
            last = Some(m);
        }
        let est = p.estimate().unwrap();
        for (got, want) in est.jacobian.iter().flatten().zip(truth.iter().flatten()) {
            assert!((got - want).abs() < 1e-3, "{est:?}");
        }
        let s = image(&truth, q);
        assert!((s[0] - target[0]).abs() < 0.01 && (s[1] - target[1]).abs() < 0.01);
    }

    #[test]
    fn broyden_update_makes_the_estimate_agree_with_the_last_move() {
        let mut est = BroydenEstimate::new([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        est.mark(&ctx([100.0, 100.0], None, [0.0; 2]));
        let dq = [1.0f32, 2.0, -1.0];
        est.update(&ctx([105.0, 97.0], Some(dq), [0.0; 2]));
        for (r, want) in [5.0, -3.0].iter().enumerate() {
            let got: f64 = (0..3).map(|k| est.jacobian[r][k] * f64::from(dq[k])).sum();
            assert!((got - want).abs() < 1e-9);
        }
        assert_eq!(est.updates, 1);
    }
}
