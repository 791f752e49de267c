//! The outputs of `servo-tools eval`: the markdown tables (the random episodes per
//! controller, the thesis experiments beside the thesis's own numbers, the same experiments
//! over the renderer's noise seeds, the `learned` nets' report) and the per-episode CSV (with
//! the seed runs as rows of their own, named by the columns `thesis_experiment` and
//! `thesis_seed`).
//!
//! Owns: the columns, their wording and their number formats.
//! Never: writes a timing or anything machine-dependent (same seed → the same bytes; wall
//! times are printed by `running` to stdout only), or computes a statistic (that is
//! `summary`).

use super::distribution::{zone_of, EpisodeSpec, DISTRIBUTION};
use super::running::SeedRun;
use super::summary::{
    moves_until, SeedSummary, Summary, TARGET_ERROR_PX, TARGET_ITERATIONS, TARGET_MISS_MM,
};
use super::Args;
use crate::controllers::{self, ControllerName, Resources};
use crate::episode::{EpisodeResult, SimSetup, THESIS_CUBE_A, THESIS_CUBE_B};
use servo::control::ControlSettings;
use servo::runner::Ending;
use std::fmt::Write as _;

const THESIS_A_ERROR: (u32, [f32; 2]) = (11, [11.0, -18.0]);
const THESIS_B_ERROR: (u32, [f32; 2]) = (16, [14.0, 0.0]);

/// A table cell: `v` at `digits`, `∞`, or `—` when there is none.
pub(super) fn opt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        Some(_) => "∞".into(),
        None => "—".into(),
    }
}

/// Converged episodes in percent of all (0 when there were none).
pub(super) fn percent(m: &Summary) -> f64 {
    if m.episodes > 0 {
        100.0 * m.converged as f64 / m.episodes as f64
    } else {
        0.0
    }
}

