//! Start-up: from a checked config to running devices and a ready controller.
//!
//! Owns: starting the built-in rig (when asked), opening the serial port and the camera (each
//! failure is a config-class error naming the path: exit 2), building perception and the
//! controller with the compiled-in model, opening the telemetry files, and the handshake with
//! the arm controller (`ER`, optional `RS`, optional `MO n`) — the first bytes ever sent, and
//! only after all of the above succeeded and the fault latch (if configured) was set.
//! In a dry run (`servo --dry-run`) the handshake's `ER` (and `WH`) are real, `RS` and the
//! start moves are printed as "would send" and not sent, and the controller is built without
//! `SP` in its start batch (see `workbench`).
//! Never: sends anything before every check has passed, or retries a failed device silently.
use std::time::Duration;

use servo::control::Controller;
use servo::perception::Perception;
use servo::runner::Seams;
use servo_hal::camera_link::{CameraLinkClient, ClientOptions};
use servo_hal::command::Command;
use servo_hal::serial::SerialLink;
use servo_hal::sim::config::ClockMode;
use servo_hal::sim::rig::Rig;

use super::camera::Camera;
use super::camera_clock::ClockedCamera;
use super::logger::{LoggerOptions, Sinks};
use super::notify::SystemdNotifier;
use super::recorder::{TapCamera, TapLink};
use servo::config::{CameraBackend, Config};
use servo::latch::Latch;

pub enum StartError {
    /// Bad config, missing device, busy port, camera that cannot do the format: exit 2.
    Config(String),
    /// The arm did not answer the handshake as expected: exit 1.
    Runtime(String),
}

/// Everything the loop needs, opened and checked.
pub struct Parts {
    /// The built-in rig, kept alive for the run (dropped last: it outlives the link).
    pub _rig: Option<Rig>,
    /// The camera and the serial link, with the reply intake the handshake started.
    /// Tapped for `--record` (the taps are transparent: `Deref` to the drivers).
    /// The camera's frames pass the clock check (`camera.max_clock_lag_ms`) under the tap,
    /// so a frame it refuses is recorded as that pull's camera error.
    pub seams: Seams<TapCamera<ClockedCamera<Camera>>, TapLink<SerialLink>>,
    pub perception: Box<Perception>,
    pub controller: Controller,
    pub notifier: SystemdNotifier,
    pub sinks: Option<Sinks>,
}

