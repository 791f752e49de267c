//! The depth goal and image offset at the object, fitted from the joint-1 sweep's paired rows
//! (`train`; the core uses it as `servo_models::GoalFit`).
//!
//! Owns: the least-squares fit of three cubic polynomials in the held object's normalised
//! image position — ln(effector area) and the effector − object centroid offset (u, v) —
//! over the plane rows that carry the effector pass's sighting, and its residuals.
//! Never: uses kinematics or the camera model (only the two blobs seen at the same pose),
//! or returns a fit with a non-finite coefficient or from too few rows.

use crate::dataset::PlaneSample;
use crate::export::ExportedGoal;
use nalgebra::{DMatrix, DVector};
use servo_models::{GoalFit, GOAL_TERMS};

/// Fewer paired rows than this: no fit (the depth stage stays off).
pub const MIN_ROWS: usize = 3 * GOAL_TERMS;

/// The fit and how well it holds on its rows.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalOutcome {
    pub exported: ExportedGoal,
    pub rows: usize,
    /// RMS residual of ln(effector area) (≈ 2 × the relative depth error it stands for).
    pub rms_ln_area: f64,
    /// RMS residual of the centroid offset, px (u, v).
    pub rms_offset_px: [f64; 2],
    /// Range of the fitted ln effector area over the rows.
    pub ln_area_range: (f64, f64),
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    })
}

/// Fits the goal from the plane rows with an effector sighting; `None` with fewer than
/// [`MIN_ROWS`] such rows, a degenerate spread of positions, or a non-finite result.
pub fn fit(plane: &[PlaneSample]) -> Option<GoalOutcome> {
    let rows: Vec<(&PlaneSample, f64, f64, f64)> = plane
        .iter()
        .filter_map(|p| {
            let g = p.effector?;
            (g.area_g > 0.0).then(|| (p, g.area_g.ln(), g.u_g - p.u_obj, g.v_g - p.v_obj))
        })
        .collect();
    if rows.len() < MIN_ROWS {
        return None;
    }
    let ur = range(rows.iter().map(|r| r.0.u_obj));
    let vr = range(rows.iter().map(|r| r.0.v_obj));
    // The ranges as the core will use them (f32), so the terms match exactly.
    let input_range = [(ur.0 as f32, ur.1 as f32), (vr.0 as f32, vr.1 as f32)];
    if !input_range
        .iter()
        .all(|(lo, hi)| (hi - lo).is_finite() && hi - lo > 1.0)
    {
        return None;
    }
    let mut probe = GoalFit {
        input_range,
        coef: [[0.0; GOAL_TERMS]; 3],
    };
    let n = rows.len();
    let a = DMatrix::from_fn(n, GOAL_TERMS, |i, j| {
        let p = rows[i].0;
        f64::from(probe.terms(p.u_obj as f32, p.v_obj as f32)[j])
    });
    let svd = a.clone().svd(true, true);
    let mut coef = [[0.0f32; GOAL_TERMS]; 3];
    let mut rms = [0.0f64; 3];
    for (k, row) in coef.iter_mut().enumerate() {
        let b = DVector::from_fn(n, |i, _| match k {
            0 => rows[i].1,
            1 => rows[i].2,
            _ => rows[i].3,
        });
        let x = svd.solve(&b, 1e-9).ok()?;
        for (c, v) in row.iter_mut().zip(x.iter()) {
            *c = *v as f32;
            if !c.is_finite() {
                return None;
            }
        }
        let r = &a * &x - &b;
        rms[k] = (r.norm_squared() / n as f64).sqrt();
    }
    probe.coef = coef;
    let ln_area_range = range(
        rows.iter()
            .map(|r| f64::from(probe.eval(r.0.u_obj as f32, r.0.v_obj as f32)[0])),
    );
    let description = format!(
        "Depth goal and image offset at the object: cubic fits in the object's image position \
         over {n} joint-1 rows with the effector pass; RMS residual ln(effector area) {:.4}, \
         offset u {:.3} px, v {:.3} px.",
        rms[0], rms[1], rms[2]
    );
    Some(GoalOutcome {
        exported: ExportedGoal {
            fit: probe,
            description,
        },
        rows: n,
        rms_ln_area: rms[0],
        rms_offset_px: [rms[1], rms[2]],
        ln_area_range,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::EffectorSighting;

    fn sample(u: f64, v: f64, with_effector: bool) -> PlaneSample {
        // A ratio and an offset that vary smoothly with the position.
        let area = 200.0 + 0.1 * (u - 300.0) + 0.2 * (v - 200.0);
        PlaneSample {
            zone: 2,
            pose: [0.0; 4],
            u_obj: u,
            v_obj: v,
            area_obj: 400.0,
            area_mark: 300.0,
            area_ratio: 400.0 / 300.0,
            effector: with_effector.then_some(EffectorSighting {
                u_g: u + 0.01 * (u - 300.0),
                v_g: v - 1.5,
                area_g: area,
            }),
        }
    }

    #[test]
    fn recovers_a_smooth_relation_and_needs_enough_paired_rows() {
        let rows: Vec<PlaneSample> = (0..60)
            .map(|k| sample(250.0 + 3.0 * k as f64, 150.0 + (k % 7) as f64 * 8.0, true))
            .collect();
        let out = fit(&rows).unwrap();
        assert_eq!(out.rows, 60);
        assert!(out.rms_ln_area < 1e-4, "{out:?}");
        let [ln, du, dv] = out.exported.fit.eval(310.0, 190.0);
        let want = (200.0 + 0.1 * 10.0 - 0.2 * 10.0f64).ln();
        assert!((f64::from(ln) - want).abs() < 1e-4, "{ln} vs {want}");
        assert!(
            (du - 0.1).abs() < 1e-3 && (dv + 1.5).abs() < 1e-3,
            "{du} {dv}"
        );
        // Without the effector pass (or too few rows), no fit.
        let bare: Vec<PlaneSample> = rows
            .iter()
            .map(|r| PlaneSample {
                effector: None,
                ..*r
            })
            .collect();
        assert!(fit(&bare).is_none());
        assert!(fit(&rows[..MIN_ROWS - 1]).is_none());
    }
}
