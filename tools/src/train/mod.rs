//! `servo-tools train`: trains every network of the servo model from a babbling data file
//! and exports them into the models package.
//!
//! Owns: the command — its arguments and their checks, the exit codes, the command line that
//! reproduces a run, and the order of its steps: read the data, check that every net can be
//! fed before any training ([`jobs`]), train, measure and report ([`report`]), then the
//! all-or-nothing writing of `DIR/src/default_model.rs`, `DIR/default_model.json` and
//! `DIR/training_curves.png` (with the provenance of the run).
//! Never: writes a file when the data or the training is bad (exit code 2 for bad input,
//! 1 for a failed training or export), or puts anything run-dependent (time, absolute paths)
//! into the exported files.

mod jobs;
mod report;

// The Table-1 statistics, which `eval` and the `learned` nets' report share.
pub(crate) use report::mae_and_variance;
pub use report::THESIS_TABLE1;

use crate::dataset::{self, DataError, TestSet};
use crate::export::{self, ExportedNet, Provenance};
use crate::lm::TrainSettings;
use crate::output::Staged;
use crate::plot;
use indicatif::{ProgressBar, ProgressStyle};
use jobs::{jobs, prepare, train_job};
use report::{image_check, print_report, table1};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Babbling data file (CSV written by `servo-tools collect`).
    #[arg(long)]
    pub data: PathBuf,
    /// Output directory: the models package (writes src/default_model.rs,
    /// default_model.json and training_curves.png under it).
    #[arg(long, default_value = "models")]
    pub out: PathBuf,
    /// Hidden units of the approach nets (joints 2, 3, 4); the thesis uses 3.
    #[arg(long, default_value_t = 3)]
    pub hidden: usize,
    /// Hidden units of the two joint-1 nets.
    #[arg(long, default_value_t = 3)]
    pub plane_hidden: usize,
    /// Seed of the weight initialisation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Initialisations per net; the one with the lowest validation error is kept.
    #[arg(long, default_value_t = 3)]
    pub restarts: usize,
    /// Maximum epochs.
    #[arg(long, default_value_t = 200)]
    pub epochs: usize,
    /// Goal on the training MSE of the normalised output.
    #[arg(long, default_value_t = 0.01)]
    pub goal: f64,
    /// Early stop after this many epochs of validation error above its best.
    #[arg(long, default_value_t = 6)]
    pub max_fail: usize,
    /// Test set: the unseen quarter, or the thesis's (unseen quarter + a training quarter).
    #[arg(long, value_enum, default_value_t = TestSet::Unseen)]
    pub test_set: TestSet,
    /// Image-space check of the predicted moves: replay them through the simulator's
    /// kinematics and the thesis camera (meaningful for data from the simulated rig).
    #[arg(long, value_enum, default_value_t = ImageCheck::Thesis)]
    pub image_check: ImageCheck,
}

/// Which camera the image-space check uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ImageCheck {
    /// The thesis simulation camera (the rig's default).
    Thesis,
    /// No image-space check.
    None,
}

/// The outcome of a failed run, with its exit code.
#[derive(Debug)]
pub enum Failure {
    /// Bad input (data file, options): exit code 2.
    BadInput(String),
    /// Training or writing failed: exit code 1.
    Failed(String),
}

impl From<DataError> for Failure {
    fn from(e: DataError) -> Failure {
        Failure::BadInput(e.to_string())
    }
}

pub fn run(args: Args) -> ExitCode {
    match train_and_export(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::BadInput(m)) => {
            eprintln!("servo-tools train: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Failed(m)) => {
            eprintln!("servo-tools train: {m}");
            ExitCode::from(1)
        }
    }
}

/// The command line that reproduces a run (no `--out`: it does not change the files).
pub fn command_line(a: &Args) -> String {
    format!(
        "servo-tools train --data {} --seed {} --hidden {} --plane-hidden {} --restarts {} \
         --epochs {} --goal {} --max-fail {} --test-set {}",
        a.data.display(),
        a.seed,
        a.hidden,
        a.plane_hidden,
        a.restarts,
        a.epochs,
        a.goal,
        a.max_fail,
        match a.test_set {
            TestSet::Unseen => "unseen",
            TestSet::Thesis => "thesis",
        }
    )
}

fn check_args(a: &Args) -> Result<(), Failure> {
    let bad = |m: String| Err(Failure::BadInput(m));
    if !(1..=64).contains(&a.hidden) {
        return bad(format!("--hidden {}: must be 1..=64", a.hidden));
    }
    if !(1..=64).contains(&a.plane_hidden) {
        return bad(format!("--plane-hidden {}: must be 1..=64", a.plane_hidden));
    }
    if !(1..=100).contains(&a.restarts) {
        return bad(format!("--restarts {}: must be 1..=100", a.restarts));
    }
    if !(1..=100_000).contains(&a.epochs) {
        return bad(format!("--epochs {}: must be 1..=100000", a.epochs));
    }
    if !(a.goal.is_finite() && a.goal >= 0.0) {
        return bad(format!("--goal {}: must be a finite number >= 0", a.goal));
    }
    if a.max_fail == 0 {
        return bad("--max-fail 0: must be >= 1".into());
    }
    Ok(())
}

