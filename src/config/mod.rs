//! The `servo` configuration file: one TOML document holding every setting.
//!
//! Owns: the file's schema (serde, unknown keys rejected), its defaults, turning a TOML error
//! into one line that names the file, the line and the key, the checks that need more than
//! one key (hardware mode requires the joint limits to be written), and the conversion into
//! the core's settings (whose own validation names `control.<field>`/`markers.<field>`).
//! Never: opens a device; that is start-up's job, after every check here has passed.
//!
//! A library module compiled only with the `std` feature (the core stays `no_std` without
//! it): the `servo` binary and `servo-tools arm` load the same file with the same checks and
//! the same errors.
use std::prelude::rust_2021::*;

use std::fmt;
use std::path::{Path, PathBuf};

use crate::control::{ControlSettings, PlaneNetVariant, ReplyTimeout, RunMode, RunSettings};
use crate::perception::{Connectivity, PerceptionSettings, YuvRange};
use crate::runner::{BadFrameLimit, CameraLimits, MAX_BAD_FRAME_WINDOW};
use serde::{Deserialize, Serialize};
use servo_hal::serial::{FlowControl, Parity, SerialSettings};
use servo_hal::sim::config::{ConfigError as RigConfigError, RigConfig};

use as_written::as_written;

// How f32 keys are printed (`--print-config`).
mod as_written;
mod camera_controls;
// [console] (issue 13)
mod console;
mod control;
mod markers;
// The values measured at the arm, required with one (issue 25).
mod measured;
// [record] (issue 15)
mod record;
pub mod reference;
mod telemetry;
pub use camera_controls::CameraControlsConfig;
pub use console::ConsoleConfig;
pub use control::{ControlConfig, PlaneNetConfig, RunModeConfig};
pub use markers::{ConnectivityConfig, MarkerConfig, MarkersConfig};
pub use measured::{StartPose, Unmeasured};
pub use record::RecordConfig;
pub use telemetry::TelemetryConfig;

/// A configuration problem: exit code 2, one line.
#[derive(Debug)]
pub struct ConfigError(pub String);

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub camera: CameraConfig,
    pub serial: SerialConfig,
    pub control: ControlConfig,
    pub markers: MarkersConfig,
    pub realtime: RealtimeSettings,
    pub telemetry: TelemetryConfig,
    /// The built-in simulated rig (camera backend `builtin`).
    pub sim: SimConfig,
    pub safety: SafetyConfig,
    /// `[record]`: `servo --record DIR` (issue 15).
    pub record: RecordConfig,
    /// `[console]`: `servo --console SOCKET` (issue 13).
    pub console: ConsoleConfig,
}

/// `[safety]`: what keeps the arm from moving unattended after a fault.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// The fault latch file (see `servo --clear-fault`): set before the first byte goes to
    /// the arm, kept when a run faults or is killed, removed by a clean end. Required with a
    /// real arm.
    pub fault_latch: Option<PathBuf>,
}

