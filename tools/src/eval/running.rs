//! The running of `servo-tools eval`: the argument checks, the controllers' resources (the
//! `learned` nets trained if a controller needs them), every controller on every random
//! episode, on the two thesis experiments and on those again with the renderer noise seeds
//! of `--thesis-seeds`, on `crate::workers`, then the outputs.
//!
//! Owns: [`run_one`] (one controller on one setup, through `episode::run_episode` with the
//! core's joint-1 plane step from the default model), [`resources`], and `evaluate`, the
//! order of the whole command (results in input order; one perception per worker thread).
//! Never: lets the thread count or the timing change a result or a table (wall times go to
//! stdout only), or runs a controller outside the core's guards.

use super::distribution::{episodes, EpisodeSpec};
use super::formats::{csv, markdown};
use super::report;
use super::summary::{summarise, summarise_seeds, SeedSummary, Summary};
use super::Args;
use crate::controllers::{self, ControllerName, Resources};
use crate::episode::{
    self, default_perception, EpisodeLimits, EpisodeResult, SimSetup, THESIS_CUBE_A, THESIS_CUBE_B,
};
use crate::learned_nets;
use crate::progress::Progress;
use indicatif::ProgressBar;
use servo::control::{ControlSettings, LearnedPlane};
use servo_hal::sim::camera::Camera;
use servo_hal::sim::kinematics::START_POSE;
use servo_models::ServoModel;
use std::sync::Arc;
use std::time::Instant;

/// Runs controller `name` on `setup`; `perception` is the calling thread's.
pub fn run_one(
    name: ControllerName,
    res: &Resources,
    setup: &SimSetup,
    step_bound_deg: f32,
    limits: &EpisodeLimits,
    perception: &mut servo::perception::Perception,
) -> Result<EpisodeResult, String> {
    let settings = episode::control_settings(setup, step_bound_deg);
    let approach = controllers::build(name, res, &settings)?;
    let plane = LearnedPlane::new(&res.model, settings.plane_net)
        .map_err(|e| format!("plane model: {e}"))?;
    episode::run_episode(
        setup,
        &settings,
        limits,
        perception,
        approach,
        plane,
        res.model.goal,
    )
    .map_err(|e| e.to_string())
}

/// The resources of the controllers in `names` on the thesis camera with the compiled-in
/// model (trains the learned nets if needed).
pub fn resources(
    names: &[ControllerName],
    learned_args: &learned_nets::LearnedArgs,
    threads: usize,
) -> Result<Resources, String> {
    resources_for(
        names,
        learned_args,
        Camera::thesis(),
        servo_models::DEFAULT,
        threads,
    )
}

/// The resources of the controllers in `names` on `camera`, with `model` for
/// `learned-thesis` and the plane step (the learned nets babble through that camera).
pub fn resources_for(
    names: &[ControllerName],
    learned_args: &learned_nets::LearnedArgs,
    camera: Camera,
    model: ServoModel,
    threads: usize,
) -> Result<Resources, String> {
    let learned = if names.iter().any(|n| n.needs_learned_nets()) {
        let spec = learned_args.spec()?;
        let bar = ProgressBar::new_spinner();
        bar.set_message("learned nets: babbling");
        let progress = |stage: &str| Progress::stage(&bar, format!("learned nets: {stage}"));
        let nets = learned_nets::train(&spec, &camera, &model, threads, &progress);
        bar.finish_and_clear();
        Some(Arc::new(nets?))
    } else {
        None
    };
    Ok(Resources {
        learned,
        camera,
        model,
    })
}

/// One thesis experiment run with one renderer noise seed.
pub(super) struct SeedRun {
    /// `a` or `b`.
    pub experiment: char,
    pub seed: u64,
    pub name: ControllerName,
    pub cube: [f64; 3],
    pub start: servo_hal::sim::kinematics::Joints,
    pub result: EpisodeResult,
}

/// What `evaluate` checked and chose before running anything.
pub(super) struct Plan {
    pub threads: usize,
    pub names: Vec<ControllerName>,
    pub settings: ControlSettings,
    pub limits: EpisodeLimits,
}

