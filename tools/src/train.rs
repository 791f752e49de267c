//! `servo-tools train`: trains every network of the servo model from a babbling data file
//! and exports them into the models package.
//!
//! Owns: the list of nets (joint 1: ratio → θ1 and (u_obj, v_obj, ratio) → θ1; per zone and
//! per joint 2, 3, 4: (u_g, v_g, du, dv) → dθ), the checks that the data can feed them, the
//! seed of each net (one ChaCha stream per net, so a net does not depend on the others), the
//! metrics and the Table-1 report, and the all-or-nothing writing of
//! `DIR/src/default_model.rs`, `DIR/default_model.json` and `DIR/training_curves.png`.
//! Never: writes a file when the data or the training is bad (exit code 2 for bad input,
//! 1 for a failed training or export), or puts anything run-dependent (time, absolute paths)
//! into the exported files.

use crate::dataset::{self, col, DataError, Dataset, TestSet, COLUMNS};
use crate::export::{self, ExportedNet, ImageError, NetMetrics, Provenance, Table1Row};
use crate::lm::{self, Net, Range, Subsets, TrainSettings};
use crate::output::Staged;
use crate::plot;
use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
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

/// Table 1 of the thesis: (joint, mean absolute error °, variance).
pub const THESIS_TABLE1: [(u8, f64, f64); 2] = [(2, 0.2616, 0.1670), (4, 0.6075, 0.8471)];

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
            eprintln!("error: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Failed(m)) => {
            eprintln!("error: {m}");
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

/// One net to train: its place in the model and its raw rows.
struct Job {
    slot: String,
    const_name: String,
    type_name: &'static str,
    description: String,
    /// Data file columns of the inputs, and of the output.
    input_cols: Vec<usize>,
    output_col: usize,
    hidden: usize,
    /// What the rows are, for messages ("`plane` rows", "zone 2 `approach` rows").
    rows_name: String,
    lines: Vec<usize>,
    inputs: Vec<Vec<f64>>,
    targets: Vec<f64>,
    /// Approach nets: (zone index, joint index); the poses, for the image check.
    approach: Option<(usize, usize)>,
}

fn jobs(data: &Dataset, a: &Args) -> Vec<Job> {
    let mut jobs = Vec::new();
    let plane_lines: Vec<usize> = data.plane.iter().map(|(l, _)| *l).collect();
    jobs.push(Job {
        slot: "plane".into(),
        const_name: "PLANE".into(),
        type_name: "PlaneNet",
        description: "Joint 1, thesis variant: area ratio object / fixed mark → θ1.".into(),
        input_cols: vec![col::AREA_RATIO],
        output_col: col::THETA1,
        hidden: a.plane_hidden,
        rows_name: "`plane` rows".into(),
        lines: plane_lines.clone(),
        inputs: data.plane.iter().map(|(_, s)| vec![s.area_ratio]).collect(),
        targets: data.plane.iter().map(|(_, s)| s.pose[0]).collect(),
        approach: None,
    });
    jobs.push(Job {
        slot: "plane_image".into(),
        const_name: "PLANE_IMAGE".into(),
        type_name: "PlaneImageNet",
        description: "Joint 1, image variant: object image position and area ratio → θ1.".into(),
        input_cols: vec![col::U_OBJ, col::V_OBJ, col::AREA_RATIO],
        output_col: col::THETA1,
        hidden: a.plane_hidden,
        rows_name: "`plane` rows".into(),
        lines: plane_lines,
        inputs: data
            .plane
            .iter()
            .map(|(_, s)| vec![s.u_obj, s.v_obj, s.area_ratio])
            .collect(),
        targets: data.plane.iter().map(|(_, s)| s.pose[0]).collect(),
        approach: None,
    });
    for zone in 0..3usize {
        let rows: Vec<_> = data
            .approach
            .iter()
            .filter(|(_, s)| s.zone as usize == zone + 1)
            .collect();
        for joint in 0..3usize {
            jobs.push(Job {
                slot: format!("approach[{zone}][{joint}]"),
                const_name: format!("ZONE{}_JOINT{}", zone + 1, joint + 2),
                type_name: "ApproachNet",
                description: format!(
                    "Zone {}, joint {}: effector image position and wanted displacement → dθ{}.",
                    zone + 1,
                    joint + 2,
                    joint + 2
                ),
                input_cols: vec![col::U_G, col::V_G, col::DU, col::DV],
                output_col: col::DTHETA2 + joint,
                hidden: a.hidden,
                rows_name: format!("zone-{} `approach` rows", zone + 1),
                lines: rows.iter().map(|(l, _)| *l).collect(),
                inputs: rows
                    .iter()
                    .map(|(_, s)| vec![s.u_g, s.v_g, s.du, s.dv])
                    .collect(),
                targets: rows.iter().map(|(_, s)| s.dtheta[joint]).collect(),
                approach: Some((zone, joint)),
            });
        }
    }
    jobs
}

/// A job's rows normalised and split, with the exported (f32) ranges.
struct Prepared {
    input_ranges: Vec<Range>,
    output_range: Range,
    split: dataset::Split,
    /// Normalised inputs (row-major) and targets of every row.
    x: Vec<f64>,
    t: Vec<f64>,
}

fn prepare(job: &Job, path: &Path, test_set: TestSet) -> Result<Prepared, Failure> {
    let n = job.targets.len();
    let params = Net::param_count(job.input_cols.len(), job.hidden);
    let split = dataset::split(n, test_set);
    if split.train.len() < params || split.validation.is_empty() || split.test.is_empty() {
        let needed = (1..)
            .find(|&m| {
                let s = dataset::split(m, test_set);
                s.train.len() >= params && !s.validation.is_empty() && !s.test.is_empty()
            })
            .unwrap_or(usize::MAX);
        let lines = match (job.lines.first(), job.lines.last()) {
            (Some(a), Some(b)) => format!(" (lines {a}–{b})"),
            _ => String::new(),
        };
        return Err(Failure::BadInput(format!(
            "{}: {n} {}{lines} are too few for the split of net {}: {} training rows for \
             {params} weights ({}-{}-1); need at least {needed} rows",
            path.display(),
            job.rows_name,
            job.const_name,
            split.train.len(),
            job.input_cols.len(),
            job.hidden,
        )));
    }
    let range_of = |values: Vec<f64>, c: usize| -> Result<Range, Failure> {
        Range::of(values).map(Range::to_f32).ok_or_else(|| {
            Failure::BadInput(format!(
                "{}: column {} ({}) is constant over the {}: premnmx cannot normalise it",
                path.display(),
                c + 1,
                COLUMNS[c].name,
                job.rows_name
            ))
        })
    };
    let mut input_ranges = Vec::new();
    for (i, &c) in job.input_cols.iter().enumerate() {
        input_ranges.push(range_of(job.inputs.iter().map(|r| r[i]).collect(), c)?);
    }
    let output_range = range_of(job.targets.clone(), job.output_col)?;
    let x = job
        .inputs
        .iter()
        .flat_map(|row| row.iter().zip(&input_ranges).map(|(v, r)| r.normalise(*v)))
        .collect();
    let t = job
        .targets
        .iter()
        .map(|v| output_range.normalise(*v))
        .collect();
    Ok(Prepared {
        input_ranges,
        output_range,
        split,
        x,
        t,
    })
}

fn gather(p: &Prepared, inputs: usize, idx: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let mut x = Vec::with_capacity(idx.len() * inputs);
    let mut t = Vec::with_capacity(idx.len());
    for &i in idx {
        x.extend_from_slice(&p.x[i * inputs..(i + 1) * inputs]);
        t.push(p.t[i]);
    }
    (x, t)
}

/// Mean absolute value and sample variance of `e` (the Table-1 statistics; the evaluation
/// reports its nets' errors with the same function).
pub(crate) fn mae_and_variance(e: &[f64]) -> (f64, f64) {
    if e.is_empty() {
        return (0.0, 0.0);
    }
    let n = e.len() as f64;
    let mae = e.iter().map(|v| v.abs()).sum::<f64>() / n;
    let mean = e.iter().sum::<f64>() / n;
    let var = if e.len() > 1 {
        e.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mae, var)
}

/// One trained job: the export record, its curves and its test errors (output unit).
struct Outcome {
    exported: ExportedNet,
    trained: lm::Trained,
    /// (row index within the job, predicted output) over the test set.
    test_predictions: Vec<(usize, f64)>,
    test_errors: Vec<f64>,
}

fn train_job(
    job: &Job,
    prep: &Prepared,
    stream: u64,
    a: &Args,
    settings: &TrainSettings,
) -> Result<Outcome, Failure> {
    let ni = job.input_cols.len();
    let (x_train, t_train) = gather(prep, ni, &prep.split.train);
    let (x_val, t_val) = gather(prep, ni, &prep.split.validation);
    let (x_test, t_test) = gather(prep, ni, &prep.split.test);
    let subsets = Subsets {
        inputs: ni,
        x_train,
        t_train,
        x_val,
        t_val,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    rng.set_stream(stream);
    let trained = lm::train(&subsets, job.hidden, settings, &mut rng).map_err(|e| match e {
        lm::TrainError::TooFewSamples { .. } => {
            Failure::BadInput(format!("net {}: {e}", job.const_name))
        }
        lm::TrainError::NonFinite { .. } => Failure::Failed(format!("net {}: {e}", job.const_name)),
    })?;
    // Everything below is measured on what ships: the weights rounded to f32.
    let net = trained.net.rounded_to_f32();
    if !net.all_finite() {
        return Err(Failure::Failed(format!(
            "net {}: weights are not finite in f32: refused",
            job.const_name
        )));
    }
    let mut test_predictions = Vec::new();
    let mut test_errors = Vec::new();
    for (k, &i) in prep.split.test.iter().enumerate() {
        let y = prep
            .output_range
            .denormalise(net.eval(&x_test[k * ni..(k + 1) * ni]));
        test_predictions.push((i, y));
        test_errors.push(y - job.targets[i]);
    }
    let (mae, var) = mae_and_variance(&test_errors);
    let metrics = NetMetrics {
        samples_train: prep.split.train.len(),
        samples_validation: prep.split.validation.len(),
        samples_test: prep.split.test.len(),
        epochs: trained.epochs,
        best_epoch: trained.best_epoch,
        stop: trained.stop,
        restart: trained.restart,
        mse_train: net.mse(&subsets.x_train, &subsets.t_train),
        mse_validation: net.mse(&subsets.x_val, &subsets.t_val),
        mse_test: net.mse(&x_test, &t_test),
        test_mean_abs_error: mae,
        test_error_variance: var,
    };
    if ![
        metrics.mse_train,
        metrics.mse_validation,
        metrics.mse_test,
        mae,
        var,
    ]
    .iter()
    .all(|v| v.is_finite())
    {
        return Err(Failure::Failed(format!(
            "net {}: non-finite errors after training: refused",
            job.const_name
        )));
    }
    Ok(Outcome {
        exported: ExportedNet {
            slot: job.slot.clone(),
            const_name: job.const_name.clone(),
            type_name: job.type_name,
            description: job.description.clone(),
            input_names: job.input_cols.iter().map(|&c| COLUMNS[c].name).collect(),
            output_name: COLUMNS[job.output_col].name,
            net,
            input_ranges: prep.input_ranges.clone(),
            output_range: prep.output_range,
            metrics,
        },
        trained,
        test_predictions,
        test_errors,
    })
}

/// Replays the predicted joint moves of the approach test samples through the simulator's
/// kinematics and the thesis camera: distance (px) between the image displacement the
/// predicted move produces and the one that was asked for.
fn image_check(data: &Dataset, jobs: &[Job], outcomes: &[Outcome]) -> Option<ImageError> {
    use servo_hal::sim::camera::Camera;
    use servo_hal::sim::kinematics::tool_point;
    let camera = Camera::thesis();
    let project = |pose: &[f64; 4], d: [f64; 3]| {
        let j = [pose[0], pose[1] + d[0], pose[2] + d[1], pose[3] + d[2], 0.0];
        camera.project(tool_point(&j)).map(|p| (p[0], p[1]))
    };
    let mut errors = Vec::new();
    let mut wanted = Vec::new();
    for zone in 0..3 {
        let samples = data.approach_in_zone(zone as u8 + 1);
        let nets: Vec<&Outcome> = jobs
            .iter()
            .zip(outcomes)
            .filter(|(j, _)| j.approach.map(|(z, _)| z) == Some(zone))
            .map(|(_, o)| o)
            .collect();
        if nets.len() != 3 {
            return None;
        }
        // The three joint nets share rows and split: row i has one prediction per net.
        for k in 0..nets[0].test_predictions.len() {
            let i = nets[0].test_predictions[k].0;
            let d = [
                nets[0].test_predictions[k].1,
                nets[1].test_predictions[k].1,
                nets[2].test_predictions[k].1,
            ];
            let s = &samples[i];
            let (Some(p0), Some(p1)) = (project(&s.pose, [0.0; 3]), project(&s.pose, d)) else {
                continue;
            };
            let (du, dv) = (p1.0 - p0.0, p1.1 - p0.1);
            errors.push(libm::hypot(du - s.du, dv - s.dv));
            wanted.push(libm::hypot(s.du, s.dv));
        }
    }
    if errors.is_empty() {
        return None;
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let mut sorted = errors.clone();
    sorted.sort_by(f64::total_cmp);
    let at = |q: f64| sorted[((sorted.len() - 1) as f64 * q).round() as usize];
    Some(ImageError {
        camera: "thesis simulation camera (hal::sim::camera::Camera::thesis)".into(),
        samples: errors.len(),
        mean_px: mean(&errors),
        median_px: at(0.5),
        p90_px: at(0.9),
        mean_wanted_px: mean(&wanted),
    })
}

fn table1(jobs: &[Job], outcomes: &[Outcome]) -> Vec<Table1Row> {
    let mut rows = Vec::new();
    for joint in 0..3usize {
        let thesis = THESIS_TABLE1.iter().find(|t| t.0 as usize == joint + 2);
        let mut pooled = Vec::new();
        for zone in 0..3usize {
            for (j, o) in jobs.iter().zip(outcomes) {
                if j.approach == Some((zone, joint)) {
                    pooled.extend_from_slice(&o.test_errors);
                    let (mae, var) = mae_and_variance(&o.test_errors);
                    rows.push(Table1Row {
                        joint: joint as u8 + 2,
                        zone: (zone + 1).to_string(),
                        mean_abs_error_deg: mae,
                        variance: var,
                        thesis_mean_abs_error_deg: None,
                        thesis_variance: None,
                    });
                }
            }
        }
        let (mae, var) = mae_and_variance(&pooled);
        rows.push(Table1Row {
            joint: joint as u8 + 2,
            zone: "all".into(),
            mean_abs_error_deg: mae,
            variance: var,
            thesis_mean_abs_error_deg: thesis.map(|t| t.1),
            thesis_variance: thesis.map(|t| t.2),
        });
    }
    rows
}

fn print_report(outcomes: &[Outcome], table: &[Table1Row], image: &Option<ImageError>) {
    println!(
        "{:<12} {:>3}-{:<2}-1 {:>9} {:>9} {:>9} {:>6} {:>5} {:<16} {:>10}",
        "net", "in", "h", "mse_train", "mse_val", "mse_test", "epochs", "best", "stop", "test|err|"
    );
    for o in outcomes {
        let m = &o.exported.metrics;
        let stop = serde_json::to_string(&m.stop).unwrap_or_default();
        println!(
            "{:<12} {:>3}-{:<2}-1 {:>9.5} {:>9.5} {:>9.5} {:>6} {:>5} {:<16} {:>9.4}°",
            o.exported.const_name.to_lowercase(),
            o.exported.net.inputs,
            o.exported.net.hidden,
            m.mse_train,
            m.mse_validation,
            m.mse_test,
            m.epochs,
            m.best_epoch,
            stop.trim_matches('"'),
            m.test_mean_abs_error
        );
    }
    println!();
    println!(
        "Table 1 (test set): mean absolute error (°) and variance of the error, beside the thesis"
    );
    println!(
        "{:<6} {:<5} {:>10} {:>10} {:>12} {:>12}",
        "joint", "zone", "mae", "variance", "thesis mae", "thesis var"
    );
    for r in table {
        let t = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.4}"));
        println!(
            "{:<6} {:<5} {:>9.4}° {:>10.4} {:>12} {:>12}",
            r.joint,
            r.zone,
            r.mean_abs_error_deg,
            r.variance,
            t(r.thesis_mean_abs_error_deg),
            t(r.thesis_variance)
        );
    }
    if let Some(i) = image {
        println!();
        println!(
            "image-space error of the predicted moves ({} test samples, {}): mean {:.2} px, \
             median {:.2} px, p90 {:.2} px (wanted displacement: mean {:.2} px)",
            i.samples, i.camera, i.mean_px, i.median_px, i.p90_px, i.mean_wanted_px
        );
    }
}

/// The whole command: read, check, train, measure, export; nothing is written on error.
pub fn train_and_export(a: &Args) -> Result<(), Failure> {
    check_args(a)?;
    let bytes = std::fs::read(&a.data)
        .map_err(|e| Failure::BadInput(format!("{}: cannot read: {e}", a.data.display())))?;
    let data = dataset::parse(&a.data, &bytes)?;
    let sha = Sha256::digest(&bytes);
    let sha_hex: String = sha.iter().map(|b| format!("{b:02x}")).collect();
    let jobs = jobs(&data, a);
    // Check every net's data before spending time on any training.
    let mut prepared = Vec::new();
    for job in &jobs {
        prepared.push(prepare(job, &a.data, a.test_set)?);
    }
    let settings = TrainSettings {
        max_epochs: a.epochs,
        goal: a.goal,
        max_fail: a.max_fail,
        restarts: a.restarts,
    };
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} nets {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix("training");
    let started = Instant::now();
    let mut outcomes = Vec::new();
    for (stream, (job, prep)) in jobs.iter().zip(&prepared).enumerate() {
        bar.set_message(job.const_name.to_lowercase());
        let o = train_job(job, prep, stream as u64, a, &settings);
        match o {
            Ok(o) => outcomes.push(o),
            Err(e) => {
                bar.abandon();
                return Err(e);
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let elapsed = started.elapsed();
    let table = table1(&jobs, &outcomes);
    let image = match a.image_check {
        ImageCheck::Thesis => image_check(&data, &jobs, &outcomes),
        ImageCheck::None => None,
    };
    print_report(&outcomes, &table, &image);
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
    };
    let source = export::rust_source(
        &command,
        "models/default_model.json",
        a.plane_hidden,
        a.hidden,
        &exported,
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
