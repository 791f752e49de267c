//! The collect configuration (TOML: `[protocol]`, `[motion]`, `[perception]`, and `[link]`
//! for hardware or `[rig]` for `--sim`) and its checks.
//!
//! Owns: the configuration types and their defaults, reading the file, and turning
//! `[motion]` and `[perception]` into the core's settings ([`guard_settings`]: the guards'
//! `ControlSettings`, validated by the core; `windows`: the babbling plan's joint windows,
//! limits minus margin; `perception_settings`: the colour preset).
//! Never: opens a link or a camera, moves anything, or accepts a value the core's validation
//! refuses: every error names the key that is wrong.

use super::CollectError;
use crate::babble::{ProtocolConfig, Windows};
use serde::Deserialize;
use servo::control::{ControlSettings, FloorSettings, ReplyTimeout};
use servo::perception::PerceptionSettings;
use servo_hal::arm_geometry::GripperGeometry;
use servo_hal::serial::SerialSettings;
use servo_hal::sim::kinematics::{JointLimits, START_POSE};
use std::path::{Path, PathBuf};

/// The collect configuration file.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollectConfig {
    pub protocol: ProtocolConfig,
    pub motion: MotionConfig,
    pub perception: PerceptionConfig,
    /// Hardware (or the standalone rig): serial port and camera.
    pub link: Option<LinkConfig>,
    /// The in-process rig of `--sim` (its own configuration format).
    pub rig: Option<servo_hal::sim::config::RigConfig>,
}

/// `[motion]`: how the arm is moved.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    /// Where the arm is when collect starts (origin of the dead reckoning), W,S,E,P,R.
    pub start_pose_deg: [f64; 5],
    /// Joint limits (W,S,E,P,R); moves stay `joint_margin_deg` inside them.
    pub joint_limits: JointLimitsConfig,
    pub joint_margin_deg: f64,
    /// Largest |increment| of one MJ field (travel between poses is split into such steps).
    pub step_bound_deg: f64,
    /// Frames skipped after an ER reply before measuring.
    pub settle_frames: u16,
    /// `SP n` sent at the start (None: leave the controller's speed).
    pub speed: Option<u8>,
    /// MJ fields: 5 or 6.
    pub mj_fields: u8,
    /// Fraction digits of MJ's angles (0, 1 or 2), as the firmware's `control.mj_decimals`:
    /// every move is planned on that grid, so what is planned is what is sent.
    pub mj_decimals: u8,
    /// Longest wait for a camera frame, ms.
    pub frame_timeout_ms: u32,
    /// Longest wait (in frame time) for the ER reply after a motion, ms.
    pub reply_timeout_ms: u64,
    /// Travel back to the start pose at the end (so the next run's dead reckoning holds).
    pub return_to_start: bool,
    /// The table's height (mm, arm base frame) as taught (`servo-tools arm jog`, step
    /// `floor`), as the firmware's `control.floor_mm`. Required with a real arm; unset with
    /// `--sim`: the rig's table (z = −146). No pose or travel puts the gripper below it plus
    /// `floor_margin_mm`: such a pose is skipped and counted.
    pub floor_mm: Option<f64>,
    pub floor_margin_mm: f64,
    /// The gripper's box (mm), as the firmware's `control.gripper_*` keys.
    pub gripper_tip_beyond_tool_mm: f64,
    pub gripper_half_width_mm: f64,
    pub gripper_half_thickness_mm: f64,
    pub gripper_length_mm: f64,
    pub gripper_wrist_radius_mm: f64,
}

/// Joint limits in the configuration.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimitsConfig {
    pub min: [f64; 5],
    pub max: [f64; 5],
}

impl Default for MotionConfig {
    fn default() -> Self {
        MotionConfig {
            start_pose_deg: START_POSE,
            joint_limits: JointLimitsConfig {
                min: JointLimits::THESIS.min,
                max: JointLimits::THESIS.max,
            },
            joint_margin_deg: 2.0,
            step_bound_deg: f64::from(ControlSettings::PROGRAM.step_bound_deg[0]),
            settle_frames: 1,
            speed: None,
            mj_fields: 5,
            mj_decimals: ControlSettings::PROGRAM.mj_decimals,
            frame_timeout_ms: 2000,
            reply_timeout_ms: 20_000,
            return_to_start: true,
            floor_mm: None,
            floor_margin_mm: f64::from(FloorSettings::PROGRAM.floor_margin_mm),
            gripper_tip_beyond_tool_mm: GripperGeometry::DEFAULT.tip_beyond_tool_mm,
            gripper_half_width_mm: GripperGeometry::DEFAULT.half_width_mm,
            gripper_half_thickness_mm: GripperGeometry::DEFAULT.half_thickness_mm,
            gripper_length_mm: GripperGeometry::DEFAULT.length_mm,
            gripper_wrist_radius_mm: GripperGeometry::DEFAULT.wrist_radius_mm,
        }
    }
}

/// `[perception]`: which colour preset the core's perception uses.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionConfig {
    /// `default` (green cube, red effector, blue fixed mark: the rig's colours) or
    /// `thesis-red-red` (fixed mark red like the effector, told apart by region of interest).
    pub preset: String,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        PerceptionConfig {
            preset: "default".into(),
        }
    }
}

