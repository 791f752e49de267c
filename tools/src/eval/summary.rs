//! The statistics of `servo-tools eval`: the aggregates of one controller over the random
//! episodes ([`Summary`]), of one thesis experiment and controller over the renderer's noise
//! seeds with the issue-14 target ([`SeedSummary`]) and the moves an episode needed to reach
//! an error ([`moves_until`]).
//!
//! Owns: what is counted (success, faults, joint-limit clamps, safety-invariant breaches,
//! the reasons of the failures, contacts by kind) and the quantiles (nearest rank).
//! Never: formats anything (that is `formats`) or reads the time.

use crate::controllers::ControllerName;
use crate::episode::EpisodeResult;
use servo::runner::Ending;
use servo_hal::sim::contact::CONTACT_KINDS;
use servo_hal::sim::scene::ArmPart;

/// The arm's parts in the contacts' counts.
pub const ARM_PARTS: [ArmPart; 3] = [ArmPart::Finger, ArmPart::Palm, ArmPart::Wrist];

/// Aggregates of one controller over the random episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub name: ControllerName,
    pub episodes: usize,
    pub converged: usize,
    /// Over converged episodes.
    pub iterations_median: Option<f64>,
    pub iterations_p90: Option<f64>,
    /// |e| at the end, over all episodes.
    pub error_median: Option<f64>,
    pub error_p90: Option<f64>,
    /// Over converged episodes.
    pub miss_median_mm: Option<f64>,
    /// Over converged episodes (the camera placements' tables).
    pub miss_p90_mm: Option<f64>,
    pub joint_limit_moves: u32,
    pub joint_limit_episodes: usize,
    pub faults: usize,
    /// Episodes whose transcript breaks a safety invariant (DESIGN.md §4, 1–5).
    pub invariant_breaches: usize,
    /// Non-converged episodes by reason word, sorted.
    pub failures: Vec<(&'static str, usize)>,
    /// What the motion-evidence rule saw (issue 24).
    pub evidence: EvidenceStats,
    /// Contacts with the rig's solids (`--contacts`), per `contact::CONTACT_KINDS` and
    /// `ARM_PARTS`.
    pub contacts: [[usize; 3]; 2],
    /// Episodes with at least one contact.
    pub contact_episodes: usize,
}

/// The motion-evidence rule over a controller's episodes: how close clean runs come to its
/// bounds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EvidenceStats {
    /// Moves judged (predicted to move the effector by at least `evidence_min_px`).
    pub judged: usize,
    /// Of those, disagreeing with the prediction.
    pub disagreed: usize,
    /// Episodes with two disagreeing moves in a row (Fault `marker_implausible`).
    pub implausible_episodes: usize,
    /// 1st percentile of the measured motion along the prediction / its length.
    pub along_share_p01: Option<f64>,
    /// 99th percentile of |measured − predicted| / |predicted| (the rule wants ≤
    /// `evidence_jump_share` + `evidence_min_px` / |predicted|).
    pub off_share_p99: Option<f64>,
}

fn evidence_stats(results: &[&EpisodeResult]) -> EvidenceStats {
    let judged = || results.iter().flat_map(|r| r.evidence.iter());
    let share = |j: &servo::control::evidence::Judged| {
        let (p, m) = (j.predicted.motion_px, j.measured_px);
        let n = f64::from(p[0].hypot(p[1]));
        let along = f64::from(m[0] * p[0] + m[1] * p[1]) / n;
        let off = f64::from((m[0] - p[0]).hypot(m[1] - p[1]));
        (along / n, off / n)
    };
    let mut along: Vec<f64> = judged().map(|j| share(j).0).collect();
    let mut off: Vec<f64> = judged().map(|j| share(j).1).collect();
    EvidenceStats {
        judged: judged().count(),
        disagreed: judged()
            .filter(|j| j.verdict != servo::control::evidence::Verdict::Agrees)
            .count(),
        implausible_episodes: results
            .iter()
            .filter(|r| r.evidence.iter().any(|j| j.in_a_row >= 2))
            .count(),
        along_share_p01: quantile(&mut along, 0.01),
        off_share_p99: quantile(&mut off, 0.99),
    }
}

