//! `servo-tools`: host-side rig, babbling data collection, training, export and evaluation.
#![forbid(unsafe_code)]
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod arm;
mod babble;
mod camera;
mod collect;
mod console;
mod controllers;
mod dataset;
mod episode;
mod eval;
mod export;
mod failure;
mod goal_fit;
mod learned_nets;
mod lm;
mod output;
mod plot;
mod progress;
mod replay;
mod rig;
mod sim;
mod train;
mod trajectory_plot;
mod workers;

#[derive(Parser)]
#[command(
    name = "servo-tools",
    version,
    about = "Host-side tools of the servo firmware"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Start the simulated rig standalone (fake Movemaster on a PTY + sim camera socket).
    Rig(rig::Args),
    /// Collect babbling data (simulated rig in-process, or a serial port + camera).
    Collect(collect::Args),
    /// Train the networks from a data file and export them as Rust source.
    Train(train::Args),
    /// Run one closed-loop episode in-process and print it (optionally as a PNG).
    Sim(sim::Args),
    /// The serial workbench at the real arm: `arm probe` (ER, WH) and `arm jog` (one joint,
    /// small steps, each confirmed), with the firmware's own config file.
    Arm(arm::Args),
    /// The camera workbench: `camera probe` (formats, sizes, rates, controls of a V4L2
    /// camera) and `camera grab` (one frame as a PNG with the detected blobs drawn).
    Camera(camera::Args),
    /// Evaluate every controller on the same random episodes and the thesis experiments.
    ///
    /// A run includes: first the `learned` nets are trained (babbling through the simulated
    /// camera, then 9 nets; only when --controllers includes learned or hybrid); then every
    /// controller runs the --episodes random episodes, the two thesis experiments, and those
    /// two again with the renderer's noise seeds 1..=N of --thesis-seeds (default 20: with the
    /// 5 controllers that is 200 thesis seed runs whatever --episodes is; 0 = off). The plan
    /// is printed first; progress goes to stderr (a bar on a terminal, else a line every 5 s);
    /// stdout gets one summary line per controller; the full tables go to --markdown FILE
    /// (--markdown - prints them on stdout), every episode to --csv FILE.
    ///
    /// How long (Release build, `cargo build --release`, 2 cores): the default run
    /// (--episodes 100, 710 episode runs) about 1 minute; --episodes 20 (310 runs) about 40 s;
    /// --episodes 500 (2710 runs) about 2 minutes. The `learned` nets take 20-30 s of that.
    /// A debug build is many times slower.
    Eval(eval::Args),
    /// Replay a recording of `servo --record DIR` through the core: identical bytes, or the
    /// first frame where they differ; `--model`/`--controller` for a what-if.
    Replay(replay::Args),
    /// The operator's console: a local web page with what the firmware sees (masks, blobs),
    /// the marker tuning (saved into `--config`), and the run view of a running `servo`.
    /// Never reaches the arm.
    Console(console::Args),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return servo::usage::usage_error(e, "servo-tools"),
    };
    match cli.command {
        Command::Rig(a) => rig::run(a),
        Command::Collect(a) => collect::run(a),
        Command::Train(a) => train::run(a),
        Command::Sim(a) => sim::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Arm(a) => arm::run(a),
        Command::Camera(a) => camera::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Console(a) => console::run(a),
    }
}
