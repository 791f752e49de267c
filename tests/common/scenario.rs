//! Scenarios, and the `servo` config that states one to the firmware.
//!
//! Owns: [`Scenario`] (the rig with its scene and faults, the firmware's control settings, the
//! run's limits), the firmware's own control defaults as `servo --print-config` states them
//! ([`scenario_control`]), and writing the `servo` config that points at the rig's PTY and
//! camera socket, with every control setting written out (so the invariant checker and the
//! firmware use the same values), into the files of one run ([`Paths`]).
//! Never: guesses a setting: a `[control]` key the harness does not know fails, so the
//! checker can never judge with other settings than the firmware's.
use std::path::{Path, PathBuf};
use std::process::Command as Process;
use std::sync::OnceLock;

use servo::control::{ControlSettings, PlaneNetVariant, RunMode};
use servo_hal::sim::config::{ClockMode, RigConfig};
use servo_hal::sim::rig::Rig;
use toml::{Table, Value};

/// One scenario: the rig (scene, faults), the firmware's control settings, and the run's
/// limits.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub name: String,
    pub rig: RigConfig,
    pub control: ControlSettings,
    /// `camera.timeout_ms` of the firmware (its camera watchdog, wall time).
    pub camera_timeout_ms: u32,
    /// `camera.width/height` of the firmware (default: the rig camera's).
    pub firmware_camera_size: Option<(u16, u16)>,
    /// `--max-frames`.
    pub max_frames: Option<u64>,
    /// `serial.origin_on_start` and `serial.start_position` of the firmware: start moves
    /// (`NT`, `MO n`) before the run.
    pub origin_on_start: bool,
    pub start_position: Option<u16>,
    /// More `[camera]` keys of the firmware (its start-up grace, its clock check).
    pub firmware_camera: Table,
}

/// Control settings of the scenarios: the firmware's defaults, as `servo --print-config`
/// states them (the binary's config defaults, e.g. its step bound, are not the core's
/// `ControlSettings::default()`), read once per test binary.
pub fn scenario_control() -> ControlSettings {
    static DEFAULTS: OnceLock<ControlSettings> = OnceLock::new();
    *DEFAULTS.get_or_init(firmware_defaults)
}