/// `[realtime]`: lock memory, SCHED_FIFO priority, CPU affinity (applied by the binary).
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeSettings {
    /// Lock all current and future pages in memory (mlockall).
    pub lock_memory: bool,
    /// SCHED_FIFO priority for the loop thread (1..=99); 0 = leave the normal scheduler.
    pub fifo_priority: u8,
    /// Pin the loop thread to this CPU.
    pub cpu: Option<usize>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraBackend {
    /// The simulated rig inside this process (fake controller on a real PTY, frames over the
    /// sim camera link): `servo` with no arguments.
    #[default]
    Builtin,
    /// A standalone rig (`servo-tools rig`): frames from its Unix socket.
    Sim,
    /// A V4L2 camera (build with `--features v4l`).
    V4l,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    pub backend: CameraBackend,
    /// V4L2 device (backend `v4l`).
    pub device: String,
    /// Socket of the sim camera link (backend `sim`).
    pub socket: Option<PathBuf>,
    pub width: u16,
    pub height: u16,
    /// Only `YUYV` is supported.
    pub pixel_format: String,
    pub frame_rate: u32,
    /// `limited` (BT.601 studio swing, V4L2's default) or `full`.
    pub yuv_range: YuvRangeConfig,
    /// Camera watchdog: longest wait for one frame.
    pub timeout_ms: u32,
    /// Longest wait for the first frame of a run (a camera warming up: exposure settling,
    /// USB bandwidth negotiated); at least `timeout_ms`.
    pub first_frame_timeout_ms: u32,
    /// Bad frames (flagged or short buffers, skipped) tolerated in `bad_frame_window`
    /// frames pulled; one more is Fault `camera`. Less than `bad_frame_window`.
    pub max_bad_frames: u16,
    /// Frames pulled (good and bad) the bad-frame count spans, 1..=256.
    pub bad_frame_window: u16,
    /// The camera's start-up grace: its first this many frames may each take up to
    /// `first_frame_timeout_ms`, and the frame watchdog (`control.frame_timeout_us`) does not
    /// judge the gaps between them (a webcam settling after STREAMON); then the normal
    /// watchdogs. 1..=100 (1: only the first frame).
    pub startup_grace_frames: u16,
    /// How far (ms) the camera's timestamps may fall behind the PC's monotonic clock, counted
    /// from the last frame on which they were level or ahead, before Fault `camera` (a clock
    /// that crawls would stretch every deadline kept on frame time). 1..=60000; unset: 500
    /// with a V4L2 camera (always checked there), not checked with the rig (its lockstep
    /// time is not a clock).
    pub max_clock_lag_ms: Option<u32>,
    /// V4L2 controls set when the camera opens (backend `v4l`).
    pub controls: CameraControlsConfig,
}

impl CameraConfig {
    /// Opens the V4L2 camera this section describes (device, size, rate, controls): the one
    /// way `servo`, `camera grab` and `console` open it. The error names `camera.device`.
    #[cfg(feature = "v4l")]
    pub fn open_v4l(&self) -> Result<servo_hal::v4l_camera::V4lCamera, String> {
        use servo_hal::v4l_camera::{V4lCamera, V4lSettings};
        V4lCamera::open(&V4lSettings {
            device: self.device.clone().into(),
            width: self.width,
            height: self.height,
            frame_rate: Some(self.frame_rate),
            controls: self.controls.requests()?,
            ..V4lSettings::default()
        })
        .map_err(|e| format!("camera.device {}: {e}", self.device))
    }

    /// The runner's camera limits (bad frames, first-frame timeout, start-up grace) of this
    /// section.
    pub fn limits(&self) -> CameraLimits {
        CameraLimits {
            bad_frames: BadFrameLimit {
                max: self.max_bad_frames,
                window: self.bad_frame_window,
            },
            first_frame_timeout_us: self.first_frame_timeout_ms.saturating_mul(1000),
            startup_grace_frames: self.startup_grace_frames,
        }
    }

    /// The clock check's bound in µs (`max_clock_lag_ms`, or its default for the backend);
    /// `None`: not checked.
    pub fn max_clock_lag_us(&self) -> Option<u64> {
        match (self.max_clock_lag_ms, self.backend) {
            (Some(ms), _) => Some(u64::from(ms) * 1000),
            (None, CameraBackend::V4l) => Some(u64::from(DEFAULT_MAX_CLOCK_LAG_MS) * 1000),
            (None, _) => None,
        }
    }
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            backend: CameraBackend::Builtin,
            device: "/dev/video0".into(),
            socket: None,
            width: 640,
            height: 480,
            pixel_format: "YUYV".into(),
            frame_rate: 30,
            yuv_range: YuvRangeConfig::Limited,
            timeout_ms: 1000,
            first_frame_timeout_ms: 5000,
            max_bad_frames: BadFrameLimit::DEFAULT.max,
            bad_frame_window: BadFrameLimit::DEFAULT.window,
            startup_grace_frames: CameraLimits::DEFAULT_STARTUP_GRACE_FRAMES,
            max_clock_lag_ms: None,
            controls: CameraControlsConfig::default(),
        }
    }
}

