//! `servo-tools eval`: every controller on the same simulated episodes, in one run.
//!
//! Owns: the command's arguments and exit codes; the parts are its modules: the episode
//! distribution ([`distribution`]: seeded, documented in [`distribution::DISTRIBUTION`]),
//! the running of the episodes and of the two thesis experiments as fixed rows, and of those
//! again over the renderer's noise seeds of `--thesis-seeds` ([`running`]), the statistics per
//! controller and per experiment × controller over the seeds ([`summary`]) and the markdown
//! and CSV outputs ([`formats`]), what the run says on its way — plan, progress, summary,
//! where the report went ([`report`], `crate::progress`); with `--camera FILE |
//! --cameras N`, the camera placements ([`placements`]: the camera file and the seeded
//! random placements), their re-learning ([`relearn`]: collect + train of the compiled
//! model's nets) and the run per placement with its tables ([`per_placement`]); with `--contacts`, the
//! contacts by kind ([`contacts`]).
//! The episodes run on `crate::workers` (results in input order, so the numbers do not
//! depend on the thread count).
//! Never: lets timing or the machine into the tables (same seed → byte-identical markdown and
//! CSV; wall times go to stdout, progress to stderr), or runs a controller outside the core's guards.

mod contacts;
mod distribution;
mod formats;
mod per_placement;
mod placements;
mod relearn;
mod report;
mod running;
mod summary;

// What `servo-tools sim` runs its one episode with.
pub use running::{resources, resources_for, run_one};

use crate::controllers::ControllerName;
use crate::episode::{self, EpisodeLimits};
use crate::learned_nets;
use running::evaluate;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Random episodes (every controller runs each of them); with `--camera`/`--cameras`,
    /// on each camera placement.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Seed of the episode distribution.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Per-episode results (one row per episode and controller).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// The tables as markdown, into FILE (`-`: on stdout). Without it stdout gets only the
    /// summary lines, and says the report was not written.
    #[arg(long, value_name = "FILE")]
    pub markdown: Option<PathBuf>,
    /// The rig camera's habits: `ideal`, or `webcam` (exposure ±30 % and white balance
    /// 3000–6500 K drifting over 20 s, lens distortion k1 = −0.25, 5 % of the frames
    /// dropped). (`--camera` is a camera file.)
    #[arg(long, value_enum, default_value_t = CameraCondition::Ideal)]
    pub camera_habits: CameraCondition,
    /// The rig's solids stop the arm (`scene.contacts`): the gripper (fingers, palm) and the
    /// forearm's end against the table and the cube. A contact stops the move, the controller
    /// answers `ER 1` and the episode ends `arm_error`; the contacts are counted by kind.
    #[arg(long)]
    pub contacts: bool,
    /// The effector marker's mounting (`scene.effector.mounting`): `thesis` (a disc at the
    /// tool point facing the camera, what the compiled-in nets learned) or `gripper` (a disc
    /// fixed on the gripper, the gripper drawn; the rig's default mounting pose).
    #[arg(long, value_enum, default_value_t = MarkerMounting::Thesis)]
    pub mounting: MarkerMounting,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Controllers to run (default: all), comma separated.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub controllers: Vec<ControllerName>,
    /// Renderer noise seeds per thesis experiment: each experiment also runs with the
    /// renderer's noise seeds 1..=N for every controller, summarised in its own table (the
    /// single-run table stays the seed-1 run); 0 = off, at most 1000. Not run with
    /// `--camera`/`--cameras` (one placement's thesis runs stay single).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 20,
        value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=MAX_THESIS_SEEDS),
        allow_negative_numbers = true,
        conflicts_with_all = ["camera", "cameras"]
    )]
    pub thesis_seeds: usize,
    /// Look-and-move iterations before an episode is stopped.
    #[arg(long, default_value_t = EpisodeLimits::default().max_iterations)]
    pub max_iterations: u32,
    /// Largest increment per joint and move, degrees (the `servo` program's default).
    #[arg(long, default_value_t = episode::PROGRAM_STEP_BOUND_DEG)]
    pub step_bound_deg: f32,
    #[command(flatten)]
    pub learned: learned_nets::LearnedArgs,
    // Camera placements (issue 14 item 4): `placements` draws them, `relearn` re-learns.
    /// A camera file: a `[camera]` table with the rig camera's pose and intrinsics, the
    /// schema of `[rig.camera]` (collect) and `[sim.rig.camera]` (servo). Everything learned
    /// is re-learned with it (collect, train, the `learned` nets), then every controller runs.
    #[arg(long, conflicts_with = "cameras", value_name = "FILE")]
    pub camera: Option<PathBuf>,
    /// N random camera placements (their distribution is written into the markdown), each
    /// re-learned and evaluated; `--seed` draws them.
    #[arg(long, value_name = "N")]
    pub cameras: Option<usize>,
}

/// `--mounting`: the rig's `scene.effector.mounting`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MarkerMounting {
    Thesis,
    Gripper,
}

impl MarkerMounting {
    /// The word of the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            MarkerMounting::Thesis => "thesis",
            MarkerMounting::Gripper => "gripper",
        }
    }

    /// The rig's mounting.
    pub fn mounting(self) -> servo_hal::sim::scene::Mounting {
        match self {
            MarkerMounting::Thesis => servo_hal::sim::scene::Mounting::Thesis,
            MarkerMounting::Gripper => servo_hal::sim::scene::Mounting::Gripper,
        }
    }
}

/// The rig settings of `--contacts` and `--mounting` on `setup`.
pub fn apply_rig_flags(args: &Args, setup: &mut episode::SimSetup) {
    setup.contacts = args.contacts;
    setup.mounting = args.mounting.mounting();
}

/// Most renderer noise seeds `--thesis-seeds` runs per thesis experiment.
pub const MAX_THESIS_SEEDS: u64 = 1000;

/// The rig camera an evaluation runs on.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraCondition {
    /// Exact colours, no drift, distortion or drops.
    Ideal,
    /// A webcam's habits: exposure ±30 % and white balance 3000–6500 K drifting with 20 s
    /// periods, barrel distortion k1 = −0.25, 5 % of the frames dropped.
    Webcam,
}

impl CameraCondition {
    /// The word of the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            CameraCondition::Ideal => "ideal",
            CameraCondition::Webcam => "webcam",
        }
    }

    /// `setup` on this camera.
    pub fn apply(self, setup: &mut episode::SimSetup) {
        if self == CameraCondition::Webcam {
            let r = &mut setup.render;
            r.exposure_drift = 0.3;
            r.exposure_period_s = 20.0;
            r.white_balance_drift_k = [3000.0, 6500.0];
            r.white_balance_period_s = 20.0;
            r.distortion = [-0.25, 0.0];
            setup.drop_probability = 0.05;
        }
    }
}

pub fn run(args: Args) -> ExitCode {
    match evaluate(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err((code, m)) => {
            eprintln!("servo-tools eval: {m}");
            ExitCode::from(code)
        }
    }
}