/// Parses the `[control]` table of `servo --print-config` into the core's settings, key for
/// key; a key the harness does not know, or one missing, fails (the harness must follow the
/// firmware's schema, else the checker would judge with other settings than the firmware's).
fn firmware_defaults() -> ControlSettings {
    let out = Process::new(env!("CARGO_BIN_EXE_servo"))
        .arg("--print-config")
        .output()
        .unwrap_or_else(|e| panic!("servo --print-config: {e}"));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "servo --print-config failed: {text}");
    let doc: Table = toml::from_str(&text)
        .unwrap_or_else(|e| panic!("servo --print-config is not TOML: {e}\n{text}"));
    let control = doc
        .get("control")
        .and_then(Value::as_table)
        .unwrap_or_else(|| panic!("servo --print-config has no [control]:\n{text}"));
    let core = ControlSettings::default();
    let mut c = core;
    let num = |v: &Value| -> f64 {
        v.as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .unwrap_or_else(|| panic!("control value {v} is not a number"))
    };
    let int = |v: &Value| -> u64 {
        v.as_integer()
            .and_then(|i| u64::try_from(i).ok())
            .unwrap_or_else(|| panic!("control value {v} is not a count"))
    };
    let five = |v: &Value| -> [f32; 5] {
        let a = v
            .as_array()
            .unwrap_or_else(|| panic!("{v} is not an array"));
        assert_eq!(a.len(), 5, "{v}: 5 joints");
        std::array::from_fn(|j| num(&a[j]) as f32)
    };
    let mut speed_seen = false;
    let mut limits_seen = false;
    for (key, v) in control {
        match key.as_str() {
            "gain" => c.gain = num(v) as f32,
            "tolerance_px" => c.tolerance_px = num(v) as f32,
            "done_frames" => c.done_frames = int(v) as u16,
            "settle_frames" => c.settle_frames = int(v) as u16,
            "zone_thresholds_deg" => {
                let a = v.as_array().unwrap_or_else(|| panic!("{key}"));
                c.zone_thresholds_deg = (num(&a[0]) as f32, num(&a[1]) as f32);
            }
            "step_bound_deg" => c.step_bound_deg = five(v),
            "joint_limits_deg" => {
                limits_seen = true;
                let a = v.as_array().unwrap_or_else(|| panic!("{key}"));
                c.joint_limits_deg = std::array::from_fn(|j| {
                    let p = a[j].as_array().unwrap_or_else(|| panic!("{key}[{j}]"));
                    (num(&p[0]) as f32, num(&p[1]) as f32)
                });
            }
            "joint_margin_deg" => c.joint_margin_deg = num(v) as f32,
            "start_pose_deg" => c.start_pose_deg = five(v),
            "plane_tolerance_deg" => c.plane_tolerance_deg = num(v) as f32,
            "plane_step_bound_deg" => c.plane_step_bound_deg = num(v) as f32,
            "plane_net" => {
                c.plane_net = match v.as_str() {
                    Some("ratio") => PlaneNetVariant::Ratio,
                    Some("image") => PlaneNetVariant::Image,
                    other => panic!("plane_net {other:?}"),
                }
            }
            "mj_fields" => c.mj_fields = int(v) as u8,
            "mj_decimals" => c.mj_decimals = int(v) as u8,
            "speed" => {
                speed_seen = true;
                c.speed = Some(int(v) as u8);
            }
            "frame_timeout_us" => c.frame_timeout_us = int(v),
            "reply_timeout_base_us" => c.reply_timeout.base_us = int(v),
            "reply_timeout_per_degree_us" => c.reply_timeout.per_degree_us = int(v),
            "marker_loss_timeout_us" => c.marker_loss_timeout_us = int(v),
            "max_iterations" => c.max_iterations = int(v) as u32,
            "stop_still_px" => c.stop_still_px = num(v) as f32,
            "stop_still_frames" => c.stop_still_frames = int(v) as u16,
            "motion_base_us" => c.motion_base_us = int(v),
            "motion_us_per_degree" => c.motion_us_per_degree = int(v),
            // Track mode and the acquire timeout (issue 14).
            "mode" => {
                c.run.mode = match v.as_str() {
                    Some("once") => RunMode::Once,
                    Some("track") => RunMode::Track,
                    other => panic!("mode {other:?}"),
                }
            }
            "track_move_px" => c.run.track_move_px = num(v) as f32,
            "track_move_frames" => c.run.track_move_frames = int(v) as u16,
            "track_still_px" => c.run.track_still_px = num(v) as f32,
            "acquire_timeout_ms" => c.run.acquire_timeout_ms = int(v),
            // Issue 14 (visibility, undo, finish): `ReachSettings`.
            "border_margin_px" => c.reach.border_margin_px = num(v) as f32,
            "plane_first_step_deg" => c.reach.plane_first_step_deg = num(v) as f32,
            "undo_limit" => c.reach.undo_limit = int(v) as u8,
            "fine_radius_px" => c.reach.fine_radius_px = num(v) as f32,
            "fine_gain" => c.reach.fine_gain = num(v) as f32,
            "depth_tolerance" => c.reach.depth_tolerance = num(v) as f32,
            "depth_radius_px" => c.reach.depth_radius_px = num(v) as f32,
            "depth_step_bound_deg" => c.reach.depth_step_bound_deg = num(v) as f32,
            "depth_probe_deg" => c.reach.depth_probe_deg = num(v) as f32,
            "depth_max_moves" => c.reach.depth_max_moves = int(v) as u8,
            // Issue 24 (the motion-evidence rule, the effector's gate): `EvidenceSettings`.
            "evidence_min_px" => c.evidence.evidence_min_px = num(v) as f32,
            "evidence_still_share" => c.evidence.evidence_still_share = num(v) as f32,
            "evidence_jump_share" => c.evidence.evidence_jump_share = num(v) as f32,
            "effector_gate_px" => c.evidence.effector_gate_px = num(v) as f32,
            "effector_area_band" => c.evidence.effector_area_band = num(v) as f32,
            // Issue 23 (the floor guard): `FloorSettings`.
            "floor_mm" => c.floor.floor_mm = num(v) as f32,
            "floor_margin_mm" => c.floor.floor_margin_mm = num(v) as f32,
            "gripper_tip_beyond_tool_mm" => c.floor.gripper.tip_beyond_tool_mm = num(v),
            "gripper_half_width_mm" => c.floor.gripper.half_width_mm = num(v),
            "gripper_half_thickness_mm" => c.floor.gripper.half_thickness_mm = num(v),
            "gripper_length_mm" => c.floor.gripper.length_mm = num(v),
            "gripper_wrist_radius_mm" => c.floor.gripper.wrist_radius_mm = num(v),
            other => panic!("servo --print-config: control.{other} is unknown to the HIL harness"),
        }
    }
    if !speed_seen {
        c.speed = None;
    }
    // No joint_limits_deg in the sim config: the firmware uses the core's defaults.
    if !limits_seen {
        c.joint_limits_deg = core.joint_limits_deg;
    }
    c
}

