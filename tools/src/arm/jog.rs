//! `servo-tools arm jog --config FILE`: one joint at a time, by a small step, at a low speed,
//! each move confirmed on stdin.
//!
//! Owns: the jog's line protocol on stdin (below), the step and speed flags and their checks
//! against the config, and the order: ER (the arm reports no error) → WH (the pose) → SP
//! (acknowledged: no motion before it) → per command: the guards, a confirmation, the move,
//! WH; at a clean end (`q`, end of input) WH once more against `serial.expected_wh`.
//! Never: sends a motion the firmware's guards did not pass unchanged (a step the guards would
//! clamp, at the step bound or a joint window, is refused by name and nothing is sent), a
//! motion before SP was acknowledged, or anything after the arm reported an error; nor a
//! motion before the fault latch (`safety.fault_latch`) is set: a jogged arm is not where
//! the next `servo` run would dead-reckon from, so that run is refused until `--clear-fault`.
//!
//! Every request goes through the runner's `Seams::request` (line + ER, the reply deadline
//! of the config's rule, the settle frames), paced by a [`Ticker`] (no camera: empty frames
//! on a wall clock, so deadlines are wall-clock time). Dead reckoning starts at
//! `control.start_pose_deg`, as the firmware's does: put the arm there first (probe's WH).
//!
//! Stdin, one command a line: `J +` or `J -` (J = joint 1..5: W, S, E, P, R) moves joint J
//! by ±step; `wh` reads the pose; `floor` teaches the table's height with the gripper resting
//! on it (`super::floor`: WH, the gripper's reach below the tool point, then `control.floor_mm`
//! written into the config after a `y`); `q` (or end of input) ends. After a move line comes
//! the confirmation: `y` sends, anything else does not. With `control.floor_mm` unset (not
//! taught yet) the floor guard is off for the jog, and it says so.

use super::ticker::Ticker;
use super::{ask, finish, load, open, pose_text, start_pose_line, ConfigArg, Failure};
use servo::config::Config;
use servo::control::guards::centideg_to_deg;
use servo::control::{ControlSettings, GuardReport, Guards};
use servo::runner::Seams;
use servo_hal::command::Command;
use servo_hal::serial::SerialLink;
use std::io::BufRead;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Arguments of `servo-tools arm jog`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Stdin, one command a line:\n  \
    J +   move joint J (1..5 = W,S,E,P,R) by +step\n  \
    J -   move joint J by -step\n  \
    wh    read the pose\n  \
    floor teach the table's height: the gripper resting on the table, writes control.floor_mm\n  \
    q     quit (end of input too)\n\
    Each move is shown (\"joint 2 +2.00°: MJ 0,2,0,0,0 — send? [y/N]\") and sent only after y.")]
