//! `hybrid`: the learned nets' Jacobian as the initial estimate, refined online by Broyden.
//!
//! Owns: the initial estimate — the nets differentiated numerically at the first approach
//! frame: the columns of M = ∂(dθ2..4)/∂(du, dv) (central differences of the nets' outputs
//! around the current image position and waist angle) form the nets' inverse Jacobian, and
//! its pseudo-inverse is the forward estimate J₀ (so that J₀ M = I) — then the same servoing
//! and rank-one updates as `broyden`, with no exploratory moves; started again from the nets
//! at the current pose when [`STALL_MOVES`] moves in a row bring |e| no closer
//! ([`StallWatch`]).
//! Never: uses the camera model or the kinematics, or asks the nets on any other frame (in
//! between, the online estimate is the controller).

use super::broyden::BroydenEstimate;
use super::learned::LearnedNets;
use super::{pinv_3x2, JACOBIAN_DISPLACEMENT_PX};
use servo::control::{ApproachContext, ApproachPolicy};
use std::sync::Arc;

/// Displacement step of the numerical differentiation, px.
const H_PX: f64 = 4.0;
/// Moves without progress after which the estimate is started again from the nets at the
/// current pose: |e| not below [`PROGRESS`] × its best since the last start.
const STALL_MOVES: u32 = 3;
/// Share of the best |e| a move must get below to count as progress.
const PROGRESS: f64 = 0.9;

pub struct Hybrid {
    nets: Arc<LearnedNets>,
    bound_deg: f64,
    estimate: Option<BroydenEstimate>,
    progress: StallWatch,
}

/// Whether the Broyden estimate still makes progress. Why a restart: near a joint limit the
/// guards clamp a joint, the estimate then sees moves along one direction only (no
/// excitation of the other), grows near-singular and asks for full-bound moves along its weak
/// direction that move the image by a pixel or two, back and forth until the iteration
/// limit (measured: 10 of 500 episodes before the restart, 0 after). The nets at the
/// current pose are a fresh, well-conditioned start.
#[derive(Clone, Copy, Debug, PartialEq)]
struct StallWatch {
    /// Smallest |e| since the estimate was started, px.
    best_px: f64,
    /// Moves since |e| last got below `PROGRESS × best_px`.
    stalled: u32,
}

impl StallWatch {
    fn new() -> StallWatch {
        StallWatch {
            best_px: f64::INFINITY,
            stalled: 0,
        }
    }

    /// Counts this frame's |e|; true when the estimate should start again.
    fn stalled(&mut self, e_px: f64) -> bool {
        if e_px < PROGRESS * self.best_px {
            self.best_px = e_px;
            self.stalled = 0;
        } else {
            self.stalled += 1;
        }
        self.stalled >= STALL_MOVES
    }

    /// The estimate started again at |e| = `e_px`.
    fn restart(&mut self, e_px: f64) {
        self.best_px = e_px;
        self.stalled = 0;
    }
}

impl Hybrid {
    pub fn new(nets: Arc<LearnedNets>, bound_deg: f64) -> Hybrid {
        Hybrid {
            nets,
            bound_deg,
            estimate: None,
            progress: StallWatch::new(),
        }
    }

    /// The nets' forward Jacobian estimate at this frame.
    fn initial(&self, ctx: &ApproachContext) -> Option<super::Jacobian> {
        let (u, v) = (f64::from(ctx.effector_px[0]), f64::from(ctx.effector_px[1]));
        let t1 = f64::from(ctx.theta_deg[0]);
        let at = |d: [f64; 2]| self.nets.increments(ctx.zone, t1, u, v, d);
        let (pu, mu) = (at([H_PX, 0.0]), at([-H_PX, 0.0]));
        let (pv, mv) = (at([0.0, H_PX]), at([0.0, -H_PX]));
        let mut m = [[0.0; 2]; 3];
        for k in 0..3 {
            m[k][0] = (pu[k] - mu[k]) / (2.0 * H_PX);
            m[k][1] = (pv[k] - mv[k]) / (2.0 * H_PX);
        }
        pinv_3x2(&m)
    }
}

impl ApproachPolicy for Hybrid {
    fn displacement_range(&self, _zone: usize) -> [(f32, f32); 2] {
        let c = JACOBIAN_DISPLACEMENT_PX;
        [(-c, c), (-c, c)]
    }

    fn increments(&mut self, ctx: &ApproachContext) -> [f32; 3] {
        let e = f64::from(ctx.error_px[0]).hypot(f64::from(ctx.error_px[1]));
        let stalled = self.progress.stalled(e);
        // A fresh estimate at the start or when stalled; if the nets' Jacobian is degenerate
        // here, a stalled estimate goes on (the next frame asks again).
        let fresh = if self.estimate.is_none() || stalled {
            self.initial(ctx)
        } else {
            None
        };
        if let Some(j) = fresh {
            self.estimate = Some(BroydenEstimate::new(j));
            self.progress.restart(e);
        } else if let Some(est) = &mut self.estimate {
            est.update(ctx);
        }
        let Some(est) = &mut self.estimate else {
            return [f32::NAN; 3];
        };
        est.mark(ctx);
        est.step(ctx.displacement_px, self.bound_deg)
    }

    /// The estimate's prediction (the step is scaled to the bound, not `d`).
    fn expected_motion(&self, _ctx: &ApproachContext, increments: &[f32; 3]) -> Option<[f32; 2]> {
        self.estimate.as_ref().map(|e| e.predict(increments))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_keeps_the_estimate_and_three_moves_without_it_start_it_again() {
        let mut w = StallWatch::new();
        for e in [300.0, 200.0, 120.0, 60.0] {
            assert!(!w.stalled(e), "{e} px is progress");
        }
        // 10 % closer is needed: 55 px after 60 is not progress.
        assert!(!w.stalled(55.0));
        assert!(!w.stalled(58.0));
        assert!(w.stalled(61.0), "third move without progress");
        w.restart(61.0);
        assert!(!w.stalled(54.0), "progress against the restart's |e|");
        assert_eq!(w.best_px, 54.0);
    }
}
