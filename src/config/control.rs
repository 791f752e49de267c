//! The `[control]` section: [`ControlConfig`] mirrors the core's `ControlSettings` key for key
//! (flat, as the file writes them), with its defaults taken from the core's.
//! Never: validates a value; the core's `ControlSettings::validate` does, naming the key.
use std::prelude::rust_2021::*;

use super::as_written;
use crate::control::ControlSettings;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PlaneNetConfig {
    #[default]
    Ratio,
    Image,
}

/// Mirrors [`ControlSettings`] key for key, so that the core's errors (`control.<field>`)
/// name the key of this file. Joint limits are optional here only so that hardware mode can
/// insist on them being written.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    #[serde(serialize_with = "as_written")]
    pub gain: f32,
    #[serde(serialize_with = "as_written")]
    pub tolerance_px: f32,
    pub done_frames: u16,
    pub settle_frames: u16,
    #[serde(serialize_with = "as_written")]
    pub zone_thresholds_deg: [f32; 2],
    #[serde(serialize_with = "as_written")]
    pub step_bound_deg: [f32; 5],
    /// `[[min, max]; 5]` for W, S, E, P, R in degrees. Required with a real arm.
    #[serde(serialize_with = "as_written")]
    pub joint_limits_deg: Option<[[f32; 2]; 5]>,
    #[serde(serialize_with = "as_written")]
    pub joint_margin_deg: f32,
    #[serde(serialize_with = "as_written")]
    pub start_pose_deg: [f32; 5],
    #[serde(serialize_with = "as_written")]
    pub plane_tolerance_deg: f32,
    #[serde(serialize_with = "as_written")]
    pub plane_step_bound_deg: f32,
    pub plane_net: PlaneNetConfig,
    pub mj_fields: u8,
    /// Fraction digits of MJ's angles: 0 (1°), 1 (0.1°) or 2 (0.01°), the controller's
    /// resolution (RV-M1: 0.1°; the E3J's is unconfirmed).
    pub mj_decimals: u8,
    pub speed: Option<u8>,
    pub frame_timeout_us: u64,
    pub reply_timeout_base_us: u64,
    pub reply_timeout_per_degree_us: u64,
    pub marker_loss_timeout_us: u64,
    pub max_iterations: u32,
    /// The image must agree a move ended: effector still within this (px) ...
    #[serde(serialize_with = "as_written")]
    pub stop_still_px: f32,
    /// ... on this many frames in a row (0: trust ER alone).
    pub stop_still_frames: u16,
    /// Shortest move time: this (µs) plus `motion_us_per_degree` per degree of the largest
    /// increment, at the configured speed. Unset: `ControlSettings::HARDWARE_MOTION_BASE_US`
    /// with a real arm (also its floor there), 0 with the rig (`Config::motion_base_us`).
    pub motion_base_us: Option<u64>,
    pub motion_us_per_degree: u64,
    /// `once` (Done ends the run) or `track` (keep servoing until SIGTERM; issue 14).
    pub mode: RunModeConfig,
    /// Track mode: the object moved when its centroid is this far (px) from where it was at
    /// the convergence ...
    #[serde(serialize_with = "as_written")]
    pub track_move_px: f32,
    /// ... on this many frames in a row, at rest (each within `track_still_px` of the last).
    pub track_move_frames: u16,
    #[serde(serialize_with = "as_written")]
    pub track_still_px: f32,
    /// Once mode: Fault `acquire_timeout` after waiting this long (ms of frame time) for a
    /// marker never seen; 0 = wait forever.
    pub acquire_timeout_ms: u64,
    // Reaching a cube anywhere in view (issue 14): `ReachSettings` key for key (the image size
    // comes from [camera]).
    #[serde(serialize_with = "as_written")]
    pub border_margin_px: f32,
    #[serde(serialize_with = "as_written")]
    pub plane_first_step_deg: f32,
    pub undo_limit: u8,
    #[serde(serialize_with = "as_written")]
    pub fine_radius_px: f32,
    #[serde(serialize_with = "as_written")]
    pub fine_gain: f32,
    /// The depth stage (issue 14 item 2): ln(effector area / the learned area at the
    /// object's depth) within this at Done; 0 = off.
    #[serde(serialize_with = "as_written")]
    pub depth_tolerance: f32,
    #[serde(serialize_with = "as_written")]
    pub depth_radius_px: f32,
    #[serde(serialize_with = "as_written")]
    pub depth_step_bound_deg: f32,
    #[serde(serialize_with = "as_written")]
    pub depth_probe_deg: f32,
    pub depth_max_moves: u8,
    // The motion-evidence rule and the effector's gate (issue 24): `EvidenceSettings` key
    // for key.
    /// A move predicted to move the effector less than this (px) is not judged.
    #[serde(serialize_with = "as_written")]
    pub evidence_min_px: f32,
    /// The measured motion must be at least this share of the predicted one (not still).
    #[serde(serialize_with = "as_written")]
    pub evidence_still_share: f32,
    /// ... and differ from it by at most this × its length + `evidence_min_px`.
    #[serde(serialize_with = "as_written")]
    pub evidence_jump_share: f32,
    /// The effector is looked for within this (px) of where it can be.
    #[serde(serialize_with = "as_written")]
    pub effector_gate_px: f32,
    /// ... with an area at most this factor of its last one.
    #[serde(serialize_with = "as_written")]
    pub effector_area_band: f32,
    // The floor guard (issue 23): `FloorSettings` key for key.
    /// The table's height (mm, arm base frame, z up) as taught with `servo-tools arm jog`
    /// (step `floor`). Required with a real arm; unset with the rig: its table, z = −146.
    #[serde(serialize_with = "as_written")]
    pub floor_mm: Option<f32>,
    /// The gripper's lowest point stays this far (mm) above the floor.
    #[serde(serialize_with = "as_written")]
    pub floor_margin_mm: f32,
    /// The gripper's box around the tool axis (mm): fingertips beyond the tool point, ...
    #[serde(serialize_with = "as_written")]
    pub gripper_tip_beyond_tool_mm: f32,
    /// ... half the width across the fingers, half the thickness, tool point to flange, ...
    #[serde(serialize_with = "as_written")]
    pub gripper_half_width_mm: f32,
    #[serde(serialize_with = "as_written")]
    pub gripper_half_thickness_mm: f32,
    #[serde(serialize_with = "as_written")]
    pub gripper_length_mm: f32,
    /// ... and the forearm's end around the wrist centre (radius).
    #[serde(serialize_with = "as_written")]
    pub gripper_wrist_radius_mm: f32,
}

