//! The configuration of the fake controller and its validation.
//!
//! Owns: [`ControllerConfig`] (TOML-friendly, every field defaulted), the fault-injection
//! switches [`ControllerFaults`], and the check of every value with an error naming its key
//! ([`ControllerConfigError`]).
//! Never: holds controller state or acts on the configuration; a value is only checked here.

use super::JointSpeedModel;
use crate::sim::kinematics::{JointLimits, Joints, START_POSE};
use std::fmt;
use std::format;
use std::string::String;

/// Fault injection for the hardware-in-the-loop tests. All off by default. Command indices
/// are transcript indices (0-based, every non-empty received line counts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerFaults {
    /// Never answer an `ER` whose command index is ≥ this.
    pub ignore_er_after_command: Option<u32>,
    /// `(n, code)`: just before executing the first command with index ≥ n, latch error
    /// `code` (as if a hardware fault happened; motion is refused from then on until `RS`).
    pub er_error_code_at_command: Option<(u32, i32)>,
    /// Answer [`GARBAGE_REPLY`](super::GARBAGE_REPLY) instead of the reply of the first `ER` or `WH` whose command
    /// index is ≥ this.
    pub garbage_reply_at_command: Option<u32>,
    /// Answer the first `ER` whose command index is ≥ this twice: its reply, then the same
    /// line again at once (a stray, duplicated reply: one more than was asked).
    pub duplicate_reply_at_command: Option<u32>,
}

/// Configuration of the fake controller (TOML-friendly: every field has a default).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Fields an `MJ` must carry: 5 or 6.
    pub mj_fields: u8,
    /// Most fraction digits an `MJ` number may be written with (0, 1 or 2): the controller's
    /// resolution. A finer `MJ` is refused with error mode II (ER 2), not rounded. Default 1
    /// (0.1°): the finest any public source gives for the family (the RV-M1 manual's least
    /// increment for MJ); a default of 2 would accept what a real E3J may refuse, so that a
    /// firmware set too fine would pass every rig test and fail on the arm.
    pub mj_decimals: u8,
    /// `SP` at power-on, 0..=30.
    pub speed: u8,
    /// Joint ranges; a move whose target leaves them is refused.
    pub joint_limits: JointLimits,
    /// Joints at power-on (W, S, E, P, R degrees).
    pub start_pose: Joints,
    /// Target of `NT`.
    pub nest_pose: Joints,
    /// Target of `OG`.
    pub origin_pose: Joints,
    /// Gripper closed at power-on.
    pub gripper_closed: bool,
    /// Joint speed model.
    pub speed_model: JointSpeedModel,
    /// A position taught before power-on (`HE n` in an earlier session): `MO n` moves there.
    pub taught: Option<TaughtPosition>,
    /// How replies end: CR (the RV-E3J drivers read up to CR) or CR LF (the RV-M1 drivers
    /// wait for CR LF). The firmware must read both.
    pub reply_terminator: ReplyTerminator,
    /// The origin is known at power-on. `false`: joint moves (MJ, DJ, MO, OG) are refused
    /// with a command error until `NT` has run (an RV-M1 driver's doc says NT "must be
    /// performed immediately after power on"; unconfirmed for the E3J).
    pub origin_set_at_power_on: bool,
    /// Answer `ER` as soon as it is received, even while a motion is still running (no public
    /// source says whether the real controller holds `ER` until the move ends). Other commands
    /// still wait for the motion.
    pub er_answers_at_once: bool,
    /// A busy controller: a motion command is taken on (and, with `er_answers_at_once`, its
    /// `ER` answered) when it arrives, but the arm starts moving this long after, µs (0: at
    /// once). The move, and an `ER` held until it ends, end that much later too. What the
    /// image cannot show: a picture taken in this time is of an arm that has not moved yet.
    pub motion_start_delay_us: u64,
    /// When replies reach the serial line: a latency, and replies split in two parts that
    /// arrive apart (so that the firmware reads a part on one frame and the rest later).
    pub reply_delivery: ReplyDelivery,
    /// Fault injection (off by default).
    pub faults: ControllerFaults,
}

