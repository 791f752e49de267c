//! The controller's image goal and its depth stage (issue 14 item 2; the rules are in the
//! parent module's doc, "Depth").
//!
//! Owns: the model's goal fit as the controller holds it, where the effector should be in
//! the image ([`Controller::aim`]: the learned effector position at the object, or the
//! object's centroid), the plan of an approach move ([`Plan`]: the joint-1 part for the
//! depth or the plane's last step and, near the goal, joints 2–3, from the local Jacobian;
//! else the policy's displacement), and the move itself (the policy asked in its zone, what
//! went out measured).
//! Never: sends anything but through the controller's `release` (the guards), or uses a
//! goal fit with a non-finite number.

use super::reach::MoveKind;
use super::{clamp_range, ApproachContext, Batch, Blob, Controller, Features, Telemetry};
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

    /// The next approach move from the image error `e` (`None`: nothing to do, the image
    /// within `tolerance_px` and the depth within `depth_tolerance` or its moves used up).
    /// - Gain: `fine_gain` within `fine_radius_px`, else `gain`; halved per undone approach
    ///   move.
    /// - Depth: within `depth_radius_px` (depth stage on, moves left) the move also asks ℓ
    ///   to change by −d (0 when |d| is within [`DEPTH_AIM_SHARE`] of the tolerance, or
    ///   within the tolerance near the goal ([`DEPTH_NEAR_PX`]): then the joint-1 part only
    ///   cancels the depth change the image motion brings). The joint-1 part is solved from the
    ///   local Jacobian (a `depth_probe_deg` probe before joint 1 was measured), bounded by
    ///   `depth_step_bound_deg`, shortened to keep the effector in view, dropped below 0.05°
    ///   or the MJ resolution.
    /// - Finish: within `fine_radius_px`, once the local Jacobian is measured, joints 2–3 are
    ///   solved from it (the wrist held); else the policy is asked for gain·e less the image
    ///   motion of the joint-1 part.
    pub(super) fn plan(&self, g: &Blob, e: [f32; 2], tel: &mut Telemetry) -> Option<Plan> {
        let r = self.settings.reach;
        let norm = libm::hypotf(e[0], e[1]);
        let fine = norm <= r.fine_radius_px;
        let k = if fine {
            r.fine_gain
        } else {
            self.settings.gain
        } * self.reach.approach_scale;
        let want = [k * e[0], k * e[1]];
        let depth = self.depth_on().copied().and_then(|fit| {
            let o = self.reach.object_memory.clear()?;
            depth::depth_error(&fit, g, &o, r.image_size_px)
        });
        tel.depth_error = depth;
        let moves_left = self.reach.depth_moves < r.depth_max_moves;
        let depth_done = depth.is_none_or(|d| libm::fabsf(d) <= r.depth_tolerance) || !moves_left;
        if norm <= self.settings.tolerance_px && depth_done {
            return None;
        }
        let jac = &self.reach.finish;
        // The image motion the move will have: the policy's is at most its range.
        let expected = if fine {
            want
        } else {
            let range = self.approach.displacement_range(self.zone());
            [
                clamp_range(want[0], range[0]),
                clamp_range(want[1], range[1]),
            ]
        };
        let rate = jac
            .joint1_image_rate()
            .or(self.reach.plane_motion.rate())
            .unwrap_or([0.0, 0.0]);
        let phi = match depth {
            Some(d) if moves_left && norm <= r.depth_radius_px => {
                let share = if norm <= DEPTH_NEAR_PX {
                    1.0
                } else {
                    DEPTH_AIM_SHARE
                };
                let off = libm::fabsf(d) > share * r.depth_tolerance;
                let wanted_l = if off { -d } else { 0.0 };
                let raw = match jac.joint1_for(expected, wanted_l, rate) {
                    Some(phi) => phi,
                    None if off => -libm::copysignf(r.depth_probe_deg, d),
                    None => 0.0,
                };
                self.bounded_joint1(g, raw)
            }
            _ => 0.0,
        };
        if fine {
            if let Some(t) = jac.joints23(want, phi) {
                return Some(Plan {
                    x: want,
                    phi,
                    joints23: Some(self.within_step_bound(t)),
                    plane_step: false,
                });
            }
        }
        let x = [want[0] - rate[0] * phi, want[1] - rate[1] * phi];
        Some(Plan {
            x,
            phi,
            joints23: None,
            plane_step: false,
        })
    }

    /// Joints 2–3's increments scaled together (the direction kept) to within their step
    /// bounds: the guards would clamp each alone and turn the image motion.
    fn within_step_bound(&self, t: [f32; 2]) -> [f32; 2] {
        let b = self.settings.step_bound_deg;
        let over = (libm::fabsf(t[0]) / b[1]).max(libm::fabsf(t[1]) / b[2]);
        if over > 1.0 && over.is_finite() {
            [t[0] / over, t[1] / over]
        } else {
            t
        }
    }

    /// A depth move's joint-1 part: at most `depth_step_bound_deg`, shortened to keep the
    /// effector in view, 0 below 0.05° or the MJ resolution (it would round away: a move of
    /// nothing, again).
    fn bounded_joint1(&self, g: &Blob, raw: f32) -> f32 {
        let r = &self.settings.reach;
        let b = r.depth_step_bound_deg;
        let bounded = if !raw.is_finite() {
            0.0
        } else {
            raw.max(-b).min(b)
        };
        let phi = self
            .reach
            .plane_motion
            .keep_inside([g.cx, g.cy], bounded, r);
        let res_deg = self.settings.mj_resolution_centideg() as f32 / 100.0;
        if libm::fabsf(phi) < MIN_DEPTH_STEP_DEG.max(res_deg) {
            0.0
        } else {
            phi
        }
    }

    /// One approach move (joints 2..4, and joint 1 for the depth or for the plane step that
    /// rides on it) towards the object, as planned ([`Self::plan`]): joints 2–3 as the
    /// finish solved them, or the policy's increments for the displacement clamped to its
    /// range (the zone from the dead-reckoned θ1 after the move). The local Jacobian
    /// measures every move.
    pub(super) fn approach_move(
        &mut self,
        g: &Blob,
        o: &Blob,
        plan: Plan,
        f: &Features,
        tel: &mut Telemetry,
        batch: &mut Batch,
    ) {
        let e = self.image_error(g, o);
        let theta = self.guards.theta_deg();
        let kind = if plan.plane_step {
            MoveKind::PlaneApproach
        } else {
            MoveKind::Approach
        };
        // The zone of the plane the move ends in (the same but for a plane step).
        let zone = match kind {
            MoveKind::PlaneApproach => self.zone_at(theta[0] + plan.phi),
            _ => self.zone(),
        };
        tel.zone = Some(zone as u8);
        // The joint-1 part's image motion, where joint 1's image rate was measured.
        let rate = match kind {
            MoveKind::PlaneApproach => self.reach.plane_motion.rate(),
            _ => self
                .reach
                .finish
                .joint1_image_rate()
                .or(self.reach.plane_motion.rate()),
        };
        let joint1_motion = match rate {
            _ if plan.phi == 0.0 => Some([0.0, 0.0]),
            Some(r) => Some([r[0] * plan.phi, r[1] * plan.phi]),
            None => None,
        };
        // What the model expects the move to do in the image: joints 2–3 solved for the
        // whole of `x` (the joint-1 part included), or what the policy expects of its
        // increments (the displacement it was asked for) plus the joint-1 part's motion.
        let (inc, predicted) = if let Some([t2, t3]) = plan.joints23 {
            ([t2, t3, 0.0], Some(plan.x))
        } else {
            let range = self.approach.displacement_range(zone);
            let d = [
                clamp_range(plan.x[0], range[0]),
                clamp_range(plan.x[1], range[1]),
            ];
            tel.displacement_px = Some(d);
            let ctx = ApproachContext {
                zone,
                theta_deg: theta,
                effector_px: [g.cx, g.cy],
                object_px: [o.cx, o.cy],
                error_px: e,
                displacement_px: d,
                last_sent_deg: self.last_sent_approach,
                iteration: self.iteration,
                seq: f.seq,
                t_us: f.t_us,
            };
            let inc = if d.iter().all(|v| v.is_finite()) {
                self.approach.increments(&ctx)
            } else {
                [f32::NAN; 3]
            };
            let expected = self.approach.expected_motion(&ctx, &inc);
            let predicted = match (expected, joint1_motion) {
                (Some(x), Some(m)) => Some([x[0] + m[0], x[1] + m[1]]),
                _ => None,
            };
            (inc, predicted)
        };
        let requested = [plan.phi, inc[0], inc[1], inc[2], 0.0];
        self.release(requested, predicted, kind, f.t_us, tel, batch);
        let Some(sent) = tel.sent_deg else {
            return;
        };
        match kind {
            // Joint 1's part is the plane's: not a depth move, nor the policy's alone.
            MoveKind::PlaneApproach => {}
            _ if sent[0] != 0.0 => {
                self.reach.depth_moves = self.reach.depth_moves.saturating_add(1);
            }
            _ if plan.joints23.is_none() => {
                // The policy's own move of joints 2–4 alone: what it may learn from.
                self.last_sent_approach = Some([sent[1], sent[2], sent[3]]);
            }
            _ => {}
        }
        let l = depth::ell(g, self.settings.reach.image_size_px);
        self.reach.finish.sent([g.cx, g.cy], l, &sent);
    }

    /// The approach zone of the dead-reckoned θ1 (0, 1, 2).
    pub(super) fn zone(&self) -> usize {
        self.zone_at(self.guards.theta_deg()[0])
    }

    /// The approach zone of joint 1 at `theta1` degrees.
    fn zone_at(&self, theta1: f32) -> usize {
        let (z_lo, z_hi) = self.settings.zone_thresholds_deg;
        if theta1 < z_lo {
            0
        } else if theta1 > z_hi {
            2
        } else {
            1
        }
    }
}