/// The "not converged, by reason" cell.
pub(super) fn reasons(m: &Summary) -> String {
    if m.failures.is_empty() {
        "—".to_string()
    } else {
        m.failures
            .iter()
            .map(|(w, n)| format!("{w} {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The markdown's command sentence: `servo-tools eval {flags}` and the controllers and
/// limits it ran with.
pub(super) fn command_sentence(flags: &str, names: &[ControllerName], args: &Args) -> String {
    format!(
        "Command: `servo-tools eval {flags}` (controllers: {}; at most {} iterations; step \
         bound {} deg).\n",
        names
            .iter()
            .map(|n| n.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        args.max_iterations,
        args.step_bound_deg
    )
}

/// The cells of one row of the thesis-seeds table.
pub(super) fn seed_cells(m: &SeedSummary) -> Vec<String> {
    let cube = if m.experiment == 'a' {
        THESIS_CUBE_A
    } else {
        THESIS_CUBE_B
    };
    vec![
        format!(
            "({}) cube ({}, {}, {})",
            m.experiment, cube[0], cube[1], cube[2]
        ),
        m.name.as_str().to_string(),
        format!("{}/{}", m.converged, m.runs),
        opt(m.iterations_median, 0),
        opt(m.iterations_p90, 0),
        opt(m.iterations_max, 0),
        opt(m.error_median, 2),
        opt(m.error_max, 2),
        opt(m.miss_median_mm, 1),
        opt(m.miss_p90_mm, 1),
        opt(m.miss_max_mm, 1),
        format!("{}/{}", m.target_met, m.runs),
    ]
}

/// The thesis-seeds table with its header and the sentence under it.
fn seed_table(s: &mut String, args: &Args, seeds: &[SeedSummary]) {
    let n = seeds.first().map_or(0, |m| m.runs);
    let _ = writeln!(
        s,
        "\n#### The thesis experiments over the renderer's noise: seeds 1..={n}\n"
    );
    let _ = writeln!(
        s,
        "| experiment | controller | converged | iterations median | iterations p90 | iterations \
         max | final \\|e\\| median (px) | final \\|e\\| max (px) | miss median (mm) | miss p90 \
         (mm) | miss max (mm) | meet the target |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for m in seeds {
        let _ = writeln!(s, "| {} |", seed_cells(m).join(" | "));
    }
    let noise = SimSetup::thesis(THESIS_CUBE_A).render.noise;
    let habits = match args.camera_habits {
        super::CameraCondition::Ideal => "",
        _ => {
            " (with the webcam's habits the seed also sets the exposure and white-balance \
             drifts' phases and which frames are dropped)"
        }
    };
    let _ = writeln!(
        s,
        "\nEach thesis experiment, every controller, run with the renderer's noise seeds 1..={n} \
         (`--thesis-seeds {n}`; seed 1 is the run of the table above). What varies is the noise \
         seed only: uniform integer noise of ±{noise} grey levels on every byte of every frame, \
         so which boundary pixels each blob has, and with them its centroid and area{habits}. \
         What does not vary: the cube, the start pose 0,30,90,0,0, the camera and everything \
         learned. Iterations and miss over the converged runs, final |e| over all runs (∞: a \
         run that ended without one). Meet the target (issue 14): converged in ≤ \
         {TARGET_ITERATIONS} iterations with final |e| ≤ {TARGET_ERROR_PX} px and miss ≤ \
         {TARGET_MISS_MM} mm."
    );
}

fn uv(e: Option<[f32; 2]>) -> String {
    e.map_or("—".into(), |e| format!("({:.1}, {:.1})", e[0], e[1]))
}

/// The markdown of a run (no timings: reproducible byte for byte).
pub fn markdown(
    args: &Args,
    names: &[ControllerName],
    summaries: &[Summary],
    thesis: &[(char, ControllerName, EpisodeResult)],
    seeds: &[SeedSummary],
    res: &Resources,
    settings: &ControlSettings,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### Closed-loop evaluation: {} random episodes, seed {}\n",
        args.episodes, args.seed
    );
    let habits = match args.camera_habits {
        super::CameraCondition::Ideal => String::new(),
        c => format!(" --camera-habits {}", c.as_str()),
    };
    let flags = format!(
        "--episodes {} --seed {}{habits}{}",
        args.episodes,
        args.seed,
        super::contacts::rig_flags(args)
    );
    let _ = writeln!(s, "{}", command_sentence(&flags, names, args));
    let _ = writeln!(
        s,
        "| controller | success | iterations median | iterations p90 | final \\|e\\| median (px) \
         | final \\|e\\| p90 (px) | miss median (mm) | miss p90 (mm) \
         | joint-limit clamps (moves / episodes) \
         | faults | not converged, by reason | safety-invariant breaches |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for m in summaries {
        let reasons = reasons(m);
        let _ = writeln!(
            s,
            "| {} | {}/{} ({:.1} %) | {} | {} | {} | {} | {} | {} | {} / {} | {} | {} | {} |",
            m.name.as_str(),
            m.converged,
            m.episodes,
            percent(m),
            opt(m.iterations_median, 0),
            opt(m.iterations_p90, 0),
            opt(m.error_median, 1),
            opt(m.error_p90, 1),
            opt(m.miss_median_mm, 1),
            opt(m.miss_p90_mm, 1),
            m.joint_limit_moves,
            m.joint_limit_episodes,
            m.faults,
            reasons,
            m.invariant_breaches
        );
    }
    let _ = writeln!(
        s,
        "\nIterations: look-and-move moves (joint-1 plane moves included) of the converged \
         episodes. Final |e|: image error on the last frame, all episodes. Miss: distance from \
         the tool point to the cube centre at convergence. Converged: |e| ≤ {} px on {} \
         consecutive decision frames. Safety invariants: every byte sent is checked by the \
         core's `InvariantChecker` (step bound, joint limits minus margin, finite and \
         re-parsable lines, one motion outstanding, nothing after Fault). Settings: the `servo` program's defaults (gain {}, step \
         bound {} deg, joint margin {} deg, SP {}, {} settle frames).\n",
        settings.tolerance_px,
        settings.done_frames,
        settings.gain,
        controllers::step_bound_deg(settings),
        settings.joint_margin_deg,
        settings.speed.map_or("-".into(), |v| v.to_string()),
        settings.settle_frames
    );
    evidence_table(&mut s, summaries, settings);
    super::contacts::table(&mut s, args, summaries, thesis);
    let _ = writeln!(s, "{DISTRIBUTION}\n");
    let _ = writeln!(
        s,
        "#### The thesis experiments (start W,S,E,P,R = 0,30,90,0,0)\n"
    );
    let _ = writeln!(
        s,
        "| experiment | controller | result | iterations | final e (u, v) px | \\|e\\| px | miss (mm) \
         | moves until \\|e\\| ≤ the thesis's final \\|e\\| | thesis |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for (exp, name, r) in thesis {
        let (cube, (ti, te)) = if *exp == 'a' {
            (THESIS_CUBE_A, THESIS_A_ERROR)
        } else {
            (THESIS_CUBE_B, THESIS_B_ERROR)
        };
        let result = match r.ending() {
            Ending::Converged => "converged".to_string(),
            other => format!("failed: {}", other.word()),
        };
        let thesis_norm = libm::hypotf(te[0], te[1]);
        let _ = writeln!(
            s,
            "| ({exp}) cube ({}, {}, {}) | {} | {} | {} | {} | {} | {:.1} | {} ({:.1} px) | {} \
             iterations, ({}, {}) px |",
            cube[0],
            cube[1],
            cube[2],
            name.as_str(),
            result,
            r.iterations(),
            uv(r.final_error_px()),
            opt(r.final_error_norm().map(f64::from), 1),
            r.miss_mm,
            moves_until(r, thesis_norm).map_or("—".into(), |m| m.to_string()),
            thesis_norm,
            ti,
            te[0],
            te[1]
        );
    }
    if !seeds.is_empty() {
        seed_table(&mut s, args, seeds);
    }
    if let Some(nets) = &res.learned {
        let spec = &nets.spec;
        let r = &nets.report;
        let _ = writeln!(
            s,
            "\n#### The `learned` nets\n\n{} babbling samples ({} / {} / {} in zones 1 / 2 / 3): \
             {} random poses per zone where the camera sees the effector, waist spread over the \
             zone, {} perturbations of joints 2–4 uniform in ±{} deg each (the wrist's × {}){}; one {}-{}-1 tansig \
             net per zone and joint (inputs {}{}), Levenberg–Marquardt (`lm::train`, {} restarts, at \
             most {} epochs, early stop after {} rising validation epochs), equal-spacing split \
             (test = the unseen quarter, {} samples). Thesis nets = the compiled-in default \
             model on the same test samples.\n",
            nets.samples.iter().sum::<usize>(),
            nets.samples[0],
            nets.samples[1],
            nets.samples[2],
            spec.poses_per_zone,
            spec.perturbations,
            spec.perturbation_deg,
            spec.wrist_scale,
            if spec.reverse_samples {
                " (training and validation also use each move's way back)"
            } else {
                ""
            },
            spec.inputs.as_str().split(',').count(),
            spec.hidden,
            spec.inputs.as_str(),
            if spec.debias {
                "; the output for a zero displacement is subtracted"
            } else {
                ""
            },
            spec.training.restarts,
            spec.training.max_epochs,
            spec.training.max_fail,
            r.test_samples
        );
        let _ = writeln!(
            s,
            "| joint | learned mean \\|error\\| (deg) | learned variance | thesis nets mean \\|error\\| (deg) | thesis nets variance | thesis Table 1 |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|");
        for (l, t) in r.learned.iter().zip(&r.thesis) {
            let table1 = crate::train::THESIS_TABLE1
                .iter()
                .find(|x| x.0 == l.0)
                .map_or("—".to_string(), |x| format!("{} / {}", x.1, x.2));
            let _ = writeln!(
                s,
                "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {} |",
                l.0, l.1, l.2, t.1, t.2, table1
            );
        }
        let _ = writeln!(
            s,
            "\nImage error of the predicted moves replayed through the simulator (px, mean / \
             median / p90; wanted displacement mean {:.2} px): learned {:.2} / {:.2} / {:.2} \
             (without the zero-displacement bias removal {:.2} / {:.2} / {:.2}), thesis nets \
             {:.2} / {:.2} / {:.2}.",
            r.mean_wanted_px,
            r.image_learned_px.0,
            r.image_learned_px.1,
            r.image_learned_px.2,
            r.image_learned_raw_px.0,
            r.image_learned_raw_px.1,
            r.image_learned_raw_px.2,
            r.image_thesis_px.0,
            r.image_thesis_px.1,
            r.image_thesis_px.2
        );
    }
    s
}

/// The per-episode CSV: the random episodes (`episode` = the index, the last two columns
/// empty), then the thesis seed runs (`episode` empty, `thesis_experiment` = `a` or `b`,
/// `thesis_seed` = the renderer's noise seed): every column holds one kind of value.
pub(super) fn csv(
    specs: &[EpisodeSpec],
    names: &[ControllerName],
    results: &[EpisodeResult],
    seeds: &[SeedRun],
) -> String {
    let mut s = String::from(
        "episode,zone,cube_x,cube_y,cube_z,start_w,start_s,start_e,start_p,controller,outcome,\
         reason,iterations,frames,error_u,error_v,error_px,miss_mm,joint_limit_clamps,\
         step_bound_clamps,thesis_experiment,thesis_seed\n",
    );
    let episodes = results.iter().enumerate().map(|(k, r)| {
        let spec = &specs[k / names.len()];
        let setup = &spec.setup;
        (
            spec.index.to_string(),
            String::from(","),
            spec.zone,
            setup.cube,
            setup.start,
            names[k % names.len()],
            r,
        )
    });
    let seed_runs = seeds.iter().map(|r| {
        (
            String::new(),
            format!("{},{}", r.experiment, r.seed),
            zone_of(r.cube),
            r.cube,
            r.start,
            r.name,
            &r.result,
        )
    });
    for (episode, thesis, zone, c, j, name, r) in episodes.chain(seed_runs) {
        let (outcome, reason) = match r.ending() {
            Ending::Converged => ("converged", ""),
            other => ("failed", other.word()),
        };
        let (eu, ev) = r
            .final_error_px()
            .map_or((String::new(), String::new()), |e| {
                (format!("{:.2}", e[0]), format!("{:.2}", e[1]))
            });
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.2},{},{},{}",
            episode,
            zone,
            c[0],
            c[1],
            c[2],
            j[0],
            j[1],
            j[2],
            j[3],
            name.as_str(),
            outcome,
            reason,
            r.iterations(),
            r.run.frames,
            eu,
            ev,
            r.final_error_norm()
                .map_or(String::new(), |e| format!("{e:.2}")),
            r.miss_mm,
            r.joint_limit_clamps,
            r.step_bound_clamps,
            thesis
        );
    }
    s
}

/// The motion-evidence rule on the clean episodes (issue 24): how close they came to its
/// bounds. A clean run is never stopped by it when `implausible` is 0.
fn evidence_table(s: &mut String, summaries: &[Summary], settings: &ControlSettings) {
    let e = settings.evidence;
    let _ = writeln!(
        s,
        "Motion evidence (DESIGN.md §4 invariant 10): moves predicted to move the effector by \
         ≥ {} px are judged; the measured motion must be ≥ {} of the prediction, within 120° \
         of it, and differ from it by ≤ {} × its length + {} px.\n",
        e.evidence_min_px, e.evidence_still_share, e.evidence_jump_share, e.evidence_min_px
    );
    let _ = writeln!(
        s,
        "| controller | moves judged | disagreed | episodes stopped (`marker_implausible`) \
         | along / predicted, p1 | off / predicted, p99 |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for m in summaries {
        let v = m.evidence;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            m.name.as_str(),
            v.judged,
            v.disagreed,
            v.implausible_episodes,
            opt(v.along_share_p01, 2),
            opt(v.off_share_p99, 2)
        );
    }
    let _ = writeln!(s);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{self, SimSetup};
    use crate::eval::summary::summarise;
    use servo::control::Violation;
    use servo_hal::sim::camera::Camera;
    use servo_hal::sim::kinematics::START_POSE;

    /// A hand-made episode: converged, nothing else of note, `violation` as given.
    fn result(transcript: &[u8], violation: Option<Violation>) -> EpisodeResult {
        EpisodeResult {
            run: servo::runner::RunResult {
                ending: Ending::Converged,
                iterations: 3,
                frames: 20,
                error_px: Some([1.0, -1.0]),
                convergences: None,
            },
            records: Vec::new(),
            final_effector_px: Some([300.0, 200.0]),
            object_px: Some([301.0, 199.0]),
            joint_limit_clamps: 0,
            step_bound_clamps: 0,
            final_joints: START_POSE,
            miss_mm: 10.0,
            t_us: 1_000_000,
            transcript: String::from_utf8_lossy(transcript)
                .split('\r')
                .filter(|l| !l.is_empty())
                .map(String::from)
                .collect(),
            violation,
            evidence: Vec::new(),
            contacts: Vec::new(),
        }
    }

    /// A hand-made seed run: `ending` after `iterations`, final error `e` (px), `miss_mm`.
    fn seed_run(
        ending: Ending,
        iterations: u32,
        e: Option<[f32; 2]>,
        miss_mm: f64,
    ) -> EpisodeResult {
        let mut r = result(b"", None);
        r.run.ending = ending;
        r.run.iterations = iterations;
        r.run.error_px = e;
        r.miss_mm = miss_mm;
        r
    }

    #[test]
    fn the_thesis_seeds_row_has_the_distribution_and_the_target_count() {
        use crate::eval::summary::summarise_seeds;
        use servo::control::FaultReason;
        let limit = Ending::Fault(FaultReason::IterationLimit);
        let runs = [
            // Meets the target: 10 iterations, |e| 0.5 px, 4.0 mm.
            seed_run(Ending::Converged, 10, Some([0.3, 0.4]), 4.0),
            // Meets it at the edges: |e| exactly 1 px, miss exactly 5 mm.
            seed_run(Ending::Converged, 9, Some([0.6, 0.8]), 5.0),
            // One iteration too many.
            seed_run(Ending::Converged, 11, Some([0.0, 0.2]), 1.0),
            // Misses by 5.1 mm.
            seed_run(Ending::Converged, 8, Some([0.0, 0.1]), 5.1),
            // Failed: counts nowhere but in |e| (over all runs) and the run count.
            seed_run(limit, 80, Some([3.0, 4.0]), 30.0),
        ];
        let refs: Vec<&EpisodeResult> = runs.iter().collect();
        let m = summarise_seeds('b', ControllerName::Learned, &refs);
        // Nearest rank: converged iterations 8, 9, 10, 11 → median rank 2 = 9, p90 rank 4 =
        // 11; |e| 0.1, 0.2, 0.5, 1.0, 5.0 → median 0.5, max 5.0; miss 1.0, 4.0, 5.0, 5.1.
        assert_eq!(
            seed_cells(&m),
            [
                "(b) cube (500, 0, -126)",
                "learned",
                "4/5",
                "9",
                "11",
                "11",
                "0.50",
                "5.00",
                "4.0",
                "5.1",
                "5.1",
                "2/5"
            ]
        );

        // No run converged (one never saw both markers at the end): "—", not NaN, and ∞
        // for the run without a final error.
        let lost = Ending::Fault(FaultReason::MarkerLost);
        let failed = [
            seed_run(limit, 80, Some([2.0, 0.0]), 12.0),
            seed_run(lost, 3, None, 40.0),
        ];
        let refs: Vec<&EpisodeResult> = failed.iter().collect();
        let m = summarise_seeds('a', ControllerName::Ibvs, &refs);
        assert_eq!(
            seed_cells(&m),
            [
                "(a) cube (390, 0, -126)",
                "ibvs",
                "0/2",
                "—",
                "—",
                "—",
                "2.00",
                "∞",
                "—",
                "—",
                "—",
                "0/2"
            ]
        );
        // No runs at all (a controller's share of an empty set): nothing panics.
        let m = summarise_seeds('a', ControllerName::Ibvs, &[]);
        assert_eq!(
            seed_cells(&m)[2..],
            ["0/0", "—", "—", "—", "—", "—", "—", "—", "—", "0/0"]
        );
    }

    #[test]
    fn the_thesis_seeds_table_follows_the_thesis_table_and_is_left_out_at_zero() {
        use crate::eval::summary::summarise_seeds;
        #[derive(clap::Parser, Debug)]
        struct Cli {
            #[command(flatten)]
            args: Args,
        }
        let args = <Cli as clap::Parser>::parse_from(["eval", "--thesis-seeds", "2"]).args;
        assert_eq!(args.thesis_seeds, 2);
        let res = Resources {
            learned: None,
            camera: Camera::thesis(),
            model: servo_models::DEFAULT,
        };
        let settings = episode::control_settings(&SimSetup::thesis(THESIS_CUBE_A), 10.0);
        let runs = [
            seed_run(Ending::Converged, 7, Some([0.3, 0.4]), 2.0),
            seed_run(Ending::Converged, 12, Some([0.3, 0.4]), 2.0),
        ];
        let refs: Vec<&EpisodeResult> = runs.iter().collect();
        let seeds = [
            summarise_seeds('a', ControllerName::Ibvs, &refs),
            summarise_seeds('b', ControllerName::Ibvs, &refs[..1]),
        ];
        let names = [ControllerName::Ibvs];
        let md = markdown(&args, &names, &[], &[], &seeds, &res, &settings);
        let thesis = md
            .find("#### The thesis experiments (start")
            .expect("thesis table");
        let table = md
            .find("#### The thesis experiments over the renderer's noise: seeds 1..=2")
            .expect("seeds table");
        assert!(thesis < table, "{md}");
        assert!(
            md.contains("| (a) cube (390, 0, -126) | ibvs | 2/2 | 7 | 12 | 12 | 0.50 | 0.50 | 2.0 | 2.0 | 2.0 | 1/2 |"),
            "{md}"
        );
        assert!(md.contains("±3 grey levels"), "{md}");
        let without = markdown(&args, &names, &[], &[], &[], &res, &settings);
        assert!(!without.contains("renderer's noise: seeds"), "{without}");
        // Bad values are refused by clap, naming the flag.
        for bad in ["1001", "x", "-3"] {
            let e = <Cli as clap::Parser>::try_parse_from(["eval", "--thesis-seeds", bad])
                .expect_err(bad);
            assert!(e.to_string().contains("--thesis-seeds"), "{bad}: {e}");
        }
        // Not with the camera placements (they keep one run per experiment).
        let e = <Cli as clap::Parser>::try_parse_from([
            "eval",
            "--cameras",
            "2",
            "--thesis-seeds",
            "3",
        ])
        .expect_err("seeds with placements");
        assert!(e.to_string().contains("--thesis-seeds"), "{e}");
        assert!(<Cli as clap::Parser>::try_parse_from(["eval", "--cameras", "2"]).is_ok());
        assert_eq!(
            <Cli as clap::Parser>::parse_from(["eval", "--thesis-seeds", "1000"])
                .args
                .thesis_seeds,
            1000
        );
    }

    #[test]
    fn a_breach_of_each_invariant_is_counted_in_the_table() {
        use servo::control::invariants::CheckError;
        use servo::control::{check_transcript, TranscriptEvent, ViolationKind};
        use TranscriptEvent::{Fault, Reply, Sent};
        // The settings of the episodes (step bound 10 deg; elbow window 0 + 5 ..= 135 - 5,
        // from 90 deg), checked as run_episode checks what it sends.
        let settings = episode::control_settings(&SimSetup::thesis(THESIS_CUBE_A), 10.0);
        let up = Sent(b"MJ 0,0,10,0,0\rER\r");
        let long = [b'W'; 70];
        type Case<'a> = (Vec<TranscriptEvent<'a>>, fn(&ViolationKind) -> bool);
        let cases: Vec<Case<'_>> = vec![
            (vec![Sent(b"MJ 0,10.1,0,0,0\r")], |k| {
                matches!(k, ViolationKind::StepBound { joint: 1, .. })
            }),
            (vec![Sent(b"MJ 0,0.25,0,0,0\r")], |k| {
                *k == ViolationKind::FinerThanResolution { digits: 2 }
            }),
            (
                vec![
                    up,
                    Reply,
                    up,
                    Reply,
                    up,
                    Reply,
                    up,
                    Reply,
                    Sent(b"MJ 0,0,0.1,0,0\r"),
                ],
                |k| matches!(k, ViolationKind::JointLimit { joint: 2, .. }),
            ),
            (vec![Sent(b"MJ 0,nan,0,0,0\r")], |k| {
                matches!(k, ViolationKind::Unparsable(_))
            }),
            (vec![Sent(&long), Sent(b"\r")], |k| {
                *k == ViolationKind::LineTooLong
            }),
            (vec![Sent(b"SP 4\rER\r"), Reply, Sent(b"MJ 1,0")], |k| {
                *k == ViolationKind::UnterminatedLine
            }),
            (vec![Sent(b"MJ 1,0,0,0,0,0\r")], |k| {
                *k == ViolationKind::WrongFieldCount { found: 6 }
            }),
            (vec![Sent(b"NT\r")], |k| {
                *k == ViolationKind::UntrackedMotion
            }),
            (vec![Sent(b"MJ 1,0,0,0,0\rMJ 1,0,0,0,0\r")], |k| {
                *k == ViolationKind::NotErAfterMotion
            }),
            (vec![Sent(b"MJ 1,0,0,0,0\rER\rER\r")], |k| {
                *k == ViolationKind::CommandWhileAwaitingReply
            }),
            (vec![Sent(b"ER\r"), Reply, Fault, Sent(b"ER\r")], |k| {
                *k == ViolationKind::CommandAfterFault
            }),
        ];
        let sent = |events: &[TranscriptEvent<'_>]| -> Vec<u8> {
            events
                .iter()
                .filter_map(|e| match e {
                    Sent(b) => Some(*b),
                    _ => None,
                })
                .flatten()
                .copied()
                .collect()
        };
        let mut breaking = Vec::new();
        for (events, expected) in &cases {
            let v = match check_transcript(&settings, events) {
                Err(CheckError::Violation(v)) => v,
                other => panic!("{events:?}: not a breach: {other:?}"),
            };
            assert!(expected(&v.kind), "{events:?}: {v}");
            breaking.push(result(&sent(events), Some(v)));
        }
        // A clean transcript passes the same checker, so the zero below is earned.
        let clean_events = [Sent(b"SP 4\rER\r"), Reply, up, Reply, up, Reply];
        check_transcript(&settings, &clean_events).expect("clean transcript");
        let clean = result(&sent(&clean_events), None);

        // One controller breaks every invariant once (beside a clean episode), one never.
        let mut mixed: Vec<&EpisodeResult> = breaking.iter().collect();
        mixed.push(&clean);
        let summaries = [
            summarise(ControllerName::Ibvs, &mixed),
            summarise(ControllerName::Broyden, &[&clean, &clean]),
        ];
        assert_eq!(summaries[0].invariant_breaches, cases.len());
        assert_eq!(summaries[0].episodes, cases.len() + 1);
        assert_eq!(summaries[1].invariant_breaches, 0);

        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            args: Args,
        }
        let args = <Cli as clap::Parser>::parse_from(["eval"]).args;
        let res = Resources {
            learned: None,
            camera: Camera::thesis(),
            model: servo_models::DEFAULT,
        };
        let names = [ControllerName::Ibvs, ControllerName::Broyden];
        let md = markdown(&args, &names, &summaries, &[], &[], &res, &settings);
        let cells = |l: &str| -> Vec<String> {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect()
        };
        let header = md
            .lines()
            .find(|l| l.starts_with("| controller |"))
            .expect("table header");
        let column = cells(header)
            .iter()
            .position(|c| c == "safety-invariant breaches")
            .expect("breaches column");
        for (name, want) in [("ibvs", cases.len()), ("broyden", 0)] {
            let row = md
                .lines()
                .find(|l| l.starts_with(&format!("| {name} |")))
                .unwrap_or_else(|| panic!("no row for {name}:\n{md}"));
            assert_eq!(cells(row)[column], want.to_string(), "{row}");
        }
    }
}