/// When the controller's replies reach the serial line (all 0: at once, whole). Replies made
/// before the simulated clock has started (t = 0: a lockstep rig's start-up handshake) go out
/// at once and whole whatever the setting.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplyDelivery {
    /// Every reply leaves this long after the controller produced it, µs (processing, and the
    /// UART: one byte takes ~1 ms at 9600 baud).
    pub latency_us: u64,
    /// A reply longer than this many bytes is sent in two parts: these first, ...
    pub split_after_bytes: u8,
    /// ... the rest this long after them, µs.
    pub split_delay_us: u64,
}

/// The line end of the controller's replies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ReplyTerminator {
    #[default]
    Cr,
    CrLf,
}

impl ReplyTerminator {
    /// The bytes that end a reply.
    pub fn bytes(self) -> &'static [u8] {
        match self {
            ReplyTerminator::Cr => b"\r",
            ReplyTerminator::CrLf => b"\r\n",
        }
    }
}

/// A stored position of the controller's memory.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TaughtPosition {
    /// Position number (`MO n`).
    pub number: u16,
    /// Its joints (W, S, E, P, R degrees).
    pub joints: Joints,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            mj_fields: 5,
            mj_decimals: 1,
            speed: 10,
            joint_limits: JointLimits::THESIS,
            start_pose: START_POSE,
            nest_pose: [0.0, 0.0, 0.0, 0.0, 0.0],
            origin_pose: START_POSE,
            gripper_closed: false,
            speed_model: JointSpeedModel::default(),
            taught: None,
            reply_terminator: ReplyTerminator::Cr,
            origin_set_at_power_on: true,
            er_answers_at_once: false,
            motion_start_delay_us: 0,
            reply_delivery: ReplyDelivery::default(),
            faults: ControllerFaults::default(),
        }
    }
}

/// A configuration value that cannot be used; names the key.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerConfigError {
    /// The offending key, e.g. `controller.mj_fields`.
    pub key: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

impl fmt::Display for ControllerConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.reason)
    }
}

impl std::error::Error for ControllerConfigError {}

