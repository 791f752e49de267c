//! Convex solids of the simulated world: oriented boxes and spheres, in the arm base frame.
//!
//! Owns: [`Obb`] (an oriented box: centre, axes, half extents) and [`Sphere`], and the
//! geometric questions the rig asks of them: where a ray enters one (the renderer's and the
//! expected blobs' depth order), whether two overlap (the contacts: separating-axis test for
//! box against box, closest point for box against sphere), and their lowest point (contact
//! with the table plane).
//! Never: knows what a solid stands for (cube, finger, wrist: that is `scene` and `contact`),
//! allocates, or panics (non-finite input gives `false` / `None`).

/// An oriented box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obb {
    /// Centre, mm, base frame.
    pub centre: [f64; 3],
    /// The box's three axes in the base frame (unit, orthogonal): `axes[k]` is axis k.
    pub axes: [[f64; 3]; 3],
    /// Half extent along each axis, mm (≥ 0).
    pub half: [f64; 3],
}

/// A sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre, mm, base frame.
    pub centre: [f64; 3],
    /// Radius, mm.
    pub radius: f64,
}

/// Dot product.
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cross product.
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `a − b`.
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `p + s·a`.
pub fn add_scaled(p: [f64; 3], a: [f64; 3], s: f64) -> [f64; 3] {
    [p[0] + a[0] * s, p[1] + a[1] * s, p[2] + a[2] * s]
}

/// `a / |a|`; `None` for a (nearly) zero or non-finite vector.
pub fn normalized(a: [f64; 3]) -> Option<[f64; 3]> {
    let n = libm::sqrt(dot(a, a));
    if n.is_finite() && n > 1e-12 {
        Some([a[0] / n, a[1] / n, a[2] / n])
    } else {
        None
    }
}

impl Obb {
    /// An axis-aligned cube.
    pub fn cube(centre: [f64; 3], size: f64) -> Obb {
        let h = size / 2.0;
        Obb {
            centre,
            axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            half: [h; 3],
        }
    }

    /// The box spanning `lo..hi` in a frame at `origin` whose axes are the columns of
    /// `rotation` (the tool frame of `kinematics::ToolPose`).
    pub fn in_frame(origin: [f64; 3], rotation: &[[f64; 3]; 3], lo: [f64; 3], hi: [f64; 3]) -> Obb {
        let axes = [0, 1, 2].map(|k| [rotation[0][k], rotation[1][k], rotation[2][k]]);
        let mut centre = origin;
        for k in 0..3 {
            centre = add_scaled(centre, axes[k], (lo[k] + hi[k]) / 2.0);
        }
        Obb {
            centre,
            axes,
            half: [0, 1, 2].map(|k| (hi[k] - lo[k]).abs() / 2.0),
        }
    }

    /// Corner `k` (0..8): bit j of `k` picks the sign along axis j.
    pub fn corner(&self, k: usize) -> [f64; 3] {
        let mut p = self.centre;
        for j in 0..3 {
            let s = if k & (1 << j) == 0 { -1.0 } else { 1.0 };
            p = add_scaled(p, self.axes[j], s * self.half[j]);
        }
        p
    }

    /// The lowest base-frame z of the box.
    pub fn lowest_z(&self) -> f64 {
        self.centre[2]
            - (0..3)
                .map(|j| self.half[j] * self.axes[j][2].abs())
                .sum::<f64>()
    }

    /// The ray parameter t ≥ 0 at which `origin + t·dir` enters the box (0 when the origin is
    /// inside), `None` when it misses.
    pub fn ray_entry(&self, origin: [f64; 3], dir: [f64; 3]) -> Option<f64> {
        let d = sub(origin, self.centre);
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for j in 0..3 {
            let o = dot(d, self.axes[j]);
            let v = dot(dir, self.axes[j]);
            let h = self.half[j];
            if v.abs() < 1e-15 {
                if o.abs() > h {
                    return None;
                }
                continue;
            }
            let (a, b) = ((-h - o) / v, (h - o) / v);
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            t0 = t0.max(a);
            t1 = t1.min(b);
            if t0.is_nan() || t1.is_nan() || t0 > t1 {
                return None;
            }
        }
        Some(t0)
    }

    /// True when the two boxes overlap (separating-axis test; touching counts).
    pub fn overlaps(&self, other: &Obb) -> bool {
        let d = sub(other.centre, self.centre);
        let radius = |b: &Obb, axis: [f64; 3]| -> f64 {
            (0..3).map(|j| b.half[j] * dot(b.axes[j], axis).abs()).sum()
        };
        let separated = |axis: [f64; 3]| -> bool {
            let n = dot(axis, axis);
            if n.is_nan() || n <= 1e-18 {
                // Parallel edges give a zero cross product: not a separating axis.
                return false;
            }
            dot(d, axis).abs() > radius(self, axis) + radius(other, axis) + 1e-9 * n.sqrt()
        };
        for a in self.axes.iter().chain(other.axes.iter()) {
            if separated(*a) {
                return false;
            }
        }
        for a in &self.axes {
            for b in &other.axes {
                if separated(cross(*a, *b)) {
                    return false;
                }
            }
        }
        d.iter().all(|x| x.is_finite())
    }

