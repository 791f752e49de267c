//! The babbling of the `learned` nets: the plan (per zone, random poses whose effector the
//! camera sees) and its collection on a fresh in-process rig through `collect::LinkArm`.
//!
//! Owns: the pose ranges per zone, the visibility and table checks of a pose with its extreme
//! perturbations, the nearest-neighbour visiting order, the seeded perturbations, and the
//! rig of each zone (the cube not drawn, so that it cannot hide the effector).
//! Never: makes a sample from the simulator's kinematics (the camera model only chooses the
//! poses, as an operator would; the samples are what the core's perception measures through
//! the link), or moves the arm other than through collect's guards.

use super::spec::BabbleSpec;
use crate::babble::{Plan, PosePlan};
use crate::collect::{self, LinkArm, MotionConfig};
use crate::dataset::{ApproachSample, Sample};
use crate::episode::{SimSetup, THESIS_CUBE_A};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use servo::perception::PerceptionSettings;
use servo_hal::sim::camera::Camera;
use servo_hal::sim::kinematics::{tool_point, Joints, START_POSE};
use servo_hal::sim::render::RenderSettings;

/// Waist range of each zone for the babbling poses, degrees.
pub const ZONE_WAIST_DEG: [(f64, f64); 3] = [(-28.0, -5.0), (-5.0, 5.0), (5.0, 28.0)];
/// Ranges of S, E, P for the babbling poses, degrees.
const S_RANGE: (f64, f64) = (0.0, 95.0);
const E_RANGE: (f64, f64) = (30.0, 128.0);
const P_RANGE: (f64, f64) = (-70.0, 70.0);
/// Poses whose marker is this close to the image border are not used (px).
const VIEW_MARGIN_PX: f64 = 25.0;
/// Lowest tool point of a babbling move: the table plane.
const MIN_TOOL_Z_MM: f64 = -146.0;

fn round_centi(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

/// The babbling plan: per zone, random poses whose effector the camera sees (and that stay
/// above the table with their perturbations inside the joint windows), visited in a
/// nearest-neighbour order; seeded perturbations at 0.01°. The S, E, P ranges are narrowed
/// so that every perturbation stays inside collect's joint windows (limits minus margin).
pub fn plan(spec: &BabbleSpec, camera: &Camera) -> Result<Vec<Plan>, String> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let r = spec.perturbation_deg;
    let motion = MotionConfig::default();
    let mut ranges = [S_RANGE, E_RANGE, P_RANGE];
    for (k, range) in ranges.iter_mut().enumerate() {
        let lo = motion.joint_limits.min[k + 1] + motion.joint_margin_deg + r;
        let hi = motion.joint_limits.max[k + 1] - motion.joint_margin_deg - r;
        *range = (range.0.max(lo), range.1.min(hi));
        if range.0 >= range.1 {
            return Err(format!(
                "learned nets: perturbations of ±{r}° leave no room for joint {} inside its \
                 window",
                k + 2
            ));
        }
    }
    let [s_range, e_range, p_range] = ranges;
    let mut plans = Vec::new();
    for (z, &(w_lo, w_hi)) in ZONE_WAIST_DEG.iter().enumerate() {
        let mut poses: Vec<[f64; 4]> = Vec::new();
        let mut tries = 0;
        while poses.len() < spec.poses_per_zone && tries < spec.poses_per_zone * 1000 {
            tries += 1;
            let p = [
                round_centi(rng.gen_range(w_lo..=w_hi)),
                round_centi(rng.gen_range(s_range.0..=s_range.1)),
                round_centi(rng.gen_range(e_range.0..=e_range.1)),
                round_centi(rng.gen_range(p_range.0..=p_range.1)),
            ];
            if visible(camera, &p, r) {
                poses.push(p);
            }
        }
        // Nearest-neighbour order from the start pose (short travels between poses).
        let mut ordered = Vec::with_capacity(poses.len());
        let mut at = [START_POSE[0], START_POSE[1], START_POSE[2], START_POSE[3]];
        while !poses.is_empty() {
            let dist = |p: &[f64; 4]| (0..4).map(|j| (p[j] - at[j]).abs()).fold(0.0, f64::max);
            let mut best = 0;
            for (i, p) in poses.iter().enumerate() {
                if dist(p) < dist(&poses[best]) {
                    best = i;
                }
            }
            at = poses.swap_remove(best);
            ordered.push(at);
        }
        let poses = ordered
            .into_iter()
            .map(|pose| PosePlan {
                zone: z as u8 + 1,
                pose,
                perturbations: (0..spec.perturbations)
                    .map(|_| {
                        [1.0, 1.0, spec.wrist_scale]
                            .map(|k: f64| round_centi(k * rng.gen_range(-r..=r)))
                    })
                    .collect(),
            })
            .collect();
        plans.push(Plan {
            poses,
            sweeps: Vec::new(),
            effector_pass: false,
        });
    }
    Ok(plans)
}

