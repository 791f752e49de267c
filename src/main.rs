//! `servo`: the Linux program that wires the no_std control core to a camera and the arm's
//! serial port (or to the built-in simulated rig, which is what `servo` with no arguments
//! runs: one episode of the thesis scenario). Command line: DESIGN.md §6.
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
    long_about = "With no arguments, runs one episode of the thesis scenario on the built-in \
                  simulated rig (fake controller on a real PTY, frames over the sim camera \
                  link) and prints one line per look-and-move iteration and a result line."
)]
pub struct Cli {
    /// Run on the built-in simulated rig (the default when no --config is given).
    #[arg(long)]
    pub sim: bool,
    /// TOML configuration file (hardware or sim).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Cube centre in mm, base frame (built-in rig only), e.g. 390,0,-126.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true, value_parser = parse_cube)]
    pub cube: Option<[f64; 3]>,
    /// Write every byte sent on the serial link to FILE, one command per line. An earlier
    /// FILE is kept as FILE.1 (FILE.1 as FILE.2, …), as at telemetry.max_file_mb.
    #[arg(long, value_name = "FILE")]
    pub transcript: Option<PathBuf>,
    /// Write one JSON telemetry record per frame to FILE (kept and rotated as --transcript).
    #[arg(long, value_name = "FILE")]
    pub telemetry: Option<PathBuf>,
    /// Stop cleanly after N frames.
    #[arg(long, value_name = "N")]
    pub max_frames: Option<u64>,
    /// Record every input of the core (features, replies, time stamps; frames with
    /// `record.frames`) and every byte written to DIR/run.srec, for `servo-tools replay DIR`.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// With --record (or record.dir): overwrite an earlier recording in DIR instead of
    /// refusing to start (sets record.replace).
    #[arg(long)]
    pub replace_recording: bool,
    /// Publish the run (the latest frame at `console.rate_hz`, the controller's state, the
    /// iterations) on the Unix socket SOCKET for `servo-tools console` (sets `console.socket`).
    #[arg(long, value_name = "SOCKET")]
    pub console: Option<PathBuf>,
    /// Built-in rig: run as fast as possible instead of at the simulated frame rate.
    #[arg(long)]
    pub fast: bool,
    /// Print the effective configuration as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Everything up to the write: config, devices and the start-up handshake's ER (and WH
    /// with serial.expected_wh) are real; the start moves are printed as "would send: ..."; the
    /// loop runs to the controller's first motion, prints its bytes and the decision, and
    /// exits 0 without sending it. The fault latch is neither checked nor set.
    #[arg(long, conflicts_with = "step")]
    pub dry_run: bool,
    /// Before each motion batch: print it with its decision and wait for a line on stdin:
    /// Enter sends it, `q` (or end of input) stops cleanly (exit 0), nothing more is sent.
    #[arg(long)]
    pub step: bool,
    /// Clear the fault latch (`safety.fault_latch`) left by a run that faulted or was killed,
    /// after checking the arm, and exit. Nothing is sent to the arm.
    #[arg(long)]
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
        Err(e) => return usage_error(e),
    };
    app::run(cli)
}

/// `--help` and `--version` print as clap writes them; a usage error becomes one stderr line
/// and exit code 2, like every other bad input (clap's own report spans several lines).
fn usage_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp
        | ErrorKind::DisplayVersion
        | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => e.exit(),
        _ => {
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("bad command line").trim();
            let first = first.strip_prefix("error: ").unwrap_or(first);
            eprintln!("servo: {first} (see servo --help)");
            ExitCode::from(2)
        }
    }
}