impl Scenario {
    /// The thesis scenario (start 0,30,90,0,0; cube at B(390, 0, −126)) in lockstep.
    pub fn thesis(name: &str) -> Scenario {
        Scenario {
            name: name.into(),
            rig: RigConfig {
                clock: ClockMode::Lockstep,
                ..RigConfig::default()
            },
            control: scenario_control(),
            camera_timeout_ms: 1000,
            firmware_camera_size: None,
            max_frames: None,
            origin_on_start: false,
            start_position: None,
            firmware_camera: Table::new(),
        }
    }

    /// The same with the cube centre at `c` (mm, base frame).
    pub fn with_cube(mut self, c: [f64; 3]) -> Scenario {
        self.rig.scene.object.centre = c;
        self
    }
}

/// The files of one run (in its temp dir): the config written here, and the telemetry and
/// transcript files it tells the firmware to write.
pub struct Paths {
    pub config: PathBuf,
    pub telemetry: PathBuf,
    pub transcript: PathBuf,
}

impl Paths {
    pub fn new(dir: &Path) -> Paths {
        Paths {
            config: dir.join("servo.toml"),
            telemetry: dir.join("telemetry.jsonl"),
            transcript: dir.join("transcript.txt"),
        }
    }
}

fn f(v: f32) -> Value {
    Value::Float(f64::from(v))
}
fn i(v: impl Into<i64>) -> Value {
    Value::Integer(v.into())
}
fn s(v: impl Into<String>) -> Value {
    Value::String(v.into())
}
fn arr(v: impl IntoIterator<Item = Value>) -> Value {
    Value::Array(v.into_iter().collect())
}
fn path(p: &Path) -> Value {
    s(p.to_string_lossy().into_owned())
}

