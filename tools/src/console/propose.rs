//! A colour range proposed from a click on a marker.
//!
//! Owns: gathering the marker's pixels around the click (a flood from the clicked pixel over
//! pixels of a similar colour, at most [`MAX_RADIUS`] px away) and turning their HSV, as
//! perception computes it (`servo::perception::yuv_to_hsv`, the config's YUV range), into a
//! range with margins: the hue's spread plus [`HUE_MARGIN_DEG`] (at least
//! ±[`MIN_HUE_HALF_WIDTH_DEG`], wrapping through 0 for red), saturation down to
//! [`SATURATION_FLOOR`] of the marker's 10th percentile (below the 50 % edge mix with the
//! background, as the `HsvRange` tuning note asks), value down to [`VALUE_FLOOR`] of its
//! 10th percentile, maxima 1.
//! Never: applies the proposal (the caller checks that it finds the marker and the page
//! applies it), or proposes from a grey pixel.

use servo::perception::{yuv_to_hsv, HsvRange, YuvRange};

/// How far from the click the marker's pixels are gathered (pixels).
pub const MAX_RADIUS: i32 = 24;
/// The hue margin beyond the pixels' own spread (degrees, each side).
pub const HUE_MARGIN_DEG: f32 = 8.0;
/// The narrowest half-width of a proposed hue range (degrees): the class table's cells are
/// up to 7° off a pixel's own hue for saturated colours.
pub const MIN_HUE_HALF_WIDTH_DEG: f32 = 15.0;
/// `s_min` = this × the 10th percentile of the marker's saturation.
pub const SATURATION_FLOOR: f32 = 0.6;
/// `v_min` = this × the 10th percentile of the marker's value.
pub const VALUE_FLOOR: f32 = 0.4;
/// A clicked pixel less saturated than this is background, not a marker.
pub const MIN_SEED_SATURATION: f32 = 0.2;

/// A proposal and what it was made from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Proposal {
    pub hsv: HsvRange,
    /// Pixels gathered.
    pub pixels: usize,
    /// The clicked pixel's (h, s, v).
    pub seed: (f32, f32, f32),
}

/// The HSV of pixel (x, y) of a YUYV frame, as perception computes it.
pub fn hsv_at(frame: &[u8], width: usize, x: usize, y: usize, range: YuvRange) -> (f32, f32, f32) {
    let i = (y * width + x) * 2;
    let pair = (y * width + (x & !1)) * 2;
    let luma = frame[i];
    let (u, v) = (frame[pair + 1], frame[pair + 3]);
    yuv_to_hsv(f32::from(luma), f32::from(u), f32::from(v), range)
}

/// Signed hue difference a − b in −180..180.
fn hue_diff(a: f32, b: f32) -> f32 {
    (a - b + 540.0).rem_euclid(360.0) - 180.0
}

fn wrap(h: f32) -> f32 {
    h.rem_euclid(360.0)
}

fn round_to(x: f32, step: f32) -> f32 {
    (x / step).round() * step
}

