//! `servo`: the Linux program that wires the no_std control core to a camera and the arm's
//! serial port (or to the built-in simulated rig, which is what `servo` with no arguments
//! runs: one episode of the thesis scenario). Command line: DESIGN.md §6 (in code only:
//! user text never names internal documents).
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

mod app;

#[global_allocator]
static ALLOCATOR: app::alloc_count::CountingAllocator = app::alloc_count::CountingAllocator;

#[derive(Parser, Debug)]
#[command(
    name = "servo",
    version,
    about = "Vision-guided look-and-move firmware for the Movemaster RV-E3J",
    long_about = "Vision-guided look-and-move firmware for the Movemaster RV-E3J.\n\n\
With no arguments, runs one episode of the thesis scenario on the built-in simulated rig\n\
(a fake controller on a real pseudo-terminal, frames over the rig's camera socket), prints\n\
one line per look-and-move iteration and a result line.",
    after_long_help = "Examples:
  servo                                      one thesis episode on the built-in rig
  servo --cube 500,0,-126 --fast             another cube, without pacing
  servo --config /etc/servo/lab.toml --dry-run
                                             the real devices, up to the first move
  servo --config /etc/servo/lab.toml --print-config
                                             every setting, with its meaning

Exit codes:
  0  converged, or stopped cleanly (SIGINT/SIGTERM, --max-frames, --dry-run, q in --step)
  1  runtime fault: the arm is left still and the fault latch kept
  2  bad usage, config or file, a set fault latch, or an error the arm reported at start:
     nothing was moved

Every output line is explained in README.md (\"Output reference\").",
    after_help = "Exit codes: 0 converged or stopped cleanly, 1 runtime fault, 2 bad usage or\n\
config (nothing moved). Examples and more: servo --help"
)]
pub struct Cli {
    /// Run on the built-in simulated rig (the default without --config)
    #[arg(long)]
    pub sim: bool,
    /// TOML configuration file (hardware or sim); see --print-config
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Cube centre in mm, base frame (built-in rig only), e.g. 390,0,-126
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true, value_parser = parse_cube)]
    pub cube: Option<[f64; 3]>,
    /// Write every byte sent to the arm to FILE, one command per line
    ///
    /// An earlier FILE is kept as FILE.1 (FILE.1 as FILE.2, …), as at telemetry.max_file_mb.
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    pub transcript: Option<PathBuf>,
    /// Write one JSON telemetry record per frame to FILE (kept and rotated as --transcript)
    #[arg(long, value_name = "FILE")]
    pub telemetry: Option<PathBuf>,
    /// Stop cleanly after N frames
    #[arg(long, value_name = "N")]
    pub max_frames: Option<u64>,
    /// Record the run to DIR/run.srec for `servo-tools replay DIR`
    ///
    /// Every input of the control core (features, replies, time stamps; the frames too
    /// with `record.frames = true`) and every byte written to the arm.
    #[arg(long, value_name = "DIR", verbatim_doc_comment)]
    pub record: Option<PathBuf>,
    /// With --record (or record.dir): overwrite an earlier recording in DIR
    ///
    /// Without it an existing recording is refused (sets record.replace).
    #[arg(long, verbatim_doc_comment)]
    pub replace_recording: bool,
    /// Publish the run on the Unix socket SOCKET for `servo-tools console`
    ///
    /// The latest frame (at `console.rate_hz`), the controller's state and the
    /// iterations; sets `console.socket`.
    #[arg(long, value_name = "SOCKET", verbatim_doc_comment)]
    pub console: Option<PathBuf>,
    /// Built-in rig: run as fast as possible, not at the simulated frame rate
    #[arg(long)]
    pub fast: bool,
    /// Print every setting with its meaning, and exit
    ///
    /// Keys without a default are printed commented out, with an example.
    #[arg(long, verbatim_doc_comment)]
    pub print_config: bool,
    /// Run up to the first move and print it instead of sending it (exit 0)
    ///
    /// Config, devices and the start-up ER (and WH with serial.expected_wh) are real;
    /// the start moves are printed as "would send: ...". The fault latch is neither
    /// checked nor set.
    #[arg(long, conflicts_with = "step", verbatim_doc_comment)]
    pub dry_run: bool,
    /// Show each move and send it only after Enter on stdin; q stops (exit 0)
    ///
    /// End of input stops too; nothing more is sent. The pause counts neither as
    /// latency nor as dropped frames.
    #[arg(long, verbatim_doc_comment)]
    pub step: bool,
    /// Clear the fault latch after checking the arm, and exit
    ///
    /// A run that faulted or was killed, or `servo-tools arm jog`, leaves the latch
    /// (`safety.fault_latch`) set. Nothing is sent to the arm.
    #[arg(long, verbatim_doc_comment)]
    pub clear_fault: bool,
}

fn parse_cube(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected X,Y,Z in mm, got {s:?}"));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        let v: f64 = p
            .parse()
            .map_err(|_| format!("{p:?} is not a number (expected X,Y,Z in mm)"))?;
        if !v.is_finite() {
            return Err(format!("{p:?} is not a finite number"));
        }
        *o = v;
    }
    Ok(out)
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return servo::usage::usage_error(e, "servo"),
    };
    app::run(cli)
}
