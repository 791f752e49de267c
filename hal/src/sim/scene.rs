//! The simulated scene: what is in front of the camera and where it appears in the image.
//!
//! Owns: the scene description (DESIGN.md §5: green cube on the table, red effector disc,
//! blue fixed mark lying on the table, neutral grey table/background; colours configurable,
//! including the thesis's red/red variant; the table's height, the gripper's size and whether
//! the rig's solids stop the arm: `contacts`), the projection of every object to image
//! polygons with the pinhole camera, the painter's order (far to near) with each shape's depth
//! plane (the renderer's per-pixel depth test), and the analytic blob each marker should make
//! (polygon area and centroid).
//! Never: touches pixels (that is `render`), allocates (polygons are fixed capacity), or
//! panics on a configuration (`validate` names what is wrong).
//!
//! Geometry choices (documented because DESIGN.md leaves them open):
//! - The cube is axis-aligned in the base frame. Its faces that face the camera (back-face
//!   test against the optical centre) are projected as quadrilaterals, each with its own shade
//!   (`face_shade`: faces normal to X, Y, Z). Their union is the cube's silhouette, the convex
//!   hull of the projected corners, which is what [`Scene::expected_blob`] measures.
//! - Discs are regular polygons of [`DISC_VERTICES`] vertices (area 0.16 % below the circle's),
//!   projected vertex by vertex in 3D, so perspective shapes them exactly as it would shape
//!   the polygon. The fixed mark lies flat on the table (normal +Z_B): a thin ellipse.
//! - The effector disc is mounted as `effector.mounting` says (`effector`): `thesis` — in the
//!   plane through the tool point parallel to the image plane (its image is a circle of
//!   radius f·r/Z), drawn over everything with `on_top`; `gripper` — at a pose fixed in the
//!   tool frame, foreshortened as the wrist turns, invisible from behind, and the gripper
//!   (two fingers and a palm, `gripper`) is drawn too. With the gripper mounting every shape
//!   is depth-tested per pixel (its depth plane), so the cube and the gripper hide the disc
//!   where they are in front of it and the gripper hides the cube.
//! - A pixel belongs to a shape when its centre lies inside the projected polygon (pixel
//!   centres at integer (u, v), see `camera`). Expected blobs are clipped to the image. With
//!   the thesis mounting they ignore occlusion between objects (as the rig always did); with
//!   the gripper mounting occlusion is counted (`occlusion`): an occluder hides the part of a
//!   marker it overlaps in the image when it is nearer along the ray through that part's
//!   centroid — exact unless the two pierce each other (a contact).
//! - The table is the background: it is not depth-tested, so with `contacts = false` a
//!   gripper below the table top is still drawn.

use std::format;

use crate::sim::camera::Camera;
use crate::sim::invalid_field::InvalidField;
use crate::sim::kinematics::{tool_pose, ToolPose, START_POSE};
use crate::sim::solid::Obb;
use heapless::Vec as FixedVec;
use serde::{Deserialize, Serialize};

mod effector;
mod gripper;
mod occlusion;
mod polygon;
pub use effector::{EffectorDiscConfig, Mounting, PlacedDisc};
pub use gripper::{ArmPart, GripperConfig};
use polygon::convex_hull;
pub use polygon::{area_centroid, clip_convex, clip_to_rect};

/// Vertices of a disc's outline polygon.
pub const DISC_VERTICES: usize = 64;
/// Capacity of an outline polygon (a disc clipped by the four image borders gains ≤ 4).
pub const MAX_POLYGON_VERTICES: usize = DISC_VERTICES + 8;
/// At most three cube faces face the camera, plus two discs, plus three faces of each of the
/// gripper's three parts.
pub const MAX_SHAPES: usize = 14;

/// An outline in pixel coordinates (u, v), convex, either orientation.
pub type Polygon = FixedVec<[f64; 2], MAX_POLYGON_VERTICES>;

/// The three markers of the scene; the discriminants match the firmware's `Marker` indices.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneMarker {
    /// The red disc on the gripper (at the tool point in the thesis mounting).
    Effector = 0,
    /// The green cube to reach.
    Object = 1,
    /// The fixed mark on the table near the arm base.
    Fixed = 2,
}