/// `camera.max_clock_lag_ms` with a V4L2 camera when unset: V4L2 stamps its buffers with
/// the kernel's CLOCK_MONOTONIC (the driver refuses any other clock), which is the PC's
/// monotonic clock, so a working camera's timestamps lag it only by the frames queued in the
/// driver (a few frame periods); 500 ms is the lab config's camera watchdog. Every deadline
/// kept on frame time is then reached within it (plus the camera watchdog) of PC time.
pub const DEFAULT_MAX_CLOCK_LAG_MS: u32 = 500;

/// The largest `camera.max_clock_lag_ms` (a minute).
pub const MAX_CLOCK_LAG_MS: u32 = 60_000;

/// The largest `camera.startup_grace_frames`.
pub const MAX_STARTUP_GRACE_FRAMES: u16 = 100;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum YuvRangeConfig {
    #[default]
    Limited,
    Full,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ParityConfig {
    None,
    Even,
    Odd,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FlowControlConfig {
    None,
    Software,
    Hardware,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SerialConfig {
    /// Device path; required unless the camera backend is `builtin` (which brings its PTY).
    pub path: Option<String>,
    pub baud: u32,
    pub data_bits: u8,
    pub parity: ParityConfig,
    pub stop_bits: u8,
    pub flow_control: FlowControlConfig,
    pub write_timeout_ms: u32,
    /// Start-up handshake: longest wait for each reply.
    pub handshake_timeout_ms: u32,
    /// Send `RS` at start-up when `ER` reports an error (clears it unattended: off by
    /// default, so that an operator sees every error the arm reports before it moves again).
    pub reset_on_start: bool,
    /// Send `MO n` at start-up: position `n` must hold `control.start_pose_deg`.
    pub start_position: Option<u16>,
    /// Send `NT` (return to the origin) at start-up, before `MO n`: for a controller that
    /// refuses joint moves until its origin was set after power-on.
    pub origin_on_start: bool,
    /// The tool point X, Y, Z (mm) that `WH` answers at `control.start_pose_deg` (read off
    /// the controller once, at a teach): checked before the first move; unset = unchecked.
    pub expected_wh: Option<[f64; 3]>,
    /// Largest distance (mm) between the `WH` answer and `expected_wh`.
    pub expected_wh_tolerance_mm: f64,
}

impl Default for SerialConfig {
    fn default() -> Self {
        let d = SerialSettings::default();
        SerialConfig {
            path: None,
            baud: d.baud,
            data_bits: d.data_bits,
            parity: ParityConfig::Even,
            stop_bits: d.stop_bits,
            flow_control: FlowControlConfig::None,
            write_timeout_ms: d.write_timeout_ms,
            handshake_timeout_ms: 2000,
            reset_on_start: false,
            start_position: None,
            origin_on_start: false,
            expected_wh: None,
            expected_wh_tolerance_mm: 5.0,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Pace {
    /// Show frames at the simulated frame rate (a person watches the episode).
    #[default]
    Realtime,
    /// As fast as the loop runs (tests, evaluation).
    Fast,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    pub pace: Pace,
    /// The rig: scene, camera, fake controller, faults (see `servo-tools rig`).
    pub rig: RigConfig,
}

/// Reads and checks a config file. Every error names the file and the key. A real arm's
/// file must write the values measured at the arm ([`Unmeasured`]).
pub fn load(path: &Path) -> Result<Config, ConfigError> {
    let (cfg, unmeasured) = load_for_measuring(path)?;
    refuse_unmeasured(cfg, &unmeasured, &path.display().to_string())
}

/// [`load`] without refusing what is not measured yet, which it returns: for the tools that
/// measure it (`servo-tools arm probe|jog`).
pub fn load_for_measuring(path: &Path) -> Result<(Config, Unmeasured), ConfigError> {
    let text = crate::files::read_text(path, crate::files::CONFIG)
        .map_err(|e| ConfigError(format!("config {}: {e}", path.display())))?;
    parse_for_measuring(&text, &path.display().to_string())
}

/// Parses config text; `origin` names it in errors.
pub fn parse(text: &str, origin: &str) -> Result<Config, ConfigError> {
    let (cfg, unmeasured) = parse_for_measuring(text, origin)?;
    refuse_unmeasured(cfg, &unmeasured, origin)
}

/// [`parse`] without refusing what is not measured yet, which it returns.
pub fn parse_for_measuring(text: &str, origin: &str) -> Result<(Config, Unmeasured), ConfigError> {
    let mut cfg: Config =
        servo_hal::strict_toml::from_str(text).map_err(|e| toml_error(text, origin, &e))?;
    let unmeasured = Unmeasured::of(&cfg, text);
    if unmeasured.floor() {
        // Not taught yet: the tools that measure (the jog teaches it) run with the floor out
        // of the arm's reach, the guard off, and say so (`Unmeasured::warnings`); a run is
        // refused by `refuse_unmeasured`.
        cfg.control.floor_mm = Some(-crate::control::FLOOR_MAX_ABS_MM);
    }
    cfg.check()
        .map_err(|e| ConfigError(format!("config {origin}: {e}")))?;
    Ok((cfg, unmeasured))
}

fn refuse_unmeasured(cfg: Config, u: &Unmeasured, origin: &str) -> Result<Config, ConfigError> {
    match u.refusal() {
        Some(e) => Err(ConfigError(format!("config {origin}: {e}"))),
        None => Ok(cfg),
    }
}

/// One line from a TOML error: file, line, the key on that line, and serde's message.
fn toml_error(text: &str, origin: &str, e: &toml::de::Error) -> ConfigError {
    let message = servo_hal::strict_toml::suggest(
        &e.message().trim().replace('\n', " "),
        "`servo --print-config`",
    );
    match e.span() {
        Some(span) => {
            let line_no = text[..span.start.min(text.len())].matches('\n').count() + 1;
            let line = text.lines().nth(line_no - 1).unwrap_or("").trim();
            let key = line.split('=').next().unwrap_or("").trim();
            if !key.is_empty() && line.contains('=') {
                ConfigError(format!(
                    "config {origin} line {line_no}: key `{key}`: {message}"
                ))
            } else {
                ConfigError(format!(
                    "config {origin} line {line_no} (`{line}`): {message}"
                ))
            }
        }
        None => ConfigError(format!("config {origin}: {message}")),
    }
}

impl Config {
    /// Checks that need more than one key, and every core setting (through the core's own
    /// validation, whose field names are this file's keys).
    pub fn check(&self) -> Result<(), String> {
        self.record.check()?;
        self.telemetry.check()?;
        self.console.check()?;
        // The values measured at the arm (joint limits, start pose) are `Unmeasured`'s.
        let hardware = self.camera.backend == CameraBackend::V4l;
        match self.camera.backend {
            CameraBackend::Builtin => {
                if self.serial.path.is_some() {
                    return Err("serial.path: must not be set with camera.backend = \"builtin\" (the built-in rig brings its own PTY)".into());
                }
            }
            CameraBackend::Sim | CameraBackend::V4l => {
                if self.serial.path.is_none() {
                    return Err(format!(
                        "serial.path: required with camera.backend = \"{}\"",
                        backend_name(self.camera.backend)
                    ));
                }
            }
        }
        if self.camera.backend == CameraBackend::Sim && self.camera.socket.is_none() {
            return Err("camera.socket: required with camera.backend = \"sim\"".into());
        }
        if self.camera.pixel_format != "YUYV" {
            return Err(format!(
                "camera.pixel_format: only \"YUYV\" is supported, not {:?}",
                self.camera.pixel_format
            ));
        }
        if self.camera.frame_rate == 0 || self.camera.frame_rate > 1000 {
            return Err(format!(
                "camera.frame_rate: must be 1..=1000, not {}",
                self.camera.frame_rate
            ));
        }
        self.camera.controls.requests()?;
        if self.camera.timeout_ms == 0 {
            return Err("camera.timeout_ms: must be greater than zero".into());
        }
        if self.camera.first_frame_timeout_ms < self.camera.timeout_ms {
            return Err(format!(
                "camera.first_frame_timeout_ms: must be at least camera.timeout_ms ({}), not {}",
                self.camera.timeout_ms, self.camera.first_frame_timeout_ms
            ));
        }
        if !(1..=MAX_BAD_FRAME_WINDOW).contains(&self.camera.bad_frame_window) {
            return Err(format!(
                "camera.bad_frame_window: must be 1..={MAX_BAD_FRAME_WINDOW}, not {}",
                self.camera.bad_frame_window
            ));
        }
        if !(1..=MAX_STARTUP_GRACE_FRAMES).contains(&self.camera.startup_grace_frames) {
            return Err(format!(
                "camera.startup_grace_frames: must be 1..={MAX_STARTUP_GRACE_FRAMES} (1: only the first frame), not {}",
                self.camera.startup_grace_frames
            ));
        }
        if let Some(ms) = self.camera.max_clock_lag_ms {
            if !(1..=MAX_CLOCK_LAG_MS).contains(&ms) {
                return Err(format!(
                    "camera.max_clock_lag_ms: must be 1..={MAX_CLOCK_LAG_MS} ms (with a V4L2 camera it is always checked; leave it out for the default, {DEFAULT_MAX_CLOCK_LAG_MS}), not {ms}"
                ));
            }
        }
        if self.camera.max_bad_frames >= self.camera.bad_frame_window {
            return Err(format!(
                "camera.max_bad_frames: must be less than camera.bad_frame_window ({}), not {}",
                self.camera.bad_frame_window, self.camera.max_bad_frames
            ));
        }
        let base = self.motion_base_us();
        if hardware && base < ControlSettings::HARDWARE_MOTION_BASE_US {
            return Err(format!(
                "control.motion_base_us: must be at least {} µs with a real arm (camera.backend = \"v4l\"), not {base}: a controller that answers ER before its move has started would have the next decision taken on a picture of an arm that has not moved yet (no public source gives the controller's motion times; leave the key out for this floor, or measure the arm's start delay and set more)",
                ControlSettings::HARDWARE_MOTION_BASE_US
            ));
        }
        if self.serial.handshake_timeout_ms == 0 {
            return Err("serial.handshake_timeout_ms: must be greater than zero".into());
        }
        // The built-in rig's PTY is opened with these settings too: checked here for every
        // backend, so that `--print-config` refuses what the run would refuse.
        const BUILTIN_PTY: &str = "(the built-in rig's PTY)";
        let port = self.serial.path.as_deref().unwrap_or(BUILTIN_PTY);
        self.serial_settings(port)
            .validate()
            .map_err(|e| e.to_string())?;
        // Perception first: it checks camera.width and camera.height by name, which the
        // control settings only see as their image size (`image_size_px`, no key of this file).
        self.perception_settings().validate().map_err(|e| {
            // Perception names its fields by the core's struct (`hsv.h_min`, `roi.x1`);
            // this file spells them `hue`, `saturation`, `value`, `roi`.
            let field = match e.field {
                "hsv.h_min" | "hsv.h_max" => "hue",
                "hsv.s_min" | "hsv.s_max" => "saturation",
                "hsv.v_min" | "hsv.v_max" => "value",
                f if f.starts_with("roi") => "roi",
                "width" | "height" => return format!("camera.{}: {}", e.field, e.problem),
                other => other,
            };
            match e.marker {
                Some(m) => format!(
                    "markers.{}.{field}: {}",
                    crate::perception::marker_name(m),
                    e.problem
                ),
                None => format!("markers.{field}: {}", e.problem),
            }
        })?;
        self.control_settings().validate().map_err(|e| {
            let field = match e.field {
                "reply_timeout.base_us" => "reply_timeout_base_us",
                "reply_timeout.per_degree_us" => "reply_timeout_per_degree_us",
                // Made of [camera] width and height (checked above; kept for a new rule).
                "image_size_px" => return format!("camera.width, camera.height: {}", e.problem),
                other => other,
            };
            format!("control.{field}: {}", e.problem)
        })?;
        self.sim.rig.validate().map_err(|e| match e {
            // The rig's own messages say "rig config: `key` …": here the key is under sim.rig.
            RigConfigError::Invalid { key, problem } => format!("sim.rig.{key}: {problem}"),
            RigConfigError::Parse { message } => format!("sim.rig: {}", message.trim_end()),
        })?;
        if self.serial.origin_on_start && self.serial.start_position.is_none() {
            return Err("serial.origin_on_start: after NT the arm is at its nest pose, not at control.start_pose_deg: set serial.start_position to a position taught at the start pose".into());
        }
        if let Some(w) = self.serial.expected_wh {
            if w.iter().any(|v| !v.is_finite()) {
                return Err(format!(
                    "serial.expected_wh: {w:?} is not three finite numbers (mm)"
                ));
            }
        }
        let tol = self.serial.expected_wh_tolerance_mm;
        if !(tol.is_finite() && tol > 0.0 && tol <= 1000.0) {
            return Err(format!(
                "serial.expected_wh_tolerance_mm: must be in (0, 1000] mm, got {tol}"
            ));
        }
        // Last, so that every value of the file is checked first.
        if hardware && self.safety.fault_latch.is_none() {
            return Err("safety.fault_latch: required with a real arm (camera.backend = \"v4l\"): a state file (e.g. /var/lib/servo/fault-latch) that keeps a faulted or killed run from being restarted into motion unattended".into());
        }
        Ok(())
    }

    pub fn serial_settings(&self, path: &str) -> SerialSettings {
        let s = &self.serial;
        SerialSettings {
            path: path.to_string(),
            baud: s.baud,
            data_bits: s.data_bits,
            parity: match s.parity {
                ParityConfig::None => Parity::None,
                ParityConfig::Even => Parity::Even,
                ParityConfig::Odd => Parity::Odd,
            },
            stop_bits: s.stop_bits,
            flow_control: match s.flow_control {
                FlowControlConfig::None => FlowControl::None,
                FlowControlConfig::Software => FlowControl::Software,
                FlowControlConfig::Hardware => FlowControl::Hardware,
            },
            write_timeout_ms: s.write_timeout_ms,
        }
    }

    pub fn control_settings(&self) -> ControlSettings {
        let c = &self.control;
        let d = ControlSettings::default();
        ControlSettings {
            gain: c.gain,
            tolerance_px: c.tolerance_px,
            done_frames: c.done_frames,
            settle_frames: c.settle_frames,
            zone_thresholds_deg: (c.zone_thresholds_deg[0], c.zone_thresholds_deg[1]),
            step_bound_deg: c.step_bound_deg,
            joint_limits_deg: match c.joint_limits_deg {
                Some(l) => l.map(|[lo, hi]| (lo, hi)),
                None => d.joint_limits_deg,
            },
            joint_margin_deg: c.joint_margin_deg,
            start_pose_deg: c.start_pose_deg,
            plane_tolerance_deg: c.plane_tolerance_deg,
            plane_step_bound_deg: c.plane_step_bound_deg,
            plane_net: match c.plane_net {
                PlaneNetConfig::Ratio => PlaneNetVariant::Ratio,
                PlaneNetConfig::Image => PlaneNetVariant::Image,
            },
            mj_fields: c.mj_fields,
            mj_decimals: c.mj_decimals,
            speed: c.speed,
            frame_timeout_us: c.frame_timeout_us,
            reply_timeout: ReplyTimeout {
                base_us: c.reply_timeout_base_us,
                per_degree_us: c.reply_timeout_per_degree_us,
            },
            marker_loss_timeout_us: c.marker_loss_timeout_us,
            max_iterations: c.max_iterations,
            stop_still_px: c.stop_still_px,
            stop_still_frames: c.stop_still_frames,
            motion_base_us: self.motion_base_us(),
            motion_us_per_degree: c.motion_us_per_degree,
            run: RunSettings {
                mode: match c.mode {
                    RunModeConfig::Once => RunMode::Once,
                    RunModeConfig::Track => RunMode::Track,
                },
                track_move_px: c.track_move_px,
                track_move_frames: c.track_move_frames,
                track_still_px: c.track_still_px,
                acquire_timeout_ms: c.acquire_timeout_ms,
            },
            reach: crate::control::ReachSettings {
                image_size_px: [u32::from(self.camera.width), u32::from(self.camera.height)],
                border_margin_px: c.border_margin_px,
                plane_first_step_deg: c.plane_first_step_deg,
                undo_limit: c.undo_limit,
                fine_radius_px: c.fine_radius_px,
                fine_gain: c.fine_gain,
                depth_tolerance: c.depth_tolerance,
                depth_radius_px: c.depth_radius_px,
                depth_step_bound_deg: c.depth_step_bound_deg,
                depth_probe_deg: c.depth_probe_deg,
                depth_max_moves: c.depth_max_moves,
            },
            evidence: c.evidence_settings(),
            floor: c.floor_settings(),
        }
    }

    pub fn perception_settings(&self) -> PerceptionSettings {
        let m = &self.markers;
        // Indexed by `Marker as usize`: effector, object, fixed.
        let markers = [m.effector.to_spec(), m.object.to_spec(), m.fixed.to_spec()];
        PerceptionSettings {
            width: self.camera.width,
            height: self.camera.height,
            markers,
            yuv_range: match self.camera.yuv_range {
                YuvRangeConfig::Limited => YuvRange::Limited,
                YuvRangeConfig::Full => YuvRange::Full,
            },
            connectivity: match m.connectivity {
                ConnectivityConfig::Four => Connectivity::Four,
                ConnectivityConfig::Eight => Connectivity::Eight,
            },
        }
    }

    /// `control.motion_base_us`, or its default for the backend: the real arm's floor
    /// ([`ControlSettings::HARDWARE_MOTION_BASE_US`]) with a V4L2 camera, the program's
    /// default (0: the rig's controller says when it holds `ER`) with the rig.
    pub fn motion_base_us(&self) -> u64 {
        match (self.control.motion_base_us, self.camera.backend) {
            (Some(us), _) => us,
            (None, CameraBackend::V4l) => ControlSettings::HARDWARE_MOTION_BASE_US,
            (None, _) => ControlSettings::PROGRAM.motion_base_us,
        }
    }

    /// The effective config as TOML (`--print-config` adds [`reference::annotate`]'s
    /// comments): the defaults that depend on the camera backend written out as they apply.
    pub fn to_toml(&self) -> Result<String, ConfigError> {
        let mut effective = self.clone();
        effective.control.motion_base_us = Some(self.motion_base_us());
        if effective.camera.backend == CameraBackend::V4l {
            effective.camera.max_clock_lag_ms = Some(
                self.camera
                    .max_clock_lag_ms
                    .unwrap_or(DEFAULT_MAX_CLOCK_LAG_MS),
            );
        }
        toml::to_string_pretty(&effective)
            .map_err(|e| ConfigError(format!("cannot print config: {e}")))
    }
}

pub fn backend_name(b: CameraBackend) -> &'static str {
    match b {
        CameraBackend::Builtin => "builtin",
        CameraBackend::Sim => "sim",
        CameraBackend::V4l => "v4l",
    }
}

#[cfg(test)]
mod tests;
