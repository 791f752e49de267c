//! The simulated camera: a pinhole model with a pose in the arm base frame.
//!
//! Owns: the camera's extrinsics (rotation and position in the base frame), its intrinsics
//! (fx, fy, cx, cy) and image size, the thesis defaults (DIGEST.md §"Camera model"), and the
//! projection of a base-frame point to pixel coordinates plus depth.
//! Never: renders pixels, knows about the scene, or panics (a degenerate camera yields `None`
//! or non-finite numbers, which `validate` reports by name).
//!
//! Conventions: `p_cam = rotation · (p_base − position)`; the rows of `rotation` are the camera
//! axes x_c, y_c, z_c (optical axis) expressed in base coordinates. Pixel coordinates follow
//! OpenCV: the centre of pixel (i, j) is the point (u, v) = (i, j), so `u = fx·X/Z + cx`,
//! `v = fy·Y/Z + cy` address pixel centres directly. With the thesis pose v grows with Z_B.

use std::{
    format,
    string::{String, ToString},
};

use crate::sim::invalid_field::InvalidField;
use serde::{Deserialize, Serialize};

/// Points closer to the camera plane than this (mm, along the optical axis) are not projected.
pub const NEAR_PLANE_MM: f64 = 1.0;

/// A pinhole camera placed in the arm base frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Camera {
    /// Rows: the camera axes x_c, y_c, z_c in base coordinates (an orthonormal, right-handed
    /// matrix mapping base directions to camera directions).
    pub rotation: [[f64; 3]; 3],
    /// Optical centre in the base frame, mm.
    pub position: [f64; 3],
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels.
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
    /// Image width, pixels (even: YUYV packs pixel pairs).
    pub width: u16,
    /// Image height, pixels.
    pub height: u16,
}

impl Default for Camera {
    fn default() -> Self {
        Camera::thesis()
    }
}

impl Camera {
    /// The thesis simulation camera: centre B(350, 700, 0) mm, x_c = +X_B, y_c = +Z_B,
    /// z_c = −Y_B (a base point maps to (p_x − 350, p_z, 700 − p_y)); 640×480, f = 400 px,
    /// c = (320, 240).
    pub fn thesis() -> Camera {
        Camera {
            rotation: [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]],
            position: [350.0, 700.0, 0.0],
            fx: 400.0,
            fy: 400.0,
            cx: 320.0,
            cy: 240.0,
            width: 640,
            height: 480,
        }
    }

    /// Base-frame point → camera-frame point (mm).
    pub fn to_camera(&self, p: [f64; 3]) -> [f64; 3] {
        let d = [
            p[0] - self.position[0],
            p[1] - self.position[1],
            p[2] - self.position[2],
        ];
        let r = &self.rotation;
        [
            r[0][0] * d[0] + r[0][1] * d[1] + r[0][2] * d[2],
            r[1][0] * d[0] + r[1][1] * d[1] + r[1][2] * d[2],
            r[2][0] * d[0] + r[2][1] * d[1] + r[2][2] * d[2],
        ]
    }

    /// Camera-frame point → (u, v, depth), `None` when not in front of the near plane.
    pub fn project_camera(&self, c: [f64; 3]) -> Option<[f64; 3]> {
        if c[2].is_nan() || c[2] <= NEAR_PLANE_MM || !c[0].is_finite() || !c[1].is_finite() {
            return None;
        }
        Some([
            self.fx * c[0] / c[2] + self.cx,
            self.fy * c[1] / c[2] + self.cy,
            c[2],
        ])
    }

    /// Base-frame point (mm) → (u, v, depth mm); `None` when the point is behind the camera
    /// (closer than [`NEAR_PLANE_MM`] along the optical axis) or not finite. The point may still be outside
    /// the image: see [`Camera::in_frame`].
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        self.project_camera(self.to_camera(p))
    }

    /// True when (u, v) lies on the image (pixel centres 0..width−1, 0..height−1, with half a
    /// pixel of border: the area covered by the pixels).
    pub fn in_frame(&self, u: f64, v: f64) -> bool {
        u >= -0.5
            && v >= -0.5
            && u < f64::from(self.width) - 0.5
            && v < f64::from(self.height) - 0.5
    }

    /// The camera's optical axis (z_c) in base coordinates.
    pub fn optical_axis(&self) -> [f64; 3] {
        self.rotation[2]
    }

    /// Checks that the camera is usable: finite positive focal lengths, finite principal
    /// point and position, a non-zero even width and non-zero height, and an orthonormal
    /// right-handed rotation (tolerance 1e-6).
    pub fn validate(&self) -> Result<(), InvalidField> {
        let err = |field: &'static str, problem: String| Err(InvalidField { field, problem });
        for (field, value) in [("fx", self.fx), ("fy", self.fy)] {
            if !(value.is_finite() && value > 0.0) {
                return err(field, format!("must be a finite number > 0, got {value}"));
            }
        }
        for (field, value) in [("cx", self.cx), ("cy", self.cy)] {
            if !value.is_finite() {
                return err(field, format!("must be finite, got {value}"));
            }
        }
        if self.position.iter().any(|x| !x.is_finite()) {
            return err(
                "position",
                format!("must be finite, got {:?}", self.position),
            );
        }
        if self.width == 0 || self.width % 2 != 0 {
            return err(
                "width",
                format!(
                    "must be even and > 0 (YUYV pairs pixels), got {}",
                    self.width
                ),
            );
        }
        if self.height == 0 {
            return err("height", "must be > 0".to_string());
        }
        let r = &self.rotation;
        for i in 0..3 {
            for k in 0..3 {
                let dot: f64 = (0..3).map(|m| r[i][m] * r[k][m]).sum();
                let want = if i == k { 1.0 } else { 0.0 };
                if dot.is_nan() || (dot - want).abs() > 1e-6 {
                    return err(
                        "rotation",
                        format!("rows must be orthonormal (row {i} · row {k} = {dot}), got {r:?}"),
                    );
                }
            }
        }
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        if det < 0.0 {
            return err(
                "rotation",
                format!("must be right-handed (determinant +1), got determinant {det}"),
            );
        }
        Ok(())
    }
}