impl ControllerConfig {
    /// Check every value; the error names the key (prefixed `controller.`).
    pub fn validate(&self) -> Result<(), ControllerConfigError> {
        let err = |key, reason: String| Err(ControllerConfigError { key, reason });
        if self.mj_fields != 5 && self.mj_fields != 6 {
            return err(
                "controller.mj_fields",
                format!("must be 5 or 6, not {}", self.mj_fields),
            );
        }
        if self.mj_decimals > crate::command::MAX_DECIMALS {
            return err(
                "controller.mj_decimals",
                format!(
                    "must be 0, 1 or 2 (fraction digits of an MJ angle), not {}",
                    self.mj_decimals
                ),
            );
        }
        if self.speed > crate::command::SP_MAX {
            return err(
                "controller.speed",
                format!("must be 0..=30, not {}", self.speed),
            );
        }
        let l = &self.joint_limits;
        for i in 0..5 {
            if !(l.min[i].is_finite() && l.max[i].is_finite() && l.min[i] <= l.max[i]) {
                return err(
                    "controller.joint_limits",
                    format!(
                        "joint {} range {}..{} is not a finite interval",
                        i + 1,
                        l.min[i],
                        l.max[i]
                    ),
                );
            }
        }
        for (key, pose) in [
            ("controller.start_pose", &self.start_pose),
            ("controller.nest_pose", &self.nest_pose),
            ("controller.origin_pose", &self.origin_pose),
        ] {
            if let Some(i) = l.first_violation(pose) {
                return err(
                    key,
                    format!("joint {} = {} is outside the joint limits", i + 1, pose[i]),
                );
            }
        }
        if let Some(t) = &self.taught {
            if let Some(i) = l.first_violation(&t.joints) {
                return err(
                    "controller.taught.joints",
                    format!(
                        "joint {} = {} is outside the joint limits",
                        i + 1,
                        t.joints[i]
                    ),
                );
            }
        }
        let s = &self.speed_model;
        if !(s.deg_per_s_at_sp0.is_finite() && s.deg_per_s_at_sp0 > 0.0) {
            return err(
                "controller.speed_model.deg_per_s_at_sp0",
                "must be finite and > 0".into(),
            );
        }
        if !(s.deg_per_s_at_sp_max.is_finite() && s.deg_per_s_at_sp_max >= s.deg_per_s_at_sp0) {
            return err(
                "controller.speed_model.deg_per_s_at_sp_max",
                "must be finite and ≥ deg_per_s_at_sp0".into(),
            );
        }
        if !(s.accel_deg_per_s2.is_finite() && s.accel_deg_per_s2 >= 0.0) {
            return err(
                "controller.speed_model.accel_deg_per_s2",
                "must be finite and ≥ 0 (0: constant speed)".into(),
            );
        }
        if !(s.overshoot.is_finite() && (0.0..=0.5).contains(&s.overshoot)) {
            return err(
                "controller.speed_model.overshoot",
                "must be in 0..=0.5 (a fraction of the travel)".into(),
            );
        }
        if s.settle_us > 10_000_000 {
            return err(
                "controller.speed_model.settle_us",
                "must be at most 10 s".into(),
            );
        }
        if self.motion_start_delay_us > 10_000_000 {
            return err(
                "controller.motion_start_delay_us",
                "must be at most 10 s".into(),
            );
        }
        let d = &self.reply_delivery;
        if d.latency_us > 10_000_000 {
            return err(
                "controller.reply_delivery.latency_us",
                "must be at most 10 s".into(),
            );
        }
        if d.split_delay_us > 10_000_000 {
            return err(
                "controller.reply_delivery.split_delay_us",
                "must be at most 10 s".into(),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::controller::FakeController;

    #[test]
    fn default_config_is_valid_and_documented_speed_model() {
        let cfg = ControllerConfig::default();
        assert_eq!(cfg.validate(), Ok(()));
        let m = cfg.speed_model;
        assert!((m.deg_per_s(0) - 5.0).abs() < 1e-12);
        assert!((m.deg_per_s(30) - 180.0).abs() < 1e-12);
        assert!((m.deg_per_s(10) - (5.0 + 175.0 / 3.0)).abs() < 1e-12);
        // 90° at SP 30: 0.5 s + 1 ms overhead.
        assert_eq!(m.motion_time_us(90.0, 30), 501_000);
    }

    #[test]
    fn config_errors_name_the_key() {
        let bad = |f: fn(&mut ControllerConfig)| {
            let mut c = ControllerConfig::default();
            f(&mut c);
            c.validate().map_err(|e| e.key)
        };
        assert_eq!(bad(|c| c.mj_fields = 4), Err("controller.mj_fields"));
        assert_eq!(bad(|c| c.speed = 31), Err("controller.speed"));
        assert_eq!(bad(|c| c.mj_decimals = 3), Err("controller.mj_decimals"));
        assert_eq!(
            bad(|c| c.start_pose[2] = 140.0),
            Err("controller.start_pose")
        );
        assert_eq!(
            bad(|c| c.joint_limits.min[0] = f64::NAN),
            Err("controller.joint_limits")
        );
        assert_eq!(
            bad(|c| c.speed_model.deg_per_s_at_sp0 = 0.0),
            Err("controller.speed_model.deg_per_s_at_sp0")
        );
        assert!(FakeController::new(ControllerConfig {
            mj_fields: 7,
            ..Default::default()
        })
        .is_err());
    }

    #[test]
    fn config_from_toml_rejects_unknown_keys() {
        let cfg: Result<ControllerConfig, _> =
            toml::from_str("mj_fields = 6\nspeed = 3\n[faults]\nignore_er_after_command = 4\n");
        let cfg = match cfg {
            Ok(c) => c,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(cfg.mj_fields, 6);
        assert_eq!(cfg.faults.ignore_er_after_command, Some(4));
        assert_eq!(cfg.start_pose, START_POSE);
        let bad: Result<ControllerConfig, _> = toml::from_str("mj_feilds = 6\n");
        assert!(bad.is_err());
    }
}
