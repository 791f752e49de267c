//! The effector marker: how it is mounted and where its disc is for a tool pose.
//!
//! Owns: [`EffectorDiscConfig`] (radius, colour, the [`Mounting`] and the gripper mounting's
//! pose in the tool frame), its validation, and [`PlacedDisc`], the disc in the base frame for
//! a tool pose (centre, two in-plane axes, normal), with the back-face rule of a marker taped
//! on one side of the gripper.
//! Never: projects or draws (that is the scene and the renderer), or knows the gripper's
//! solids (a mounting inside the gripper is the lab's mistake, shown as a hidden marker).

use crate::sim::camera::Camera;
use crate::sim::invalid_field::InvalidField;
use crate::sim::kinematics::ToolPose;
use crate::sim::solid::{add_scaled, cross, dot, normalized, sub};
use serde::{Deserialize, Serialize};
use std::format;

use super::RED;

/// How the effector marker sits on the arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mounting {
    /// The thesis's model: a disc at the tool point, always facing the camera (its image is a
    /// circle), drawn over everything when `on_top` (the compiled-in nets learned this one).
    Thesis,
    /// A disc fixed on the gripper: centre at `offset_mm` and normal `normal` in the tool frame.
    /// It turns with the wrist (foreshortened into an ellipse), is invisible from behind, and
    /// the cube and the drawn gripper hide it where they are in front of it (depth per pixel).
    Gripper,
}

/// The effector marker: a disc, mounted as `mounting` says.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EffectorDiscConfig {
    /// Radius, mm.
    pub radius: f64,
    /// Colour (sRGB).
    pub colour: [u8; 3],
    /// Thesis mounting only: draw the disc over everything else. The tool point is inside the
    /// cube at the goal, and a depth-sorted disc at the tool point would vanish behind the
    /// cube's front face just before it (a real marker taped to the gripper's camera side is
    /// never hidden by the object it is about to grasp). `false` restores plain depth order.
    pub on_top: bool,
    /// Where the disc is: `"thesis"` (default) or `"gripper"`.
    pub mounting: Mounting,
    /// Gripper mounting: the disc's centre in the tool frame, mm (x, y, z; z is the approach
    /// axis, the tool point is the origin). The default: 41 mm along −y (towards the camera
    /// at the thesis start pose, just outside the default gripper's 40 mm half width) and
    /// 40 mm back up the approach axis.
    pub offset_mm: [f64; 3],
    /// Gripper mounting: the disc's normal (the side it is seen from) in the tool frame; any
    /// length but zero. Default −y: facing the camera at the thesis start pose.
    pub normal: [f64; 3],
}

impl Default for EffectorDiscConfig {
    fn default() -> Self {
        EffectorDiscConfig {
            radius: 15.0,
            colour: RED,
            on_top: true,
            mounting: Mounting::Thesis,
            offset_mm: [0.0, -41.0, -40.0],
            normal: [0.0, -1.0, 0.0],
        }
    }
}

/// The effector disc in the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlacedDisc {
    /// Centre, mm.
    pub centre: [f64; 3],
    /// Two orthonormal axes in the disc's plane.
    pub a: [f64; 3],
    pub b: [f64; 3],
    /// Unit normal, on the side the disc is seen from.
    pub normal: [f64; 3],
    /// Radius, mm.
    pub radius: f64,
}

impl PlacedDisc {
    /// The ray parameter at which `origin + t·dir` meets the disc, `None` when it misses.
    pub fn ray_hit(&self, origin: [f64; 3], dir: [f64; 3]) -> Option<f64> {
        let den = dot(self.normal, dir);
        if den.abs() < 1e-15 {
            return None;
        }
        let t = dot(self.normal, sub(self.centre, origin)) / den;
        let p = add_scaled(origin, dir, t);
        let d = sub(p, self.centre);
        (t >= 0.0 && dot(d, d) <= self.radius * self.radius).then_some(t)
    }
}

fn rotate(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}

impl EffectorDiscConfig {
    /// The disc for the tool pose `pose` seen by `camera`; `None` when a gripper-mounted disc
    /// shows the camera its back (or lies edge-on).
    pub fn placed(&self, pose: &ToolPose, camera: &Camera) -> Option<PlacedDisc> {
        match self.mounting {
            Mounting::Thesis => {
                let r = &camera.rotation;
                Some(PlacedDisc {
                    centre: pose.position,
                    a: r[0],
                    b: r[1],
                    normal: r[2].map(|x| -x),
                    radius: self.radius,
                })
            }
            Mounting::Gripper => {
                let centre = add_scaled(pose.position, rotate(&pose.rotation, self.offset_mm), 1.0);
                let normal = normalized(rotate(&pose.rotation, self.normal))?;
                if dot(sub(camera.position, centre), normal) <= 0.0 {
                    return None;
                }
                // In-plane axes from the tool axis least aligned with the normal.
                let axes = [0, 1, 2].map(|k| [0, 1, 2].map(|i| pose.rotation[i][k]));
                let v = axes
                    .iter()
                    .copied()
                    .min_by(|x, y| dot(*x, normal).abs().total_cmp(&dot(*y, normal).abs()))?;
                let a = normalized(add_scaled(v, normal, -dot(v, normal)))?;
                let b = cross(normal, a);
                Some(PlacedDisc {
                    centre,
                    a,
                    b,
                    normal,
                    radius: self.radius,
                })
            }
        }
    }

    /// Checks the radius and the gripper mounting's pose; fields relative to the scene.
    pub fn validate(&self) -> Result<(), InvalidField> {
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(InvalidField {
                field: "effector.radius",
                problem: format!("must be a finite number > 0 (mm), got {}", self.radius),
            });
        }
        if !self
            .offset_mm
            .iter()
            .all(|x| x.is_finite() && x.abs() <= 1000.0)
        {
            return Err(InvalidField {
                field: "effector.offset_mm",
                problem: format!(
                    "must be finite and within ±1000 mm of the tool point, got {:?}",
                    self.offset_mm
                ),
            });
        }
        if normalized(self.normal).is_none() {
            return Err(InvalidField {
                field: "effector.normal",
                problem: format!("must be a finite, non-zero vector, got {:?}", self.normal),
            });
        }
        Ok(())
    }
}
