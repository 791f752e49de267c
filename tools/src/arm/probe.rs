//! `servo-tools arm probe --config FILE`: is the arm there, and what does it say?
//!
//! Owns: ER then WH on the firmware's port with the firmware's settings, and printing the
//! settings, every reply's bytes as received (escaped), the error status by name
//! (`ErReply::meaning`) and the pose (`parse_wh`: X, Y, Z, the angles, the R/L, A/B, O/C
//! flags), then the pose against `serial.expected_wh` (or the line to write there).
//! Never: sends anything but `ER` and `WH`, or guesses a value from a reply it cannot parse
//! (that is one stderr line naming the bytes and what was expected, exit 2).

use super::{ask, finish, load, open, pose_text, start_pose_line, ConfigArg, Failure};
use servo_hal::reply::{parse_er, parse_wh, ErReply};
use std::process::ExitCode;
use std::time::Duration;

/// Arguments of `servo-tools arm probe`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub config: ConfigArg,
}

pub fn run(args: Args) -> ExitCode {
    finish("probe", probe(&args))
}

use servo_hal::reply::{ER_EXPECTED, WH_EXPECTED};

fn probe(args: &Args) -> Result<(), Failure> {
    let (cfg, settings) = load(&args.config.config)?;
    let timeout = Duration::from_millis(u64::from(cfg.serial.handshake_timeout_ms));
    let mut link = open(&settings)?;

    let er = ask(&mut link, b"ER\r", timeout, ER_EXPECTED)?;
    println!("ER reply: {}", er.shown());
    let code = parse_er(&er.line).map_err(|e| {
        Failure::input(format!(
            "ER on {}: received {} ({e}); expected {ER_EXPECTED} ending in CR",
            link.path(),
            er.shown()
        ))
    })?;
    println!(
        "ER status: {} ({})",
        code.code,
        ErReply { code: code.code }.meaning()
    );

    let wh = ask(&mut link, b"WH\r", timeout, WH_EXPECTED)?;
    println!("WH reply: {}", wh.shown());
    let pose = parse_wh(&wh.line).map_err(|e| {
        Failure::input(format!(
            "WH on {}: received {} ({e}); expected {WH_EXPECTED} ending in CR",
            link.path(),
            wh.shown()
        ))
    })?;
    println!("pose: {}", pose_text(&pose));
    println!("{}", start_pose_line(&cfg, &pose));
    Ok(())
}