fn percentile(sorted: &[f32], p: f32) -> f32 {
    let i = ((sorted.len() - 1) as f32 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// The range of the marker under pixel (x, y) of a YUYV frame of `width` × `height`.
pub fn propose(
    frame: &[u8],
    width: u16,
    height: u16,
    range: YuvRange,
    x: u16,
    y: u16,
) -> Result<Proposal, String> {
    let (w, h) = (usize::from(width), usize::from(height));
    if frame.len() != w * h * 2 || usize::from(x) >= w || usize::from(y) >= h {
        return Err(format!(
            "({x}, {y}) is not inside the {width}x{height} frame"
        ));
    }
    let seed = hsv_at(frame, w, x.into(), y.into(), range);
    if seed.1 < MIN_SEED_SATURATION {
        return Err(format!(
            "the pixel at ({x}, {y}) is grey (saturation {:.2}): click on a coloured marker",
            seed.1
        ));
    }
    let similar = |p: (f32, f32, f32)| {
        hue_diff(p.0, seed.0).abs() <= 30.0 && p.1 >= 0.6 * seed.1 && p.2 >= 0.5 * seed.2
    };
    // Flood over 4-neighbours of a similar colour, within MAX_RADIUS of the click.
    let mut seen = vec![false; w * h];
    let mut stack = vec![(usize::from(x), usize::from(y))];
    seen[usize::from(y) * w + usize::from(x)] = true;
    let mut gathered = Vec::new();
    while let Some((px, py)) = stack.pop() {
        let p = hsv_at(frame, w, px, py, range);
        if !similar(p) {
            continue;
        }
        gathered.push(p);
        let near = |nx: usize, ny: usize| {
            let (dx, dy) = (nx as i32 - i32::from(x), ny as i32 - i32::from(y));
            dx * dx + dy * dy <= MAX_RADIUS * MAX_RADIUS
        };
        let neighbours = [
            (px.wrapping_sub(1), py),
            (px + 1, py),
            (px, py.wrapping_sub(1)),
            (px, py + 1),
        ];
        for (nx, ny) in neighbours {
            if nx < w && ny < h && near(nx, ny) && !seen[ny * w + nx] {
                seen[ny * w + nx] = true;
                stack.push((nx, ny));
            }
        }
    }
    let mut dh: Vec<f32> = gathered.iter().map(|p| hue_diff(p.0, seed.0)).collect();
    let mut s: Vec<f32> = gathered.iter().map(|p| p.1).collect();
    let mut v: Vec<f32> = gathered.iter().map(|p| p.2).collect();
    for list in [&mut dh, &mut s, &mut v] {
        list.sort_by(f32::total_cmp);
    }
    let centre = percentile(&dh, 0.5);
    let spread = dh.iter().map(|d| (d - centre).abs()).fold(0.0f32, f32::max);
    let half = (spread + HUE_MARGIN_DEG).clamp(MIN_HUE_HALF_WIDTH_DEG, 90.0);
    let mid = seed.0 + centre;
    let hsv = HsvRange {
        h_min: wrap(round_to(mid - half, 1.0)),
        h_max: wrap(round_to(mid + half, 1.0)),
        s_min: round_to(SATURATION_FLOOR * percentile(&s, 0.1), 0.01).clamp(0.05, 0.95),
        s_max: 1.0,
        v_min: round_to(VALUE_FLOOR * percentile(&v, 0.1), 0.01).clamp(0.02, 0.95),
        v_max: 1.0,
    };
    Ok(Proposal {
        hsv,
        pixels: gathered.len(),
        seed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use servo::perception::{PerceptionSettings, RED};

    /// Limited-range BT.601 of an sRGB colour (the rig's encoding).
    fn yuv(rgb: [u8; 3]) -> [u8; 3] {
        servo_hal::sim::render::rgb_to_yuv(rgb)
    }

    fn frame_with_disc(w: usize, h: usize, cx: f64, cy: f64, r: f64, c: [u8; 3]) -> Vec<u8> {
        let (grey, col) = (yuv([160, 160, 160]), yuv(c));
        let mut out = vec![0u8; w * h * 2];
        for y in 0..h {
            for x in (0..w).step_by(2) {
                let inside = |x: usize| (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) <= r * r;
                let (a, b) = (
                    if inside(x) { col } else { grey },
                    if inside(x + 1) { col } else { grey },
                );
                let i = (y * w + x) * 2;
                out[i] = a[0];
                out[i + 1] = ((u16::from(a[1]) + u16::from(b[1])) / 2) as u8;
                out[i + 2] = b[0];
                out[i + 3] = ((u16::from(a[2]) + u16::from(b[2])) / 2) as u8;
            }
        }
        out
    }

    #[test]
    fn a_click_on_a_red_disc_proposes_a_range_wrapping_through_zero() {
        let f = frame_with_disc(64, 48, 30.0, 20.0, 8.0, [200, 40, 40]);
        let p = propose(&f, 64, 48, YuvRange::Limited, 30, 20).unwrap();
        assert!(p.hsv.h_min > 300.0 && p.hsv.h_max < 60.0, "{p:?}");
        assert!(p.hsv.contains(0.0, 0.8, 0.78), "{p:?}");
        assert!(!p.hsv.contains(120.0, 0.8, 0.7) && !p.hsv.contains(0.0, 0.0, 0.63));
        // Below the edge mix with grey (the default red's 0.46 sits between 0.37 and 0.56).
        assert!(p.hsv.s_min > 0.37 && p.hsv.s_min < 0.56, "{p:?}");
        assert!(p.pixels > 150 && p.pixels <= 220, "{p:?}");
        let mut s = PerceptionSettings::default();
        s.markers[0].hsv = p.hsv;
        assert_eq!(s.validate(), Ok(()));
        assert_ne!(p.hsv, RED);
    }

    #[test]
    fn grey_and_outside_clicks_are_refused() {
        let f = frame_with_disc(64, 48, 30.0, 20.0, 8.0, [40, 60, 200]);
        let e = propose(&f, 64, 48, YuvRange::Limited, 2, 2).unwrap_err();
        assert!(e.contains("grey"), "{e}");
        assert!(propose(&f, 64, 48, YuvRange::Limited, 64, 2).is_err());
        assert!(propose(&f[..10], 64, 48, YuvRange::Limited, 1, 1).is_err());
        let p = propose(&f, 64, 48, YuvRange::Limited, 31, 21).unwrap();
        assert!(p.hsv.h_min < 232.0 && p.hsv.h_max > 232.0, "{p:?}");
    }
}