/// All markers, in index order.
pub const SCENE_MARKERS: [SceneMarker; 3] = [
    SceneMarker::Effector,
    SceneMarker::Object,
    SceneMarker::Fixed,
];

impl SceneMarker {
    /// The marker's name as written in configuration files.
    pub fn name(self) -> &'static str {
        match self {
            SceneMarker::Effector => "effector",
            SceneMarker::Object => "object",
            SceneMarker::Fixed => "fixed",
        }
    }
}

/// Default colours (sRGB, 8 bit).
pub const GREEN: [u8; 3] = [40, 170, 60];
/// Default effector colour.
pub const RED: [u8; 3] = [200, 40, 40];
/// Default fixed-mark colour.
pub const BLUE: [u8; 3] = [40, 60, 200];
/// Default table/background colour (neutral grey).
pub const GREY: [u8; 3] = [160, 160, 160];

/// The object to reach: an axis-aligned cube.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CubeConfig {
    /// Centre, mm, base frame.
    pub centre: [f64; 3],
    /// Edge length, mm.
    pub size: f64,
    /// Colour (sRGB).
    pub colour: [u8; 3],
    /// Brightness factor of the faces normal to X, Y and Z (0..=1).
    pub face_shade: [f64; 3],
    /// While the gripper is closed (GC), the cube is in it: drawn centred on the tool point,
    /// with the effector marker hidden behind it (the joint-1 babbling of `collect`, which
    /// measures the held object's area at known waist angles).
    pub held_when_gripper_closed: bool,
}

impl Default for CubeConfig {
    fn default() -> Self {
        CubeConfig {
            centre: [390.0, 0.0, -126.0],
            size: 40.0,
            colour: GREEN,
            face_shade: [0.8, 1.0, 0.9],
            held_when_gripper_closed: false,
        }
    }
}

/// The fixed mark: a disc lying flat (normal +Z_B) on the table.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FixedMarkConfig {
    /// Centre, mm, base frame (on the table plane z = −146 by default).
    pub centre: [f64; 3],
    /// Radius, mm.
    pub radius: f64,
    /// Colour (sRGB). Set it to the effector's colour for the thesis's red/red variant.
    pub colour: [u8; 3],
}

impl Default for FixedMarkConfig {
    fn default() -> Self {
        FixedMarkConfig {
            centre: [150.0, 150.0, -146.0],
            radius: 30.0,
            colour: BLUE,
        }
    }
}

/// The whole scene (defaults: DESIGN.md §5).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneConfig {
    /// Table and background colour (sRGB), one neutral grey by default.
    pub background: [u8; 3],
    /// The cube.
    pub object: CubeConfig,
    /// The effector disc.
    pub effector: EffectorDiscConfig,
    /// The fixed mark.
    pub fixed_mark: FixedMarkConfig,
    /// The table top's height, mm, base frame (the cube and the fixed mark rest on it by
    /// default). A solid for the contacts; raise it to make a test arm touch it.
    pub table_z_mm: f64,
    /// The gripper and the forearm's end (solids for the contacts; drawn with the gripper
    /// mounting).
    pub gripper: GripperConfig,
    /// The gripper, the forearm's end, the cube and the table are solids: a motion that would
    /// bring them into contact stops there and the controller answers `ER 1` until `RS`
    /// (`sim::contact`). Off by default (the rig had no collisions).
    pub contacts: bool,
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            background: GREY,
            object: CubeConfig::default(),
            effector: EffectorDiscConfig::default(),
            fixed_mark: FixedMarkConfig::default(),
            table_z_mm: -146.0,
            gripper: GripperConfig::default(),
            contacts: false,
        }
    }
}

impl SceneConfig {
    /// The thesis's own marker colours: the fixed mark is red like the effector (the firmware
    /// then tells them apart by region of interest).
    pub fn thesis_red_red() -> SceneConfig {
        let mut s = SceneConfig::default();
        s.fixed_mark.colour = s.effector.colour;
        s
    }

