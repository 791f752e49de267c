//! `servo --dry-run` and `servo --step`: which of the controller's batches are written.
//!
//! Owns: the [`Gate`] the firmware's edges consult before every write
//! ([`servo::runner::Edges::release`]), what it prints (the batch's exact bytes, escaped, and
//! the decision behind it: in `--step` the move's one line, `decision: iteration …`, which
//! the logger does not repeat), and the operator's line on stdin in `--step`.
//! Never: writes to the arm itself, changes a batch, or lets a motion through in a dry run.
//!
//! A dry run's controller has no `SP` in its start batch (start-up prints it as "would
//! send"): the start batch is then a bare `ER`, which is sent, so that the loop reaches the
//! first motion decision with the arm's real status; that motion is printed and held back.
//!
//! On a live camera (V4L2 or a realtime rig) frame time runs on while the prompt waits: a
//! confirmed batch is released as [`Release::SendAfterPause`], so the frame watchdog does not
//! take the pause for a stalled camera and the move's reply deadline and shortest time count
//! from the first frame after the write. Frames a V4L2 driver captured during the pause (up
//! to its buffer count) come first and show the arm before the move: harmless while `ER` is
//! held until the move ends; if the arm answers `ER` early, set `control.motion_base_us`.
//! The built-in rig's time moves only with frames.
use std::io::{BufRead, Write};

use servo::control::Telemetry;
use servo::runner::{Release, StopReason};

use super::logger::IterationLine;

/// Which batches the loop writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gate {
    /// Every batch (a normal run).
    Run,
    /// `--dry-run`: batches without motion (the bare `ER` start batch) go out; the first
    /// motion is printed and held back, which ends the run.
    DryRun,
    /// `--step`: each motion batch is printed and sent only after the operator's Enter.
    Step,
}

impl Gate {
    /// The decision on one released batch (see the module doc).
    pub fn release(self, batch: &[u8], t: &Telemetry) -> Release {
        let motion = t.sent_deg.is_some();
        match self {
            Gate::Run => Release::Send,
            Gate::DryRun | Gate::Step if !motion => Release::Send,
            Gate::DryRun => {
                println!("decision: {}", IterationLine(t));
                println!(
                    "would send: \"{}\" (dry run: not sent)",
                    batch.escape_ascii()
                );
                Release::Stop(StopReason::DryRun)
            }
            Gate::Step => {
                // The move's one line, said before the operator confirms it: the logger
                // leaves its iteration line out in `--step`.
                println!("decision: {}", IterationLine(t));
                ask(batch)
            }
        }
    }
}

/// Prints the batch and waits for the operator's line: empty sends, `q` (or end of input, or
/// an unreadable stdin) stops. Reads into a fixed buffer (no allocation on the loop thread;
/// stdin's own buffer was made before the loop: [`prepare`]).
fn ask(batch: &[u8]) -> Release {
    let mut line = [0u8; 64];
    loop {
        println!(
            "step: \"{}\" — Enter sends it, q + Enter stops",
            batch.escape_ascii()
        );
        let _ = std::io::stdout().flush();
        let got = match read_line(&mut line) {
            Ok(Some(n)) => n,
            Ok(None) => {
                println!("step: end of input: stopping, nothing more is sent");
                return Release::Stop(StopReason::Operator);
            }
            Err(e) => {
                println!("step: cannot read stdin ({e}): stopping, nothing more is sent");
                return Release::Stop(StopReason::Operator);
            }
        };
        match line[..got].trim_ascii() {
            b"" => return Release::SendAfterPause,
            b"q" | b"Q" => {
                println!("step: stopped by the operator, nothing more is sent");
                return Release::Stop(StopReason::Operator);
            }
            other => println!(
                "step: \"{}\" is neither an empty line nor q",
                other.escape_ascii()
            ),
        }
    }
}

/// One line of stdin into `buf` (what does not fit is read and dropped): its length, or
/// `None` at end of input.
fn read_line(buf: &mut [u8]) -> std::io::Result<Option<usize>> {
    let mut stdin = std::io::stdin().lock();
    let mut n = 0;
    loop {
        let available = match stdin.fill_buf() {
            Ok(a) => a,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if available.is_empty() {
            return Ok(if n == 0 { None } else { Some(n) });
        }
        let (take, end) = match available.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (available.len(), false),
        };
        let keep = take.min(buf.len() - n);
        buf[n..n + keep].copy_from_slice(&available[..keep]);
        n += keep;
        stdin.consume(take);
        if end {
            return Ok(Some(n));
        }
    }
}

/// Makes stdin's and stdout's buffers (each allocated once, on first use) before the loop
/// counts allocations.
pub fn prepare(gate: Gate) {
    if gate != Gate::Run {
        let _ = std::io::stdin();
        let _ = std::io::stdout().flush();
    }
}
