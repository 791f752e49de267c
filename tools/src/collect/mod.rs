//! `servo-tools collect`: babbling data through the same seams the firmware uses.
//!
//! Owns: the command — its arguments, its error kinds and exit codes, and the order of its
//! steps: read and check the configuration ([`config`]), plan the babbling
//! (`crate::babble::plan`), open the link and the camera ([`source`]: `--sim`'s in-process
//! rig, a serial port with the rig's camera socket, or a V4L2 camera), drive the arm through
//! the plan ([`arm`], [`execution`]), and write the data file ([`data_file`]) all or nothing.
//! Never: sends a motion the guards did not release, sends anything after a controller
//! error, writes a partial data file, or uses the simulator's kinematics to make data: with
//! `--sim` the data come from the rig's PTY and camera socket exactly as from hardware (the
//! rig draws the cube in the closed gripper for the joint-1 sweep).

mod arm;
mod checkpoint;
mod config;
mod data_file;
mod execution;
mod source;
#[cfg(test)]
mod test_arm;

// Used by the learned nets' babbling (the same arm and plan execution as the command).
pub use arm::LinkArm;
pub use config::{guard_settings, CollectConfig, MotionConfig};
pub use execution::{execute, Counts, Progress};

use crate::babble;
use crate::dataset;
use crate::output::Staged;
use checkpoint::Checkpoint;
use config::{perception_settings, read_config, windows};
use data_file::data_file_text;
use servo_hal::camera_link::{CameraLinkClient, ClientOptions};
use servo_hal::serial::SerialLink;
use source::{run_on_link, sim, v4l, Start};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Collect from the simulated rig, started in-process (through its PTY and camera
    /// socket, in lockstep: the data are reproducible).
    #[arg(long)]
    pub sim: bool,
    /// Configuration (TOML): [protocol], [motion], [perception]; [link] (serial + camera)
    /// without --sim, [rig] with --sim.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Data file to write (CSV, see `servo-tools train`). Written at every checkpoint (each
    /// approach pose, the effector pass, each held sweep) with an `# incomplete:` line until
    /// the run is complete; `OUT.resume.json` beside it says how far it got.
    #[arg(long)]
    pub out: PathBuf,
    /// Continue a stopped run (a fault, an arm error, Ctrl-C) from its last checkpoint in
    /// --out, with the same --config: the arm must be back at motion.start_pose_deg (clear
    /// the controller's error with RS first). The rows already written are kept as they are.
    #[arg(long)]
    pub resume: bool,
}

/// Why collect stopped.
#[derive(Debug)]
pub enum CollectError {
    /// Bad configuration or usage: exit code 2.
    Config(String),
    /// The arm, the link or the camera failed: exit code 1.
    Run(String),
}

impl CollectError {
    fn run(m: impl Into<String>) -> CollectError {
        CollectError::Run(m.into())
    }
}

pub fn run(args: Args) -> ExitCode {
    match collect(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(CollectError::Config(m)) => {
            eprintln!("servo-tools collect: {m}");
            ExitCode::from(2)
        }
        Err(CollectError::Run(m)) => {
            eprintln!("servo-tools collect: {m}");
            ExitCode::from(1)
        }
    }
}

/// `[rig]` checked with the full key (`rig.camera.fx`), before anything starts.
fn check_rig(cfg: &CollectConfig) -> Result<(), CollectError> {
    use servo_hal::sim::config::ConfigError;
    match cfg.rig.as_ref().map(|r| r.validate()) {
        Some(Err(ConfigError::Invalid { key, problem })) => {
            Err(CollectError::Config(format!("rig.{key}: {problem}")))
        }
        Some(Err(e)) => Err(CollectError::Config(format!("rig: {e}"))),
        _ => Ok(()),
    }
}

/// Every check of the configuration that needs no link, then the babbling plan.
fn checked_plan(cfg: &CollectConfig) -> Result<babble::Plan, CollectError> {
    check_rig(cfg)?;
    let _ = guard_settings(&cfg.motion)?;
    let _ = perception_settings(&cfg.perception)?;
    let plan = babble::plan(&cfg.protocol, &windows(&cfg.motion)).map_err(CollectError::Config)?;
    let largest = cfg.protocol.perturbation_deg;
    if largest > cfg.motion.step_bound_deg {
        return Err(CollectError::Config(format!(
            "protocol.perturbation_deg {largest} exceeds motion.step_bound_deg {}",
            cfg.motion.step_bound_deg
        )));
    }
    Ok(plan)
}

/// A collect configuration from its TOML `text` (read from `origin`, for messages).
pub fn parse_config(text: &str, origin: &str) -> Result<CollectConfig, CollectError> {
    servo_hal::strict_toml::from_str(text)
        .map_err(|e| CollectError::Config(format!("{origin}: {e}")))
}