    /// Checks sizes and positions; the field is named relative to the scene section.
    pub fn validate(&self) -> Result<(), InvalidField> {
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(InvalidField {
                    field,
                    problem: format!("must be a finite number > 0 (mm), got {v}"),
                })
            }
        };
        let finite = |field: &'static str, p: [f64; 3]| {
            if p.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(InvalidField {
                    field,
                    problem: format!("must be finite, got {p:?}"),
                })
            }
        };
        positive("object.size", self.object.size)?;
        finite("object.centre", self.object.centre)?;
        if !self
            .object
            .face_shade
            .iter()
            .all(|s| s.is_finite() && (0.0..=1.0).contains(s))
        {
            return Err(InvalidField {
                field: "object.face_shade",
                problem: format!("each must be in 0..=1, got {:?}", self.object.face_shade),
            });
        }
        self.effector.validate()?;
        positive("fixed_mark.radius", self.fixed_mark.radius)?;
        finite("fixed_mark.centre", self.fixed_mark.centre)?;
        if !(self.table_z_mm.is_finite() && self.table_z_mm.abs() <= 10_000.0) {
            return Err(InvalidField {
                field: "table_z_mm",
                problem: format!("must be finite, within ±10000 mm, got {}", self.table_z_mm),
            });
        }
        self.gripper.validate()?;
        Ok(())
    }
}

/// One filled polygon to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// Which marker it belongs to (`None`: the gripper).
    pub marker: Option<SceneMarker>,
    /// Depth (camera z, mm) used for the painter's order.
    pub depth: f64,
    /// Colour (sRGB) with the face shade applied.
    pub colour: [u8; 3],
    /// Outline in pixel coordinates (not clipped: the rasteriser clips).
    pub outline: Polygon,
    /// The shape's plane as inverse depth over the image: `1/Z = a·u + b·v + c` (`None`: no
    /// depth test, drawn over what is there).
    pub inv_depth: Option<[f64; 3]>,
}

/// The blob a marker should produce, from the projected geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExpectedBlob {
    /// Centroid u, pixels.
    pub u: f64,
    /// Centroid v, pixels.
    pub v: f64,
    /// Area, pixels².
    pub area: f64,
}

/// A scene seen through a camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scene {
    /// The camera.
    pub camera: Camera,
    /// What is in front of it.
    pub config: SceneConfig,
}

/// The unit vectors of the base frame.
const AXES: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn add_scaled(p: [f64; 3], a: [f64; 3], s: f64) -> [f64; 3] {
    [p[0] + a[0] * s, p[1] + a[1] * s, p[2] + a[2] * s]
}

fn shade(colour: [u8; 3], s: f64) -> [u8; 3] {
    // s is validated to 0..=1, so the product stays in 0..=255.
    colour.map(|c| (f64::from(c) * s).round() as u8)
}

/// A tool frame at `tool_point` turned as at the thesis start pose (for callers that only
/// have a tool point: with the thesis mounting only the point matters).
pub fn pose_at(tool_point: [f64; 3]) -> ToolPose {
    ToolPose {
        position: tool_point,
        rotation: tool_pose(&START_POSE).rotation,
    }
}

impl Scene {
    /// A scene through a camera; both are validated.
    pub fn new(camera: Camera, config: SceneConfig) -> Result<Scene, InvalidField> {
        camera.validate()?;
        config.validate()?;
        Ok(Scene { camera, config })
    }

    /// True when shapes are depth-tested per pixel (the gripper mounting).
    pub fn depth_tested(&self) -> bool {
        self.config.effector.mounting == Mounting::Gripper
    }

    /// True when the gripper is drawn.
    pub fn gripper_drawn(&self) -> bool {
        self.depth_tested() && self.config.gripper.visible
    }

    /// The inverse-depth plane over the image of the plane through `point` with `normal`
    /// (base frame); `None` when the plane passes through the optical centre.
    fn inv_depth_plane(&self, point: [f64; 3], normal: [f64; 3]) -> Option<[f64; 3]> {
        let r = &self.camera.rotation;
        let m = [0, 1, 2].map(|k| r[k][0] * normal[0] + r[k][1] * normal[1] + r[k][2] * normal[2]);
        let q = self.camera.to_camera(point);
        let d = m[0] * q[0] + m[1] * q[1] + m[2] * q[2];
        if d.is_nan() || d.abs() <= 1e-9 {
            return None;
        }
        let (fx, fy, cx, cy) = (
            self.camera.fx,
            self.camera.fy,
            self.camera.cx,
            self.camera.cy,
        );
        Some([
            m[0] / (fx * d),
            m[1] / (fy * d),
            (m[2] - m[0] * cx / fx - m[1] * cy / fy) / d,
        ])
    }

