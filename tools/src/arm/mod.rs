//! `servo-tools arm probe|jog --config FILE`: the serial workbench for the technician at the
//! real arm (DESIGN.md §6).
//!
//! Owns: the command line of both, loading the firmware's own config file
//! (`servo::config::load_for_measuring`: the same file, checks and errors as `servo
//! --config`, except that the values measured at the arm, which these tools measure, may
//! still be missing), comparing WH with `serial.expected_wh` ([`start_pose_line`]), opening the
//! serial port exactly as the firmware does (`SerialLink::open`, stale input discarded and
//! reported), printing the port settings, and reading one reply line with its raw bytes
//! ([`read_reply`]) for messages that show what was received.
//! Never: sends anything but what its subcommand documents (probe: `ER`, `WH`; jog: `ER`,
//! `WH`, `SP`, and guarded `MJ` lines each confirmed on stdin).
//!
//! Exit codes: 0 done (jog: `q` or end of input); 1 the arm answered with an error or stopped
//! answering during a move; 2 bad usage, bad config, or a port that answers nothing, garbage
//! or without a line end (one stderr line naming what was received and what was expected).

pub mod floor;
pub mod jog;
pub mod probe;
pub mod ticker;

use servo::config::Config;
use servo_hal::link::ByteLink;
use servo_hal::serial::{SerialLink, SerialSettings};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Arguments of `servo-tools arm`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub command: ArmCommand,
}

#[derive(clap::Subcommand, Debug)]
pub enum ArmCommand {
    /// Open the serial port as the firmware does, send ER then WH, print the port settings,
    /// every reply's bytes, the error status by name and the pose. Nothing else is sent.
    Probe(probe::Args),
    /// Move one joint at a time by a small step at a low speed, each move confirmed on stdin.
    Jog(jog::Args),
}

/// Runs `servo-tools arm`.
pub fn run(args: Args) -> ExitCode {
    match args.command {
        ArmCommand::Probe(a) => probe::run(a),
        ArmCommand::Jog(a) => jog::run(a),
    }
}

pub use crate::failure::Failure;

/// Prints `servo-tools arm WHAT: line` and returns its exit code.
pub fn finish(what: &str, r: Result<(), Failure>) -> ExitCode {
    crate::failure::finish("arm", what, r)
}

/// The firmware's config file and the serial port it names. The values measured at the arm
/// may be missing (these tools measure them): each missing one is said, with what the tool
/// assumes instead.
pub fn load(path: &std::path::Path) -> Result<(Config, SerialSettings), Failure> {
    let (cfg, unmeasured) =
        servo::config::load_for_measuring(path).map_err(|e| Failure::input(e.to_string()))?;
    for w in unmeasured.warnings() {
        println!("config: {w}");
    }
    let Some(port) = cfg.serial.path.clone() else {
        return Err(Failure::input(format!(
            "config {}: serial.path: required here (with camera.backend = \"builtin\" the \
             firmware brings its own rig; point serial.path at the arm's port)",
            path.display()
        )));
    };
    let settings = cfg.serial_settings(&port);
    Ok((cfg, settings))
}

/// Opens the port as the firmware does and prints the settings used and the stale input.
pub fn open(settings: &SerialSettings) -> Result<SerialLink, Failure> {
    println!(
        "port: {} baud={} data_bits={} parity={} stop_bits={} flow_control={} write_timeout_ms={}",
        settings.path,
        settings.baud,
        settings.data_bits,
        format!("{:?}", settings.parity).to_lowercase(),
        settings.stop_bits,
        format!("{:?}", settings.flow_control).to_lowercase(),
        settings.write_timeout_ms
    );
    let link = SerialLink::open(settings).map_err(|e| Failure::input(e.to_string()))?;
    print_port_report(&link);
    let stale = link.stale_input();
    if stale.count == 0 {
        println!("stale input: none");
    } else {
        println!(
            "stale input: discarded {} byte(s) waiting before the first command: \"{}\"{}",
            stale.count,
            stale.shown().escape_ascii(),
            if stale.count > stale.shown().len() {
                "…"
            } else {
                ""
            }
        );
    }
    Ok(link)
}

/// What the port itself reports after the open (a Linux PTY forces 8 data bits, no parity).
fn print_port_report(link: &SerialLink) {
    use serialport::SerialPort;
    let p = link.port();
    let show = |r: Result<String, serialport::Error>| r.unwrap_or_else(|e| format!("? ({e})"));
    println!(
        "port reports: baud={} data_bits={} parity={} stop_bits={} flow_control={}",
        show(p.baud_rate().map(|b| b.to_string())),
        show(p.data_bits().map(|d| d.to_string())),
        show(p.parity().map(|d| d.to_string())),
        show(p.stop_bits().map(|d| d.to_string())),
        show(p.flow_control().map(|d| d.to_string())),
    );
}

/// One reply line as received: its raw bytes (terminator included) and the line without it.
pub struct RawReply {
    pub raw: Vec<u8>,
    pub line: Vec<u8>,
}

impl RawReply {
    pub fn shown(&self) -> String {
        shown(&self.raw)
    }
}