pub struct Args {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Step in degrees (> 0, at most the config's control.step_bound_deg of the joint).
    #[arg(long, value_name = "DEG", default_value_t = 2.0)]
    pub step: f32,
    /// Speed sent as `SP n` before the first move (0..=30, at most the config's
    /// control.speed). Default: 2, or control.speed if lower.
    #[arg(long, value_name = "N")]
    pub speed: Option<u8>,
}

pub fn run(args: Args) -> ExitCode {
    finish("jog", jog(&args))
}

fn jog(args: &Args) -> Result<(), Failure> {
    let (cfg, settings) = load(&args.config.config)?;
    let control = cfg.control_settings();
    let speed = check_flags(args, &control)?;
    let mut guards = Guards::new(&control);
    let timeout = Duration::from_millis(u64::from(cfg.serial.handshake_timeout_ms));
    let mut link = open(&settings)?;

    // The arm's state before anything else: no error, and where it is.
    let er = ask(&mut link, b"ER\r", timeout, "an error code")?;
    let code = servo_hal::reply::parse_er(&er.line).map_err(|e| {
        Failure::input(format!(
            "ER: received {} ({e}); expected an error code ending in CR",
            er.shown()
        ))
    })?;
    let meaning = servo_hal::reply::ErReply { code: code.code }.meaning();
    if code.code != 0 {
        return Err(Failure::runtime(format!(
            "the arm answers ER with {} ({meaning}): nothing was sent; clear it at the \
             controller first",
            code.code
        )));
    }
    println!("ER status: 0 ({meaning})");
    let mut arm = Jog {
        seams: Seams::new(Ticker::new(frame_period(&cfg)), link),
        control,
        timeout,
        frame_timeout_us: cfg.camera.timeout_ms.saturating_mul(1000),
    };
    let wh = arm.print_pose()?;
    println!("{}", start_pose_line(&cfg, &wh));
    println!(
        "dead reckoning starts at control.start_pose_deg = {:?} (the arm must be there)",
        guards.theta_deg()
    );

    // Invariant 7: SP, acknowledged, before any motion.
    let sp = guards
        .checked_line(&Command::Speed(speed))
        .map_err(|e| Failure::input(format!("SP {speed}: the guards refuse it: {e:?}")))?;
    arm.request(&sp, 0, &format!("SP {speed}"))?;
    println!("SP {speed}: acknowledged (ER 0)");

    let stdin = std::io::stdin();
    let mut lines = stdin.lock().lines();
    // The fault latch is set before the first move goes out (see `set_latch`).
    let mut latched = false;
    loop {
        println!("jog> (J + | J - | wh | floor | q)");
        let Some(Ok(line)) = lines.next() else {
            println!("end of input: done");
            return arm.end(&cfg, latched);
        };
        let line = line.trim();
        let (joint, sign) = match parse_command(line) {
            Ok(Parsed::Quit) => {
                println!("done");
                return arm.end(&cfg, latched);
            }
            Ok(Parsed::Where) => {
                arm.print_pose()?;
                continue;
            }
            Ok(Parsed::Floor) => {
                let wh = arm.print_pose()?;
                teach_floor(&args.config.config, &wh, &guards, &control, &mut lines)?;
                continue;
            }
            Ok(Parsed::Move { joint, sign }) => (joint, sign),
            Err(why) => {
                println!("{line:?}: {why}");
                continue;
            }
        };
        let mut request = [0.0f32; 5];
        request[joint] = sign * args.step;
        let mut trial = guards;
        let mut report = GuardReport::default();
        let released = match trial.guard_move(&request, &mut report) {
            Ok(Some(r)) if report.is_empty() && r.sent_deg() == request => r,
            Ok(_) => {
                println!(
                    "refused by the guards: joint {} {:+.2}° {}: nothing sent",
                    joint + 1,
                    request[joint],
                    refusal_text(&report, &guards, joint)
                );
                continue;
            }
            Err(e) => {
                println!("refused by the guards: {e:?}: nothing sent");
                continue;
            }
        };
        let text = String::from_utf8_lossy(&released.line)
            .trim_end()
            .to_string();
        println!(
            "joint {} {:+.2}°: {text} — send? [y/N]",
            joint + 1,
            request[joint]
        );
        match lines.next() {
            Some(Ok(answer)) if answer.trim() == "y" => {}
            Some(Ok(_)) => {
                println!("not sent");
                continue;
            }
            _ => {
                println!("end of input: not sent, done");
                return arm.end(&cfg, latched);
            }
        }
        if !latched {
            set_latch(&cfg)?;
            latched = true;
        }
        arm.request(&released.line, released.max_centideg, &text)?;
        guards = trial;
        println!(
            "moved: {text} acknowledged (ER 0); dead-reckoned joints {:?}",
            guards.theta_deg()
        );
        arm.print_pose()?;
    }
}

/// Before the first move: the arm is about to leave the pose the next `servo` run would
/// dead-reckon from (`control.start_pose_deg`), and a jog that fails mid-move leaves it
/// anywhere, so the fault latch is set now and stays set when the jog ends, however it ends:
/// the next start is refused until an operator has checked the pose and run `servo
/// --clear-fault`. A latch that is set already is kept as it is (with its reason).
fn set_latch(cfg: &Config) -> Result<(), Failure> {
    let Some(path) = cfg.safety.fault_latch.as_deref() else {
        println!(
            "fault latch: none configured (safety.fault_latch): the next servo run will not \
             know the arm was moved"
        );
        return Ok(());
    };
    let latch = servo::latch::Latch::new(path);
    match latch.jogged().map_err(Failure::input)? {
        None => println!(
            "fault latch {}: set (the arm is moved by hand: the next servo run is refused until \
             `servo --clear-fault`)",
            path.display()
        ),
        Some(held) => println!("fault latch {}: already set ({held}): kept", path.display()),
    }
    Ok(())
}

/// The speed to send: the flag, within 0..=30 and the config's control.speed.
fn check_flags(args: &Args, control: &ControlSettings) -> Result<u8, Failure> {
    let smallest_bound = control
        .step_bound_deg
        .iter()
        .copied()
        .fold(f32::INFINITY, f32::min);
    if !(args.step.is_finite() && args.step > 0.0 && args.step <= smallest_bound) {
        return Err(Failure::input(format!(
            "--step {}: must be > 0 and at most the config's smallest control.step_bound_deg \
             ({smallest_bound}°)",
            args.step
        )));
    }
    let limit = control.speed.unwrap_or(servo_hal::command::SP_MAX);
    let speed = args.speed.unwrap_or(2.min(limit));
    if speed > servo_hal::command::SP_MAX || speed > limit {
        return Err(Failure::input(format!(
            "--speed {speed}: must be 0..={} (the controller's range) and at most the config's \
             control.speed ({limit})",
            servo_hal::command::SP_MAX
        )));
    }
    Ok(speed)
}

enum Parsed {
    Move { joint: usize, sign: f32 },
    Where,
    Floor,
    Quit,
}

/// The `floor` step: the table's height from `wh` at the dead-reckoned pose, shown, and
/// written as `control.floor_mm` after a `y`.
fn teach_floor(
    path: &std::path::Path,
    wh: &servo_hal::reply::WhReply,
    guards: &Guards,
    control: &ControlSettings,
    lines: &mut impl Iterator<Item = std::io::Result<String>>,
) -> Result<(), Failure> {
    let xyz = match wh.values.get(..3) {
        Some(&[x, y, z]) => [x, y, z].map(f64::from),
        _ => return Err(Failure::runtime("WH: fewer than 3 values")),
    };
    let joints = guards.theta_deg().map(f64::from);
    let taught = match super::floor::teach(&joints, xyz, &control.floor) {
        Ok(t) => t,
        Err(why) => {
            println!("floor: {why}");
            return Ok(());
        }
    };
    println!(
        "floor: WH Z = {:.1} mm; at this pose the gripper reaches {:.1} mm below the tool point \
         → control.floor_mm = {:.1} — write it into {}? [y/N]",
        xyz[2],
        taught.below_tool_mm,
        taught.floor_mm,
        path.display()
    );
    match lines.next() {
        Some(Ok(answer)) if answer.trim() == "y" => {}
        _ => {
            println!("floor: not written");
            return Ok(());
        }
    }
    super::floor::write_floor(path, taught.floor_mm).map_err(Failure::input)?;
    println!(
        "floor: control.floor_mm = {:.1} written to {} (servo and the next jog use it; this \
         jog keeps the floor it started with)",
        taught.floor_mm,
        path.display()
    );
    Ok(())
}

fn parse_command(line: &str) -> Result<Parsed, &'static str> {
    match line {
        "q" => return Ok(Parsed::Quit),
        "wh" => return Ok(Parsed::Where),
        "floor" => return Ok(Parsed::Floor),
        _ => {}
    }
    let mut parts = line.split_whitespace();
    let (Some(j), Some(s), None) = (parts.next(), parts.next(), parts.next()) else {
        return Err("expected `J +`, `J -` (J = 1..5), `wh`, `floor` or `q`");
    };
    let joint = match j.parse::<usize>() {
        Ok(n @ 1..=5) => n - 1,
        _ => return Err("the joint is 1..5 (W, S, E, P, R)"),
    };
    let sign = match s {
        "+" => 1.0,
        "-" => -1.0,
        _ => return Err("the direction is + or -"),
    };
    Ok(Parsed::Move { joint, sign })
}

