//! The execution of a babbling plan on an [`Arm`]: the approach perturbations at each pose
//! (measure, move, measure, move back) and the joint-1 sweeps with the object held.
//!
//! Owns: the order of the plan's moves and measurements, the samples they make, and the
//! counts of what was recorded or skipped ([`Counts`]: a sample needs every marker it reads).
//! Never: moves other than through the [`Arm`] (so never around its guards), invents a
//! sample for a marker not seen, or writes anything.

use super::arm::{on_grid, to_centideg, travel_to, Arm};
use super::CollectError;
use crate::babble::{self, Plan};
use crate::dataset::{ApproachSample, EffectorSighting, PlaneSample, Sample};

/// Counts of what the run did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    pub approach: usize,
    pub plane: usize,
    /// Samples dropped because a needed marker was not seen.
    pub skipped_approach: usize,
    pub skipped_plane: usize,
}

/// Runs the plan on `arm`; `tick` is called once per planned step.
pub fn execute(
    arm: &mut impl Arm,
    plan: &Plan,
    mut tick: impl FnMut(),
) -> Result<(Vec<Sample>, Counts), CollectError> {
    let mut samples = Vec::new();
    let mut counts = Counts::default();
    let res = arm.resolution_centideg();
    for pose in &plan.poses {
        travel_to(arm, pose.pose)?;
        for d in &pose.perturbations {
            // On the arm's MJ resolution: the sample records what was sent.
            let inc = [
                0,
                on_grid(to_centideg(d[0]), res),
                on_grid(to_centideg(d[1]), res),
                on_grid(to_centideg(d[2]), res),
                0,
            ];
            let before = arm.observe()?;
            arm.move_by(inc)?;
            let after = arm.observe()?;
            arm.move_by(inc.map(|v| -v))?;
            tick();
            match (before.effector, after.effector, before.fixed) {
                (Some(b), Some(a), Some(fixed)) => {
                    samples.push(Sample::Approach(ApproachSample {
                        zone: pose.zone,
                        pose: pose.pose,
                        u_g: f64::from(b.cx),
                        v_g: f64::from(b.cy),
                        du: f64::from(a.cx) - f64::from(b.cx),
                        dv: f64::from(a.cy) - f64::from(b.cy),
                        dtheta: [inc[1], inc[2], inc[3]].map(|c| f64::from(c) / 100.0),
                        area_g: f64::from(b.area),
                        area_mark: f64::from(fixed.area),
                    }));
                    counts.approach += 1;
                }
                _ => counts.skipped_approach += 1,
            }
        }
    }
    if !plan.sweeps.is_empty() {
        // The effector pass: the gripper open, the effector alone at every sweep pose (in
        // the order of the held pass, which pairs its rows with these by index).
        let mut effector = Vec::new();
        if plan.effector_pass {
            for sweep in &plan.sweeps {
                for &w in &sweep.w_deg {
                    travel_to(arm, [w, sweep.arm[0], sweep.arm[1], sweep.arm[2]])?;
                    let seen = arm.observe()?;
                    tick();
                    effector.push(seen.effector.map(|g| EffectorSighting {
                        u_g: f64::from(g.cx),
                        v_g: f64::from(g.cy),
                        area_g: f64::from(g.area),
                    }));
                }
            }
        }
        let first = &plan.sweeps[0];
        travel_to(
            arm,
            [first.w_deg[0], first.arm[0], first.arm[1], first.arm[2]],
        )?;
        arm.grip(true)?;
        let mut index = 0;
        for sweep in &plan.sweeps {
            for &w in &sweep.w_deg {
                let pose = [w, sweep.arm[0], sweep.arm[1], sweep.arm[2]];
                travel_to(arm, pose)?;
                let seen = arm.observe_held()?;
                tick();
                let effector = effector.get(index).copied().flatten();
                index += 1;
                match (seen.object, seen.fixed) {
                    (Some(o), Some(f)) => {
                        samples.push(Sample::Plane(PlaneSample {
                            zone: babble::zone_of(w),
                            pose,
                            u_obj: f64::from(o.cx),
                            v_obj: f64::from(o.cy),
                            area_obj: f64::from(o.area),
                            area_mark: f64::from(f.area),
                            area_ratio: f64::from(o.area) / f64::from(f.area),
                            effector,
                        }));
                        counts.plane += 1;
                    }
                    _ => counts.skipped_plane += 1,
                }
            }
        }
        arm.grip(false)?;
    }
    Ok((samples, counts))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::babble::ProtocolConfig;
    use crate::collect::config::{windows, CollectConfig};
    use crate::collect::data_file::data_file_text;
    use crate::collect::test_arm::GeometryArm;
    use crate::dataset;
    use std::path::Path;

    fn small_protocol() -> ProtocolConfig {
        let mut p = ProtocolConfig {
            zones: vec![2, 3],
            s_deg: vec![65.0],
            e_deg: vec![95.0],
            p_deg: vec![0.0, 10.0],
            perturbations: 3,
            ..ProtocolConfig::default()
        };
        p.plane.poses.truncate(1);
        p.plane.w_min_deg = -2.0;
        p.plane.w_max_deg = 2.0;
        p
    }

    #[test]
    fn execute_records_what_the_plan_asks_and_returns_to_each_pose() {
        let cfg = CollectConfig {
            protocol: small_protocol(),
            ..CollectConfig::default()
        };
        let plan = babble::plan(&cfg.protocol, &windows(&cfg.motion)).unwrap();
        let mut arm = GeometryArm::new();
        let mut ticks = 0;
        let (samples, counts) = execute(&mut arm, &plan, || ticks += 1).unwrap();
        assert_eq!(ticks, plan.steps());
        assert_eq!(counts.approach, 12);
        assert_eq!(counts.plane, 5);
        assert!(plan.effector_pass);
        assert_eq!(counts.skipped_approach + counts.skipped_plane, 0);
        let Sample::Approach(a) = samples[0] else {
            panic!("first sample is not approach")
        };
        assert_eq!(a.zone, 2);
        assert_eq!(a.pose, [0.0, 65.0, 95.0, 0.0]);
        assert_eq!(a.dtheta, plan.poses[0].perturbations[0]);
        assert!(a.du.abs() + a.dv.abs() > 1.0, "{a:?}");
        let Sample::Plane(p) = samples[12] else {
            panic!("sample 12 is not plane")
        };
        assert_eq!(p.pose[0], -2.0);
        assert_eq!(p.zone, 2);
        // The effector pass's sighting at the same pose: the disc at the tool point, where
        // the held cube's centre is (its silhouette's centroid is near, not on, it).
        let g = p.effector.expect("effector pass");
        assert!(
            (g.u_g - p.u_obj).abs() < 3.0 && (g.v_g - p.v_obj).abs() < 3.0,
            "{p:?}"
        );
        assert!(
            g.area_g > 0.2 * p.area_obj && g.area_g < p.area_obj,
            "{p:?}"
        );
        assert!(!arm.closed, "gripper opened at the end");
        // The text parses back through the trainer's reader.
        let text = data_file_text("test", &cfg, &samples);
        let d = dataset::parse(Path::new("t.csv"), text.as_bytes()).unwrap();
        assert_eq!(d.approach.len(), 12);
        assert_eq!(d.plane.len(), 5);
    }
}
