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
use serde::{Deserialize, Serialize};

/// Counts of what the run did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counts {
    pub approach: usize,
    pub plane: usize,
    /// Samples dropped because a needed marker was not seen.
    pub skipped_approach: usize,
    pub skipped_plane: usize,
    /// Poses and perturbations not visited because the way there, or the pose itself, would
    /// put the gripper below the floor plus margin (nothing was sent for them).
    #[serde(default)]
    pub skipped_floor: usize,
}

/// How far a run got: what a checkpoint records and `--resume` continues from. The plan is
/// visited in order: the approach poses, the effector pass over every sweep pose, then the
/// held sweeps.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Approach poses finished (every perturbation made or skipped).
    pub poses_done: usize,
    /// The effector pass's sightings (u, v, area), once the whole pass is done.
    pub effector: Option<Vec<Option<[f64; 3]>>>,
    /// Held sweeps finished.
    pub sweeps_done: usize,
    /// Planned steps done (the progress bar's position).
    pub steps_done: u64,
    pub counts: Counts,
}

/// Where a step of the plan is, for messages: which pose caused a stop.
fn at_pose(
    what: &str,
    index: usize,
    of: usize,
    pose: [f64; 4],
) -> impl Fn(CollectError) -> CollectError {
    let place = format!(
        "at {what} {} of {of} (W,S,E,P = {:.1}, {:.1}, {:.1}, {:.1})",
        index + 1,
        pose[0],
        pose[1],
        pose[2],
        pose[3]
    );
    move |e| match e {
        CollectError::Run(m) => CollectError::Run(format!("{m} ({place})")),
        other => other,
    }
}

/// Runs the plan on `arm` from the start; `tick` is called once per planned step.
pub fn execute(
    arm: &mut impl Arm,
    plan: &Plan,
    mut tick: impl FnMut(),
) -> Result<(Vec<Sample>, Counts), CollectError> {
    let mut samples = Vec::new();
    let progress = execute_from(
        arm,
        plan,
        Progress::default(),
        &mut samples,
        |_| tick(),
        |_, _| Ok(()),
    )?;
    Ok((samples, progress.counts))
}

