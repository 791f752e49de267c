//! What of a marker is hidden behind the other things in the scene (gripper mounting only).
//!
//! Owns: the expected blob with occlusion counted: the marker's clipped outline less the parts
//! the cube, the effector disc and the gripper's parts cover where they are nearer to the
//! camera, by inclusion–exclusion over their convex silhouettes (area and first moments are
//! additive), and the ray casts that decide "nearer" (at the centroid of each overlap).
//! Never: draws, allocates, or counts an occluder that is behind the marker.

use super::{area_centroid, clip_convex, ExpectedBlob, Polygon, Scene, SceneMarker};
use crate::sim::kinematics::ToolPose;
use crate::sim::scene::PlacedDisc;
use crate::sim::solid::Obb;
use heapless::Vec as FixedVec;

/// Most occluders of one marker: the cube or the effector disc, the other of them, three
/// gripper parts.
const MAX_OCCLUDERS: usize = 5;

/// Something that can be in front of a marker.
#[derive(Clone, Copy, Debug)]
enum Solid {
    Box(Obb),
    Disc(PlacedDisc),
}

impl Solid {
    fn ray_hit(&self, origin: [f64; 3], dir: [f64; 3]) -> Option<f64> {
        match self {
            Solid::Box(b) => b.ray_entry(origin, dir),
            Solid::Disc(d) => d.ray_hit(origin, dir),
        }
    }
}

impl Scene {
    /// The ray from the optical centre through pixel (u, v), base frame (not unit).
    fn pixel_ray(&self, u: f64, v: f64) -> [f64; 3] {
        let c = &self.camera;
        let d = [(u - c.cx) / c.fx, (v - c.cy) / c.fy, 1.0];
        let r = &c.rotation;
        [0, 1, 2].map(|i| r[0][i] * d[0] + r[1][i] * d[1] + r[2][i] * d[2])
    }

    fn fixed_disc(&self) -> PlacedDisc {
        let f = &self.config.fixed_mark;
        PlacedDisc {
            centre: f.centre,
            a: [1.0, 0.0, 0.0],
            b: [0.0, 1.0, 0.0],
            normal: [0.0, 0.0, 1.0],
            radius: f.radius,
        }
    }

    fn silhouette(&self, s: &Solid) -> Option<Polygon> {
        match s {
            Solid::Box(b) => self.box_silhouette(b),
            Solid::Disc(d) => self.disc_outline(d.centre, d.a, d.b, d.radius),
        }
    }

    /// The marker's visible blob within `clipped` (its outline clipped to the image).
    pub(super) fn visible_blob(
        &self,
        marker: SceneMarker,
        pose: &ToolPose,
        clipped: &Polygon,
    ) -> Option<ExpectedBlob> {
        let (area0, u0, v0) = area_centroid(clipped)?;
        let effector = self.effector_disc(pose).map(Solid::Disc);
        let target = match marker {
            SceneMarker::Effector => effector?,
            SceneMarker::Object => Solid::Box(self.cube()),
            SceneMarker::Fixed => Solid::Disc(self.fixed_disc()),
        };
        let mut candidates: FixedVec<Solid, MAX_OCCLUDERS> = FixedVec::new();
        if marker != SceneMarker::Object {
            let _ = candidates.push(Solid::Box(self.cube()));
        }
        if marker != SceneMarker::Effector {
            if let Some(e) = effector {
                let _ = candidates.push(e);
            }
        }
        if self.gripper_drawn() {
            for (_, part) in self.config.gripper.parts(pose) {
                let _ = candidates.push(Solid::Box(part));
            }
        }
        let eye = self.camera.position;
        let mut silhouettes: FixedVec<Polygon, MAX_OCCLUDERS> = FixedVec::new();
        for c in &candidates {
            let Some(sil) = self.silhouette(c) else {
                continue;
            };
            let overlap = clip_convex(clipped, &sil);
            let Some((_, u, v)) = area_centroid(&overlap) else {
                continue;
            };
            let ray = self.pixel_ray(u, v);
            let nearer = match (c.ray_hit(eye, ray), target.ray_hit(eye, ray)) {
                (Some(tc), Some(tt)) => tc < tt,
                // The marker's own surface is missed at the overlap's centroid only at its
                // rim; the occluder decides.
                (Some(_), None) => true,
                _ => false,
            };
            if nearer {
                let _ = silhouettes.push(sil);
            }
        }
        // Inclusion–exclusion: hidden = Σ over non-empty subsets S of (−1)^{|S|+1}·(P ∩ ⋂S).
        let n = silhouettes.len();
        let (mut area, mut mu, mut mv) = (area0, area0 * u0, area0 * v0);
        for subset in 1u32..(1 << n) {
            let mut part = clipped.clone();
            for (k, sil) in silhouettes.iter().enumerate() {
                if subset & (1 << k) != 0 {
                    part = clip_convex(&part, sil);
                }
            }
            let Some((a, u, v)) = area_centroid(&part) else {
                continue;
            };
            let sign = if subset.count_ones() % 2 == 1 {
                -1.0
            } else {
                1.0
            };
            area += sign * a;
            mu += sign * a * u;
            mv += sign * a * v;
        }
        if area.is_nan() || area <= 1e-6 {
            return None;
        }
        Some(ExpectedBlob {
            u: mu / area,
            v: mv / area,
            area,
        })
    }
}