/// The marker is in view with a margin, at the pose and at its extreme perturbations, and
/// the tool stays above the table.
fn visible(camera: &Camera, p: &[f64; 4], r: f64) -> bool {
    let corners = [-r, r];
    for a in corners {
        for b in corners {
            for c in corners {
                let j: Joints = [p[0], p[1] + a, p[2] + b, p[3] + c, 0.0];
                if tool_point(&j)[2] < MIN_TOOL_Z_MM {
                    return false;
                }
                let Some(q) = camera.project(tool_point(&j)) else {
                    return false;
                };
                let (w, h) = (f64::from(camera.width), f64::from(camera.height));
                if q[0] < VIEW_MARGIN_PX
                    || q[1] < VIEW_MARGIN_PX
                    || q[0] > w - VIEW_MARGIN_PX
                    || q[1] > h - VIEW_MARGIN_PX
                {
                    return false;
                }
            }
        }
    }
    true
}

/// Runs one zone's plan on a fresh in-process rig (the cube not drawn: it must not hide the
/// effector) through `collect::LinkArm`, as `servo-tools collect` does on a link.
pub fn collect_zone(
    plan: &Plan,
    spec: &BabbleSpec,
    camera: &Camera,
    mut tick: impl FnMut(),
) -> Result<Vec<ApproachSample>, String> {
    let mut render = RenderSettings::default();
    render.occlude.object = true;
    let setup = SimSetup {
        render,
        seed: spec
            .seed
            .wrapping_add(u64::from(plan.poses.first().map_or(0, |p| p.zone))),
        camera: *camera,
        ..SimSetup::thesis(THESIS_CUBE_A)
    };
    let rig = setup.rig().map_err(|e| e.to_string())?;
    let motion = MotionConfig {
        speed: Some(30),
        ..MotionConfig::default()
    };
    let control = collect::guard_settings(&motion).map_err(collect_error)?;
    let mut arm = LinkArm::new(
        rig.link,
        rig.camera,
        &PerceptionSettings::default(),
        &control,
        &motion,
    )
    .map_err(collect_error)?;
    let (samples, _counts) = collect::execute(&mut arm, plan, &mut tick).map_err(collect_error)?;
    Ok(samples
        .into_iter()
        .filter_map(|s| match s {
            Sample::Approach(a) => Some(a),
            Sample::Plane(_) => None,
        })
        .collect())
}

fn collect_error(e: collect::CollectError) -> String {
    match e {
        collect::CollectError::Config(m) | collect::CollectError::Run(m) => m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_is_seeded_and_keeps_poses_in_view() {
        let spec = BabbleSpec {
            poses_per_zone: 8,
            perturbations: 3,
            ..BabbleSpec::default()
        };
        let cam = Camera::thesis();
        let a = plan(&spec, &cam).unwrap();
        assert_eq!(a, plan(&spec, &cam).unwrap());
        assert_eq!(a.len(), 3);
        for (z, p) in a.iter().enumerate() {
            assert_eq!(p.poses.len(), 8);
            for pose in &p.poses {
                assert_eq!(usize::from(pose.zone), z + 1);
                let (lo, hi) = ZONE_WAIST_DEG[z];
                assert!(pose.pose[0] >= lo && pose.pose[0] <= hi);
                assert!(visible(&cam, &pose.pose, 0.0));
                assert!(pose
                    .perturbations
                    .iter()
                    .flatten()
                    .all(|d| d.abs() <= spec.perturbation_deg));
            }
        }
        // Large perturbations narrow the pose ranges to collect's windows (E ≤ 133°) ...
        let wide = BabbleSpec {
            perturbation_deg: 6.0,
            ..spec
        };
        for p in plan(&wide, &cam).unwrap() {
            assert!(p.poses.iter().all(|p| p.pose[2] + 6.0 <= 133.0));
        }
        // ... and too large ones are refused by name.
        let huge = BabbleSpec {
            perturbation_deg: 80.0,
            ..spec
        };
        assert!(plan(&huge, &cam).unwrap_err().contains("joint 3"));
    }
}