fn train_settings(a: &Args) -> TrainSettings {
    TrainSettings {
        max_epochs: a.epochs,
        goal: a.goal,
        max_fail: a.max_fail,
        restarts: a.restarts,
    }
}

/// Checks every net's data before any training (refused by name), then trains each net in
/// turn; `done` is called with each net's const name once it is trained.
fn train_all(
    a: &Args,
    jobs: &[jobs::Job],
    done: &mut dyn FnMut(&str),
) -> Result<Vec<jobs::Outcome>, Failure> {
    let mut prepared = Vec::new();
    for job in jobs {
        prepared.push(prepare(job, &a.data, a.test_set)?);
    }
    let settings = train_settings(a);
    let mut outcomes = Vec::new();
    for (stream, (job, prep)) in jobs.iter().zip(&prepared).enumerate() {
        outcomes.push(train_job(job, prep, stream as u64, a, &settings)?);
        done(&job.const_name);
    }
    Ok(outcomes)
}

/// What the command exports for the data file text `bytes` (named `a.data` in messages),
/// as the in-memory model the core runs instead of the generated source: `servo-tools eval
/// --camera`/`--cameras` re-train each camera placement's model with it. The hidden sizes
/// must be the compiled architecture's (`servo_models::PLANE_HIDDEN`, `APPROACH_HIDDEN`).
pub fn train_model(a: &Args, bytes: &[u8]) -> Result<servo_models::ServoModel, Failure> {
    check_args(a)?;
    let data = dataset::parse(&a.data, bytes)?;
    let jobs = jobs(&data, a);
    let outcomes = train_all(a, &jobs, &mut |_| {})?;
    let nets: Vec<ExportedNet> = outcomes.into_iter().map(|o| o.exported).collect();
    let goal = goal_of(&data);
    export::servo_model(&nets, goal.as_ref().map(|g| &g.exported))
        .map_err(|e| Failure::Failed(e.to_string()))
}

/// The whole command: read, check, train, measure, export; nothing is written on error.
/// The depth goal fitted from the plane rows with the effector pass, if they are enough.
fn goal_of(data: &dataset::Dataset) -> Option<crate::goal_fit::GoalOutcome> {
    let plane: Vec<dataset::PlaneSample> = data.plane.iter().map(|(_, s)| *s).collect();
    crate::goal_fit::fit(&plane)
}

