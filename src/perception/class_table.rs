//! The colour class lookup table: quantised YUV → colour class id, built once from the
//! markers' HSV ranges.
//!
//! Owns: the assignment of markers to colour classes (markers with identical HSV ranges share
//! one class; so the thesis's red effector and red fixed mark are one class told apart by
//! ROI), the YUV → RGB → HSV conversion (BT.601, limited or full range), and the table.
//! Never: allocates, or is rebuilt per frame.
//!
//! # Quantisation
//! The table has 64 × 64 × 64 cells (256 KiB, one byte each): each of Y, U, V is cut to its
//! top 6 bits (`code >> 2`), so one cell holds 4 consecutive codes per channel. A cell is
//! classified by converting its centre (`4·q + 1.5` per channel) to HSV, so any pixel is
//! classified as if its Y, U and V were each off by at most 1.5 codes. Through the BT.601
//! matrices that is at most 4.8 codes (1.9 % of full scale) on any of R, G, B. The worst
//! deviation of the cell-centre HSV from a pixel's own HSV, measured over the codes by the
//! test `quantisation_error_is_bounded` (BT.601 limited range; full range is similar):
//!
//! | pixels with        | \|Δh\| | \|Δs\| | \|Δv\| |
//! |--------------------|--------|-------|-------|
//! | s ≥ 0.3, v ≥ 0.2   | 18°    | 0.10  | 0.019 |
//! | s ≥ 0.4, v ≥ 0.3   | 7°     | 0.066 | 0.019 |
//! | s ≥ 0.4, v ≥ 0.5   | 6°     | 0.041 | 0.019 |
//!
//! (The error grows as chroma shrinks: dark or pale pixels.) Only pixels that close to a
//! range boundary can change class; keep range boundaries that far from the marker colours.
//!
//! Layout: the index is `U6 << 12 | V6 << 6 | Y6`, so the 64 cells that share one chroma (all
//! brightnesses of one colour) fill one 64-byte cache line; both pixels of a YUYV pair, and
//! most of a uniformly coloured region, hit the same line.
//!
//! Overlapping ranges: a cell inside the ranges of two different classes goes to the class of
//! the lower marker index (effector, then object, then fixed).

use super::features::MARKERS;
use super::settings::{HsvRange, PerceptionSettings, YuvRange};

/// Class id of pixels that belong to no marker.
pub const BACKGROUND: u8 = 0;
/// Number of class ids including background (at most one class per marker).
pub const CLASS_COUNT: usize = 4;
/// Number of cells of the table.
pub const TABLE_LEN: usize = 1 << 18;

/// The table index of a (Y, U, V) triple.
#[inline(always)]
pub fn index(y: u8, u: u8, v: u8) -> usize {
    ((usize::from(u) >> 2) << 12 | (usize::from(v) >> 2) << 6 | (usize::from(y) >> 2))
        & (TABLE_LEN - 1)
}

/// YUV → HSV (h in degrees 0..360, s and v in 0..1), BT.601.
pub fn yuv_to_hsv(y: f32, u: f32, v: f32, range: YuvRange) -> (f32, f32, f32) {
    let (yy, cb, cr) = match range {
        YuvRange::Limited => (
            (y - 16.0) * (255.0 / 219.0),
            (u - 128.0) * (255.0 / 224.0),
            (v - 128.0) * (255.0 / 224.0),
        ),
        YuvRange::Full => (y, u - 128.0, v - 128.0),
    };
    let r = yy + 1.402 * cr;
    let g = yy - 0.344_136 * cb - 0.714_136 * cr;
    let b = yy + 1.772 * cb;
    rgb_to_hsv(
        clamp_unit(r / 255.0),
        clamp_unit(g / 255.0),
        clamp_unit(b / 255.0),
    )
}

fn clamp_unit(x: f32) -> f32 {
    x.clamp(0.0, 1.0)
}

