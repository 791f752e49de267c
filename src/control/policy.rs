//! The controller's two decision seams and their learned (thesis) implementations.
//!
//! Owns: [`PlanePolicy`] (joint 1: where the working plane is) and [`ApproachPolicy`]
//! (joints 2..4: the increments that move the effector by the wanted image displacement),
//! their per-frame contexts, and [`LearnedPlane`] / [`LearnedApproach`], which run the
//! compiled-in networks of `servo-models`. Alternative controllers (IBVS, Broyden, test
//! scripts injecting arbitrary outputs) implement the same traits.
//! Never: sends anything or enforces safety: whatever a policy returns (NaN, ∞, huge) goes
//! through the guards, which are the only way to the wire.

use servo_models::{ApproachNet, PlaneImageNet, PlaneNet, ServoModel, ZONES};

use super::mlp::Mlp;
use super::settings::{PlaneNetVariant, Problem, SettingsError};

/// What the plane policy sees on a decision frame in Plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneContext {
    /// Blob area of the object / blob area of the fixed mark.
    pub ratio: f32,
    /// Object centroid (u, v), px.
    pub object_px: [f32; 2],
    pub object_area: u32,
    pub fixed_area: u32,
    /// Dead-reckoned θ1, degrees.
    pub theta1_deg: f32,
}

/// Joint 1: the θ1 (degrees, absolute) that puts the arm in the object's vertical plane.
pub trait PlanePolicy {
    /// Non-finite results are refused by the guards (and fault the controller).
    fn theta1_target(&mut self, ctx: &PlaneContext) -> f32;
}

/// What the approach policy sees on a decision frame in Approach.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachContext {
    /// Zone index from the dead-reckoned θ1: 0 (θ1 < low), 1 (low ≤ θ1 ≤ high), 2 (θ1 > high).
    pub zone: usize,
    /// Dead-reckoned joint vector, degrees.
    pub theta_deg: [f32; 5],
    /// Effector centroid (u_g, v_g), px.
    pub effector_px: [f32; 2],
    /// Object centroid, px.
    pub object_px: [f32; 2],
    /// e = c_obj − c_g, px.
    pub error_px: [f32; 2],
    /// (du, dv) = gain·e clamped to [`ApproachPolicy::displacement_range`], px.
    pub displacement_px: [f32; 2],
    /// Increments of joints 2..4 released by the previous move (re-parsed), if that move was
    /// this policy's approach move of joints 2–4 alone; `None` after any other move (a plane
    /// step, an undo, a move with a joint-1 depth part, a finish move solved by the
    /// controller), so that what the image did since is this policy's move alone.
    pub last_sent_deg: Option<[f32; 3]>,
    /// Look-and-move iterations so far.
    pub iteration: u32,
    pub seq: u32,
    pub t_us: u64,
}

/// Joints 2..4: increments (degrees) for the wanted displacement.
pub trait ApproachPolicy {
    /// The (du, dv) range this policy accepts in `zone` (inclusive); the controller clamps
    /// gain·e into it. For the learned nets: the range they were trained on.
    fn displacement_range(&self, zone: usize) -> [(f32, f32); 2];
    /// dθ2, dθ3, dθ4 in degrees. Non-finite values are refused by the guards.
    fn increments(&mut self, ctx: &ApproachContext) -> [f32; 3];
    /// The effector's image motion (px) this policy expects of `increments`, which it just
    /// returned for `ctx`; the motion-evidence rule judges the move against it (`None`: no
    /// prediction, e.g. an exploratory move). The default: the displacement it was asked for
    /// (what an inverse model of the image × arm map is for).
    fn expected_motion(&self, ctx: &ApproachContext, increments: &[f32; 3]) -> Option<[f32; 2]> {
        let _ = increments;
        Some(ctx.displacement_px)
    }
}

const APPROACH_FIELDS: [[&str; 3]; ZONES] = [
    [
        "model.approach[0][0]",
        "model.approach[0][1]",
        "model.approach[0][2]",
    ],
    [
        "model.approach[1][0]",
        "model.approach[1][1]",
        "model.approach[1][2]",
    ],
    [
        "model.approach[2][0]",
        "model.approach[2][1]",
        "model.approach[2][2]",
    ],
];

type ApproachMlp = Mlp<4, { servo_models::APPROACH_HIDDEN }, 1>;