pub fn open(cfg: &Config, latch: Option<&Latch>, dry_run: bool) -> Result<Parts, StartError> {
    let cfg_err = StartError::Config;

    // Pure checks first: settings and model (nothing is opened yet).
    let perception_settings = cfg.perception_settings();
    let perception = servo_hal::boxed::new_in_place(|slot| {
        Perception::init_in_place(slot, &perception_settings)
    })
    .map_err(|e| cfg_err(format!("markers: {e}")))?;
    let mut control = cfg.control_settings();
    if dry_run {
        // The start batch becomes a bare ER (its SP is printed by the handshake, not sent).
        control.speed = None;
    }
    let controller = Controller::new(&control, &servo_models::DEFAULT)
        .map_err(|e| cfg_err(format!("control.{e} (compiled-in model or settings)")))?;
    let sinks = Sinks::open(&LoggerOptions {
        iterations_to_stdout: cfg.telemetry.iterations,
        json: cfg.telemetry.json.clone(),
        transcript: cfg.telemetry.transcript.clone(),
        rotation: super::rotation::Policy {
            max_bytes: cfg.telemetry.max_file_bytes(),
            keep: cfg.telemetry.keep_files,
        },
    })
    .map_err(cfg_err)?;
    let notifier = SystemdNotifier::from_env()
        .map_err(|e| cfg_err(format!("NOTIFY_SOCKET: cannot connect: {e}")))?;

    // Devices.
    let (rig, serial_path, socket_path) = match cfg.camera.backend {
        CameraBackend::Builtin => {
            let mut rig_cfg = cfg.sim.rig.clone();
            // The built-in rig always runs in lockstep: deterministic, paced by our pulls.
            rig_cfg.clock = ClockMode::Lockstep;
            let rig = Rig::start(rig_cfg)
                .map_err(|e| cfg_err(format!("built-in rig: cannot start: {e}")))?;
            let serial = rig.serial_path().to_string_lossy().into_owned();
            let socket = rig.camera_path().to_path_buf();
            (Some(rig), serial, Some(socket))
        }
        CameraBackend::Sim => (
            None,
            cfg.serial.path.clone().unwrap_or_default(),
            cfg.camera.socket.clone(),
        ),
        CameraBackend::V4l => (None, cfg.serial.path.clone().unwrap_or_default(), None),
    };
    let link = SerialLink::open(&cfg.serial_settings(&serial_path))
        .map_err(|e| cfg_err(format!("{e}")))?;
    let stale = link.stale_input();
    if stale.count > 0 {
        // Not an error (a reply of an earlier run, line noise at power-on), but worth a line:
        // it was thrown away, not read as the answer to this run's first ER.
        eprintln!(
            "servo: warning: {}: discarded {} byte(s) waiting before the first command: \"{}\"{}",
            link.path(),
            stale.count,
            stale.shown().escape_ascii(),
            if stale.count > stale.shown().len() {
                "…"
            } else {
                ""
            }
        );
    }
    let camera = match (cfg.camera.backend, socket_path) {
        (CameraBackend::Builtin | CameraBackend::Sim, Some(socket)) => {
            let client = CameraLinkClient::connect_with(
                &socket,
                ClientOptions {
                    max_width: cfg.camera.width,
                    max_height: cfg.camera.height,
                    tx_counter: Some(link.tx_counter()),
                },
            )
            .map_err(|e| cfg_err(format!("camera.socket: {e}")))?;
            Camera::Sim(client)
        }
        (CameraBackend::V4l, _) => open_v4l(cfg)?,
        (_, None) => return Err(cfg_err("camera.socket: required".into())),
    };

    let mut parts = Parts {
        _rig: rig,
        seams: {
            let camera = ClockedCamera::new(camera, cfg.camera.max_clock_lag_us());
            let mut seams = Seams::new(TapCamera::new(camera), TapLink::new(link));
            // The start moves pull the run's first frames: the warm-up timeout is theirs.
            seams.set_camera_limits(cfg.camera.limits());
            seams
        },
        perception,
        controller,
        notifier,
        sinks: Some(sinks),
    };
    // The latch is set before the first byte goes to the arm: a run killed from here on
    // leaves it set.
    if let Some(latch) = latch {
        latch.arm().map_err(cfg_err)?;
    }
    handshake(cfg, &mut parts, dry_run)?;
    // The handshake's lines go to the transcript now: a file that cannot be written (a full
    // disk) is found before the controller's first move, as a bad output file (exit 2).
    if let Some(s) = &mut parts.sinks {
        s.flush()
            .map_err(|e| cfg_err(format!("{e} (nothing was moved by the controller)")))?;
    }
    Ok(parts)
}

#[cfg(feature = "v4l")]
fn open_v4l(cfg: &Config) -> Result<Camera, StartError> {
    use servo_hal::camera_controls::ControlOutcome;
    // The controls were checked by the config loader already: an error here names the device.
    let camera = cfg.camera.open_v4l().map_err(StartError::Config)?;
    // Every control as the camera has it now: the log of what the run saw with.
    for outcome in camera.controls() {
        match outcome {
            ControlOutcome::Set { .. } => eprintln!("servo: camera: {outcome}"),
            _ => eprintln!("servo: warning: {outcome}"),
        }
    }
    Ok(Camera::V4l(camera))
}

#[cfg(not(feature = "v4l"))]
fn open_v4l(_cfg: &Config) -> Result<Camera, StartError> {
    Err(StartError::Config(
        "camera.backend = \"v4l\": this servo was built without V4L2 support; rebuild with `cargo build --release --features v4l`".into(),
    ))
}

/// `ER` (and `RS` if the arm reports an error and `serial.reset_on_start`), then, if start
/// moves are configured, `SP n` (the configured speed, acknowledged), `NT`
/// (`serial.origin_on_start`) and `MO n` (`serial.start_position`), each with a deadline
/// from its travel bound; then the start pose check (`serial.expected_wh`). Every byte goes
/// to the transcript.
fn handshake(cfg: &Config, parts: &mut Parts, dry_run: bool) -> Result<(), StartError> {
    let timeout = Duration::from_millis(u64::from(cfg.serial.handshake_timeout_ms));
    let code = ask_er(parts, timeout)?;
    if code != 0 {
        if !cfg.serial.reset_on_start || dry_run {
            // Nothing moved: a config-class refusal (exit 2), with what to check.
            return Err(StartError::Config(format!(
                "the arm controller answers ER with {code} at start ({}); nothing was moved. \
                 Check the arm and the controller's panel or teaching box, clear the error \
                 there, then start again (servo does not reset an error {})",
                servo_hal::reply::ErReply { code }.meaning(),
                if dry_run {
                    "in a dry run"
                } else {
                    "unattended: serial.reset_on_start = false"
                }
            )));
        }
        send(parts, &Command::Reset)?;
        let after = ask_er(parts, timeout)?;
        if after != 0 {
            return Err(StartError::Runtime(format!(
                "the arm controller still reports error {after} after RS"
            )));
        }
    }
    if dry_run {
        print_start_moves(cfg);
        return check_start_pose(cfg, parts, timeout, false);
    }
    let origin = cfg.serial.origin_on_start;
    if origin || cfg.serial.start_position.is_some() {
        // Invariant 7: no motion, the start moves included, before the configured speed has
        // been sent and acknowledged (control.speed is always set: TOML cannot unset it).
        let Some(speed) = cfg.control.speed else {
            return Err(StartError::Config(
                "serial.start_position: needs control.speed (no motion before SP)".into(),
            ));
        };
        send(parts, &Command::Speed(speed))?;
        let code = ask_er(parts, timeout)?;
        if code != 0 {
            return Err(StartError::Runtime(format!(
                "the arm controller answers ER with {code} after SP {speed} ({}); nothing was moved",
                servo_hal::reply::ErReply { code }.meaning()
            )));
        }
    }
    if origin {
        start_move(cfg, parts, Command::Nest)?;
    }
    if let Some(n) = cfg.serial.start_position {
        start_move(cfg, parts, Command::MovePosition(n))?;
    }
    check_start_pose(cfg, parts, timeout, cfg.serial.start_position.is_some())
}