/// Every controller on one camera's random episodes and thesis experiments.
pub(super) struct RunSet {
    pub specs: Vec<EpisodeSpec>,
    /// Episode-major: `all[e * names.len() + c]`.
    pub all: Vec<EpisodeResult>,
    pub summaries: Vec<Summary>,
    pub thesis: Vec<(char, ControllerName, EpisodeResult)>,
    /// The thesis experiments over the renderer's noise seeds (`--thesis-seeds`):
    /// experiment-major, then seed, then controller.
    pub seeds: Vec<SeedRun>,
    /// Per experiment × controller (experiment-major), one per `names` each; empty when no
    /// seeds ran.
    pub seed_summaries: Vec<SeedSummary>,
    /// Episode runs made (random episodes × controllers + thesis runs + seed runs).
    pub runs: usize,
    pub run_time: std::time::Duration,
}

fn checked(args: &Args) -> Result<Plan, (u8, String)> {
    let usage = |m: String| (2u8, m);
    if args.episodes > 1_000_000 {
        return Err(usage(format!(
            "--episodes {}: at most 1000000",
            args.episodes
        )));
    }
    if !(1..=10_000).contains(&args.max_iterations) {
        return Err(usage(format!(
            "--max-iterations {}: must be 1..=10000",
            args.max_iterations
        )));
    }
    if !(args.step_bound_deg.is_finite() && (0.1..=45.0).contains(&args.step_bound_deg)) {
        return Err(usage(format!(
            "--step-bound-deg {}: must be 0.1..=45",
            args.step_bound_deg
        )));
    }
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if !(1..=256).contains(&threads) {
        return Err(usage(format!("--threads {threads}: must be 1..=256")));
    }
    let names: Vec<ControllerName> = if args.controllers.is_empty() {
        controllers::ALL.to_vec()
    } else {
        let mut v = Vec::new();
        for n in &args.controllers {
            if !v.contains(n) {
                v.push(*n);
            }
        }
        v
    };
    args.learned.spec().map_err(usage)?;
    let base = SimSetup::thesis(THESIS_CUBE_A);
    let settings = episode::control_settings(&base, args.step_bound_deg);
    let limits = EpisodeLimits {
        max_iterations: args.max_iterations,
        ..EpisodeLimits::default()
    };
    Ok(Plan {
        threads,
        names,
        settings,
        limits,
    })
}

pub(super) fn evaluate(args: &Args) -> Result<(), (u8, String)> {
    let failed = |m: String| (1u8, m);
    let plan = checked(args)?;
    if args.camera.is_some() || args.cameras.is_some() {
        return super::per_placement::evaluate(args, &plan);
    }
    let Plan {
        threads,
        ref names,
        settings,
        ..
    } = plan;
    eprintln!("{}", report::plan_line(args, names, args.thesis_seeds));
    let started = Instant::now();
    let res = resources(names, &args.learned, threads).map_err(failed)?;
    let train_time = started.elapsed();
    if let Some(n) = &res.learned {
        println!(
            "learned nets: {} samples babbled in {:.1} s, 9 nets trained in {:.1} s ({} threads)",
            n.samples.iter().sum::<usize>(),
            n.report.collect_seconds,
            n.report.train_seconds,
            threads
        );
    }
    let set = run_set(args, &plan, &res, "eval", args.thesis_seeds)?;
    let md = markdown(
        args,
        names,
        &set.summaries,
        &set.thesis,
        &set.seed_summaries,
        &res,
        &settings,
    );
    print!("{}", report::summary(&set.summaries));
    report::write_markdown(args.markdown.as_deref(), &md)?;
    println!(
        "timing: {} episode runs ({} episodes x {} controllers + {} thesis runs + {} thesis \
         seed runs) in {:.1} s on {} threads; learned nets {:.1} s; total {:.1} s",
        set.runs,
        set.specs.len(),
        names.len(),
        set.thesis.len(),
        set.seeds.len(),
        set.run_time.as_secs_f64(),
        threads,
        train_time.as_secs_f64(),
        started.elapsed().as_secs_f64()
    );
    if let Some(p) = &args.csv {
        std::fs::write(p, csv(&set.specs, names, &set.all, &set.seeds).as_bytes())
            .map_err(|e| failed(format!("{}: cannot write: {e}", p.display())))?;
    }
    Ok(())
}