impl ControlConfig {
    /// The motion-evidence rule's keys as the core's settings.
    pub fn evidence_settings(&self) -> crate::control::EvidenceSettings {
        crate::control::EvidenceSettings {
            evidence_min_px: self.evidence_min_px,
            evidence_still_share: self.evidence_still_share,
            evidence_jump_share: self.evidence_jump_share,
            effector_gate_px: self.effector_gate_px,
            effector_area_band: self.effector_area_band,
        }
    }

    /// The floor guard's keys as the core's settings (`floor_mm` unset: the rig's table).
    pub fn floor_settings(&self) -> crate::control::FloorSettings {
        let d = crate::control::FloorSettings::PROGRAM;
        crate::control::FloorSettings {
            floor_mm: self.floor_mm.unwrap_or(d.floor_mm),
            floor_margin_mm: self.floor_margin_mm,
            gripper: servo_hal::arm_geometry::GripperGeometry {
                tip_beyond_tool_mm: f64::from(self.gripper_tip_beyond_tool_mm),
                half_width_mm: f64::from(self.gripper_half_width_mm),
                half_thickness_mm: f64::from(self.gripper_half_thickness_mm),
                length_mm: f64::from(self.gripper_length_mm),
                wrist_radius_mm: f64::from(self.gripper_wrist_radius_mm),
            },
        }
    }
}

/// `control.mode`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RunModeConfig {
    #[default]
    Once,
    Track,
}

impl Default for ControlConfig {
    fn default() -> Self {
        let d = ControlSettings::default();
        ControlConfig {
            gain: d.gain,
            tolerance_px: d.tolerance_px,
            done_frames: d.done_frames,
            settle_frames: d.settle_frames,
            zone_thresholds_deg: [d.zone_thresholds_deg.0, d.zone_thresholds_deg.1],
            step_bound_deg: d.step_bound_deg,
            joint_limits_deg: None,
            joint_margin_deg: d.joint_margin_deg,
            start_pose_deg: d.start_pose_deg,
            plane_tolerance_deg: d.plane_tolerance_deg,
            plane_step_bound_deg: d.plane_step_bound_deg,
            plane_net: PlaneNetConfig::Ratio,
            mj_fields: d.mj_fields,
            mj_decimals: d.mj_decimals,
            speed: d.speed,
            frame_timeout_us: d.frame_timeout_us,
            reply_timeout_base_us: d.reply_timeout.base_us,
            reply_timeout_per_degree_us: d.reply_timeout.per_degree_us,
            marker_loss_timeout_us: d.marker_loss_timeout_us,
            max_iterations: d.max_iterations,
            stop_still_px: d.stop_still_px,
            stop_still_frames: d.stop_still_frames,
            motion_base_us: None,
            motion_us_per_degree: d.motion_us_per_degree,
            mode: RunModeConfig::Once,
            track_move_px: d.run.track_move_px,
            track_move_frames: d.run.track_move_frames,
            track_still_px: d.run.track_still_px,
            acquire_timeout_ms: d.run.acquire_timeout_ms,
            border_margin_px: d.reach.border_margin_px,
            plane_first_step_deg: d.reach.plane_first_step_deg,
            undo_limit: d.reach.undo_limit,
            fine_radius_px: d.reach.fine_radius_px,
            fine_gain: d.reach.fine_gain,
            depth_tolerance: d.reach.depth_tolerance,
            depth_radius_px: d.reach.depth_radius_px,
            depth_step_bound_deg: d.reach.depth_step_bound_deg,
            depth_probe_deg: d.reach.depth_probe_deg,
            depth_max_moves: d.reach.depth_max_moves,
            evidence_min_px: d.evidence.evidence_min_px,
            evidence_still_share: d.evidence.evidence_still_share,
            evidence_jump_share: d.evidence.evidence_jump_share,
            effector_gate_px: d.evidence.effector_gate_px,
            effector_area_band: d.evidence.effector_area_band,
            floor_mm: None,
            floor_margin_mm: d.floor.floor_margin_mm,
            gripper_tip_beyond_tool_mm: d.floor.gripper.tip_beyond_tool_mm as f32,
            gripper_half_width_mm: d.floor.gripper.half_width_mm as f32,
            gripper_half_thickness_mm: d.floor.gripper.half_thickness_mm as f32,
            gripper_length_mm: d.floor.gripper.length_mm as f32,
            gripper_wrist_radius_mm: d.floor.gripper.wrist_radius_mm as f32,
        }
    }
}
