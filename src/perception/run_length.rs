//! Row classification and run-length encoding: one YUYV row → runs of equal colour class.
//!
//! Owns: the per-pixel class decision (table lookup, plus the chroma-edge refinement below)
//! and the fixed-capacity run buffer of one row ([`RunRow`]); a run that does not fit is
//! dropped and counted.
//! Never: allocates, indexes out of bounds on any row content, or looks at other rows.
//!
//! # Chroma edges
//! YUYV stores one (U, V) per pixel pair. Where a colour edge falls inside a pair, that
//! pair's chroma is a 50 % mix, and classifying both pixels with it would move the edge by
//! one pixel (always the same way for a given threshold: a biased area). So wherever the raw
//! class changes between two pairs, the two pixels on either side of that boundary are
//! classified again with linearly interpolated chroma, `(3·own + neighbour) / 4`, i.e. with
//! each pair's chroma taken to sit at the pair's centre. For a hard edge this restores the
//! per-pixel class when the class threshold sits between the 25 % and 75 % mixes (see
//! `HsvRange`'s tuning note).
//!
//! # Speed
//! Neutral background (almost every pixel) is skipped four pixels at a time by the class
//! table's `NeutralGate` (a SWAR test on one `u64`, exact: it only passes blocks whose every
//! pixel the table calls background); inside uniform regions a pair costs two lookups and no
//! branch taken; only class changes take the slow path.

use super::class_table::{ClassTable, BACKGROUND};
use super::settings::MAX_WIDTH;

/// Capacity of one row's run buffer. A row of alternating pixel pairs of one class and
/// background has `width / 2` runs; only rows whose class changes inside most pairs (luma
/// edges between two classes, every pair) can exceed it.
pub const MAX_RUNS_PER_ROW: usize = MAX_WIDTH as usize / 2;

/// Label value of a run that has none (not yet linked, or dropped).
pub const NO_LABEL: u16 = u16::MAX;

/// A horizontal stretch of pixels of one class in one row (inclusive columns).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Run {
    pub x0: u16,
    pub x1: u16,
    pub class: u8,
    /// The connected-component label (see `components`).
    pub label: u16,
}

/// The runs of one row, fixed capacity.
pub struct RunRow {
    pub runs: [Run; MAX_RUNS_PER_ROW],
    pub len: usize,
}

impl RunRow {
    #[cfg(test)]
    pub const EMPTY: RunRow = RunRow {
        runs: [Run {
            x0: 0,
            x1: 0,
            class: 0,
            label: NO_LABEL,
        }; MAX_RUNS_PER_ROW],
        len: 0,
    };

    /// The runs in the row, left to right.
    pub fn as_slice(&self) -> &[Run] {
        &self.runs[..self.len.min(MAX_RUNS_PER_ROW)]
    }

    pub fn as_mut_slice(&mut self) -> &mut [Run] {
        let n = self.len.min(MAX_RUNS_PER_ROW);
        &mut self.runs[..n]
    }
}

/// Interpolated chroma `(3·own + other) / 4`, rounded.
#[inline(always)]
fn mix(own: u8, other: u8) -> u8 {
    ((3 * u16::from(own) + u16::from(other) + 2) >> 2) as u8
}

/// Run builder state for one row.
struct Builder<'a> {
    out: &'a mut RunRow,
    dropped: u32,
    class: u8,
    start: u16,
}

impl Builder<'_> {
    /// Pixel `x` has class `c`.
    #[inline(always)]
    fn pixel(&mut self, x: u16, c: u8) {
        if c != self.class {
            self.close(x);
            self.class = c;
            self.start = x;
        }
    }

    /// Ends the open run (if any) before column `x`.
    #[inline(always)]
    fn close(&mut self, x: u16) {
        if self.class == BACKGROUND || x == 0 {
            return;
        }
        match self.out.runs.get_mut(self.out.len) {
            Some(slot) => {
                *slot = Run {
                    x0: self.start,
                    x1: x - 1,
                    class: self.class,
                    label: NO_LABEL,
                };
                self.out.len += 1;
            }
            None => self.dropped += 1,
        }
    }
}