/// What `collect --sim` writes for `cfg`, without writing it: the data file text and the
/// sample counts. `servo-tools eval --camera` and `--cameras` re-collect each camera
/// placement's data with it, through the same in-process rig, PTY and camera socket as the
/// command.
pub fn sim_data_text(cfg: &CollectConfig) -> Result<(String, Counts), CollectError> {
    let plan = checked_plan(cfg)?;
    if cfg.link.is_some() {
        return Err(CollectError::Config(
            "[link]: the simulated rig is in-process".into(),
        ));
    }
    let (source, (samples, counts)) = sim::run(cfg, &plan, Start::fresh())?;
    Ok((data_file_text(&source, cfg, &samples), counts))
}

/// The whole command.
pub fn collect(args: &Args) -> Result<(), CollectError> {
    let cfg = read_config(args.config.as_deref())?;
    let plan = checked_plan(&cfg)?;
    if !args.sim && cfg.motion.floor_mm.is_none() && cfg.link.is_some() {
        return Err(CollectError::Config(
            "motion.floor_mm: required with a real arm: teach the table's height with \
             `servo-tools arm jog` (step `floor`) and write it here"
                .into(),
        ));
    }
    let checkpoint = Checkpoint::new(&args.out, &cfg, plan.steps());
    let (progress, samples) = if args.resume {
        checkpoint.load()?
    } else {
        if checkpoint.state_path().exists() {
            return Err(CollectError::Config(format!(
                "{}: a stopped run's checkpoint is there: continue it with --resume, or remove \
                 it (and {}) to start again",
                checkpoint.state_path().display(),
                args.out.display()
            )));
        }
        (Progress::default(), Vec::new())
    };
    if args.resume {
        eprintln!(
            "resuming {}: {} rows kept, {} of {} steps done",
            args.out.display(),
            samples.len(),
            progress.steps_done,
            plan.steps()
        );
    }
    let save =
        |source: &str, p: &Progress, s: &[dataset::Sample]| checkpoint.save(source, &cfg, p, s);
    let start = Start {
        progress,
        samples,
        save: &save,
    };
    let result = gather(args, &cfg, &plan, start);
    let (source, (samples, counts)) = result.map_err(|e| match e {
        CollectError::Run(m) if checkpoint.state_path().exists() => CollectError::Run(format!(
            "{m}\nthe rows gathered so far are kept in {} (marked incomplete); clear the \
             controller's error (RS), bring the arm back to motion.start_pose_deg and run the \
             same command with --resume",
            args.out.display()
        )),
        other => other,
    })?;
    let text = data_file_text(&source, &cfg, &samples);
    let mut staged = Staged::new();
    staged
        .stage(&args.out, text.as_bytes())
        .map_err(|e| CollectError::run(format!("{}: cannot write: {e}", args.out.display())))?;
    staged
        .commit()
        .map_err(|e| CollectError::run(e.to_string()))?;
    checkpoint.finish()?;
    eprintln!(
        "wrote {}: {} approach and {} plane samples ({} and {} skipped: a marker not seen; {} \
         skipped: below the floor)",
        args.out.display(),
        counts.approach,
        counts.plane,
        counts.skipped_approach,
        counts.skipped_plane,
        counts.skipped_floor
    );
    Ok(())
}

/// Runs the plan on the source the arguments and the configuration name.
fn gather(
    args: &Args,
    cfg: &CollectConfig,
    plan: &babble::Plan,
    start: Start<'_>,
) -> Result<(String, (Vec<dataset::Sample>, Counts)), CollectError> {
    if args.sim {
        if cfg.link.is_some() {
            return Err(CollectError::Config(
                "--sim uses the in-process rig: remove [link] from the configuration (or drop --sim)"
                    .into(),
            ));
        }
        return sim::run(cfg, plan, start);
    }
    let Some(link) = &cfg.link else {
        return Err(CollectError::Config(match &args.config {
            None => "give --sim, or --config FILE with a [link] section (serial + camera)".into(),
            Some(p) => format!(
                "{}: no [link] section (serial + camera); or use --sim",
                p.display()
            ),
        }));
    };
    if cfg.rig.is_some() {
        return Err(CollectError::Config("[rig] is only used with --sim".into()));
    }
    if !matches!(link.camera.kind.as_str(), "sim-link" | "v4l") {
        return Err(CollectError::Config(format!(
            "link.camera.kind: unknown kind `{}` (known: sim-link, v4l)",
            link.camera.kind
        )));
    }
    let serial = SerialLink::open(&link.serial)
        .map_err(|e| CollectError::Config(format!("link.serial: {e}")))?;
    let serial_path = link.serial.path.clone();
    match link.camera.kind.as_str() {
        "sim-link" => {
            let Some(path) = &link.camera.path else {
                return Err(CollectError::Config(
                    "link.camera.path: missing (the rig's camera socket)".into(),
                ));
            };
            let camera = CameraLinkClient::connect_with(
                path,
                ClientOptions {
                    tx_counter: Some(serial.tx_counter()),
                    ..ClientOptions::default()
                },
            )
            .map_err(|e| CollectError::Run(format!("link.camera: {e}")))?;
            let source = format!("serial {serial_path} + camera socket {}", path.display());
            let out = run_on_link(serial, camera, cfg, plan, &source, start)?;
            Ok((source, out))
        }
        _ => v4l::run(serial, &link.camera, cfg, plan, start),
    }
}