fn quantile(v: &mut [f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    // Nearest rank.
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    Some(v[rank - 1])
}

/// The samples both summaries take quantiles of: iterations and miss of the converged runs,
/// the final |e| of all (∞ for a run that ended without one).
struct Samples {
    iterations: Vec<f64>,
    errors: Vec<f64>,
    misses: Vec<f64>,
}

fn samples(results: &[&EpisodeResult]) -> Samples {
    let converged = || results.iter().filter(|r| r.converged());
    Samples {
        iterations: converged().map(|r| f64::from(r.iterations())).collect(),
        errors: results
            .iter()
            .map(|r| r.final_error_norm().map_or(f64::INFINITY, f64::from))
            .collect(),
        misses: converged().map(|r| r.miss_mm).collect(),
    }
}

pub fn summarise(name: ControllerName, results: &[&EpisodeResult]) -> Summary {
    let Samples {
        iterations: mut its,
        errors: mut errs,
        misses: mut miss,
    } = samples(results);
    let mut failures: Vec<(&'static str, usize)> = Vec::new();
    for r in results {
        if !r.converged() {
            let word = r.ending().word();
            match failures.iter_mut().find(|(w, _)| *w == word) {
                Some((_, n)) => *n += 1,
                None => failures.push((word, 1)),
            }
        }
    }
    failures.sort();
    Summary {
        name,
        episodes: results.len(),
        converged: results.iter().filter(|r| r.converged()).count(),
        iterations_median: quantile(&mut its, 0.5),
        iterations_p90: quantile(&mut its, 0.9),
        error_median: quantile(&mut errs, 0.5),
        error_p90: quantile(&mut errs, 0.9),
        miss_median_mm: quantile(&mut miss, 0.5),
        miss_p90_mm: quantile(&mut miss, 0.9),
        joint_limit_moves: results.iter().map(|r| r.joint_limit_clamps).sum(),
        joint_limit_episodes: results.iter().filter(|r| r.joint_limit_clamps > 0).count(),
        faults: results
            .iter()
            .filter(|r| matches!(r.ending(), Ending::Fault(_)))
            .count(),
        invariant_breaches: results.iter().filter(|r| r.violation.is_some()).count(),
        failures,
        evidence: evidence_stats(results),
        contacts: CONTACT_KINDS.map(|k| {
            ARM_PARTS.map(|p| {
                results
                    .iter()
                    .flat_map(|r| r.contacts.iter())
                    .filter(|c| c.kind == k && c.part == p)
                    .count()
            })
        }),
        contact_episodes: results.iter().filter(|r| !r.contacts.is_empty()).count(),
    }
}

/// The thesis experiments' target (issue 14): at most this many iterations…
pub const TARGET_ITERATIONS: u32 = 10;
/// …to a final |e| of at most this (px)…
pub const TARGET_ERROR_PX: f64 = 1.0;
/// …with a 3D miss of at most this (mm).
pub const TARGET_MISS_MM: f64 = 5.0;

/// One thesis experiment with one controller over the renderer's noise seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct SeedSummary {
    /// `a` or `b`.
    pub experiment: char,
    pub name: ControllerName,
    pub runs: usize,
    pub converged: usize,
    /// Over the converged runs.
    pub iterations_median: Option<f64>,
    pub iterations_p90: Option<f64>,
    pub iterations_max: Option<f64>,
    /// |e| at the end, over all runs (∞ for a run that ended without one).
    pub error_median: Option<f64>,
    pub error_max: Option<f64>,
    /// Over the converged runs.
    pub miss_median_mm: Option<f64>,
    pub miss_p90_mm: Option<f64>,
    pub miss_max_mm: Option<f64>,
    /// Runs that converged in at most [`TARGET_ITERATIONS`] iterations with a final |e| of
    /// at most [`TARGET_ERROR_PX`] and a miss of at most [`TARGET_MISS_MM`].
    pub target_met: usize,
}

/// Whether one run meets the thesis experiments' target (see [`SeedSummary::target_met`]).
pub fn meets_target(r: &EpisodeResult) -> bool {
    r.converged()
        && r.iterations() <= TARGET_ITERATIONS
        && r.final_error_norm()
            .is_some_and(|e| f64::from(e) <= TARGET_ERROR_PX)
        && r.miss_mm <= TARGET_MISS_MM
}

/// The statistics of `results`, the runs of thesis experiment `experiment` with controller
/// `name` over the noise seeds.
pub fn summarise_seeds(
    experiment: char,
    name: ControllerName,
    results: &[&EpisodeResult],
) -> SeedSummary {
    let Samples {
        iterations: mut its,
        errors: mut errs,
        misses: mut miss,
    } = samples(results);
    SeedSummary {
        experiment,
        name,
        runs: results.len(),
        converged: its.len(),
        iterations_median: quantile(&mut its, 0.5),
        iterations_p90: quantile(&mut its, 0.9),
        iterations_max: quantile(&mut its, 1.0),
        error_median: quantile(&mut errs, 0.5),
        error_max: quantile(&mut errs, 1.0),
        miss_median_mm: quantile(&mut miss, 0.5),
        miss_p90_mm: quantile(&mut miss, 0.9),
        miss_max_mm: quantile(&mut miss, 1.0),
        target_met: results.iter().filter(|r| meets_target(r)).count(),
    }
}

/// Moves made before the first decision frame with |e| ≤ `px` (or all moves, if only the
/// final frame gets there).
pub fn moves_until(r: &EpisodeResult, px: f32) -> Option<u32> {
    let within = |e: [f32; 2]| libm::hypotf(e[0], e[1]) <= px;
    r.records
        .iter()
        .find(|rec| rec.error_px.is_some_and(within))
        .map(|rec| rec.iteration - 1)
        .or_else(|| {
            r.final_error_px()
                .filter(|e| within(*e))
                .map(|_| r.iterations())
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_nearest_rank() {
        let mut v = vec![5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(quantile(&mut v, 0.5), Some(3.0));
        assert_eq!(quantile(&mut v, 0.9), Some(5.0));
        assert_eq!(quantile(&mut [], 0.5), None);
    }
}
