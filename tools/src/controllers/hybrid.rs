//! `hybrid`: the learned nets' Jacobian as the initial estimate, refined online by Broyden.
//!
//! Owns: the initial estimate — the nets differentiated numerically at the first approach
//! frame: the columns of M = ∂(dθ2..4)/∂(du, dv) (central differences of the nets' outputs
//! around the current image position and waist angle) form the nets' inverse Jacobian, and
//! its pseudo-inverse is the forward estimate J₀ (so that J₀ M = I) — then the same servoing
//! and rank-one updates as `broyden`, with no exploratory moves.
//! Never: uses the camera model or the kinematics, or keeps asking the nets after the
//! first frame (from then on the online estimate is the controller).

use super::broyden::BroydenEstimate;
use super::learned::LearnedNets;
use super::{pinv_3x2, JACOBIAN_DISPLACEMENT_PX};
use servo::control::{ApproachContext, ApproachPolicy};
use std::sync::Arc;

/// Displacement step of the numerical differentiation, px.
const H_PX: f64 = 4.0;

pub struct Hybrid {
    nets: Arc<LearnedNets>,
    bound_deg: f64,
    estimate: Option<BroydenEstimate>,
}

impl Hybrid {
    pub fn new(nets: Arc<LearnedNets>, bound_deg: f64) -> Hybrid {
        Hybrid {
            nets,
            bound_deg,
            estimate: None,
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
        match &mut self.estimate {
            Some(est) => est.update(ctx),
            None => match self.initial(ctx) {
                Some(j) => self.estimate = Some(BroydenEstimate::new(j)),
                None => return [f32::NAN; 3],
            },
        }
        let Some(est) = &mut self.estimate else {
            return [f32::NAN; 3];
        };
        est.mark(ctx);
        est.step(ctx.displacement_px, self.bound_deg)
    }
}