/// The thesis's per-zone, per-joint networks: dθ_j = `net[zone][j](u_g, v_g, du, dv)`.
#[derive(Clone, Copy, Debug)]
pub struct LearnedApproach {
    nets: [[ApproachMlp; 3]; ZONES],
    /// Per zone: the intersection of the three nets' (du, dv) input ranges.
    ranges: [[(f32, f32); 2]; ZONES],
}

impl LearnedApproach {
    pub fn new(model: &ServoModel) -> Result<Self, SettingsError> {
        let build = |z: usize, j: usize| -> Result<ApproachMlp, SettingsError> {
            let net: &ApproachNet = &model.approach[z][j];
            Mlp::new(net).map_err(|e| SettingsError {
                field: APPROACH_FIELDS[z][j],
                problem: Problem::Model(e),
            })
        };
        let seed = build(0, 0)?;
        let mut nets = [[seed; 3]; ZONES];
        let mut ranges = [[(f32::MIN, f32::MAX); 2]; ZONES];
        for (z, (row, zone_ranges)) in nets.iter_mut().zip(ranges.iter_mut()).enumerate() {
            for (j, slot) in row.iter_mut().enumerate() {
                let mlp = build(z, j)?;
                for (k, r) in zone_ranges.iter_mut().enumerate() {
                    let (lo, hi) = mlp.input_range()[2 + k];
                    *r = (r.0.max(lo), r.1.min(hi));
                }
                *slot = mlp;
            }
            if zone_ranges.iter().any(|&(lo, hi)| lo > hi) {
                // The three nets of this zone share no (du, dv): nothing can be fed to all.
                return Err(SettingsError {
                    field: APPROACH_FIELDS[z][0],
                    problem: Problem::OutOfRange,
                });
            }
        }
        Ok(Self { nets, ranges })
    }
}

impl ApproachPolicy for LearnedApproach {
    fn displacement_range(&self, zone: usize) -> [(f32, f32); 2] {
        self.ranges.get(zone).copied().unwrap_or([(0.0, 0.0); 2])
    }

    fn increments(&mut self, ctx: &ApproachContext) -> [f32; 3] {
        let Some(row) = self.nets.get(ctx.zone) else {
            return [f32::NAN; 3];
        };
        let x = [
            ctx.effector_px[0],
            ctx.effector_px[1],
            ctx.displacement_px[0],
            ctx.displacement_px[1],
        ];
        // An inference error (non-finite in or out) becomes NaN: the guards refuse it.
        row.map(|net| net.infer(&x).map(|y| y[0]).unwrap_or(f32::NAN))
    }
}

type PlaneMlp = Mlp<1, { servo_models::PLANE_HIDDEN }, 1>;
type PlaneImageMlp = Mlp<3, { servo_models::PLANE_HIDDEN }, 1>;

#[derive(Clone, Copy, Debug)]
enum PlaneNets {
    Ratio(PlaneMlp),
    Image(PlaneImageMlp),
}

/// The thesis's joint-1 network (or its image variant). Inputs are clamped to the range the
/// net was trained on, so an odd ratio saturates at the edge of the trained plane range
/// instead of extrapolating.
#[derive(Clone, Copy, Debug)]
pub struct LearnedPlane {
    nets: PlaneNets,
}

impl LearnedPlane {
    pub fn new(model: &ServoModel, variant: PlaneNetVariant) -> Result<Self, SettingsError> {
        let nets = match variant {
            PlaneNetVariant::Ratio => {
                let net: &PlaneNet = &model.plane;
                PlaneNets::Ratio(Mlp::new(net).map_err(|e| SettingsError {
                    field: "model.plane",
                    problem: Problem::Model(e),
                })?)
            }
            PlaneNetVariant::Image => {
                let net: &PlaneImageNet = &model.plane_image;
                PlaneNets::Image(Mlp::new(net).map_err(|e| SettingsError {
                    field: "model.plane_image",
                    problem: Problem::Model(e),
                })?)
            }
        };
        Ok(Self { nets })
    }
}

fn clamp_into<const I: usize>(x: [f32; I], ranges: &[(f32, f32); I]) -> [f32; I] {
    let mut out = x;
    for (v, &(lo, hi)) in out.iter_mut().zip(ranges.iter()) {
        // NaN stays NaN (and is reported by the net); finite values are clamped.
        if *v < lo {
            *v = lo;
        } else if *v > hi {
            *v = hi;
        }
    }
    out
}

