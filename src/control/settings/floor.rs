//! The settings of the floor guard (DESIGN.md §4 invariant 11, issue 23): the table's height
//! as the lab taught it, the margin kept above it, and the gripper's size.
//!
//! Owns: [`FloorSettings`] (a `Copy` sub-struct of `ControlSettings`, keys flat under
//! `[control]` in the config file) and its validation, naming the field.
//! Never: holds run-time state (`control::floor` does), reads files, or calibrates anything:
//! the geometry is the arm's published kinematics and the gripper's measured box.

use servo_hal::arm_geometry::GripperGeometry;

use super::{err, finite, Problem, SettingsError};

/// Largest |height| of the floor (mm): the RV-E3J reaches about ±1,100 mm from its base.
pub const FLOOR_MAX_ABS_MM: f32 = 2000.0;
/// Largest gripper dimension accepted (mm).
pub const GRIPPER_MAX_MM: f64 = 500.0;

/// Where the gripper may go: its lowest point stays at least `floor_margin_mm` above
/// `floor_mm` at the end of every move (and at the samples along it, `control::floor`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorSettings {
    /// The table's height in the arm base frame (mm, z up), as taught: the gripper jogged
    /// down onto the table and read with `WH` (`servo-tools arm jog`, step `floor`).
    pub floor_mm: f32,
    /// Kept between the gripper's lowest point and the floor (mm, ≥ 0).
    pub floor_margin_mm: f32,
    /// The gripper's box around the tool axis and the forearm's end.
    pub gripper: GripperGeometry,
}

impl FloorSettings {
    /// The program's defaults: the thesis rig's table top (z = −146 mm, DESIGN.md §5), 5 mm
    /// above it, the generic gripper of `arm_geometry`. A real arm must be taught its own
    /// floor (the config loader refuses hardware mode without `control.floor_mm`).
    pub const PROGRAM: FloorSettings = FloorSettings {
        floor_mm: -146.0,
        floor_margin_mm: 5.0,
        gripper: GripperGeometry::DEFAULT,
    };

    /// The lowest height the gripper may reach (mm).
    pub fn lowest_allowed_mm(&self) -> f64 {
        f64::from(self.floor_mm) + f64::from(self.floor_margin_mm)
    }

    pub fn validate(&self) -> Result<(), SettingsError> {
        finite("floor_mm", self.floor_mm)?;
        if self.floor_mm.abs() > FLOOR_MAX_ABS_MM {
            return Err(err("floor_mm", Problem::OutOfRange));
        }
        finite("floor_margin_mm", self.floor_margin_mm)?;
        if !(0.0..=100.0).contains(&self.floor_margin_mm) {
            return Err(err("floor_margin_mm", Problem::OutOfRange));
        }
        let g = &self.gripper;
        for (field, v, least) in [
            ("gripper_tip_beyond_tool_mm", g.tip_beyond_tool_mm, 0.0),
            ("gripper_half_width_mm", g.half_width_mm, 0.0),
            ("gripper_half_thickness_mm", g.half_thickness_mm, 0.0),
            ("gripper_length_mm", g.length_mm, 0.0),
            ("gripper_wrist_radius_mm", g.wrist_radius_mm, 0.0),
        ] {
            if !v.is_finite() {
                return Err(err(field, Problem::NotFinite));
            }
            if !(least..=GRIPPER_MAX_MM).contains(&v) {
                return Err(err(field, Problem::OutOfRange));
            }
        }
        Ok(())
    }
}

impl Default for FloorSettings {
    fn default() -> Self {
        Self::PROGRAM
    }
}