/// `[link]`: the serial port and the camera of a real arm or of the standalone rig.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    pub serial: SerialSettings,
    pub camera: CameraConfig,
}

/// `[link.camera]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// `sim-link` (the rig's camera socket at `path`) or `v4l` (a V4L2 device, settings in
    /// `[link.camera.v4l]`; needs servo-tools built with the `v4l` feature).
    pub kind: String,
    /// `sim-link`: the socket path.
    pub path: Option<PathBuf>,
    /// `v4l`: device, width, height, buffers, frame_rate (see servo_hal::v4l_camera).
    pub v4l: Option<toml::Table>,
}

/// Reads the configuration file (all sections optional).
pub fn read_config(path: Option<&Path>) -> Result<CollectConfig, CollectError> {
    let Some(path) = path else {
        return Ok(CollectConfig::default());
    };
    let text = servo::files::read_text(path, servo::files::CONFIG)
        .map_err(|e| CollectError::Config(format!("{}: {e}", path.display())))?;
    super::parse_config(&text, &path.display().to_string())
}

/// Control settings for the guards, from `[motion]`; errors name the key.
pub fn guard_settings(m: &MotionConfig) -> Result<ControlSettings, CollectError> {
    let bad = |key: &str, why: String| CollectError::Config(format!("motion.{key}: {why}"));
    let finite = |key: &str, v: &[f64]| match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(bad(key, format!("{x} is not finite"))),
        None => Ok(()),
    };
    finite("start_pose_deg", &m.start_pose_deg)?;
    finite("joint_limits.min", &m.joint_limits.min)?;
    finite("joint_limits.max", &m.joint_limits.max)?;
    if !(m.step_bound_deg.is_finite() && m.step_bound_deg >= 0.01 && m.step_bound_deg <= 90.0) {
        return Err(bad(
            "step_bound_deg",
            format!("must be 0.01..=90, got {}", m.step_bound_deg),
        ));
    }
    if !(m.joint_margin_deg.is_finite() && m.joint_margin_deg >= 0.0) {
        return Err(bad(
            "joint_margin_deg",
            format!("must be ≥ 0, got {}", m.joint_margin_deg),
        ));
    }
    let mut s = ControlSettings {
        step_bound_deg: [m.step_bound_deg as f32; 5],
        joint_margin_deg: m.joint_margin_deg as f32,
        start_pose_deg: m.start_pose_deg.map(|v| v as f32),
        mj_fields: m.mj_fields,
        mj_decimals: m.mj_decimals,
        speed: m.speed,
        settle_frames: m.settle_frames,
        // The runner's deadline rule: base + per degree of the largest increment.
        reply_timeout: ReplyTimeout {
            base_us: m.reply_timeout_ms.saturating_mul(1000),
            ..ControlSettings::PROGRAM.reply_timeout
        },
        floor: FloorSettings {
            floor_mm: m
                .floor_mm
                .unwrap_or(f64::from(FloorSettings::PROGRAM.floor_mm)) as f32,
            floor_margin_mm: m.floor_margin_mm as f32,
            gripper: GripperGeometry {
                tip_beyond_tool_mm: m.gripper_tip_beyond_tool_mm,
                half_width_mm: m.gripper_half_width_mm,
                half_thickness_mm: m.gripper_half_thickness_mm,
                length_mm: m.gripper_length_mm,
                wrist_radius_mm: m.gripper_wrist_radius_mm,
            },
        },
        ..ControlSettings::PROGRAM
    };
    for j in 0..5 {
        s.joint_limits_deg[j] = (m.joint_limits.min[j] as f32, m.joint_limits.max[j] as f32);
    }
    s.validate()
        .map_err(|e| CollectError::Config(format!("motion: {e}")))?;
    Ok(s)
}

pub(super) fn windows(m: &MotionConfig) -> Windows {
    let mut w = Windows {
        min: [0.0; 4],
        max: [0.0; 4],
    };
    for j in 0..4 {
        w.min[j] = m.joint_limits.min[j] + m.joint_margin_deg;
        w.max[j] = m.joint_limits.max[j] - m.joint_margin_deg;
    }
    w
}

pub(super) fn perception_settings(
    p: &PerceptionConfig,
) -> Result<PerceptionSettings, CollectError> {
    match p.preset.as_str() {
        "default" => Ok(PerceptionSettings::default()),
        "thesis-red-red" => Ok(PerceptionSettings::thesis_red_red()),
        other => Err(CollectError::Config(format!(
            "perception.preset: unknown preset `{other}` (known: default, thesis-red-red)"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_errors_name_the_key() {
        let e = |text: &str| match toml::from_str::<CollectConfig>(text) {
            Err(e) => e.to_string(),
            Ok(c) => match guard_settings(&c.motion) {
                Err(CollectError::Config(m)) => m,
                _ => String::from("accepted"),
            },
        };
        assert!(e("[motion]\nstep_bound_deg = 0.0\n").contains("motion.step_bound_deg"));
        assert!(e("[protocol]\nbogus = 1\n").contains("bogus"));
        assert!(e("[motion]\nstart_pose_deg = [0.0, 30.0, 200.0, 0.0, 0.0]\n").contains("motion"));
    }
}