/// Why the guards would have changed the move, by name.
fn refusal_text(report: &GuardReport, guards: &Guards, joint: usize) -> String {
    let (lo, hi) = guards.window_centideg(joint);
    if report.fired(GuardReport::JOINT_LIMIT) {
        format!(
            "would leave the joint window [{:.2}, {:.2}]° (control.joint_limits_deg minus \
             control.joint_margin_deg; dead-reckoned at {:.2}°)",
            centideg_to_deg(lo),
            centideg_to_deg(hi),
            guards.theta_deg()[joint]
        )
    } else if report.fired(GuardReport::FLOOR) {
        format!(
            "would put the gripper's lowest point below the floor (control.floor_mm + \
             control.floor_margin_mm; now {:.1} mm)",
            guards.lowest_mm()
        )
    } else if report.fired(GuardReport::STEP_BOUND) {
        "is larger than control.step_bound_deg".into()
    } else {
        format!("is not what the guards would send ({report:?})")
    }
}

fn frame_period(cfg: &Config) -> Duration {
    Duration::from_micros(1_000_000 / u64::from(cfg.camera.frame_rate.max(1)))
}

/// The seams of the jog: the ticker and the firmware's serial link.
struct Jog {
    seams: Seams<Ticker, SerialLink>,
    control: ControlSettings,
    timeout: Duration,
    frame_timeout_us: u32,
}