/// Runs the plan on `arm` from `progress` on (`Progress::default()`: from the start),
/// appending to `samples` (the rows of the run so far). `tick` is called once per planned
/// step with the counts so far; `checkpoint` after every approach pose, after the effector
/// pass and after every held sweep, with the progress and every sample so far: what it saves
/// is what a stop keeps.
pub fn execute_from(
    arm: &mut impl Arm,
    plan: &Plan,
    mut progress: Progress,
    samples: &mut Vec<Sample>,
    mut tick: impl FnMut(&Counts),
    mut checkpoint: impl FnMut(&Progress, &[Sample]) -> Result<(), CollectError>,
) -> Result<Progress, CollectError> {
    let res = arm.resolution_centideg();
    let n_poses = plan.poses.len();
    for (i, pose) in plan.poses.iter().enumerate().skip(progress.poses_done) {
        let here = at_pose("approach pose", i, n_poses, pose.pose);
        if !travel_to(arm, pose.pose).map_err(&here)? {
            progress.counts.skipped_floor += pose.perturbations.len();
            for _ in &pose.perturbations {
                progress.steps_done += 1;
                tick(&progress.counts);
            }
        } else {
            for d in &pose.perturbations {
                // On the arm's MJ resolution: the sample records what was sent.
                let inc = [
                    0,
                    on_grid(to_centideg(d[0]), res),
                    on_grid(to_centideg(d[1]), res),
                    on_grid(to_centideg(d[2]), res),
                    0,
                ];
                progress.steps_done += 1;
                let at = arm.joints_centideg();
                let mut out = at;
                for (o, i) in out.iter_mut().zip(inc) {
                    *o += i;
                }
                if !(arm.clears_floor(at, inc) && arm.clears_floor(out, inc.map(|v| -v))) {
                    progress.counts.skipped_floor += 1;
                    tick(&progress.counts);
                    continue;
                }
                let before = arm.observe().map_err(&here)?;
                arm.move_by(inc).map_err(&here)?;
                let after = arm.observe().map_err(&here)?;
                arm.move_by(inc.map(|v| -v)).map_err(&here)?;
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
                        progress.counts.approach += 1;
                    }
                    _ => progress.counts.skipped_approach += 1,
                }
                tick(&progress.counts);
            }
        }
        progress.poses_done = i + 1;
        checkpoint(&progress, samples)?;
    }
    if plan.sweeps.is_empty() {
        return Ok(progress);
    }
    let sweep_poses: Vec<[f64; 4]> = plan
        .sweeps
        .iter()
        .flat_map(|s| s.w_deg.iter().map(|&w| [w, s.arm[0], s.arm[1], s.arm[2]]))
        .collect();
    let n = sweep_poses.len();
    if progress.effector.is_none() {
        // The effector pass: the gripper open, the effector alone at every sweep pose (in
        // the order of the held pass, which pairs its rows with these by index).
        let mut effector = Vec::with_capacity(n);
        if plan.effector_pass {
            for (k, &pose) in sweep_poses.iter().enumerate() {
                let here = at_pose("effector-pass pose", k, n, pose);
                progress.steps_done += 1;
                if !travel_to(arm, pose).map_err(&here)? {
                    progress.counts.skipped_floor += 1;
                    effector.push(None);
                    tick(&progress.counts);
                    continue;
                }
                let seen = arm.observe().map_err(&here)?;
                tick(&progress.counts);
                effector.push(
                    seen.effector
                        .map(|g| [g.cx, g.cy, g.area as f32].map(f64::from)),
                );
            }
        }
        progress.effector = Some(effector);
        checkpoint(&progress, samples)?;
    }
    let effector = progress.effector.clone().unwrap_or_default();
    let mut index: usize = plan.sweeps[..progress.sweeps_done]
        .iter()
        .map(|s| s.w_deg.len())
        .sum();
    let n_sweeps = plan.sweeps.len();
    // The gripper closes on the object once, at the first held pose it can reach (a resumed
    // run closes it again there), and opens at the end: between sweeps it keeps the object.
    let mut closed = false;
    for (si, sweep) in plan.sweeps.iter().enumerate().skip(progress.sweeps_done) {
        for &w in &sweep.w_deg {
            let pose = [w, sweep.arm[0], sweep.arm[1], sweep.arm[2]];
            let here = at_pose("held pose", index, n, pose);
            let sighting = effector.get(index).copied().flatten();
            index += 1;
            progress.steps_done += 1;
            if !travel_to(arm, pose).map_err(&here)? {
                progress.counts.skipped_floor += 1;
                tick(&progress.counts);
                continue;
            }
            if !closed {
                arm.grip(true).map_err(&here)?;
                closed = true;
            }
            let seen = arm.observe_held().map_err(&here)?;
            tick(&progress.counts);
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
                        effector: sighting.map(|[u_g, v_g, area_g]| EffectorSighting {
                            u_g,
                            v_g,
                            area_g,
                        }),
                    }));
                    progress.counts.plane += 1;
                }
                _ => progress.counts.skipped_plane += 1,
            }
        }
        progress.sweeps_done = si + 1;
        let last = si + 1 == n_sweeps;
        if last && closed {
            let end = plan.sweeps[si].arm;
            let here = at_pose("held sweep", si, n_sweeps, [0.0, end[0], end[1], end[2]]);
            arm.grip(false).map_err(&here)?;
        }
        checkpoint(&progress, samples)?;
    }
    Ok(progress)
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

    /// Issue 23 item 4: a grid pose below the floor (S 90°, E 90°: the gripper 1 mm below
    /// the rig's table) is skipped and counted, nothing is sent for it, and every move that is
    /// sent clears the floor.
    #[test]
    fn poses_below_the_floor_are_skipped_and_counted() {
        let cfg = CollectConfig {
            protocol: ProtocolConfig {
                s_deg: vec![65.0, 90.0],
                e_deg: vec![90.0],
                ..small_protocol()
            },
            ..CollectConfig::default()
        };
        let plan = babble::plan(&cfg.protocol, &windows(&cfg.motion)).unwrap();
        let mut arm = GeometryArm::new();
        let (_, counts) = execute(&mut arm, &plan, || {}).unwrap();
        let per_pose = plan.poses[0].perturbations.len();
        let planned: usize = plan.poses.iter().map(|p| p.perturbations.len()).sum();
        assert!(counts.skipped_floor >= 2 * per_pose, "{counts:?}");
        assert!(counts.approach >= 2 * per_pose, "{counts:?}");
        assert_eq!(
            counts.approach + counts.skipped_floor,
            planned,
            "{counts:?}"
        );
        assert!(arm.all_moves_cleared);
    }
}
