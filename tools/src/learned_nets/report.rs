//! The Table-1-style report of the `learned` nets ([`NetReport`]): their errors (degrees) on
//! the unseen test quarter of the new data, beside the compiled-in thesis nets on the same
//! samples, and the image error of the predicted moves replayed through the simulator.
//!
//! Owns: the measures and their order statistics (mean, median, p90).
//! Never: feeds anything back into the training (the test quarter stays unseen), or lets the
//! simulator's camera make data: it only scores moves.

use crate::controllers::learned::LearnedNets;
use crate::dataset::{self, ApproachSample, TestSet};
use servo::control::Mlp;
use servo_hal::sim::camera::Camera;
use servo_hal::sim::kinematics::tool_point;

/// Table-1-style errors (degrees) on the unseen test quarter of the new data, and the image
/// error of the predicted moves replayed through the simulator.
#[derive(Clone, Debug, PartialEq)]
pub struct NetReport {
    pub test_samples: usize,
    /// (joint, mean |error|, variance of the error) for the learned nets.
    pub learned: Vec<(u8, f64, f64)>,
    /// The same for the compiled-in thesis nets on the same samples.
    pub thesis: Vec<(u8, f64, f64)>,
    /// Image error of the predicted moves (px): (mean, median, p90) learned / learned without
    /// the bias removal / thesis, and the mean wanted displacement.
    pub image_learned_px: (f64, f64, f64),
    pub image_learned_raw_px: (f64, f64, f64),
    pub image_thesis_px: (f64, f64, f64),
    pub mean_wanted_px: f64,
    pub train_seconds: f64,
    pub collect_seconds: f64,
}

fn mean_median_p90(v: &mut [f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (v.iter().sum::<f64>() / v.len() as f64, at(0.5), at(0.9))
}

pub(super) fn report(
    nets: &LearnedNets,
    data: &[Vec<ApproachSample>],
    camera: &Camera,
    thesis_model: &servo_models::ServoModel,
    collect_seconds: f64,
    train_seconds: f64,
) -> Result<NetReport, String> {
    type ThesisMlp = Mlp<4, { servo_models::APPROACH_HIDDEN }, 1>;
    let mut thesis_nets: Vec<[ThesisMlp; 3]> = Vec::new();
    for z in 0..3 {
        let m = &thesis_model.approach[z];
        let b = |j: usize| ThesisMlp::new(&m[j]).map_err(|e| format!("thesis model: {e}"));
        thesis_nets.push([b(0)?, b(1)?, b(2)?]);
    }
    let image = |pose: &[f64; 4], d: [f64; 3]| {
        let j = [pose[0], pose[1] + d[0], pose[2] + d[1], pose[3] + d[2], 0.0];
        camera.project(tool_point(&j)).map(|q| [q[0], q[1]])
    };
    let (mut err_l, mut err_t) = (vec![Vec::new(); 3], vec![Vec::new(); 3]);
    let (mut img_l, mut img_r, mut img_t, mut wanted) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut count = 0;
    for (z, samples) in data.iter().enumerate() {
        let split = dataset::split(samples.len(), TestSet::Unseen);
        for &i in &split.test {
            let s = &samples[i];
            count += 1;
            let pl = nets.increments(z, s.pose[0], s.u_g, s.v_g, [s.du, s.dv]);
            let pr = nets.raw_increments(z, s.pose[0], s.u_g, s.v_g, [s.du, s.dv]);
            let x = [s.u_g, s.v_g, s.du, s.dv].map(|v| v as f32);
            let pt =
                thesis_nets[z].map(|n| n.infer(&x).map(|y| f64::from(y[0])).unwrap_or(f64::NAN));
            for j in 0..3 {
                err_l[j].push(pl[j] - s.dtheta[j]);
                err_t[j].push(pt[j] - s.dtheta[j]);
            }
            let Some(s0) = image(&s.pose, [0.0; 3]) else {
                continue;
            };
            let miss = |d: [f64; 3]| {
                image(&s.pose, d).map(|s1| libm::hypot(s1[0] - s0[0] - s.du, s1[1] - s0[1] - s.dv))
            };
            if let (Some(a), Some(r), Some(b)) = (miss(pl), miss(pr), miss(pt)) {
                img_l.push(a);
                img_r.push(r);
                img_t.push(b);
                wanted.push(libm::hypot(s.du, s.dv));
            }
        }
    }
    let table = |e: &[Vec<f64>]| {
        (0..3)
            .map(|j| {
                let (m, v) = crate::train::mae_and_variance(&e[j]);
                (j as u8 + 2, m, v)
            })
            .collect()
    };
    let mean_wanted_px = if wanted.is_empty() {
        0.0
    } else {
        wanted.iter().sum::<f64>() / wanted.len() as f64
    };
    Ok(NetReport {
        test_samples: count,
        learned: table(&err_l),
        thesis: table(&err_t),
        image_learned_px: mean_median_p90(&mut img_l),
        image_learned_raw_px: mean_median_p90(&mut img_r),
        image_thesis_px: mean_median_p90(&mut img_t),
        mean_wanted_px,
        train_seconds,
        collect_seconds,
    })
}
