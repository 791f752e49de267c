//! `servo-tools eval --camera FILE | --cameras N`: every controller on each camera
//! placement, after re-learning everything learned for it, with a table per placement and a
//! summary table (markdown), and the per-episode rows with their placement (CSV).
//!
//! Owns: the order per placement (re-learn the compiled model's nets [`relearn`], train the
//! `learned` nets through the placement's camera, run every controller on that camera's
//! episodes and thesis experiments with `running::run_set`), and the placement tables.
//! Never: lets timing or the thread count into the tables (wall times go to stdout only), or
//! evaluates a placement with anything learned through another camera.

use super::distribution::DISTRIBUTION as EPISODES;
use super::formats::{command_sentence, csv, opt, percent, reasons};
use super::placements::{camera_toml, draw, read_camera_file, Placement, DISTRIBUTION};
use super::relearn::{relearn, Relearned};
use super::running::{resources_for, run_set, Plan, RunSet};
use super::summary::summarise;
use super::Args;
use crate::controllers;
use crate::episode::EpisodeResult;
use servo::runner::Ending;
use std::fmt::Write as _;
use std::time::Instant;

/// One placement's results.
struct Outcome {
    placement: Placement,
    relearned: Relearned,
    /// Babbling samples of the `learned` nets, if they were trained.
    learned_samples: Option<usize>,
    set: RunSet,
}

/// Most placements one run draws.
pub const MAX_CAMERAS: usize = 100;

pub(super) fn evaluate(args: &Args, plan: &Plan) -> Result<(), (u8, String)> {
    let usage = |m: String| (2u8, m);
    let failed = |m: String| (1u8, m);
    let placements = match (&args.camera, args.cameras) {
        (Some(path), _) => vec![Placement {
            index: 1,
            camera: read_camera_file(path).map_err(usage)?,
            drawn: None,
        }],
        (None, Some(n)) if (1..=MAX_CAMERAS).contains(&n) => draw(n, args.seed).map_err(failed)?,
        (None, n) => {
            return Err(usage(format!(
                "--cameras {}: must be 1..={MAX_CAMERAS}",
                n.unwrap_or(0)
            )))
        }
    };
    eprintln!(
        "eval: {} camera placements, each re-learned (collect + train), then {}",
        placements.len(),
        super::report::plan_line(args, &plan.names, 0).trim_start_matches("eval: ")
    );
    let started = Instant::now();
    let mut outcomes = Vec::new();
    for p in &placements {
        let k = p.index;
        let t0 = Instant::now();
        println!("placement {k}/{}: {}", placements.len(), describe(p));
        // collect's own progress bar shows the re-collection; the training takes < 1 s.
        let relearned = relearn(&p.camera).map_err(|e| failed(format!("placement {k}: {e}")))?;
        let t_learned = Instant::now();
        let res = resources_for(
            &plan.names,
            &args.learned,
            p.camera,
            relearned.model,
            plan.threads,
        )
        .map_err(|e| failed(format!("placement {k}: {e}")))?;
        let learned_time = t_learned.elapsed();
        // The thesis seeds stay out of the placements (one run per experiment each).
        let set = run_set(args, plan, &res, &format!("placement {k}"), 0)?;
        println!(
            "placement {k}: collect {:.1} s ({} approach + {} plane rows), train {:.1} s, \
             learned nets {:.1} s, {} episode runs {:.1} s on {} threads; placement {:.1} s",
            relearned.collect_seconds,
            relearned.approach_rows,
            relearned.plane_rows,
            relearned.train_seconds,
            learned_time.as_secs_f64(),
            set.runs,
            set.run_time.as_secs_f64(),
            plan.threads,
            t0.elapsed().as_secs_f64()
        );
        outcomes.push(Outcome {
            placement: *p,
            learned_samples: res.learned.as_ref().map(|n| n.samples.iter().sum()),
            relearned,
            set,
        });
    }
    let md = markdown(args, plan, &outcomes);
    for o in &outcomes {
        println!("placement {}:", o.placement.index);
        print!("{}", super::report::summary(&o.set.summaries));
    }
    super::report::write_markdown(args.markdown.as_deref(), &md)?;
    println!(
        "timing: {} placements x ({} episodes x {} controllers + {} thesis runs), re-learned \
         each, in {:.1} s on {} threads",
        outcomes.len(),
        args.episodes,
        plan.names.len(),
        2 * plan.names.len(),
        started.elapsed().as_secs_f64(),
        plan.threads
    );
    if let Some(p) = &args.csv {
        let mut text = String::new();
        for (i, o) in outcomes.iter().enumerate() {
            let body = csv(&o.set.specs, &plan.names, &o.set.all, &[]);
            for (l, line) in body.lines().enumerate() {
                if l == 0 {
                    if i == 0 {
                        let _ = writeln!(text, "placement,{line}");
                    }
                } else {
                    let _ = writeln!(text, "{},{line}", o.placement.index);
                }
            }
        }
        std::fs::write(p, text.as_bytes())
            .map_err(|e| failed(format!("{}: cannot write: {e}", p.display())))?;
    }
    Ok(())
}