/// Where a camera looks from and at, with its focal length: what a lab measures when it moves
/// its camera (and what `servo-tools eval --cameras` draws).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LookAt {
    /// Optical centre in the base frame, mm.
    pub position: [f64; 3],
    /// The point on the optical axis, mm (the image centre sees it).
    pub target: [f64; 3],
    /// Focal length (fx = fy), pixels.
    pub focal_px: f64,
}

impl Camera {
    /// The camera at `look.position` looking at `look.target`, 640×480 with the principal
    /// point at the centre, its image rows level (x_c horizontal) and, as the thesis pose,
    /// y_c pointing up (v grows with Z_B). Refuses, naming the field: a non-finite number, a
    /// focal length ≤ 0, a target closer than 1 mm to the position, or a vertical optical axis
    /// (no level image row exists; within 0.1° of vertical).
    pub fn looking_at(look: &LookAt) -> Result<Camera, InvalidField> {
        let err = |field: &'static str, problem: String| Err(InvalidField { field, problem });
        if look.position.iter().any(|v| !v.is_finite()) {
            return err(
                "position",
                format!("must be finite, got {:?}", look.position),
            );
        }
        if look.target.iter().any(|v| !v.is_finite()) {
            return err("target", format!("must be finite, got {:?}", look.target));
        }
        if !(look.focal_px.is_finite() && look.focal_px > 0.0) {
            return err(
                "focal_px",
                format!("must be a finite number > 0, got {}", look.focal_px),
            );
        }
        let d = [0, 1, 2].map(|i| look.target[i] - look.position[i]);
        let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let n = norm(d);
        if n < 1.0 {
            return err(
                "target",
                format!("is {n:.3} mm from the position: no viewing direction"),
            );
        }
        let z = d.map(|v| v / n);
        // x_c = Z_B × z_c (level), y_c = z_c × x_c (up).
        let x = [-z[1], z[0], 0.0];
        let nx = norm(x);
        if nx < (0.1f64).to_radians().sin() {
            return err(
                "target",
                "is straight above or below the position: a vertical optical axis has no \
                 level image row"
                    .to_string(),
            );
        }
        let x = x.map(|v| v / nx);
        let y = [
            z[1] * x[2] - z[2] * x[1],
            z[2] * x[0] - z[0] * x[2],
            z[0] * x[1] - z[1] * x[0],
        ];
        let cam = Camera {
            rotation: [x, y, z],
            position: look.position,
            fx: look.focal_px,
            fy: look.focal_px,
            ..Camera::thesis()
        };
        cam.validate()?;
        Ok(cam)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::kinematics::{tool_point, START_POSE};

    fn assert_inside(cam: &Camera, p: [f64; 3]) -> [f64; 3] {
        let q = cam.project(p).expect("point in front of the camera");
        assert!(
            cam.in_frame(q[0], q[1]),
            "{p:?} projects to {q:?}, outside the frame"
        );
        q
    }

    #[test]
    fn thesis_pose_maps_base_points_as_the_digest_says() {
        let cam = Camera::thesis();
        let c = cam.to_camera([400.0, 100.0, -50.0]);
        assert_eq!(c, [50.0, -50.0, 600.0]);
        assert!(cam.validate().is_ok());
    }

    #[test]
    fn start_pose_tool_point_is_in_the_frame() {
        let cam = Camera::thesis();
        let q = assert_inside(&cam, tool_point(&START_POSE));
        // (657.01, 0, 340.20) → camera (307.01, 340.20, 700).
        assert!((q[0] - (400.0 * 307.01 / 700.0 + 320.0)).abs() < 0.05);
        assert!((q[1] - (400.0 * 340.20 / 700.0 + 240.0)).abs() < 0.05);
        assert!((q[2] - 700.0).abs() < 1e-9);
    }

    #[test]
    fn both_thesis_cube_centres_are_in_the_frame() {
        let cam = Camera::thesis();
        let a = assert_inside(&cam, [390.0, 0.0, -126.0]);
        let b = assert_inside(&cam, [500.0, 0.0, -126.0]);
        assert!((a[0] - (320.0 + 400.0 * 40.0 / 700.0)).abs() < 1e-9);
        assert!((b[0] - (320.0 + 400.0 * 150.0 / 700.0)).abs() < 1e-9);
        assert!((a[1] - (240.0 - 400.0 * 126.0 / 700.0)).abs() < 1e-9);
        assert!(
            b[0] > a[0],
            "a cube further along +X_B appears further right"
        );
    }

    #[test]
    fn points_behind_the_camera_are_not_projected() {
        let cam = Camera::thesis();
        assert_eq!(cam.project([350.0, 800.0, 0.0]), None);
        assert_eq!(cam.project([350.0, 700.0, 0.0]), None);
        assert_eq!(cam.project([f64::NAN, 0.0, 0.0]), None);
        assert_eq!(cam.project([0.0, f64::NAN, 0.0]), None);
    }

    #[test]
    fn apparent_size_shrinks_with_depth() {
        let cam = Camera::thesis();
        let near = cam.project([400.0, 100.0, 0.0]).unwrap();
        let far = cam.project([400.0, -100.0, 0.0]).unwrap();
        assert!((near[0] - cam.cx) > (far[0] - cam.cx));
    }

    #[test]
    fn validate_names_the_bad_field() {
        let mut cam = Camera::thesis();
        cam.fx = -1.0;
        assert_eq!(cam.validate().unwrap_err().field, "fx");
        let mut cam = Camera::thesis();
        cam.width = 641;
        assert_eq!(cam.validate().unwrap_err().field, "width");
        let mut cam = Camera::thesis();
        cam.rotation[0] = [2.0, 0.0, 0.0];
        assert_eq!(cam.validate().unwrap_err().field, "rotation");
        let mut cam = Camera::thesis();
        cam.rotation[0] = [-1.0, 0.0, 0.0];
        assert!(cam.validate().unwrap_err().problem.contains("right-handed"));
    }
    #[test]
    fn looking_at_rebuilds_the_thesis_pose_and_refuses_degenerate_views() {
        let look = LookAt {
            position: [350.0, 700.0, 0.0],
            target: [350.0, 0.0, 0.0],
            focal_px: 400.0,
        };
        let cam = Camera::looking_at(&look).unwrap();
        for (r, t) in cam
            .rotation
            .iter()
            .flatten()
            .zip(Camera::thesis().rotation.iter().flatten())
        {
            assert!((r - t).abs() < 1e-12, "{:?}", cam.rotation);
        }
        // The target projects to the principal point.
        let q = cam.project([350.0, 0.0, 0.0]).unwrap();
        assert!((q[0] - 320.0).abs() < 1e-9 && (q[1] - 240.0).abs() < 1e-9);
        let tilted = Camera::looking_at(&LookAt {
            position: [100.0, 800.0, 300.0],
            target: [420.0, 10.0, -120.0],
            ..look
        })
        .unwrap();
        assert!(tilted.validate().is_ok());
        let q = tilted.project([420.0, 10.0, -120.0]).unwrap();
        assert!((q[0] - 320.0).abs() < 1e-9 && (q[1] - 240.0).abs() < 1e-9);
        let field = |l: LookAt| Camera::looking_at(&l).unwrap_err().field;
        assert_eq!(
            field(LookAt {
                target: look.position,
                ..look
            }),
            "target"
        );
        assert_eq!(
            field(LookAt {
                target: [350.0, 700.0, -500.0],
                ..look
            }),
            "target"
        );
        assert_eq!(
            field(LookAt {
                focal_px: 0.0,
                ..look
            }),
            "focal_px"
        );
        assert_eq!(
            field(LookAt {
                focal_px: f64::NAN,
                ..look
            }),
            "focal_px"
        );
        assert_eq!(
            field(LookAt {
                position: [f64::INFINITY, 0.0, 0.0],
                ..look
            }),
            "position"
        );
    }
}