impl PlanePolicy for LearnedPlane {
    fn theta1_target(&mut self, ctx: &PlaneContext) -> f32 {
        let y = match &self.nets {
            PlaneNets::Ratio(net) => net.infer(&clamp_into([ctx.ratio], net.input_range())),
            PlaneNets::Image(net) => net.infer(&clamp_into(
                [ctx.object_px[0], ctx.object_px[1], ctx.ratio],
                net.input_range(),
            )),
        };
        y.map(|y| y[0]).unwrap_or(f32::NAN)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use servo_models::MlpWeights;

    /// A net whose output is ≈ `k · input[idx]` over a symmetric range (tanh near-linear).
    fn linear4(idx: usize, k: f32) -> ApproachNet {
        let mut w = [[0.0; 4]; 3];
        w[0][idx] = 0.001;
        MlpWeights {
            w_hidden: w,
            b_hidden: [0.0; 3],
            w_out: [[1000.0 * k.signum(), 0.0, 0.0]],
            b_out: [0.0],
            input_range: [(0.0, 640.0), (0.0, 480.0), (-40.0, 40.0), (-30.0, 30.0)],
            output_range: [(-40.0 * k.abs(), 40.0 * k.abs())],
        }
    }

    fn model() -> ServoModel {
        let mut m = servo_models::DEFAULT;
        for z in 0..ZONES {
            m.approach[z] = [linear4(2, 0.1), linear4(3, -0.1), linear4(2, 0.05)];
        }
        m.approach[1][0].input_range[2] = (-20.0, 35.0);
        m
    }

    #[test]
    fn learned_approach_runs_the_zone_nets() {
        let mut p = LearnedApproach::new(&model()).unwrap();
        assert_eq!(p.displacement_range(1), [(-20.0, 35.0), (-30.0, 30.0)]);
        assert_eq!(p.displacement_range(0), [(-40.0, 40.0), (-30.0, 30.0)]);
        let ctx = ApproachContext {
            zone: 0,
            theta_deg: [0.0; 5],
            effector_px: [320.0, 240.0],
            object_px: [0.0; 2],
            error_px: [0.0; 2],
            displacement_px: [20.0, -10.0],
            last_sent_deg: None,
            iteration: 0,
            seq: 0,
            t_us: 0,
        };
        let d = p.increments(&ctx);
        // x_n(du) = 20/40 = 0.5 → output ≈ 0.5 · 4 = 2; x_n(dv) = -1/3 → ≈ +1.333; 0.5 · 2 = 1.
        assert!((d[0] - 2.0).abs() < 1e-2, "{d:?}");
        assert!((d[1] - 1.333).abs() < 1e-2, "{d:?}");
        assert!((d[2] - 1.0).abs() < 1e-2, "{d:?}");
        let bad = ApproachContext {
            effector_px: [f32::NAN, 0.0],
            ..ctx
        };
        assert!(p.increments(&bad).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn bad_model_is_a_settings_error_naming_the_net() {
        let mut m = model();
        m.approach[2][1].w_out[0][0] = f32::INFINITY;
        let e = LearnedApproach::new(&m).unwrap_err();
        assert_eq!(e.field, "model.approach[2][1]");
        let mut m = model();
        m.plane.input_range[0] = (1.0, 1.0);
        assert_eq!(
            LearnedPlane::new(&m, PlaneNetVariant::Ratio)
                .unwrap_err()
                .field,
            "model.plane"
        );
        // The image variant does not need the ratio net.
        assert!(LearnedPlane::new(&m, PlaneNetVariant::Image).is_ok());
    }

    #[test]
    fn plane_input_is_clamped_to_the_trained_range() {
        let mut m = model();
        m.plane = MlpWeights {
            w_hidden: [[0.001], [0.0], [0.0]],
            b_hidden: [0.0; 3],
            w_out: [[1000.0, 0.0, 0.0]],
            b_out: [0.0],
            input_range: [(0.5, 1.5)],
            output_range: [(-20.0, 20.0)],
        };
        let mut p = LearnedPlane::new(&m, PlaneNetVariant::Ratio).unwrap();
        let ctx = |ratio| PlaneContext {
            ratio,
            object_px: [0.0; 2],
            object_area: 1,
            fixed_area: 1,
            theta1_deg: 0.0,
        };
        assert!((p.theta1_target(&ctx(1.25)) - 10.0).abs() < 0.05);
        let edge = p.theta1_target(&ctx(1.5));
        assert_eq!(p.theta1_target(&ctx(50.0)), edge);
    }
}