/// `servo --dry-run`: the bytes the start moves and the controller's start batch would send.
fn print_start_moves(cfg: &Config) {
    let would = |cmd: Command, why: &str| match cmd.encode() {
        Ok(line) => println!(
            "would send: \"{}{}\" ({why}; dry run: not sent)",
            line.escape_ascii(),
            servo::runner::ER_LINE.escape_ascii()
        ),
        Err(e) => println!("would send: {cmd:?}: cannot encode: {e:?}"),
    };
    let start_moves = cfg.serial.origin_on_start || cfg.serial.start_position.is_some();
    if let (true, Some(speed)) = (start_moves, cfg.control.speed) {
        would(
            Command::Speed(speed),
            "start-up: the speed before the start moves",
        );
    }
    if cfg.serial.origin_on_start {
        would(Command::Nest, "serial.origin_on_start");
    }
    if let Some(n) = cfg.serial.start_position {
        would(Command::MovePosition(n), "serial.start_position");
    }
    if let Some(speed) = cfg.control.speed {
        would(
            Command::Speed(speed),
            "the controller's start batch: in a dry run its ER goes alone",
        );
    }
}

/// `serial.expected_wh`: the pose dead reckoning starts from is checked against what the
/// controller says (`WH`) before the controller's first move; a mismatch is a config-class
/// refusal (exit 2). Unset: a warning with a real arm, nothing on the built-in rig.
fn check_start_pose(
    cfg: &Config,
    parts: &mut Parts,
    timeout: Duration,
    moved: bool,
) -> Result<(), StartError> {
    let Some(expected) = cfg.serial.expected_wh else {
        if cfg.camera.backend != CameraBackend::Builtin {
            eprintln!(
                "servo: warning: serial.expected_wh is not set: the arm is assumed, not checked, \
                 to be at control.start_pose_deg"
            );
        }
        return Ok(());
    };
    send(parts, &Command::WhereRead)?;
    let deadline = std::time::Instant::now() + timeout;
    let wh = loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        if left.is_zero() {
            return Err(StartError::Config(format!(
                "no reply to WH from the arm controller on {} within {} ms (serial.expected_wh is set)",
                parts.seams.link().path(),
                timeout.as_millis()
            )));
        }
        let wait_us = left.as_micros().min(u128::from(u32::MAX)) as u32;
        match parts.seams.wait_wh(wait_us) {
            Ok(Some(r)) => break r,
            Ok(None) => {}
            Err(_) => return Err(StartError::Config(failure_text(parts))),
        }
    };
    // parse_wh guarantees at least 5 numbers; a short reply is still refused, not indexed.
    let Some(pose) = servo::config::StartPose::of(cfg, &wh.values) else {
        return Err(StartError::Config(
            "WH answered fewer than 3 numbers".into(),
        ));
    };
    if pose.at_start() == Some(false) {
        let (got, miss) = (pose.wh, pose.miss_mm().unwrap_or(f64::NAN));
        let tol = pose.tolerance_mm;
        return Err(StartError::Config(format!(
            "the arm is not at the start pose: WH answers X,Y,Z = {:.2},{:.2},{:.2} mm, \
             serial.expected_wh is {:.2},{:.2},{:.2} ({miss:.1} mm apart, more than \
             serial.expected_wh_tolerance_mm = {tol}); {}put the arm at control.start_pose_deg \
             = {:?} and start again",
            got[0],
            got[1],
            got[2],
            expected[0],
            expected[1],
            expected[2],
            if moved {
                "the start move was made (check the taught position); "
            } else {
                "nothing was moved; "
            },
            cfg.control.start_pose_deg
        )));
    }
    Ok(())
}