impl Jog {
    /// `line` + ER through the runner's request, its deadline counted from a fresh tick.
    fn request(&mut self, line: &[u8], max_centideg: u32, what: &str) -> Result<(), Failure> {
        // The deadline counts from the last frame pulled: pull one now (the operator may
        // have been thinking for a minute).
        let _ = self.seams.next_frame(self.frame_timeout_us);
        let span = self.control.reply_timeout.span_us(max_centideg);
        self.seams
            .request(
                line,
                span,
                self.control.settle_frames,
                // A lower bound at `control.speed` is one at jog's lower speed too.
                self.control.shortest_motion_us(max_centideg),
                self.frame_timeout_us,
            )
            .map_err(|reason| {
                let why = self
                    .seams
                    .failure()
                    .map_or_else(|| reason.as_str().to_string(), |f| f.to_string());
                Failure::runtime(format!("{what}: {why}: stopped, nothing more is sent"))
            })
    }

    /// The jog's clean end: where the arm is against the start pose (`serial.expected_wh`),
    /// and what the next servo run needs.
    fn end(&mut self, cfg: &Config, latched: bool) -> Result<(), Failure> {
        let wh = self.print_pose()?;
        println!("{}", start_pose_line(cfg, &wh));
        if latched {
            println!(
                "the fault latch stays set: check the arm, then `servo --config FILE \
                 --clear-fault` before the next servo run"
            );
        }
        Ok(())
    }

    fn print_pose(&mut self) -> Result<servo_hal::reply::WhReply, Failure> {
        self.seams
            .write(b"WH\r")
            .map_err(|_| Failure::runtime(self.failure_text("WH")))?;
        let deadline = Instant::now() + self.timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(Failure::runtime(format!(
                    "no reply to WH within {} ms",
                    self.timeout.as_millis()
                )));
            }
            let wait_us = left.as_micros().min(u128::from(u32::MAX)) as u32;
            match self.seams.wait_wh(wait_us) {
                Ok(Some(wh)) => {
                    println!("pose: {}", pose_text(&wh));
                    return Ok(wh);
                }
                Ok(None) => {}
                Err(_) => return Err(Failure::runtime(self.failure_text("WH"))),
            }
        }
    }

    fn failure_text(&self, what: &str) -> String {
        match self.seams.failure() {
            Some(f) => format!("{what}: {f}"),
            None => format!("{what}: serial failed"),
        }
    }
}