pub fn train_and_export(a: &Args) -> Result<(), Failure> {
    check_args(a)?;
    let bytes = servo::files::read(&a.data, servo::files::DATASET)
        .map_err(|e| Failure::BadInput(format!("{}: {e}", a.data.display())))?;
    let data = dataset::parse(&a.data, &bytes)?;
    let sha = Sha256::digest(&bytes);
    let sha_hex: String = sha.iter().map(|b| format!("{b:02x}")).collect();
    let jobs = jobs(&data, a);
    let settings = train_settings(a);
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} nets {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix("training");
    let started = Instant::now();
    let outcomes = match train_all(a, &jobs, &mut |name| {
        bar.set_message(name.to_lowercase());
        bar.inc(1);
    }) {
        Ok(o) => o,
        Err(e) => {
            bar.abandon();
            return Err(e);
        }
    };
    bar.finish_and_clear();
    let elapsed = started.elapsed();
    let table = table1(&jobs, &outcomes);
    let image = match a.image_check {
        ImageCheck::Thesis => image_check(&data, &jobs, &outcomes),
        ImageCheck::None => None,
    };
    print_report(&outcomes, &table, &image);
    let goal = goal_of(&data);
    println!();
    match &goal {
        Some(g) => println!(
            "depth goal: {} plane rows with the effector pass; ln(effector area) {:.3}..{:.3}, \
             RMS residual {:.4}; centroid offset RMS residual u {:.3} px, v {:.3} px",
            g.rows,
            g.ln_area_range.0,
            g.ln_area_range.1,
            g.rms_ln_area,
            g.rms_offset_px[0],
            g.rms_offset_px[1]
        ),
        None => println!(
            "depth goal: none (fewer than {} plane rows with the effector pass): the firmware \
             servoes the image only",
            crate::goal_fit::MIN_ROWS
        ),
    }
    println!();
    println!(
        "trained {} nets in {:.2} s wall time ({} restarts each)",
        outcomes.len(),
        elapsed.as_secs_f64(),
        a.restarts
    );

    let command = command_line(a);
    let exported: Vec<ExportedNet> = outcomes.iter().map(|o| o.exported.clone()).collect();
    let provenance = Provenance {
        generated_by: command.clone(),
        data_file: a.data.display().to_string(),
        data_sha256: sha_hex,
        approach_rows: data.approach.len(),
        plane_rows: data.plane.len(),
        seed: a.seed,
        plane_hidden: a.plane_hidden,
        approach_hidden: a.hidden,
        training: settings,
        test_set: a.test_set,
        normalisation: "premnmx to [-1, 1] with the (min, max) over all rows of each net, \
                        rounded to f32",
        split: "equal spacing per net in file order, 1-based k: training k = 1, 3 (mod 4), \
                test k = 2 (mod 4), validation k = 0 (mod 4); test-set `thesis` adds k = 1",
        optimiser: "Levenberg-Marquardt (levenberg-marquardt 0.15), one epoch per accepted \
                    step; weights from the best-validation epoch of the best restart; \
                    Nguyen-Widrow initialisation from ChaCha8 (seed, stream = net index)",
        table1: table,
        image_error_px: image,
        depth_goal: goal.as_ref().map(|g| export::GoalMetrics {
            rows: g.rows,
            terms: "1, x, y, x^2, xy, y^2, x^3, x^2 y, x y^2, y^3 of the object's image \
                    position normalised to [-1, 1] over input_range",
            input_range: g.exported.fit.input_range,
            rms_ln_effector_area: g.rms_ln_area,
            rms_offset_px: g.rms_offset_px,
            ln_effector_area_range: g.ln_area_range,
        }),
    };
    let source = export::rust_source(
        &command,
        "models/default_model.json",
        a.plane_hidden,
        a.hidden,
        &exported,
        goal.as_ref().map(|g| &g.exported),
    )
    .map_err(|e| Failure::Failed(e.to_string()))?;
    let json = export::provenance_json(&provenance, &exported)
        .map_err(|e| Failure::Failed(e.to_string()))?;

    let fail = |what: &Path, e: &dyn std::fmt::Display| {
        Failure::Failed(format!("{}: cannot write: {e}", what.display()))
    };
    let rs_path = a.out.join("src").join("default_model.rs");
    let json_path = a.out.join("default_model.json");
    let png_path = a.out.join("training_curves.png");
    let mut staged = Staged::new();
    staged
        .stage(&rs_path, source.as_bytes())
        .map_err(|e| fail(&rs_path, &e))?;
    staged
        .stage(&json_path, json.as_bytes())
        .map_err(|e| fail(&json_path, &e))?;
    let titles: Vec<String> = outcomes
        .iter()
        .map(|o| {
            format!(
                "{} ({} epochs, kept {})",
                o.exported.const_name.to_lowercase(),
                o.trained.epochs,
                o.trained.best_epoch
            )
        })
        .collect();
    let panels: Vec<plot::Curves> = outcomes
        .iter()
        .zip(&titles)
        .map(|(o, t)| plot::Curves {
            title: t,
            train: &o.trained.train_curve,
            validation: &o.trained.val_curve,
            best_epoch: o.trained.best_epoch,
        })
        .collect();
    staged
        .stage_with(&png_path, |tmp| {
            plot::training_curves(tmp, &panels).map_err(PlotError::Plot)
        })
        .map_err(|e| fail(&png_path, &e))?;
    staged
        .commit()
        .map_err(|e| Failure::Failed(e.to_string()))?;
    println!();
    println!(
        "wrote {}, {}, {}",
        rs_path.display(),
        json_path.display(),
        png_path.display()
    );
    Ok(())
}

/// Errors while staging the picture.
#[derive(Debug)]
enum PlotError {
    Io(std::io::Error),
    Plot(String),
}

impl From<std::io::Error> for PlotError {
    fn from(e: std::io::Error) -> PlotError {
        PlotError::Io(e)
    }
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlotError::Io(e) => write!(f, "{e}"),
            PlotError::Plot(e) => f.write_str(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_in_memory_model_is_the_compiled_in_one_for_its_data() {
        // The command recorded in the generated source, on the data file it names: the
        // in-memory model must be exactly what that source compiled to.
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            args: Args,
        }
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
        let provenance: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(format!("{root}/models/default_model.json")).unwrap(),
        )
        .unwrap();
        let command = provenance["generated_by"].as_str().unwrap();
        let mut words: Vec<String> = command
            .split_whitespace()
            .skip(1)
            .map(String::from)
            .collect();
        words.extend(["--image-check".into(), "none".into()]);
        let mut args = <Cli as clap::Parser>::parse_from(words).args;
        let bytes = std::fs::read(format!("{root}/{}", args.data.display())).unwrap();
        args.data = PathBuf::from("thesis_sim.csv");
        let model = train_model(&args, &bytes).unwrap();
        assert_eq!(model, servo_models::DEFAULT);
        // Another architecture does not fit the compiled one, and is refused by net.
        let wide = Args { hidden: 4, ..args };
        match train_model(&wide, &bytes) {
            Err(Failure::Failed(m)) => assert!(m.contains("ZONE1_JOINT2"), "{m}"),
            other => panic!("{:?}", other.map(|_| ())),
        }
    }
}