/// Classifies one YUYV row (`row.len() / 4` pixel pairs, at most `MAX_WIDTH / 2`; a trailing
/// partial pair is ignored) into `out` (cleared first). Returns the number of runs dropped
/// for lack of room.
pub fn encode_row(table: &ClassTable, row: &[u8], out: &mut RunRow) -> u32 {
    out.len = 0;
    let mut b = Builder {
        out,
        dropped: 0,
        class: BACKGROUND,
        start: 0,
    };
    let gate = *table.gate();
    let pairs = (row.len() / 4).min(usize::from(MAX_WIDTH) / 2);
    let row = &row[..pairs * 4];
    // Raw class of the right pixel of the previous pair (pending: not yet fed to `b`).
    let mut prev_raw = BACKGROUND;
    let mut i = 0usize;
    while i < pairs {
        // Bulk: two neutral pairs while nothing is open (the common case by far).
        if prev_raw == BACKGROUND && b.class == BACKGROUND {
            let mut skipped = false;
            while let Some(bytes) = row.get(4 * i..4 * i + 8) {
                let mut w = [0u8; 8];
                w.copy_from_slice(bytes);
                if !gate.is_background(u64::from_le_bytes(w)) {
                    break;
                }
                i += 2;
                skipped = true;
            }
            if skipped {
                continue;
            }
        }
        let Some(&[y0, u, y1, v]) = row
            .get(4 * i..4 * i + 4)
            .and_then(|p| <&[u8; 4]>::try_from(p).ok())
        else {
            break;
        };
        let x = (2 * i) as u16;
        let c0 = table.class(y0, u, v);
        let c1 = table.class(y1, u, v);
        i += 1;
        if c0 == prev_raw && c1 == prev_raw && prev_raw == b.class {
            // The open run (or background) simply continues.
            continue;
        }
        if x == 0 {
            b.pixel(0, c0);
        } else if c0 != prev_raw {
            // A class boundary between pairs: re-decide both neighbours of it with
            // interpolated chroma.
            let (py1, pu, pv) = match row.get(4 * i - 8..4 * i - 4) {
                Some(&[_, pu, py1, pv]) => (py1, pu, pv),
                _ => (y0, u, v),
            };
            let left = table.class(py1, mix(pu, u), mix(pv, v));
            let right = table.class(y0, mix(u, pu), mix(v, pv));
            b.pixel(x - 1, left);
            b.pixel(x, right);
        } else {
            b.pixel(x - 1, prev_raw);
            b.pixel(x, c0);
        }
        prev_raw = c1;
    }
    let end = (2 * pairs) as u16;
    if end > 0 {
        b.pixel(end - 1, prev_raw);
    }
    b.close(end);
    b.dropped
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::perception::settings::PerceptionSettings;
    use crate::perception::test_frames::{self, Rgb, GREEN_PAINT, GREY, RED_PAINT};
    use std::vec::Vec;

    fn table() -> std::boxed::Box<ClassTable> {
        test_frames::class_table(&PerceptionSettings::default())
    }

    /// Encodes one row of per-pixel colours the way a renderer would (chroma averaged per pair).
    fn row_of(colours: &[Rgb]) -> Vec<u8> {
        test_frames::encode_yuyv(colours)
    }

    #[test]
    fn runs_of_a_row_with_edges_inside_and_between_pairs() {
        let t = table();
        let mut out = RunRow::EMPTY;
        for start in 0..8usize {
            for len in 1..12usize {
                let mut colours = [GREY; 32];
                for c in colours.iter_mut().skip(start + 4).take(len) {
                    *c = RED_PAINT;
                }
                let row = row_of(&colours);
                let dropped = encode_row(&t, &row, &mut out);
                assert_eq!(dropped, 0);
                if len == 1 {
                    // A lone pixel in a pair is a 50 % mix at best: it may vanish or show, but
                    // never as more than its own pair.
                    assert!(out.len <= 1);
                    continue;
                }
                assert_eq!(out.len, 1, "start {start} len {len}: {:?}", out.as_slice());
                let r = out.as_slice()[0];
                assert_eq!(
                    (r.x0, r.x1, r.class),
                    ((start + 4) as u16, (start + 4 + len - 1) as u16, 1),
                    "start {start} len {len}"
                );
            }
        }
    }

    #[test]
    fn gate_changes_nothing() {
        let t = table();
        let mut plain = table();
        plain.disable_gate();
        let (mut a, mut b) = (RunRow::EMPTY, RunRow::EMPTY);
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        for k in 0..400 {
            // Grey with noise, random red/green stretches, some raw random bytes.
            let mut colours = [GREY; 640];
            for c in colours.iter_mut() {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                if state % 50 == 0 {
                    *c = if state % 3 == 0 {
                        RED_PAINT
                    } else {
                        GREEN_PAINT
                    };
                }
            }
            let mut row = row_of(&colours);
            test_frames::add_noise(&mut row, (k % 8) as u8, k);
            if k % 10 == 0 {
                for (j, byte) in row.iter_mut().enumerate() {
                    *byte = (j as u64 ^ state).wrapping_mul(0x2545_F491_4F6C_DD1D) as u8;
                }
            }
            assert_eq!(
                encode_row(&t, &row, &mut a),
                encode_row(&plain, &row, &mut b)
            );
            assert_eq!(a.as_slice(), b.as_slice(), "row {k}");
        }
    }

    #[test]
    fn run_at_the_row_ends() {
        let t = table();
        let mut out = RunRow::EMPTY;
        let mut colours = [GREY; 16];
        colours[0] = RED_PAINT;
        colours[1] = RED_PAINT;
        colours[2] = RED_PAINT;
        colours[13] = RED_PAINT;
        colours[14] = RED_PAINT;
        colours[15] = RED_PAINT;
        encode_row(&t, &row_of(&colours), &mut out);
        let runs: Vec<(u16, u16)> = out.as_slice().iter().map(|r| (r.x0, r.x1)).collect();
        assert_eq!(runs, [(0, 2), (13, 15)]);
    }

    #[test]
    fn overflowing_runs_are_dropped_and_counted() {
        let t = table();
        let mut out = RunRow::EMPTY;
        // Red pair, grey pair, …: width / 4 runs per 640-pixel row fit.
        let colours: Vec<Rgb> = (0..640)
            .map(|x| if (x / 2) % 2 == 0 { RED_PAINT } else { GREY })
            .collect();
        assert_eq!(encode_row(&t, &row_of(&colours), &mut out), 0);
        assert_eq!(out.len, 160);
        // Garbage: every byte pattern, never a panic, runs bounded.
        let row: Vec<u8> = (0..1280u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        let dropped = encode_row(&t, &row, &mut out);
        assert!(out.len <= MAX_RUNS_PER_ROW);
        assert!(out.len > 0 || dropped == 0);
        // Odd lengths and over-long rows are cut, never read past.
        encode_row(&t, &row[..7], &mut out);
        let long: Vec<u8> = row.iter().chain(row.iter()).copied().collect();
        encode_row(&t, &long, &mut out);
        assert!(out.as_slice().iter().all(|r| r.x1 < 640));
    }
}