/// RGB in 0..1 → HSV (h in degrees 0..360, s and v in 0..1). Grey has h = 0, s = 0.
pub fn rgb_to_hsv(r: f32, g: f32, b: f32) -> (f32, f32, f32) {
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let s = if max > 0.0 { d / max } else { 0.0 };
    if d <= 0.0 {
        return (0.0, s, max);
    }
    let h = if max == r {
        60.0 * ((g - b) / d)
    } else if max == g {
        60.0 * ((b - r) / d) + 120.0
    } else {
        60.0 * ((r - g) / d) + 240.0
    };
    let h = if h < 0.0 { h + 360.0 } else { h };
    (h, s, max)
}

/// The lookup table and the marker → class assignment.
///
/// All-zero bytes are a valid (all-background) value of this type: keep every field an
/// integer, float or array of those (`Perception::init_in_place` relies on it).
pub struct ClassTable {
    /// Class id per quantised (U, V, Y) cell, see [`index`].
    cells: [u8; TABLE_LEN],
    /// Class id of each marker (`1..CLASS_COUNT`), indexed by `Marker as usize`.
    class_of_marker: [u8; 3],
    /// The HSV range of each class `1..class_count` (index 0 unused).
    ranges: [HsvRange; CLASS_COUNT],
    /// Number of class ids in use, background included.
    class_count: u8,
    /// The neutral-block test derived from the table (see [`NeutralGate`]).
    gate: NeutralGate,
}

/// A shortcut for the bulk of a frame: four pixels (two YUYV pairs, one `u64`) whose U and V
/// all lie in a small box around 128 and whose Y are all at least `y_min` are background,
/// because every table cell in that box and brightness range is background (checked when the
/// table is built; the gate is off when no box qualifies). Tested with SWAR arithmetic on
/// 16-bit lanes, a handful of instructions for four pixels; the result is identical to four
/// table lookups (test `gate_agrees_with_the_table`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NeutralGate {
    pub enabled: bool,
    /// U and V in `chroma_lo .. chroma_lo + chroma_width` (a multiple of 4, width 8 or 16).
    pub chroma_lo: u8,
    pub chroma_width: u8,
    /// Y at least this (a multiple of 4).
    pub y_min: u8,
    /// Lane constants: `add` to the chroma lanes, `mask` and `want` for the range test, and
    /// `y_add` to the luma lanes (bit 8 of each lane then says `y ≥ y_min`).
    chroma_add: u64,
    chroma_mask: u64,
    y_add: u64,
}

/// One in each 16-bit lane.
const LANES: u64 = 0x0001_0001_0001_0001;
const LOW_BYTES: u64 = 0x00FF_00FF_00FF_00FF;

impl NeutralGate {
    /// True when all four pixels of the two pairs in `w` (little-endian Y0 U Y1 V Y0 U Y1 V)
    /// are certainly background. Always false when disabled.
    #[inline(always)]
    pub fn is_background(&self, w: u64) -> bool {
        let chroma = ((w >> 8) & LOW_BYTES) + self.chroma_add;
        let luma = (w & LOW_BYTES) + self.y_add;
        self.enabled
            & ((chroma & self.chroma_mask) == 0x0100 * LANES)
            & ((luma & (0x0100 * LANES)) == 0x0100 * LANES)
    }

    fn new(chroma_lo: u8, chroma_width: u8, y_min: u8) -> NeutralGate {
        NeutralGate {
            enabled: true,
            chroma_lo,
            chroma_width,
            y_min,
            chroma_add: (256 - u64::from(chroma_lo)) * LANES,
            chroma_mask: (0xFFFF & !(u64::from(chroma_width) - 1)) * LANES,
            y_add: (256 - u64::from(y_min)) * LANES,
        }
    }
}

/// Placeholder for unused range slots.
const NO_RANGE: HsvRange = HsvRange {
    h_min: 0.0,
    h_max: 0.0,
    s_min: 0.0,
    s_max: 0.0,
    v_min: 0.0,
    v_max: 0.0,
};