/// A start move (`NT`, `MO n`), through the runner's request (frame-paced, like every
/// motion: the built-in rig's time moves only with frames). Its travel is not known (the
/// target's joints are the controller's), so its deadline is the runner's rule for the widest
/// joint range: `reply_timeout_base_us + reply_timeout_per_degree_us × widest range`, in frame
/// time, and the start-up goes on no sooner than the shortest move time of that range
/// (`control.motion_base_us` + `motion_us_per_degree`: 0 unless the lab measured them, for a
/// controller that answers `ER` before the move ends).
fn start_move(cfg: &Config, parts: &mut Parts, cmd: Command) -> Result<(), StartError> {
    let c = cfg.control_settings();
    let widest_cd = c.widest_range_centideg();
    let line = cmd
        .encode()
        .map_err(|e| StartError::Runtime(format!("cannot encode {cmd:?}: {e:?}")))?;
    let what = String::from_utf8_lossy(&line).trim_end().to_string();
    if let Some(s) = &mut parts.sinks {
        s.transcript_bytes(&line)
            .and_then(|()| s.transcript_bytes(servo::runner::ER_LINE))
            .map_err(|e| StartError::Config(e.to_string()))?;
    }
    let frame_timeout_us = cfg.camera.timeout_ms.saturating_mul(1000);
    match parts.seams.request(
        &line,
        c.reply_timeout.span_us(widest_cd),
        c.settle_frames,
        // Its travel is not known: no decision before the shortest time of the widest one.
        c.shortest_motion_us(widest_cd),
        frame_timeout_us,
    ) {
        Ok(()) => Ok(()),
        Err(reason) => Err(StartError::Runtime(format!(
            "start move {what} ({}): {}",
            reason.as_str(),
            failure_text(parts)
        ))),
    }
}

fn send(parts: &mut Parts, c: &Command) -> Result<(), StartError> {
    let line = c
        .encode()
        .map_err(|e| StartError::Runtime(format!("cannot encode {c:?}: {e:?}")))?;
    if parts.seams.write(&line).is_err() {
        return Err(StartError::Runtime(failure_text(parts)));
    }
    if let Some(s) = &mut parts.sinks {
        s.transcript_bytes(&line)
            .map_err(|e| StartError::Config(e.to_string()))?;
    }
    Ok(())
}

fn failure_text(parts: &Parts) -> String {
    match parts.seams.failure() {
        Some(f) => f.to_string(),
        None => "serial: failed".into(),
    }
}

/// Sends `ER` and waits (wall clock: no frame has been pulled yet) for its reply, through the
/// run's one reply intake. A reply already waiting before the `ER` goes out was asked by
/// nobody (a stray or duplicated one): it is refused, not taken for this `ER`'s answer.
fn ask_er(parts: &mut Parts, timeout: Duration) -> Result<i32, StartError> {
    if parts.seams.poll_reply().is_err() {
        return Err(reply_refused(parts));
    }
    send(parts, &Command::ErrorRead)?;
    let deadline = std::time::Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        if left.is_zero() {
            let pending = parts.seams.pending_reply();
            let got = if pending.is_empty() {
                String::new()
            } else {
                format!(
                    "; received {:?} without a line end (CR)",
                    pending.escape_ascii().to_string()
                )
            };
            // Before any motion: a config-class refusal (exit 2: port, baud, cable, power).
            return Err(StartError::Config(format!(
                "no reply to ER from the arm controller on {} within {} ms{got}; expected {} \
                 ending in CR (cable, baud, parity, power?)",
                parts.seams.link().path(),
                timeout.as_millis(),
                servo_hal::reply::ER_EXPECTED
            )));
        }
        let wait_us = left.as_micros().min(u128::from(u32::MAX)) as u32;
        match parts.seams.wait_reply(wait_us) {
            Ok(Some(r)) => return Ok(r.code),
            Ok(None) => {}
            Err(_) => return Err(reply_refused(parts)),
        }
    }
}

/// A reply that is not one (garbage, a wrong line, another device, one nobody asked for):
/// before any motion, a config-class refusal naming the bytes; a port I/O error stays a
/// runtime fault (exit 1).
fn reply_refused(parts: &Parts) -> StartError {
    let text = failure_text(parts);
    match parts.seams.failure() {
        Some(servo::runner::Failure::Reply(_)) => StartError::Config(format!(
            "{text}, on {} at start; nothing was moved",
            parts.seams.link().path()
        )),
        _ => StartError::Runtime(text),
    }
}
