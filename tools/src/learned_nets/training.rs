//! The training of the `learned` nets: the babbling of every zone (in parallel), one tansig
//! net per zone and joint 2, 3, 4 with `lm::train` (in parallel), and the nets' trained
//! displacement ranges.
//!
//! Owns: the training rows of a net (the samples and, if asked, their way back), its premnmx
//! ranges, the thesis's equal-spacing split, the seed of each net (one ChaCha stream per
//! zone and joint), and the assembly of [`LearnedNets`] with its report.
//! Never: depends on the thread count (each zone has its own rig and each net its own random
//! stream: the nets are deterministic for a spec), or trains on the test quarter.

use super::babbling::{collect_zone, plan};
use super::report::{report, NetReport};
use super::spec::BabbleSpec;
use crate::controllers::learned::{LearnedNets, TrainedNet};
use crate::dataset::{self, ApproachSample, TestSet};
use crate::lm::{self, Range, Subsets};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use servo_hal::sim::camera::Camera;
use servo_models::ServoModel;

/// Collects (in parallel over zones, `threads` at most) and trains (in parallel over nets),
/// with the rig's camera `camera`; the report compares with `thesis_model` (the compiled-in
/// model, or the one re-learned for that camera). Deterministic for a spec and camera: each
/// zone has its own rig and each net its own random stream.
pub fn train(
    spec: &BabbleSpec,
    camera: &Camera,
    thesis_model: &ServoModel,
    threads: usize,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<LearnedNets, String> {
    if !(1..=64).contains(&spec.hidden) {
        return Err(format!(
            "learned nets: hidden {} must be 1..=64",
            spec.hidden
        ));
    }
    let plans = plan(spec, camera)?;
    for (z, p) in plans.iter().enumerate() {
        if p.poses.len() < spec.poses_per_zone {
            return Err(format!(
                "learned nets: only {} visible babbling poses found in zone {}",
                p.poses.len(),
                z + 1
            ));
        }
    }
    let started = std::time::Instant::now();
    progress("babbling");
    let zones: Vec<Result<Vec<ApproachSample>, String>> =
        crate::workers::map(&plans, threads, |p| collect_zone(p, spec, camera, || {}))?;
    let mut data: Vec<Vec<ApproachSample>> = Vec::new();
    for z in zones {
        data.push(z?);
    }
    let collect_seconds = started.elapsed().as_secs_f64();
    progress("training");
    let started = std::time::Instant::now();
    let jobs: Vec<(usize, usize)> = (0..3).flat_map(|z| (0..3).map(move |j| (z, j))).collect();
    let trained = crate::workers::map(&jobs, threads, |&(z, j)| train_net(&data[z], z, j, spec))?;
    let mut flat = Vec::new();
    for t in trained {
        flat.push(t?);
    }
    let train_seconds = started.elapsed().as_secs_f64();
    let mut nets = Vec::new();
    let mut it = flat.into_iter();
    for _ in 0..3 {
        let (Some(a), Some(b), Some(c)) = (it.next(), it.next(), it.next()) else {
            return Err("learned nets: a net is missing".into());
        };
        nets.push([a, b, c]);
    }
    let du = spec.inputs.du_index();
    let mut displacement_ranges = [[(0.0f32, 0.0f32); 2]; 3];
    for (row, ranges) in nets.iter().zip(displacement_ranges.iter_mut()) {
        for (k, range) in ranges.iter_mut().enumerate() {
            let lo = row
                .iter()
                .map(|n| n.input_ranges[du + k].min)
                .fold(f64::MIN, f64::max);
            let hi = row
                .iter()
                .map(|n| n.input_ranges[du + k].max)
                .fold(f64::MAX, f64::min);
            *range = (lo as f32, hi as f32);
        }
    }
    let mut learned = LearnedNets {
        spec: *spec,
        inputs: spec.inputs,
        nets,
        displacement_ranges,
        report: NetReport {
            test_samples: 0,
            learned: Vec::new(),
            thesis: Vec::new(),
            image_learned_px: (0.0, 0.0, 0.0),
            image_learned_raw_px: (0.0, 0.0, 0.0),
            image_thesis_px: (0.0, 0.0, 0.0),
            mean_wanted_px: 0.0,
            train_seconds,
            collect_seconds,
        },
        samples: [data[0].len(), data[1].len(), data[2].len()],
    };
    learned.report = report(
        &learned,
        &data,
        camera,
        thesis_model,
        collect_seconds,
        train_seconds,
    )?;
    Ok(learned)
}

fn train_net(
    samples: &[ApproachSample],
    zone: usize,
    joint: usize,
    spec: &BabbleSpec,
) -> Result<TrainedNet, String> {
    let name = format!("learned net zone {} joint {}", zone + 1, joint + 2);
    // Rows 0..n: the samples; n..2n: their way back (only used for training and validation).
    let n = samples.len();
    let mut rows: Vec<Vec<f64>> = samples.iter().map(|s| spec.inputs.of_sample(s)).collect();
    let mut targets: Vec<f64> = samples.iter().map(|s| s.dtheta[joint]).collect();
    if spec.reverse_samples {
        for s in samples {
            rows.push(spec.inputs.of_sample(&reversed(s)));
            targets.push(-s.dtheta[joint]);
        }
    }
    let ni = spec.inputs.count();
    let mut input_ranges = Vec::new();
    for i in 0..ni {
        input_ranges.push(
            Range::of(rows.iter().map(|r| r[i]))
                .ok_or_else(|| format!("{name}: input {i} is constant or not finite"))?
                .to_f32(),
        );
    }
    let output_range = Range::of(targets.iter().copied())
        .ok_or_else(|| format!("{name}: output is constant or not finite"))?
        .to_f32();
    let split = dataset::split(n, TestSet::Unseen);
    let gather = |idx: &[usize]| {
        let mut x = Vec::with_capacity(idx.len() * ni * 2);
        let mut t = Vec::with_capacity(idx.len() * 2);
        let with_back = idx
            .iter()
            .copied()
            .chain(idx.iter().map(|i| i + n).filter(|&i| i < rows.len()));
        for i in with_back {
            x.extend(
                rows[i]
                    .iter()
                    .zip(&input_ranges)
                    .map(|(v, r)| r.normalise(*v)),
            );
            t.push(output_range.normalise(targets[i]));
        }
        (x, t)
    };
    let (x_train, t_train) = gather(&split.train);
    let (x_val, t_val) = gather(&split.validation);
    let subsets = Subsets {
        inputs: ni,
        x_train,
        t_train,
        x_val,
        t_val,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    rng.set_stream((zone * 3 + joint) as u64);
    let trained = lm::train(&subsets, spec.hidden, &spec.training, &mut rng)
        .map_err(|e| format!("{name}: {e}"))?;
    Ok(TrainedNet {
        net: trained.net,
        input_ranges,
        output_range,
        epochs: trained.epochs,
    })
}

/// The way back of a perturbation: from the perturbed pose, the opposite displacement.
fn reversed(s: &ApproachSample) -> ApproachSample {
    ApproachSample {
        u_g: s.u_g + s.du,
        v_g: s.v_g + s.dv,
        du: -s.du,
        dv: -s.dv,
        dtheta: s.dtheta.map(|d| -d),
        pose: [
            s.pose[0],
            s.pose[1] + s.dtheta[0],
            s.pose[2] + s.dtheta[1],
            s.pose[3] + s.dtheta[2],
        ],
        ..*s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lm::TrainSettings;

    #[test]
    fn small_training_learns_moves_better_than_nothing() {
        let spec = BabbleSpec {
            poses_per_zone: 6,
            perturbations: 12,
            hidden: 4,
            training: TrainSettings {
                max_epochs: 60,
                goal: 0.0,
                max_fail: 6,
                restarts: 1,
            },
            ..BabbleSpec::default()
        };
        let nets = train(&spec, &Camera::thesis(), &servo_models::DEFAULT, 2, &|_| {}).unwrap();
        assert!(nets.samples.iter().all(|&n| n >= 60), "{:?}", nets.samples);
        let r = &nets.report;
        assert!(r.test_samples > 0);
        // A predicted move lands much closer than "no move" (the wanted displacement).
        assert!(r.image_learned_px.0 < 0.5 * r.mean_wanted_px, "{r:?}");
        for z in 0..3 {
            let [(lo, hi), (lo2, hi2)] = nets.displacement_ranges[z];
            assert!(lo < 0.0 && hi > 0.0 && lo2 < 0.0 && hi2 > 0.0);
        }
    }
}
