//! Convex polygons in the image: area and centroid, convex hull, clipping (to the image
//! rectangle, and to another convex polygon).
//!
//! Owns: the 2D polygon arithmetic the scene's projections need, on fixed-capacity outlines.
//! Never: allocates or panics (a degenerate polygon has no area: `None`).

use super::{Polygon, MAX_POLYGON_VERTICES};
use heapless::Vec as FixedVec;

/// Area and centroid (u, v) of a simple polygon; `None` when degenerate (area ≈ 0).
pub fn area_centroid(poly: &[[f64; 2]]) -> Option<(f64, f64, f64)> {
    let n = poly.len();
    if n < 3 {
        return None;
    }
    let (mut a2, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let [x0, y0] = poly[i];
        let [x1, y1] = poly[(i + 1) % n];
        let cross = x0 * y1 - x1 * y0;
        a2 += cross;
        cx += (x0 + x1) * cross;
        cy += (y0 + y1) * cross;
    }
    if a2.is_nan() || a2.abs() <= 1e-12 {
        return None;
    }
    Some(((a2 / 2.0).abs(), cx / (3.0 * a2), cy / (3.0 * a2)))
}

/// Convex hull (Andrew's monotone chain) of at most `N` points.
pub fn convex_hull<const N: usize>(pts: &mut FixedVec<[f64; 2], N>) -> Polygon {
    pts.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull = Polygon::new();
    for &p in pts.iter() {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        let _ = hull.push(p);
    }
    let lower_len = hull.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while hull.len() >= lower_len && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
        {
            hull.pop();
        }
        let _ = hull.push(p);
    }
    // The last point pushed is the first point again.
    hull.pop();
    hull
}

/// Sutherland–Hodgman clipping of a convex polygon to the rectangle [lo, hi].
pub fn clip_to_rect(poly: &[[f64; 2]], lo: [f64; 2], hi: [f64; 2]) -> Polygon {
    let mut cur = Polygon::new();
    for &p in poly.iter().take(MAX_POLYGON_VERTICES) {
        let _ = cur.push(p);
    }
    // (axis, bound, keep when coordinate >= bound?)
    for (axis, bound, keep_above) in [
        (0, lo[0], true),
        (0, hi[0], false),
        (1, lo[1], true),
        (1, hi[1], false),
    ] {
        let inside = |p: [f64; 2]| {
            if keep_above {
                p[axis] >= bound
            } else {
                p[axis] <= bound
            }
        };
        let mut next = Polygon::new();
        let n = cur.len();
        for i in 0..n {
            let a = cur[i];
            let b = cur[(i + 1) % n];
            let (ia, ib) = (inside(a), inside(b));
            if ia {
                let _ = next.push(a);
            }
            if ia != ib {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                let _ = next.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        cur = next;
    }
    cur
}

/// The part of convex polygon `poly` inside convex polygon `clip` (either orientation;
/// Sutherland–Hodgman against each edge of `clip`). Empty when they do not overlap.
pub fn clip_convex(poly: &[[f64; 2]], clip: &[[f64; 2]]) -> Polygon {
    let mut cur = Polygon::new();
    for &p in poly.iter().take(MAX_POLYGON_VERTICES) {
        let _ = cur.push(p);
    }
    let n = clip.len();
    if n < 3 {
        cur.clear();
        return cur;
    }
    // Orientation of `clip`: its signed area's sign.
    let signed: f64 = (0..n)
        .map(|i| {
            let (a, b) = (clip[i], clip[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    let orient = if signed >= 0.0 { 1.0 } else { -1.0 };
    for e in 0..n {
        let (a, b) = (clip[e], clip[(e + 1) % n]);
        let side =
            |p: [f64; 2]| orient * ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]));
        let mut next = Polygon::new();
        let m = cur.len();
        for i in 0..m {
            let (p, q) = (cur[i], cur[(i + 1) % m]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                let _ = next.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                let _ = next.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
        cur = next;
        if cur.is_empty() {
            break;
        }
    }
    cur
}