fn describe(p: &Placement) -> String {
    let c = &p.camera;
    let pos = c.position;
    match &p.drawn {
        Some(d) => format!(
            "camera at ({:.0}, {:.0}, {:.0}) mm looking at ({:.0}, {:.0}, {:.0}): distance {:.0} \
             mm, azimuth {:.1} deg, elevation {:.1} deg, f = {:.0} px",
            pos[0],
            pos[1],
            pos[2],
            d.look.target[0],
            d.look.target[1],
            d.look.target[2],
            d.distance_mm,
            d.azimuth_deg,
            d.elevation_deg,
            d.look.focal_px
        ),
        None => format!(
            "camera file: at ({:.1}, {:.1}, {:.1}) mm, optical axis ({:.3}, {:.3}, {:.3}), fx \
             {} fy {} px, c ({}, {}), {}x{}",
            pos[0],
            pos[1],
            pos[2],
            c.rotation[2][0],
            c.rotation[2][1],
            c.rotation[2][2],
            c.fx,
            c.fy,
            c.cx,
            c.cy,
            c.width,
            c.height
        ),
    }
}

/// The target of issue 14 for the learned controllers on every placement.
const TARGET_PERCENT: f64 = 98.0;

fn markdown(args: &Args, plan: &Plan, outcomes: &[Outcome]) -> String {
    let names = &plan.names;
    let mut s = String::new();
    let what = match &args.camera {
        Some(p) => format!("the camera of `{}`", p.display()),
        None => format!("{} random placements, seed {}", outcomes.len(), args.seed),
    };
    let _ = writeln!(
        s,
        "### Camera placements: {what}, {} random episodes each\n",
        args.episodes
    );
    let command = match &args.camera {
        Some(p) => format!("--camera {}", p.display()),
        None => format!("--cameras {} --seed {}", outcomes.len(), args.seed),
    };
    let episodes = if args.episodes == 100 {
        String::new()
    } else {
        format!(" --episodes {}", args.episodes)
    };
    let flags = format!("{command}{episodes}");
    let _ = writeln!(s, "{}", command_sentence(&flags, names, args));
    let _ = writeln!(
        s,
        "Re-learned for each placement: the default model's babbling protocol re-collected \
         through the placement's camera (`servo-tools collect --sim --config \
         models/data/collect.toml` with the camera as `[rig.camera]`) and trained with `servo-tools \
         train`'s defaults (the compiled architecture) → the `learned-thesis` nets and the \
         joint-1 plane net of every controller's plane step; the `learned` (and `hybrid`) nets \
         babbled through the placement's camera; `ibvs` uses the placement camera's true \
         Jacobian. The random episodes and both thesis experiments are seen through the \
         placement's camera (the episode keep rules below apply to it).\n"
    );
    if args.camera.is_none() {
        let _ = writeln!(s, "{DISTRIBUTION}\n");
    }
    let _ = writeln!(s, "#### Every placement\n");
    let _ = writeln!(
        s,
        "| controller | success, all placements | worst placement | placements ≥ {TARGET_PERCENT} % \
         | iterations median | final \\|e\\| median (px) | miss median (mm) | miss p90 (mm) | \
         faults | safety-invariant breaches |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for (c, &name) in names.iter().enumerate() {
        let pooled: Vec<&EpisodeResult> = outcomes
            .iter()
            .flat_map(|o| o.set.all.iter().skip(c).step_by(names.len()))
            .collect();
        let m = summarise(name, &pooled);
        let per: Vec<f64> = outcomes
            .iter()
            .map(|o| percent(&o.set.summaries[c]))
            .collect();
        let worst = per.iter().copied().fold(f64::INFINITY, f64::min);
        let (worst_at, _) =
            per.iter().enumerate().fold(
                (0, f64::INFINITY),
                |b, (i, &v)| if v < b.1 { (i, v) } else { b },
            );
        let _ = writeln!(
            s,
            "| {} | {}/{} ({:.1} %) | {:.1} % (placement {}) | {}/{} | {} | {} | {} | {} | {} | {} |",
            name.as_str(),
            m.converged,
            m.episodes,
            percent(&m),
            if worst.is_finite() { worst } else { 0.0 },
            outcomes.get(worst_at).map_or(0, |o| o.placement.index),
            per.iter().filter(|&&v| v >= TARGET_PERCENT).count(),
            outcomes.len(),
            opt(m.iterations_median, 0),
            opt(m.error_median, 1),
            opt(m.miss_median_mm, 1),
            opt(m.miss_p90_mm, 1),
            m.faults,
            m.invariant_breaches
        );
    }
    for o in outcomes {
        let k = o.placement.index;
        let r = &o.relearned;
        let _ = writeln!(s, "\n#### Placement {k}: {}\n", describe(&o.placement));
        let _ = writeln!(
            s,
            "Re-learned from {} approach and {} plane rows ({} and {} samples skipped: a marker \
             not seen){}.\n",
            r.approach_rows,
            r.plane_rows,
            r.skipped.0,
            r.skipped.1,
            o.learned_samples.map_or(String::new(), |n| format!(
                "; the `learned` nets from {n} babbling samples"
            ))
        );
        let _ = writeln!(
            s,
            "| controller | success | iterations median | iterations p90 | final \\|e\\| median \
             (px) | final \\|e\\| p90 (px) | miss median (mm) | miss p90 (mm) | faults | not \
             converged, by reason | safety-invariant breaches |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
        for m in &o.set.summaries {
            let _ = writeln!(
                s,
                "| {} | {}/{} ({:.1} %) | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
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
                m.faults,
                reasons(m),
                m.invariant_breaches
            );
        }
        let _ = writeln!(
            s,
            "\nThesis experiments (start 0,30,90,0,0; cube (a) (390, 0, −126), (b) (500, 0, \
             −126)): {}.\n",
            o.set
                .thesis
                .iter()
                .map(|(exp, name, r)| format!(
                    "({exp}) {} {} in {} it, |e| {} px, miss {:.1} mm",
                    name.as_str(),
                    match r.ending() {
                        Ending::Converged => "converged".to_string(),
                        other => other.word().to_string(),
                    },
                    r.iterations(),
                    opt(r.final_error_norm().map(f64::from), 1),
                    r.miss_mm
                ))
                .collect::<Vec<_>>()
                .join("; ")
        );
        let _ = writeln!(
            s,
            "The camera as a file for `--camera` (and `[rig.camera]` / `[sim.rig.camera]`):\n\n\
             ```toml\n{}```",
            camera_toml(&o.placement.camera)
        );
    }
    let _ = writeln!(
        s,
        "\nEvery placement: the episodes of all placements pooled (worst placement: the lowest \
         success rate of one placement). Iterations and miss over the converged episodes, final \
         |e| over all. Settings: the `servo` program's defaults (step bound {} deg).\n",
        controllers::step_bound_deg(&plan.settings)
    );
    let _ = writeln!(s, "{EPISODES}");
    s
}
