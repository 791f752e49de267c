//! `servo-tools camera probe|grab`: the camera workbench, beside `arm probe|jog`.
//!
//! Owns: the command line of both, loading the firmware's own config file (the same file,
//! checks and errors as `servo --config`; without `--config`, the firmware's defaults: the
//! built-in rig), and the exit codes.
//! Never: moves the arm or writes to the serial port (the built-in rig's PTY is never
//! opened), or changes a camera control that the config does not name.
//!
//! Exit codes: 0 done; 1 the camera failed while grabbing; 2 bad usage or config, a device
//! that cannot be opened, or a `v4l` request in a build without the `v4l` feature (one stderr
//! line saying which).

pub mod grab;
pub mod image;
pub mod probe;

use servo::config::Config;
use std::path::Path;
use std::process::ExitCode;

/// Arguments of `servo-tools camera`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub command: CameraCommand,
}

#[derive(clap::Subcommand, Debug)]
pub enum CameraCommand {
    /// List a V4L2 camera's formats, sizes, frame rates and controls (range, default,
    /// current) and say whether YUYV at the configured size and rate is possible.
    Probe(probe::Args),
    /// Take one frame from the configured camera (built-in rig, sim socket or V4L2) and write
    /// it as a PNG with the detected blobs drawn (and the raw YUYV bytes, if asked).
    Grab(grab::Args),
}

/// Runs `servo-tools camera`.
pub fn run(args: Args) -> ExitCode {
    let (what, r) = match args.command {
        CameraCommand::Probe(a) => ("probe", probe::run(a)),
        CameraCommand::Grab(a) => ("grab", grab::run(a)),
    };
    crate::failure::finish("camera", what, r)
}

pub use crate::failure::Failure;

/// The firmware's config (`--config`), or its defaults. The values measured at the arm may
/// still be missing: the camera is set up before them, and nothing here moves the arm.
pub fn load(path: Option<&Path>) -> Result<Config, Failure> {
    match path {
        Some(p) => servo::config::load_for_measuring(p)
            .map(|(cfg, _)| cfg)
            .map_err(|e| Failure::input(e.to_string())),
        None => Ok(Config::default()),
    }
}