/// The depth part of a move the image needs anyway aims for |d| within this share of
/// `depth_tolerance` (the tolerance Done needs, and so a move for the depth alone), until the
/// image error is within [`DEPTH_NEAR_PX`]. Why: d's reading is a disc's pixel count (about
/// 230 px², one pixel = 0.0044 in ℓ; a few pixels come and go with the disc's sub-pixel
/// position and with the cube behind it), and a joint-1 part near the goal disturbs the image
/// by 1–4 px (joint 1's image motion, measured on few moves, is the local model's least
/// certain column): with Done and the parts at 0.02, the last moves chased that noise, and a
/// part of 1° at 2 px cost two iterations more. A depth part riding on a longer image move
/// costs nothing. The numbers are at `depth_tolerance`.
const DEPTH_AIM_SHARE: f32 = 0.5;
/// Within this image error (px) a depth part is asked only for |d| beyond `depth_tolerance`.
const DEPTH_NEAR_PX: f32 = 5.0;

/// One approach move: the displacement to ask of the policy (px, before its range clamp),
/// the joint-1 part (degrees), joints 2–3's increments when the finish solved them (then the
/// policy is not asked), and whether the joint-1 part is the plane's last step (else it is
/// the depth's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Plan {
    pub(super) x: [f32; 2],
    pub(super) phi: f32,
    pub(super) joints23: Option<[f32; 2]>,
    pub(super) plane_step: bool,
}