impl ClassTable {
    /// An all-background table (build it with [`ClassTable::build`]).
    pub const EMPTY: ClassTable = ClassTable {
        cells: [BACKGROUND; TABLE_LEN],
        class_of_marker: [BACKGROUND; 3],
        ranges: [NO_RANGE; CLASS_COUNT],
        class_count: 1,
        gate: NeutralGate {
            enabled: false,
            chroma_lo: 0,
            chroma_width: 0,
            y_min: 0,
            chroma_add: 0,
            chroma_mask: 0,
            y_add: 0,
        },
    };

    /// Fills the table for `settings` (already validated), in place.
    pub fn build(&mut self, settings: &PerceptionSettings) {
        self.ranges = [NO_RANGE; CLASS_COUNT];
        self.class_count = 1;
        for m in MARKERS {
            let hsv = settings.markers[m as usize].hsv;
            let n = usize::from(self.class_count);
            let existing = (1..n).find(|&c| self.ranges[c] == hsv);
            let class = match existing {
                Some(c) => c as u8,
                None => {
                    self.ranges[n & (CLASS_COUNT - 1)] = hsv;
                    self.class_count += 1;
                    n as u8
                }
            };
            self.class_of_marker[m as usize] = class;
        }
        for qu in 0..64u32 {
            for qv in 0..64u32 {
                for qy in 0..64u32 {
                    let centre = |q: u32| (q * 4) as f32 + 1.5;
                    let (h, s, v) =
                        yuv_to_hsv(centre(qy), centre(qu), centre(qv), settings.yuv_range);
                    let class = self.classify_hsv(h, s, v);
                    let i = ((qu << 12) | (qv << 6) | qy) as usize;
                    self.cells[i & (TABLE_LEN - 1)] = class;
                }
            }
        }
        self.gate = self.find_gate();
    }

    /// The widest chroma box around 128 (16, else 8 codes) with the lowest Y bound such that
    /// all its cells are background; disabled when even the narrow box needs Y ≥ 192.
    fn find_gate(&self) -> NeutralGate {
        // Lowest qy from which every cell of the chroma box is background.
        let y_bound = |lo: u32, width: u32| -> u32 {
            let mut bound = 0;
            for qu in lo / 4..(lo + width) / 4 {
                for qv in lo / 4..(lo + width) / 4 {
                    for qy in (0..64u32).rev() {
                        let i = ((qu << 12) | (qv << 6) | qy) as usize;
                        if self.cells[i & (TABLE_LEN - 1)] != BACKGROUND {
                            bound = bound.max(qy + 1);
                            break;
                        }
                    }
                }
            }
            bound * 4
        };
        let wide = y_bound(120, 16);
        let narrow = y_bound(124, 8);
        if wide <= 64 || (wide <= narrow + 16 && wide < 192) {
            NeutralGate::new(120, 16, wide as u8)
        } else if narrow < 192 {
            NeutralGate::new(124, 8, narrow as u8)
        } else {
            NeutralGate::default()
        }
    }

    /// The neutral-block shortcut derived from this table.
    #[inline(always)]
    pub fn gate(&self) -> &NeutralGate {
        &self.gate
    }

    /// Switches the shortcut off (to compare against the plain table path).
    #[cfg(test)]
    pub fn disable_gate(&mut self) {
        self.gate.enabled = false;
    }

    fn classify_hsv(&self, h: f32, s: f32, v: f32) -> u8 {
        let n = usize::from(self.class_count).min(CLASS_COUNT);
        for (c, range) in self.ranges.iter().enumerate().take(n).skip(1) {
            if range.contains(h, s, v) {
                return c as u8;
            }
        }
        BACKGROUND
    }

    /// The class of one pixel.
    #[inline(always)]
    pub fn class(&self, y: u8, u: u8, v: u8) -> u8 {
        self.cells[index(y, u, v)]
    }

    /// The class of a table cell (for tests and tools).
    pub fn cell(&self, i: usize) -> u8 {
        self.cells[i & (TABLE_LEN - 1)]
    }

