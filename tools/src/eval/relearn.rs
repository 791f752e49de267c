//! Re-learning the compiled model's nets for one camera placement, as a lab that moved its
//! camera does: `servo-tools collect --sim` with the default model's protocol
//! (`models/data/collect.toml`) and the placement's camera as `[rig.camera]`, then
//! `servo-tools train` with its defaults (the compiled architecture: plane nets and the
//! thesis's 4-3-1 approach nets), in memory instead of into `models/`.
//!
//! Owns: the protocol text it collects with (and its one change: a longer wall-clock frame
//! timeout) and the train options it trains with.
//! Never: writes a file, or changes the protocol or the training from what the two commands
//! do (they are called, not copied: `collect::sim_data_text`, `train::train_model`).

use crate::collect;
use crate::train;
use servo_hal::sim::camera::Camera;
use servo_hal::sim::config::RigConfig;
use servo_models::ServoModel;
use std::time::Instant;

/// The default model's babbling protocol (the file its provenance names).
const PROTOCOL: &str = include_str!("../../../models/data/collect.toml");
const PROTOCOL_PATH: &str = "models/data/collect.toml";
/// `motion.frame_timeout_ms` of the re-collection (collect's default: 2000).
const FRAME_TIMEOUT_MS: u32 = 30_000;

/// The re-learned model of one placement and what it was made from.
#[derive(Clone, Debug, PartialEq)]
pub struct Relearned {
    pub model: ServoModel,
    pub approach_rows: usize,
    pub plane_rows: usize,
    /// Samples collect dropped because a marker was not seen (approach, plane).
    pub skipped: (usize, usize),
    /// Wall times (stdout only, never in the tables).
    pub collect_seconds: f64,
    pub train_seconds: f64,
}

/// The options `servo-tools train --data DATA` runs with (its defaults; no image check: it
/// uses the thesis camera).
fn train_args() -> Result<train::Args, String> {
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        args: train::Args,
    }
    <Cli as clap::Parser>::try_parse_from([
        "train",
        "--data",
        "placement.csv",
        "--image-check",
        "none",
    ])
    .map(|c| c.args)
    .map_err(|e| format!("train options: {e}"))
}

/// Collects the default protocol's data through `camera` and trains the model on it.
pub fn relearn(camera: &Camera) -> Result<Relearned, String> {
    let collect_error = |e: collect::CollectError| match e {
        collect::CollectError::Config(m) | collect::CollectError::Run(m) => {
            format!("collect --sim --config {PROTOCOL_PATH} with the placement's [rig.camera]: {m}")
        }
    };
    let mut cfg = collect::parse_config(PROTOCOL, PROTOCOL_PATH).map_err(collect_error)?;
    cfg.rig = Some(RigConfig {
        camera: *camera,
        ..RigConfig::default()
    });
    // The rig runs in lockstep (deterministic); the frame timeout only guards liveness, in
    // wall time: placements are re-learned while the workers of other stages may hold the
    // cores.
    cfg.motion.frame_timeout_ms = FRAME_TIMEOUT_MS;
    let started = Instant::now();
    let (text, counts) = collect::sim_data_text(&cfg).map_err(collect_error)?;
    let collect_seconds = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let model = train::train_model(&train_args()?, text.as_bytes()).map_err(|e| match e {
        train::Failure::BadInput(m) | train::Failure::Failed(m) => format!("train: {m}"),
    })?;
    Ok(Relearned {
        model,
        approach_rows: counts.approach,
        plane_rows: counts.plane,
        skipped: (counts.skipped_approach, counts.skipped_plane),
        collect_seconds,
        train_seconds: started.elapsed().as_secs_f64(),
    })
}