/// Every controller of `plan` on the random episodes and the thesis experiments, all on
/// `res.camera` (with `args.camera_habits`), and each thesis experiment with the renderer
/// noise seeds 1..=`thesis_seeds`; `label` prefixes the progress bar.
pub(super) fn run_set(
    args: &Args,
    plan: &Plan,
    res: &Resources,
    label: &str,
    thesis_seeds: usize,
) -> Result<RunSet, (u8, String)> {
    let failed = |m: String| (1u8, m);
    let names = &plan.names;
    let (threads, limits) = (plan.threads, plan.limits);
    let mut specs =
        episodes(args.episodes, args.seed, &plan.settings, &res.camera).map_err(failed)?;
    // The camera condition changes the image and the stream, never the episodes.
    for spec in &mut specs {
        args.camera_habits.apply(&mut spec.setup);
        super::apply_rig_flags(args, &mut spec.setup);
    }
    let mut thesis_setups = Vec::new();
    let mut experiments = Vec::new();
    for (exp, cube) in [('a', THESIS_CUBE_A), ('b', THESIS_CUBE_B)] {
        let mut setup = SimSetup {
            start: START_POSE,
            camera: res.camera,
            ..SimSetup::thesis(cube)
        };
        args.camera_habits.apply(&mut setup);
        super::apply_rig_flags(args, &mut setup);
        experiments.push((exp, setup));
        for &name in names {
            thesis_setups.push((exp, name, setup));
        }
    }
    // The same setups with the renderer's noise seeds 1..=N (seed 1 is the run above).
    let mut seed_setups = Vec::new();
    for &(exp, setup) in &experiments {
        for seed in 1..=thesis_seeds as u64 {
            for &name in names {
                seed_setups.push((exp, seed, name, SimSetup { seed, ..setup }));
            }
        }
    }
    let mut items: Vec<(ControllerName, SimSetup)> = Vec::new();
    for spec in &specs {
        for &name in names {
            items.push((name, spec.setup));
        }
    }
    for (_, name, setup) in &thesis_setups {
        items.push((*name, *setup));
    }
    for (_, _, name, setup) in &seed_setups {
        items.push((*name, *setup));
    }
    let bar = Progress::new(label, items.len() as u64, "episode runs");
    let run_started = Instant::now();
    thread_local! {
        static PERCEPTION: std::cell::RefCell<Option<Box<servo::perception::Perception>>> =
            const { std::cell::RefCell::new(None) };
    }
    let results = crate::workers::map(&items, threads, |(name, setup)| {
        let r = PERCEPTION.with(|cell| {
            let mut slot = cell.borrow_mut();
            if slot.is_none() {
                *slot = Some(default_perception().map_err(|e| e.to_string())?);
            }
            match slot.as_mut() {
                Some(p) => run_one(*name, res, setup, args.step_bound_deg, &limits, p),
                None => Err("perception unavailable".to_string()),
            }
        });
        bar.inc();
        r
    })
    .map_err(failed)?;
    bar.finish();
    let run_time = run_started.elapsed();
    let mut all = Vec::with_capacity(results.len());
    for (r, (name, setup)) in results.into_iter().zip(&items) {
        all.push(r.map_err(|e| {
            failed(format!(
                "{} on cube {:?} from {:?}: {e}",
                name.as_str(),
                setup.cube,
                setup.start
            ))
        })?);
    }
    let seed_results = all.split_off(specs.len() * names.len() + thesis_setups.len());
    let thesis_results = all.split_off(specs.len() * names.len());
    let summaries: Vec<Summary> = names
        .iter()
        .enumerate()
        .map(|(c, &name)| {
            let mine: Vec<&EpisodeResult> = all.iter().skip(c).step_by(names.len()).collect();
            summarise(name, &mine)
        })
        .collect();
    let thesis: Vec<(char, ControllerName, EpisodeResult)> = thesis_setups
        .iter()
        .zip(thesis_results)
        .map(|((exp, name, _), r)| (*exp, *name, r))
        .collect();
    let seeds: Vec<SeedRun> = seed_setups
        .iter()
        .zip(seed_results)
        .map(|((experiment, seed, name, setup), result)| SeedRun {
            experiment: *experiment,
            seed: *seed,
            name: *name,
            cube: setup.cube,
            start: setup.start,
            result,
        })
        .collect();
    let mut seed_summaries = Vec::new();
    if thesis_seeds > 0 {
        for exp in ['a', 'b'] {
            for &name in names {
                let mine: Vec<&EpisodeResult> = seeds
                    .iter()
                    .filter(|r| r.experiment == exp && r.name == name)
                    .map(|r| &r.result)
                    .collect();
                seed_summaries.push(summarise_seeds(exp, name, &mine));
            }
        }
    }
    Ok(RunSet {
        specs,
        all,
        summaries,
        thesis,
        seeds,
        seed_summaries,
        runs: items.len(),
        run_time,
    })
}
