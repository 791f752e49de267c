//! The rasteriser: convex shapes filled into a YUYV frame, with or without the depth test.
//!
//! Owns: the scanline fill (pixel (i, j) is covered when its centre is inside the convex
//! outline; half-open edges), the chroma rule for pixel pairs a shape's edge splits (the mean
//! of the shape's and what was there), and the per-pixel depth test of the gripper mounting
//! (a pixel is drawn when the shape's plane is at least as near as what was drawn there).
//! Never: allocates (the depth buffer and the row scratch are the renderer's), or reads
//! outside the frame (spans are clipped to it).

use super::{scaled_yuv, yuv_cast, Renderer};
use crate::sim::scene::{Polygon, Shape};

/// A coplanar shape drawn later wins when its inverse depth is within this relative margin
/// (the fixed mark on the table, two faces sharing an edge).
const DEPTH_MARGIN: f32 = 1e-6;

/// The rows a convex outline covers in an image `height` rows tall, `None` when none.
fn row_range(poly: &Polygon, height: usize) -> Option<(usize, usize)> {
    if poly.len() < 3 {
        return None;
    }
    let (vmin, vmax) = poly
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p[1]), b.max(p[1]))
        });
    if !(vmin.is_finite() && vmax.is_finite()) {
        return None;
    }
    let j0 = vmin.ceil().max(0.0);
    let j1 = vmax.ceil().min(height as f64);
    (j0 < j1).then_some((j0 as usize, j1 as usize))
}

/// The pixels `i0..i1` of row `y` inside the convex outline, clipped to `width`.
fn row_span(poly: &Polygon, y: f64, width: usize) -> Option<(usize, usize)> {
    let n = poly.len();
    // Span of the convex polygon on this row: half-open edges [v0, v1).
    let (mut xl, mut xr) = (f64::INFINITY, f64::NEG_INFINITY);
    for e in 0..n {
        let [u0, v0] = poly[e];
        let [u1, v1] = poly[(e + 1) % n];
        if (v0 <= y && y < v1) || (v1 <= y && y < v0) {
            let x = u0 + (y - v0) * (u1 - u0) / (v1 - v0);
            xl = xl.min(x);
            xr = xr.max(x);
        }
    }
    if xl.is_nan() || xr.is_nan() || xl > xr {
        return None;
    }
    // Pixels i with xl <= i < xr.
    let i0 = xl.ceil().max(0.0);
    let i1 = xr.ceil().min(width as f64);
    if i0.is_nan() || i1.is_nan() || i0 >= i1 {
        return None;
    }
    Some((i0 as usize, i1 as usize))
}

/// The depth test of one fill: the shape's plane (`Shape::inv_depth`), the frame's inverse
/// depth so far (updated), and one row of scratch for the pixels the shape won.
pub(super) struct DepthTest<'a> {
    pub plane: [f64; 3],
    pub depth: &'a mut [f32],
    pub cover: &'a mut [bool],
}

impl Renderer {
    /// Scanline fill of one convex shape over whatever is there.
    pub(super) fn fill(&self, shape: &Shape, lighting: f64, out: &mut [u8]) {
        self.fill_tested(shape, lighting, None, out);
    }

    /// Scanline fill of one convex shape; with `test`, only where the shape is at least as
    /// near as what was drawn there before.
    pub(super) fn fill_tested(
        &self,
        shape: &Shape,
        lighting: f64,
        mut test: Option<DepthTest<'_>>,
        out: &mut [u8],
    ) {
        let width = usize::from(self.scene.camera.width);
        let height = usize::from(self.scene.camera.height);
        let poly = &shape.outline;
        let Some((j0, j1)) = row_range(poly, height) else {
            return;
        };
        let colour = yuv_cast(shape.colour, self.wb);
        for j in j0..j1 {
            let y = j as f64;
            let Some((i0, i1)) = row_span(poly, y, width) else {
                continue;
            };
            let (a, b) = self.gain_line(y, lighting);
            let row = &mut out[j * width * 2..(j + 1) * width * 2];
            for i in i0..i1 {
                if let Some(t) = test.as_mut() {
                    let w = (t.plane[0] * i as f64 + t.plane[1] * y + t.plane[2]) as f32;
                    let z = &mut t.depth[j * width + i];
                    let visible = w > 0.0 && w >= *z * (1.0 - DEPTH_MARGIN);
                    t.cover[i] = visible;
                    if !visible {
                        continue;
                    }
                    *z = w;
                }
                let c = scaled_yuv(colour, (a + b * i as f32).max(0.0));
                row[2 * i] = c[0];
            }
            // Chroma per pixel pair.
            let inside =
                |i: usize| (i0..i1).contains(&i) && test.as_ref().is_none_or(|t| t.cover[i]);
            for k in (i0 / 2)..=((i1 - 1) / 2) {
                let covered = usize::from(inside(2 * k)) + usize::from(inside(2 * k + 1));
                if covered == 0 {
                    continue;
                }
                let c = scaled_yuv(colour, (a + b * (2 * k) as f32 + b * 0.5).max(0.0));
                let (pu, pv) = (4 * k + 1, 4 * k + 3);
                if covered == 2 {
                    row[pu] = c[1];
                    row[pv] = c[2];
                } else {
                    row[pu] = (u16::from(row[pu]) + u16::from(c[1])).div_ceil(2) as u8;
                    row[pv] = (u16::from(row[pv]) + u16::from(c[2])).div_ceil(2) as u8;
                }
            }
        }
    }
}
