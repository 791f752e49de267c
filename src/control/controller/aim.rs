//! The controller's image goal and its depth stage (issue 14 item 2; the rules are in the
//! parent module's doc, "Depth").
//!
//! Owns: the model's goal fit as the controller holds it, where the effector should be in
//! the image ([`Controller::aim`]: the learned effector position at the object, or the
//! object's centroid), and the joint-1 part of an approach move for the depth.
//! Never: sends anything (the approach move does, through the guards), or uses a goal fit
//! with a non-finite number.

use super::{Blob, Controller, Telemetry};
use crate::control::depth::{self, MIN_DEPTH_STEP_DEG};
use crate::control::policy::{ApproachPolicy, PlanePolicy};
use servo_models::GoalFit;

impl<A: ApproachPolicy, P: PlanePolicy> Controller<A, P> {
    /// The depth goal of the model the policies came from (`None`: image only).
    /// [`Controller::new`] takes the model's own.
    pub fn with_goal(mut self, goal: Option<GoalFit>) -> Self {
        self.goal = goal.filter(|g| {
            g.coef.iter().flatten().all(|c| c.is_finite())
                && g.input_range
                    .iter()
                    .all(|&(lo, hi)| lo.is_finite() && hi.is_finite() && hi > lo)
        });
        self
    }

    /// The depth stage runs: a usable goal fit, `depth_tolerance` > 0 and a finish stage.
    pub(super) fn depth_on(&self) -> Option<&GoalFit> {
        let r = &self.settings.reach;
        self.goal
            .as_ref()
            .filter(|_| r.depth_tolerance > 0.0 && r.fine_radius_px > 0.0)
    }

    /// Where the effector should be in the image: the learned effector position at the
    /// object with the depth stage, else the object's centroid.
    pub(super) fn aim(&self, o: &Blob) -> [f32; 2] {
        match self.depth_on() {
            Some(g) => depth::goal_px(g, o),
            None => [o.cx, o.cy],
        }
    }

    /// The image error e = aim − c_g.
    pub(super) fn image_error(&self, g: &Blob, o: &Blob) -> [f32; 2] {
        let a = self.aim(o);
        [a[0] - g.cx, a[1] - g.cy]
    }

    /// The joint-1 part of this approach move for the depth (0: none is needed or possible).
    pub(super) fn depth_step(&mut self, g: &Blob, e: [f32; 2], tel: &mut Telemetry) -> f32 {
        let r = self.settings.reach;
        let Some(fit) = self.depth_on().copied() else {
            return 0.0;
        };
        let Some(o) = self.reach.object_memory.clear() else {
            return 0.0;
        };
        let Some(d) = depth::depth_error(&fit, g, &o, r.image_size_px) else {
            return 0.0;
        };
        tel.depth_error = Some(d);
        if libm::hypotf(e[0], e[1]) > r.depth_radius_px
            || d.abs() <= r.depth_tolerance
            || self.reach.depth.moves >= r.depth_max_moves
        {
            return 0.0;
        }
        let want = self.reach.depth.step(d, &r);
        let d1 = self.reach.plane_motion.keep_inside([g.cx, g.cy], want, &r);
        // Below the MJ resolution the part would round away (a move of nothing, again).
        let res_deg = self.settings.mj_resolution_centideg() as f32 / 100.0;
        if d1.abs() < MIN_DEPTH_STEP_DEG.max(res_deg) {
            0.0
        } else {
            d1
        }
    }
}