    /// The point of the box nearest to `p`.
    pub fn closest_point(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.centre);
        let mut q = self.centre;
        for j in 0..3 {
            let s = dot(d, self.axes[j]).clamp(-self.half[j], self.half[j]);
            q = add_scaled(q, self.axes[j], s);
        }
        q
    }

    /// True when the sphere touches or enters the box.
    pub fn touches_sphere(&self, s: &Sphere) -> bool {
        let q = sub(self.closest_point(s.centre), s.centre);
        dot(q, q) <= s.radius * s.radius
    }
}

impl Sphere {
    /// The ray parameter t ≥ 0 at which `origin + t·dir` (`dir` unit) enters the sphere,
    /// `None` when it misses.
    pub fn ray_entry(&self, origin: [f64; 3], dir: [f64; 3]) -> Option<f64> {
        let oc = sub(origin, self.centre);
        let b = dot(oc, dir);
        let c = dot(oc, oc) - self.radius * self.radius;
        let disc = b * b - c;
        if disc.is_nan() || disc < 0.0 {
            return None;
        }
        let t = -b - libm::sqrt(disc);
        let t_far = -b + libm::sqrt(disc);
        if t_far < 0.0 {
            None
        } else {
            Some(t.max(0.0))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_overlap_unless_an_axis_separates_them() {
        let a = Obb::cube([0.0; 3], 2.0);
        assert!(a.overlaps(&Obb::cube([1.9, 0.0, 0.0], 2.0)));
        assert!(!a.overlaps(&Obb::cube([2.1, 0.0, 0.0], 2.0)));
        // A cube turned 45° about z reaches √2 along x: overlaps at 2.3, not at 2.5.
        let s = core::f64::consts::FRAC_1_SQRT_2;
        let turned = |x: f64| Obb {
            centre: [x, 0.0, 0.0],
            axes: [[s, s, 0.0], [-s, s, 0.0], [0.0, 0.0, 1.0]],
            half: [1.0; 3],
        };
        assert!(a.overlaps(&turned(2.3)));
        assert!(!a.overlaps(&turned(2.5)));
        // A small tilted box beside the cube's edge.
        let tilted = Obb {
            centre: [1.9, 1.9, 0.0],
            axes: [[s, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, s]],
            half: [0.5, 0.5, 0.5],
        };
        assert!(!a.overlaps(&tilted));
    }

    #[test]
    fn rays_enter_boxes_and_spheres_at_their_near_surface() {
        let b = Obb::cube([0.0, 0.0, 10.0], 2.0);
        assert_eq!(b.ray_entry([0.0; 3], [0.0, 0.0, 1.0]), Some(9.0));
        assert_eq!(b.ray_entry([5.0, 0.0, 0.0], [0.0, 0.0, 1.0]), None);
        assert_eq!(b.ray_entry([0.0, 0.0, 10.0], [0.0, 0.0, 1.0]), Some(0.0));
        let s = Sphere {
            centre: [0.0, 0.0, 10.0],
            radius: 3.0,
        };
        assert_eq!(s.ray_entry([0.0; 3], [0.0, 0.0, 1.0]), Some(7.0));
        assert_eq!(s.ray_entry([0.0, 4.0, 0.0], [0.0, 0.0, 1.0]), None);
        assert_eq!(s.ray_entry([0.0, 0.0, 20.0], [0.0, 0.0, 1.0]), None);
    }

    #[test]
    fn lowest_point_and_sphere_contact() {
        let s = core::f64::consts::FRAC_1_SQRT_2;
        let b = Obb {
            centre: [0.0, 0.0, 10.0],
            axes: [[s, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, s]],
            half: [1.0, 1.0, 1.0],
        };
        assert!((b.lowest_z() - (10.0 - 2.0 * s)).abs() < 1e-12);
        let lowest = (0..8).map(|k| b.corner(k)[2]).fold(f64::MAX, f64::min);
        assert!((b.lowest_z() - lowest).abs() < 1e-12);
        let ball = |x: f64| Sphere {
            centre: [x, 0.0, 10.0],
            radius: 1.0,
        };
        assert!(b.touches_sphere(&ball(2.0 * s + 0.9)));
        assert!(!b.touches_sphere(&ball(2.0 * s + 1.1)));
    }
}