    /// The colour class id of each marker (indexed by `Marker as usize`).
    pub fn class_of_marker(&self) -> [u8; 3] {
        self.class_of_marker
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::perception::settings::{BLUE, GREEN, RED};
    use std::boxed::Box;

    pub(crate) fn rgb_to_yuv_limited(r: f32, g: f32, b: f32) -> (f32, f32, f32) {
        let y = 16.0 + (65.481 * r + 128.553 * g + 24.966 * b) / 255.0;
        let u = 128.0 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255.0;
        let v = 128.0 + (112.0 * r - 93.786 * g - 18.214 * b) / 255.0;
        (y, u, v)
    }

    fn table(settings: &PerceptionSettings) -> Box<ClassTable> {
        let mut t = Box::new(ClassTable::EMPTY);
        t.build(settings);
        t
    }

    #[test]
    fn conversion_round_trips_primaries() {
        for (rgb, hue) in [
            ((1.0, 0.0, 0.0), 0.0),
            ((0.0, 1.0, 0.0), 120.0),
            ((0.0, 0.0, 1.0), 240.0),
        ] {
            let (y, u, v) = rgb_to_yuv_limited(rgb.0 * 255.0, rgb.1 * 255.0, rgb.2 * 255.0);
            let (h, s, val) = yuv_to_hsv(y, u, v, YuvRange::Limited);
            let dh = (h - hue).abs().min(360.0 - (h - hue).abs());
            assert!(
                dh < 1.0 && s > 0.98 && val > 0.98,
                "{rgb:?} → {h} {s} {val}"
            );
        }
        let (h, s, v) = yuv_to_hsv(128.0, 128.0, 128.0, YuvRange::Full);
        assert!(s < 0.01 && (v - 128.0 / 255.0).abs() < 0.01, "{h} {s} {v}");
    }

    #[test]
    fn markers_with_equal_ranges_share_a_class() {
        let t = table(&PerceptionSettings::default());
        assert_eq!(t.class_of_marker(), [1, 2, 3]);
        let t = table(&PerceptionSettings::thesis_red_red());
        assert_eq!(t.class_of_marker(), [1, 2, 1]);
    }

    #[test]
    fn classifies_saturated_colours_and_not_grey() {
        let t = table(&PerceptionSettings::default());
        let px = |r: f32, g: f32, b: f32| {
            let (y, u, v) = rgb_to_yuv_limited(r, g, b);
            t.class(y.round() as u8, u.round() as u8, v.round() as u8)
        };
        assert_eq!(px(200.0, 30.0, 30.0), 1);
        assert_eq!(px(30.0, 180.0, 40.0), 2);
        assert_eq!(px(30.0, 60.0, 200.0), 3);
        for g in [20.0, 90.0, 128.0, 200.0, 250.0] {
            assert_eq!(px(g, g, g), BACKGROUND, "grey {g}");
        }
        assert_eq!(
            px(150.0, 120.0, 110.0),
            BACKGROUND,
            "skin-ish low saturation"
        );
    }

    /// Worst deviation of the cell-centre HSV from a pixel's own HSV, over (Y, U, V) codes
    /// (all Y, every third U and V) whose own HSV has `s ≥ s_floor` and `v ≥ v_floor`.
    fn worst_quantisation_error(range: YuvRange, s_floor: f32, v_floor: f32) -> (f32, f32, f32) {
        let (mut dh_max, mut ds_max, mut dv_max) = (0.0f32, 0.0f32, 0.0f32);
        for y in 0..=255u32 {
            for u in (0..=255u32).step_by(3) {
                for v in (0..=255u32).step_by(3) {
                    let (h, s, val) = yuv_to_hsv(y as f32, u as f32, v as f32, range);
                    if s < s_floor || val < v_floor {
                        continue;
                    }
                    let c = |x: u32| ((x >> 2) * 4) as f32 + 1.5;
                    let (hq, sq, vq) = yuv_to_hsv(c(y), c(u), c(v), range);
                    let dh = (h - hq).abs();
                    dh_max = dh_max.max(dh.min(360.0 - dh));
                    ds_max = ds_max.max((s - sq).abs());
                    dv_max = dv_max.max((val - vq).abs());
                }
            }
        }
        (dh_max, ds_max, dv_max)
    }

    /// The bounds quoted in the module doc.
    #[test]
    fn quantisation_error_is_bounded() {
        for range in [YuvRange::Limited, YuvRange::Full] {
            for (s_floor, v_floor, bound) in [
                (0.3, 0.2, (18.5, 0.105, 0.02)),
                (0.4, 0.3, (7.5, 0.07, 0.02)),
                (0.4, 0.5, (6.0, 0.045, 0.02)),
            ] {
                let (dh, ds, dv) = worst_quantisation_error(range, s_floor, v_floor);
                std::println!("{range:?}, s ≥ {s_floor}, v ≥ {v_floor}: |dh| ≤ {dh}°, |ds| ≤ {ds}, |dv| ≤ {dv}");
                assert!(
                    dh <= bound.0 && ds <= bound.1 && dv <= bound.2,
                    "{range:?} {s_floor} {v_floor}: {dh} {ds} {dv}"
                );
            }
        }
    }

    #[test]
    fn gate_agrees_with_the_table() {
        for settings in [
            PerceptionSettings::default(),
            PerceptionSettings::thesis_red_red(),
        ] {
            let t = table(&settings);
            let g = *t.gate();
            std::println!("{g:?}");
            assert!(g.enabled && g.chroma_width >= 8 && g.y_min <= 96, "{g:?}");
            // Every pixel the gate passes is background in the table, and the gate passes
            // exactly the box it claims.
            let mut state = 0x2545_F491_4F6C_DD1Du64;
            for _ in 0..200_000 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                // Bias chroma towards 128 so that both outcomes are exercised.
                let mut w = state;
                if state & 1 == 0 {
                    w = (w & !0xFF00_FF00_FF00_FF00)
                        | (((w >> 3) & 0x0F00_0F00_0F00_0F00) + 0x7800_7800_7800_7800);
                }
                let b = w.to_le_bytes();
                let in_box = |c: u8| {
                    c >= g.chroma_lo
                        && u32::from(c) < u32::from(g.chroma_lo) + u32::from(g.chroma_width)
                };
                let claimed = [b[1], b[3], b[5], b[7]].iter().all(|&c| in_box(c))
                    && [b[0], b[2], b[4], b[6]].iter().all(|&y| y >= g.y_min);
                assert_eq!(g.is_background(w), claimed, "{b:?}");
                if claimed {
                    assert_eq!(t.class(b[0], b[1], b[3]), BACKGROUND);
                    assert_eq!(t.class(b[2], b[1], b[3]), BACKGROUND);
                    assert_eq!(t.class(b[4], b[5], b[7]), BACKGROUND);
                    assert_eq!(t.class(b[6], b[5], b[7]), BACKGROUND);
                }
            }
        }
        // A range that takes grey itself leaves no neutral box: the gate is off.
        let mut s = PerceptionSettings::default();
        s.markers[1].hsv = HsvRange {
            h_min: 0.0,
            h_max: 360.0,
            s_min: 0.0,
            s_max: 1.0,
            v_min: 0.0,
            v_max: 1.0,
        };
        assert!(!table(&s).gate().enabled);
    }

    #[test]
    fn overlapping_ranges_go_to_the_first_marker() {
        let mut s = PerceptionSettings::default();
        s.markers[1].hsv = HsvRange {
            h_min: 0.0,
            h_max: 360.0,
            ..GREEN
        };
        let t = table(&s);
        let (y, u, v) = rgb_to_yuv_limited(200.0, 30.0, 30.0);
        assert_eq!(t.class(y as u8, u as u8, v as u8), 1, "red stays effector");
        let (y, u, v) = rgb_to_yuv_limited(30.0, 180.0, 40.0);
        assert_eq!(t.class(y as u8, u as u8, v as u8), 2);
        let _ = (RED, BLUE);
    }
}