    /// Projects a disc (centre, two orthonormal in-plane axes, radius) to a polygon.
    fn disc_outline(&self, centre: [f64; 3], a: [f64; 3], b: [f64; 3], r: f64) -> Option<Polygon> {
        let mut out = Polygon::new();
        for k in 0..DISC_VERTICES {
            let angle = core::f64::consts::TAU * (k as f64) / (DISC_VERTICES as f64);
            let (s, c) = libm::sincos(angle);
            let p = add_scaled(add_scaled(centre, a, r * c), b, r * s);
            let q = self.camera.project(p)?;
            out.push([q[0], q[1]]).ok()?;
        }
        Some(out)
    }

    /// The effector disc for the tool pose (`None`: seen from behind).
    pub fn effector_disc(&self, pose: &ToolPose) -> Option<PlacedDisc> {
        self.config.effector.placed(pose, &self.camera)
    }

    fn effector_outline(&self, pose: &ToolPose) -> Option<Polygon> {
        let d = self.effector_disc(pose)?;
        self.disc_outline(d.centre, d.a, d.b, d.radius)
    }

    fn fixed_outline(&self) -> Option<Polygon> {
        let f = &self.config.fixed_mark;
        self.disc_outline(f.centre, AXES[0], AXES[1], f.radius)
    }

    /// The cube as a solid.
    pub fn cube(&self) -> Obb {
        Obb::cube(self.config.object.centre, self.config.object.size)
    }