/// No reply of the controller is this long (WH's is about 50 bytes): more bytes without a
/// line end are not a reply, and reading stops (a babbling port would otherwise fill memory
/// until the timeout, and the message with it).
pub const MAX_REPLY_BYTES: usize = 1024;

/// How many of a reply's bytes a message shows.
pub const SHOWN_BYTES: usize = 80;

/// `bytes` quoted and escaped, at most [`SHOWN_BYTES`] of them, saying how many were cut.
pub fn shown(bytes: &[u8]) -> String {
    let head = &bytes[..bytes.len().min(SHOWN_BYTES)];
    let cut = bytes.len() - head.len();
    if cut == 0 {
        format!("\"{}\"", head.escape_ascii())
    } else {
        format!(
            "\"{}\"… ({cut} more of {} bytes not shown)",
            head.escape_ascii(),
            bytes.len()
        )
    }
}

/// Sends `command` (e.g. `b"ER\r"`) and reads bytes until a line end (CR, or CR LF, or a bare
/// LF) or `timeout`. A leading LF (the tail of a previous CR LF) is kept in `raw` but is not
/// part of the line. Nothing, or bytes without a line end (within the timeout or within
/// [`MAX_REPLY_BYTES`]), is an input failure naming what was received and `expected`.
pub fn ask(
    link: &mut SerialLink,
    command: &[u8],
    timeout: Duration,
    expected: &str,
) -> Result<RawReply, Failure> {
    let name = String::from_utf8_lossy(command).trim_end().to_string();
    link.write_all(command)
        .map_err(|e| Failure::input(format!("{name}: {e}")))?;
    let deadline = Instant::now() + timeout;
    let mut raw = Vec::new();
    let mut buf = [0u8; 256];
    loop {
        let body_start = raw.iter().take_while(|&&b| b == b'\n').count();
        if let Some(end) = raw[body_start..]
            .iter()
            .position(|&b| b == b'\r' || b == b'\n')
        {
            let end = body_start + end;
            // Take an LF right after the CR too, if it is already there.
            if raw[end] == b'\r' && raw.len() == end + 1 {
                if let Ok(n) = link.read_timeout(&mut buf, 20_000) {
                    raw.extend_from_slice(&buf[..n]);
                }
            }
            let line = raw[body_start..end].to_vec();
            return Ok(RawReply { raw, line });
        }
        if raw.len() > MAX_REPLY_BYTES {
            return Err(Failure::input(format!(
                "{name} on {}: received {} bytes without a line end, more than any reply \
                 ({MAX_REPLY_BYTES}), so reading stopped: {}; expected {expected} ending in \
                 CR (baud or parity wrong?)",
                link.path(),
                raw.len(),
                shown(&raw)
            )));
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            let ms = timeout.as_millis();
            return Err(Failure::input(if raw.is_empty() {
                format!(
                    "no reply to {name} on {} within {ms} ms; expected {expected} ending in CR \
                     (cable, baud, parity, power?)",
                    link.path()
                )
            } else {
                format!(
                    "{name} on {}: received {} without a line end within {ms} ms; expected \
                     {expected} ending in CR (baud or parity wrong?)",
                    link.path(),
                    shown(&raw)
                )
            }));
        }
        let wait_us = left.as_micros().min(u128::from(u32::MAX)) as u32;
        let n = link
            .read_timeout(&mut buf, wait_us)
            .map_err(|e| Failure::input(format!("{name}: {e}")))?;
        raw.extend_from_slice(&buf[..n]);
    }
}

/// The pose of a WH reply, named: X, Y, Z (mm), then the angles, then the flags.
pub fn pose_text(wh: &servo_hal::reply::WhReply) -> String {
    const NAMES: [&str; 8] = ["X", "Y", "Z", "A", "B", "6th", "7th", "8th"];
    let mut s = String::new();
    for (v, n) in wh.values.iter().zip(NAMES) {
        s += &format!("{n}={v:.2} ");
    }
    let flags: Vec<String> = wh
        .flags
        .iter()
        .map(|&f| {
            let name = match f {
                b'R' => "right",
                b'L' => "left",
                b'A' => "above",
                b'B' => "below",
                b'O' => "open",
                b'C' => "closed",
                _ => "?",
            };
            format!("{}({name})", f as char)
        })
        .collect();
    s += &format!(
        "flags={}",
        if flags.is_empty() {
            "none".into()
        } else {
            flags.join(",")
        }
    );
    s
}

/// The start pose line of probe and of jog's end ([`servo::config::StartPose::verdict`]).
pub fn start_pose_line(cfg: &Config, wh: &servo_hal::reply::WhReply) -> String {
    match servo::config::StartPose::of(cfg, &wh.values) {
        Some(p) => p.verdict(),
        None => "start pose: WH answered fewer than 3 numbers".into(),
    }
}

/// A `--config FILE` argument.
#[derive(clap::Args, Debug)]
pub struct ConfigArg {
    /// The firmware's TOML config (the file `servo --config` runs with); serial.path required.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
}
