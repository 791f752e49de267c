//! The gripper as the rig sees it: two fingers and a hand (palm) as boxes in the tool frame,
//! and the forearm's end as a sphere at the wrist centre.
//!
//! Owns: [`GripperConfig`] (the box around the tool axis of [`GripperGeometry`],
//! plus the fingers' thickness and length that split it into two fingers and a palm, the
//! colour it is drawn in and whether it is drawn), its validation, and the solids for a tool
//! pose ([`GripperConfig::parts`], [`GripperConfig::wrist`]).
//! Never: decides a contact (that is `sim::contact`) or draws (the scene projects the parts).
//!
//! The parts, in the tool frame (z the approach axis, y the fingers' opening direction):
//! - finger −y and finger +y: `x ∈ ±half_thickness`, `|y| ∈ [half_width − finger_thickness,
//!   half_width]`, `z ∈ [tip − finger_length, tip]` (the fingers are open: the object fits
//!   between them);
//! - palm: `x ∈ ±half_thickness`, `y ∈ ±half_width`, `z ∈ [−length, tip − finger_length]`.
//!
//! Their union's bounding box is the `GripperGeometry` box, so its lowest point is the floor
//! guard's.

use crate::sim::invalid_field::InvalidField;
use crate::sim::kinematics::{wrist_centre, GripperGeometry, Joints, ToolPose};
use crate::sim::solid::{Obb, Sphere};
use serde::{Deserialize, Serialize};
use std::format;

/// The gripper's size (defaults: `GripperGeometry::DEFAULT`, a generic parallel gripper of
/// the arm's size class, with 10 mm thick, 60 mm long fingers).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripperConfig {
    /// How far the fingertips reach beyond the tool point along the approach axis, mm.
    pub tip_beyond_tool_mm: f64,
    /// Half the outer width across the open fingers (tool y), mm.
    pub half_width_mm: f64,
    /// Half the thickness of fingers and hand (tool x), mm.
    pub half_thickness_mm: f64,
    /// From the tool point back to the flange along the approach axis, mm.
    pub length_mm: f64,
    /// Radius of the forearm's end around the wrist centre, mm.
    pub wrist_radius_mm: f64,
    /// Thickness of one finger across the opening (tool y), mm.
    pub finger_thickness_mm: f64,
    /// Length of the fingers from their tips back to the palm, mm.
    pub finger_length_mm: f64,
    /// Colour it is drawn in (sRGB; neutral, so no marker's colour).
    pub colour: [u8; 3],
    /// Drawn in the image (gripper mounting only; the thesis mounting draws no arm).
    pub visible: bool,
}

impl Default for GripperConfig {
    fn default() -> Self {
        let g = GripperGeometry::DEFAULT;
        GripperConfig {
            tip_beyond_tool_mm: g.tip_beyond_tool_mm,
            half_width_mm: g.half_width_mm,
            half_thickness_mm: g.half_thickness_mm,
            length_mm: g.length_mm,
            wrist_radius_mm: g.wrist_radius_mm,
            finger_thickness_mm: 10.0,
            finger_length_mm: 60.0,
            colour: [70, 70, 70],
            visible: true,
        }
    }
}

/// Which part of the arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmPart {
    /// A finger (either).
    Finger,
    /// The hand behind the fingers.
    Palm,
    /// The forearm's end at the wrist.
    Wrist,
}

impl ArmPart {
    /// The part's name in logs.
    pub fn name(self) -> &'static str {
        match self {
            ArmPart::Finger => "finger",
            ArmPart::Palm => "palm",
            ArmPart::Wrist => "wrist",
        }
    }
}

impl GripperConfig {
    /// The box around the tool axis these fingers and palm fill (the floor guard's geometry).
    pub fn geometry(&self) -> GripperGeometry {
        GripperGeometry {
            tip_beyond_tool_mm: self.tip_beyond_tool_mm,
            half_width_mm: self.half_width_mm,
            half_thickness_mm: self.half_thickness_mm,
            length_mm: self.length_mm,
            wrist_radius_mm: self.wrist_radius_mm,
        }
    }

    /// The fingers and the palm for the tool pose `pose`, with their kind.
    pub fn parts(&self, pose: &ToolPose) -> [(ArmPart, Obb); 3] {
        let (t, w, f) = (
            self.half_thickness_mm,
            self.half_width_mm,
            self.finger_thickness_mm,
        );
        let (tip, root) = (
            self.tip_beyond_tool_mm,
            self.tip_beyond_tool_mm - self.finger_length_mm,
        );
        let part =
            |lo: [f64; 3], hi: [f64; 3]| Obb::in_frame(pose.position, &pose.rotation, lo, hi);
        [
            (ArmPart::Finger, part([-t, -w, root], [t, -w + f, tip])),
            (ArmPart::Finger, part([-t, w - f, root], [t, w, tip])),
            (ArmPart::Palm, part([-t, -w, -self.length_mm], [t, w, root])),
        ]
    }

    /// The forearm's end: a sphere at the wrist centre (DH frame 4's origin) for joints `j`.
    pub fn wrist(&self, j: &Joints) -> Sphere {
        Sphere {
            centre: wrist_centre(j),
            radius: self.wrist_radius_mm,
        }
    }

    /// Checks the sizes; fields relative to the scene.
    pub fn validate(&self) -> Result<(), InvalidField> {
        for (field, v, zero_ok) in [
            ("gripper.tip_beyond_tool_mm", self.tip_beyond_tool_mm, true),
            ("gripper.half_width_mm", self.half_width_mm, false),
            ("gripper.half_thickness_mm", self.half_thickness_mm, false),
            ("gripper.length_mm", self.length_mm, false),
            ("gripper.wrist_radius_mm", self.wrist_radius_mm, true),
            (
                "gripper.finger_thickness_mm",
                self.finger_thickness_mm,
                false,
            ),
            ("gripper.finger_length_mm", self.finger_length_mm, false),
        ] {
            let ok = v.is_finite() && v <= 1000.0 && (v > 0.0 || (zero_ok && v == 0.0));
            if !ok {
                let bound = if zero_ok { "0..=1000" } else { "(0, 1000]" };
                return Err(InvalidField {
                    field,
                    problem: format!("must be in {bound} mm, got {v}"),
                });
            }
        }
        if self.finger_thickness_mm > self.half_width_mm {
            return Err(InvalidField {
                field: "gripper.finger_thickness_mm",
                problem: format!(
                    "must be at most half_width_mm ({}), got {}",
                    self.half_width_mm, self.finger_thickness_mm
                ),
            });
        }
        if self.finger_length_mm >= self.tip_beyond_tool_mm + self.length_mm {
            return Err(InvalidField {
                field: "gripper.finger_length_mm",
                problem: format!(
                    "must be shorter than the whole gripper (tip_beyond_tool_mm + length_mm = {}), got {}",
                    self.tip_beyond_tool_mm + self.length_mm,
                    self.finger_length_mm
                ),
            });
        }
        Ok(())
    }
}