    /// The faces of `b` that face the camera: (axis index, face centre, outward normal,
    /// outline).
    fn box_faces(&self, b: &Obb) -> FixedVec<(usize, [f64; 3], [f64; 3], Polygon), 3> {
        let eye = self.camera.position;
        let mut faces = FixedVec::new();
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let normal = b.axes[axis].map(|x| x * sign);
                let centre = add_scaled(b.centre, normal, b.half[axis]);
                // Back-face test: the eye must be on the outer side of the face's plane.
                let outside: f64 = (0..3).map(|k| (eye[k] - centre[k]) * normal[k]).sum();
                if outside <= 0.0 {
                    continue;
                }
                let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
                let (a, c) = (b.axes[i], b.axes[j]);
                let mut outline = Polygon::new();
                let mut ok = true;
                for (sa, sb) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                    let p = add_scaled(add_scaled(centre, a, sa * b.half[i]), c, sb * b.half[j]);
                    match self.camera.project(p) {
                        Some(q) => {
                            // Capacity 72 > 4: cannot fail.
                            let _ = outline.push([q[0], q[1]]);
                        }
                        None => ok = false,
                    }
                }
                if ok {
                    let _ = faces.push((axis, centre, normal, outline));
                }
            }
        }
        faces
    }

    /// The silhouette of a box: the convex hull of its projected corners (`None` when a corner
    /// is behind the camera).
    fn box_silhouette(&self, b: &Obb) -> Option<Polygon> {
        let mut corners: FixedVec<[f64; 2], 8> = FixedVec::new();
        for k in 0..8 {
            let q = self.camera.project(b.corner(k))?;
            let _ = corners.push([q[0], q[1]]);
        }
        Some(convex_hull(&mut corners))
    }

    /// The shapes to draw for the tool point `tool_point` (tool frame as at the start pose:
    /// [`pose_at`]); see [`Scene::shapes_at`].
    pub fn shapes(
        &self,
        tool_point: [f64; 3],
        hidden: [bool; 3],
        out: &mut FixedVec<Shape, MAX_SHAPES>,
    ) {
        self.shapes_at(&pose_at(tool_point), hidden, out)
    }

    /// The shapes to draw for this tool pose, far to near (painter's order), leaving out the
    /// markers flagged in `hidden` (indexed by `SceneMarker as usize`) and anything behind the
    /// camera. With the gripper mounting the gripper's faces are among them.
    pub fn shapes_at(
        &self,
        pose: &ToolPose,
        hidden: [bool; 3],
        out: &mut FixedVec<Shape, MAX_SHAPES>,
    ) {
        out.clear();
        let depth = |p: [f64; 3]| self.camera.to_camera(p)[2];
        if !hidden[SceneMarker::Object as usize] {
            for (axis, centre, normal, outline) in self.box_faces(&self.cube()) {
                let colour = shade(
                    self.config.object.colour,
                    self.config.object.face_shade[axis],
                );
                let _ = out.push(Shape {
                    marker: Some(SceneMarker::Object),
                    depth: depth(centre),
                    colour,
                    outline,
                    inv_depth: self.inv_depth_plane(centre, normal),
                });
            }
        }
        if self.gripper_drawn() {
            for (_, part) in self.config.gripper.parts(pose) {
                for (_, centre, normal, outline) in self.box_faces(&part) {
                    let _ = out.push(Shape {
                        marker: None,
                        depth: depth(centre),
                        colour: self.config.gripper.colour,
                        outline,
                        inv_depth: self.inv_depth_plane(centre, normal),
                    });
                }
            }
        }
        if !hidden[SceneMarker::Effector as usize] {
            if let Some(d) = self.effector_disc(pose) {
                if let Some(outline) = self.disc_outline(d.centre, d.a, d.b, d.radius) {
                    let on_top = self.config.effector.mounting == Mounting::Thesis
                        && self.config.effector.on_top;
                    let _ = out.push(Shape {
                        marker: Some(SceneMarker::Effector),
                        // Painter's order is far to near: −∞ is drawn last, over everything.
                        depth: if on_top {
                            f64::NEG_INFINITY
                        } else {
                            depth(d.centre)
                        },
                        colour: self.config.effector.colour,
                        outline,
                        inv_depth: if on_top {
                            None
                        } else {
                            self.inv_depth_plane(d.centre, d.normal)
                        },
                    });
                }
            }
        }
        if !hidden[SceneMarker::Fixed as usize] {
            if let Some(outline) = self.fixed_outline() {
                let f = &self.config.fixed_mark;
                let _ = out.push(Shape {
                    marker: Some(SceneMarker::Fixed),
                    depth: depth(f.centre),
                    colour: f.colour,
                    outline,
                    inv_depth: self.inv_depth_plane(f.centre, AXES[2]),
                });
            }
        }
        out.sort_unstable_by(|a, b| b.depth.total_cmp(&a.depth));
    }

    /// [`Scene::outline_at`] for a tool point ([`pose_at`]).
    pub fn outline(&self, marker: SceneMarker, tool_point: [f64; 3]) -> Option<Polygon> {
        self.outline_at(marker, &pose_at(tool_point))
    }

    /// The marker's whole outline in the image (the cube: its silhouette), not clipped and
    /// not occluded; `None` when part of it is behind the camera (or the effector disc is seen
    /// from behind).
    pub fn outline_at(&self, marker: SceneMarker, pose: &ToolPose) -> Option<Polygon> {
        match marker {
            SceneMarker::Effector => self.effector_outline(pose),
            SceneMarker::Fixed => self.fixed_outline(),
            SceneMarker::Object => self.box_silhouette(&self.cube()),
        }
    }

    /// [`Scene::expected_blob_at`] for a tool point ([`pose_at`]).
    pub fn expected_blob(&self, marker: SceneMarker, tool_point: [f64; 3]) -> Option<ExpectedBlob> {
        self.expected_blob_at(marker, &pose_at(tool_point))
    }

    /// The blob the marker should make in the image: area and centroid of its projected
    /// outline clipped to the image, less what is hidden in front of it with the gripper
    /// mounting (module doc). `None` when it is behind the camera, seen from behind, entirely
    /// outside the image or entirely hidden.
    pub fn expected_blob_at(&self, marker: SceneMarker, pose: &ToolPose) -> Option<ExpectedBlob> {
        let outline = self.outline_at(marker, pose)?;
        let w = f64::from(self.camera.width);
        let h = f64::from(self.camera.height);
        let clipped = clip_to_rect(&outline, [-0.5, -0.5], [w - 0.5, h - 0.5]);
        if self.depth_tested() {
            return self.visible_blob(marker, pose, &clipped);
        }
        let (area, u, v) = area_centroid(&clipped)?;
        Some(ExpectedBlob { u, v, area })
    }
}

#[cfg(test)]
mod tests;