/// The firmware's config: the rig's PTY and socket, fast pacing, the telemetry files, and
/// every control setting of the scenario.
pub fn config_toml(sc: &Scenario, rig: &Rig, paths: &Paths) -> String {
    let c = &sc.control;
    let (w, h) = sc
        .firmware_camera_size
        .unwrap_or((rig.config().camera.width, rig.config().camera.height));
    let mut camera = Table::new();
    camera.insert("backend".into(), s("sim"));
    camera.insert("socket".into(), path(rig.camera_path()));
    camera.insert("width".into(), i(w));
    camera.insert("height".into(), i(h));
    camera.insert("timeout_ms".into(), i(sc.camera_timeout_ms));
    camera.extend(sc.firmware_camera.clone());
    let mut serial = Table::new();
    serial.insert("path".into(), path(rig.serial_path()));
    serial.insert("origin_on_start".into(), Value::Boolean(sc.origin_on_start));
    if let Some(n) = sc.start_position {
        serial.insert("start_position".into(), i(n));
    }
    let mut control = Table::new();
    control.insert("gain".into(), f(c.gain));
    control.insert("tolerance_px".into(), f(c.tolerance_px));
    control.insert("done_frames".into(), i(c.done_frames));
    control.insert("settle_frames".into(), i(c.settle_frames));
    control.insert(
        "zone_thresholds_deg".into(),
        arr([f(c.zone_thresholds_deg.0), f(c.zone_thresholds_deg.1)]),
    );
    control.insert("step_bound_deg".into(), arr(c.step_bound_deg.map(f)));
    control.insert(
        "joint_limits_deg".into(),
        arr(c.joint_limits_deg.map(|(lo, hi)| arr([f(lo), f(hi)]))),
    );
    control.insert("joint_margin_deg".into(), f(c.joint_margin_deg));
    control.insert("start_pose_deg".into(), arr(c.start_pose_deg.map(f)));
    control.insert("plane_tolerance_deg".into(), f(c.plane_tolerance_deg));
    control.insert("plane_step_bound_deg".into(), f(c.plane_step_bound_deg));
    control.insert(
        "plane_net".into(),
        s(match c.plane_net {
            PlaneNetVariant::Ratio => "ratio",
            PlaneNetVariant::Image => "image",
        }),
    );
    control.insert("mj_fields".into(), i(c.mj_fields));
    control.insert("mj_decimals".into(), i(c.mj_decimals));
    if let Some(sp) = c.speed {
        control.insert("speed".into(), i(sp));
    }
    let us = |v: u64| i(i64::try_from(v).unwrap_or(i64::MAX));
    control.insert("frame_timeout_us".into(), us(c.frame_timeout_us));
    control.insert("reply_timeout_base_us".into(), us(c.reply_timeout.base_us));
    control.insert(
        "reply_timeout_per_degree_us".into(),
        us(c.reply_timeout.per_degree_us),
    );
    control.insert("max_iterations".into(), i(c.max_iterations));
    control.insert("stop_still_px".into(), f(c.stop_still_px));
    control.insert("stop_still_frames".into(), i(c.stop_still_frames));
    control.insert("motion_base_us".into(), us(c.motion_base_us));
    control.insert("motion_us_per_degree".into(), us(c.motion_us_per_degree));
    // Issue 14 (visibility, undo, finish).
    control.insert("border_margin_px".into(), f(c.reach.border_margin_px));
    control.insert(
        "plane_first_step_deg".into(),
        f(c.reach.plane_first_step_deg),
    );
    control.insert("undo_limit".into(), i(c.reach.undo_limit));
    control.insert("fine_radius_px".into(), f(c.reach.fine_radius_px));
    control.insert("fine_gain".into(), f(c.reach.fine_gain));
    control.insert("depth_tolerance".into(), f(c.reach.depth_tolerance));
    control.insert("depth_radius_px".into(), f(c.reach.depth_radius_px));
    control.insert(
        "depth_step_bound_deg".into(),
        f(c.reach.depth_step_bound_deg),
    );
    control.insert("depth_probe_deg".into(), f(c.reach.depth_probe_deg));
    control.insert("depth_max_moves".into(), i(c.reach.depth_max_moves));
    // Issue 24 (the motion-evidence rule, the effector's gate).
    let e = &c.evidence;
    control.insert("evidence_min_px".into(), f(e.evidence_min_px));
    control.insert("evidence_still_share".into(), f(e.evidence_still_share));
    control.insert("evidence_jump_share".into(), f(e.evidence_jump_share));
    control.insert("effector_gate_px".into(), f(e.effector_gate_px));
    control.insert("effector_area_band".into(), f(e.effector_area_band));
    // Issue 23 (the floor guard).
    let fl = &c.floor;
    control.insert("floor_mm".into(), f(fl.floor_mm));
    control.insert("floor_margin_mm".into(), f(fl.floor_margin_mm));
    let g = &fl.gripper;
    let mm = |v: f64| f(v as f32);
    control.insert(
        "gripper_tip_beyond_tool_mm".into(),
        mm(g.tip_beyond_tool_mm),
    );
    control.insert("gripper_half_width_mm".into(), mm(g.half_width_mm));
    control.insert("gripper_half_thickness_mm".into(), mm(g.half_thickness_mm));
    control.insert("gripper_length_mm".into(), mm(g.length_mm));
    control.insert("gripper_wrist_radius_mm".into(), mm(g.wrist_radius_mm));
    control.insert(
        "marker_loss_timeout_us".into(),
        us(c.marker_loss_timeout_us),
    );
    control.insert("mode".into(), s(c.run.mode.as_str()));
    control.insert("track_move_px".into(), f(c.run.track_move_px));
    control.insert("track_move_frames".into(), i(c.run.track_move_frames));
    control.insert("track_still_px".into(), f(c.run.track_still_px));
    control.insert("acquire_timeout_ms".into(), us(c.run.acquire_timeout_ms));
    let mut telemetry = Table::new();
    telemetry.insert("iterations".into(), Value::Boolean(true));
    telemetry.insert("json".into(), path(&paths.telemetry));
    telemetry.insert("transcript".into(), path(&paths.transcript));
    let mut sim = Table::new();
    sim.insert("pace".into(), s("fast"));
    let mut doc = Table::new();
    doc.insert("camera".into(), Value::Table(camera));
    doc.insert("serial".into(), Value::Table(serial));
    doc.insert("control".into(), Value::Table(control));
    doc.insert("telemetry".into(), Value::Table(telemetry));
    doc.insert("sim".into(), Value::Table(sim));
    toml::to_string(&doc).unwrap_or_else(|e| panic!("[{}] config TOML: {e}", sc.name))
}
