//! Connected components of equal-class runs, in one pass over the rows, fixed capacity.
//!
//! Owns: the two run rows in flight (previous and current), the union-find forest of
//! component labels with their moments (area, first moments, bounding box), and the
//! recycling of labels: a component that has no run in the current row is finished, handed
//! to the caller's sink as a [`Blob`], and its labels go back to the free list.
//! Never: allocates, panics on any run pattern, or keeps a finished component.
//!
//! Connectivity: 8-connected by default (runs of the same class in consecutive rows join when
//! they overlap or touch diagonally), 4-connected as an option (they must share a column).
//!
//! Capacity: at the start of every row each live label is the root of a component that has a
//! run in the previous row, and each run of the current row creates at most one label, so at
//! most `2 · MAX_RUNS_PER_ROW` labels are ever in use: the forest cannot run out. Should it
//! (a broken invariant), the run is dropped and counted, never a panic.

use super::features::Blob;
use super::run_length::{Run, RunRow, MAX_RUNS_PER_ROW, NO_LABEL};
use super::settings::Connectivity;

/// Labels in the forest.
pub const MAX_LABELS: usize = 2 * MAX_RUNS_PER_ROW;

#[derive(Clone, Copy)]
struct Label {
    parent: u16,
    class: u8,
    in_use: bool,
    /// Row stamp of the last row in which the component (this root) had a run.
    alive: u32,
    area: u32,
    /// Sum over pixels of 2·x (integer for any run).
    sum_x2: u64,
    sum_y: u64,
    x_min: u16,
    x_max: u16,
    y_min: u16,
    y_max: u16,
}

impl Label {
    const FREE: Label = Label {
        parent: 0,
        class: 0,
        in_use: false,
        alive: 0,
        area: 0,
        sum_x2: 0,
        sum_y: 0,
        x_min: 0,
        x_max: 0,
        y_min: 0,
        y_max: 0,
    };

    fn blob(&self) -> Blob {
        let area = f64::from(self.area.max(1));
        Blob {
            area: self.area,
            cx: (self.sum_x2 as f64 / (2.0 * area)) as f32,
            cy: (self.sum_y as f64 / area) as f32,
            x_min: self.x_min,
            y_min: self.y_min,
            x_max: self.x_max,
            y_max: self.y_max,
        }
    }
}

/// The union-find forest with its free list.
struct Forest {
    labels: [Label; MAX_LABELS],
    free: [u16; MAX_LABELS],
    free_len: usize,
    stamp: u32,
}

impl Forest {
    fn reset(&mut self) {
        for (i, slot) in self.free.iter_mut().enumerate() {
            // Pop order: label 0 first.
            *slot = (MAX_LABELS - 1 - i) as u16;
        }
        self.free_len = MAX_LABELS;
        self.labels = [Label::FREE; MAX_LABELS];
        self.stamp = 0;
    }

    fn alloc(&mut self, class: u8) -> Option<u16> {
        let n = self.free_len.checked_sub(1)?;
        let id = *self.free.get(n)?;
        self.free_len = n;
        let l = self.labels.get_mut(usize::from(id))?;
        *l = Label {
            parent: id,
            class,
            in_use: true,
            alive: self.stamp,
            area: 0,
            sum_x2: 0,
            sum_y: 0,
            x_min: u16::MAX,
            x_max: 0,
            y_min: u16::MAX,
            y_max: 0,
        };
        Some(id)
    }

    /// Root of `x`, with path halving.
    fn find(&mut self, mut x: u16) -> u16 {
        loop {
            let p = self.labels[usize::from(x)].parent;
            if p == x {
                return x;
            }
            let gp = self.labels[usize::from(p)].parent;
            self.labels[usize::from(x)].parent = gp;
            x = gp;
        }
    }

    /// Joins two roots; returns the surviving root (the one with the larger area).
    fn union(&mut self, a: u16, b: u16) -> u16 {
        if a == b {
            return a;
        }
        let (la, lb) = (self.labels[usize::from(a)], self.labels[usize::from(b)]);
        let (root, child, lc) = if la.area >= lb.area {
            (a, b, lb)
        } else {
            (b, a, la)
        };
        let r = &mut self.labels[usize::from(root)];
        r.area += lc.area;
        r.sum_x2 += lc.sum_x2;
        r.sum_y += lc.sum_y;
        r.x_min = r.x_min.min(lc.x_min);
        r.x_max = r.x_max.max(lc.x_max);
        r.y_min = r.y_min.min(lc.y_min);
        r.y_max = r.y_max.max(lc.y_max);
        self.labels[usize::from(child)].parent = root;
        root
    }

    fn add_run(&mut self, root: u16, run: &Run, y: u16) {
        let len = u32::from(run.x1 - run.x0) + 1;
        let l = &mut self.labels[usize::from(root)];
        l.area += len;
        l.sum_x2 += u64::from(len) * (u64::from(run.x0) + u64::from(run.x1));
        l.sum_y += u64::from(len) * u64::from(y);
        l.x_min = l.x_min.min(run.x0);
        l.x_max = l.x_max.max(run.x1);
        l.y_min = l.y_min.min(y);
        l.y_max = l.y_max.max(y);
    }

    /// Returns `id` to the free list unless its component is alive in the current row; a
    /// finished root is first handed to `sink`. Labels already free are skipped.
    fn release<F: FnMut(u8, Blob)>(&mut self, id: u16, sink: &mut F) {
        let Some(l) = self.labels.get_mut(usize::from(id)) else {
            return;
        };
        if !l.in_use || (l.parent == id && l.alive == self.stamp) {
            return;
        }
        l.in_use = false;
        if l.parent == id {
            sink(l.class, l.blob());
        }
        if let Some(slot) = self.free.get_mut(self.free_len) {
            *slot = id;
            self.free_len += 1;
        }
    }
}

/// The row-by-row labeller.
///
/// All-zero bytes are a valid (empty) value of this type: keep every field an integer, bool
/// or array of those (`Perception::init_in_place` relies on it).
pub struct Components {
    rows: [RunRow; 2],
    /// Index in `rows` of the row being filled.
    cur: usize,
    forest: Forest,
    /// 1 for 8-connectivity, 0 for 4-connectivity.
    reach: u16,
    /// Runs dropped because no label was free (cannot happen while the capacity argument in
    /// the module doc holds).
    pub dropped_runs: u32,
}

impl Components {
    #[cfg(test)]
    pub const EMPTY: Components = Components {
        rows: [RunRow::EMPTY, RunRow::EMPTY],
        cur: 0,
        forest: Forest {
            labels: [Label::FREE; MAX_LABELS],
            free: [0; MAX_LABELS],
            free_len: 0,
            stamp: 0,
        },
        reach: 1,
        dropped_runs: 0,
    };

    /// Forgets everything; call before the first row of a frame.
    pub fn start_frame(&mut self, connectivity: Connectivity) {
        self.forest.reset();
        self.rows[0].len = 0;
        self.rows[1].len = 0;
        self.cur = 0;
        self.reach = match connectivity {
            Connectivity::Four => 0,
            Connectivity::Eight => 1,
        };
        self.dropped_runs = 0;
    }

    /// The run buffer to fill with the next row's runs.
    pub fn current_row_mut(&mut self) -> &mut RunRow {
        &mut self.rows[self.cur & 1]
    }

    /// Links the current row (row `y`) to the previous one, hands every component that ended
    /// in the previous row to `sink`, and makes the current row the previous one.
    pub fn link_row<F: FnMut(u8, Blob)>(&mut self, y: u16, sink: &mut F) {
        let (r0, r1) = self.rows.split_at_mut(1);
        let (prev, cur) = if self.cur & 1 == 0 {
            (&r1[0], &mut r0[0])
        } else {
            (&r0[0], &mut r1[0])
        };
        let forest = &mut self.forest;
        forest.stamp = forest.stamp.wrapping_add(1);
        let k = self.reach;
        let prev_runs = prev.as_slice();
        let mut j = 0usize;
        for c in cur.as_mut_slice() {
            while j < prev_runs.len() && prev_runs[j].x1 + k < c.x0 {
                j += 1;
            }
            let mut root = NO_LABEL;
            for p in prev_runs.iter().skip(j) {
                if p.x0 > c.x1 + k {
                    break;
                }
                if p.class != c.class || p.label == NO_LABEL {
                    continue;
                }
                let pr = forest.find(p.label);
                root = if root == NO_LABEL {
                    pr
                } else {
                    forest.union(root, pr)
                };
            }
            if root == NO_LABEL {
                match forest.alloc(c.class) {
                    Some(id) => root = id,
                    None => {
                        self.dropped_runs += 1;
                        c.label = NO_LABEL;
                        continue;
                    }
                }
            }
            forest.add_run(root, c, y);
            c.label = root;
        }
        // Point every current run at its final root and mark those roots alive; labels that
        // were merged away are released (their parents stay intact for later finds).
        let stamp = forest.stamp;
        for c in cur.as_mut_slice() {
            if c.label == NO_LABEL {
                continue;
            }
            let r = forest.find(c.label);
            forest.labels[usize::from(r)].alive = stamp;
            if r != c.label {
                let old = c.label;
                c.label = r;
                forest.release(old, sink);
            }
        }
        // Components of the previous row not continued here are finished.
        for p in prev_runs {
            if p.label != NO_LABEL {
                forest.release(p.label, sink);
            }
        }
        self.cur ^= 1;
    }

    /// Ends the frame: every component still open is finished and handed to `sink`.
    pub fn finish_frame<F: FnMut(u8, Blob)>(&mut self, sink: &mut F) {
        // The last linked row is now the "previous" row; an empty current row ends it all.
        self.current_row_mut().len = 0;
        self.link_row(u16::MAX, sink);
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::boxed::Box;
    use std::vec::Vec;

    /// Labels a frame given as rows of (x0, x1, class) runs.
    fn label(rows: &[&[(u16, u16, u8)]], connectivity: Connectivity) -> Vec<(u8, Blob)> {
        let mut comp = Box::new(Components::EMPTY);
        comp.start_frame(connectivity);
        let mut out = Vec::new();
        let mut sink = |class, blob| out.push((class, blob));
        for (y, runs) in rows.iter().enumerate() {
            let row = comp.current_row_mut();
            row.len = 0;
            for &(x0, x1, class) in runs.iter() {
                row.runs[row.len] = Run {
                    x0,
                    x1,
                    class,
                    label: NO_LABEL,
                };
                row.len += 1;
            }
            comp.link_row(y as u16, &mut sink);
        }
        comp.finish_frame(&mut sink);
        assert_eq!(comp.dropped_runs, 0);
        out
    }

    #[test]
    fn a_u_shape_merges_into_one_blob() {
        // Two arms joined at the bottom: a merge in the last row.
        let blobs = label(
            &[
                &[(0, 1, 1), (5, 6, 1)],
                &[(0, 1, 1), (5, 6, 1)],
                &[(0, 6, 1)],
            ],
            Connectivity::Eight,
        );
        assert_eq!(blobs.len(), 1);
        let (class, b) = blobs[0];
        assert_eq!(class, 1);
        assert_eq!(b.area, 2 * 2 * 2 + 7);
        assert_eq!((b.x_min, b.x_max, b.y_min, b.y_max), (0, 6, 0, 2));
        let cx = (2.0 * (0.5 + 0.5 + 5.5 + 5.5) + 7.0 * 3.0) / 15.0;
        let cy = (4.0 * 0.0 + 4.0 * 1.0 + 7.0 * 2.0) / 15.0;
        assert!(
            (b.cx - cx).abs() < 1e-5 && (b.cy - cy).abs() < 1e-5,
            "{b:?}"
        );
    }

    #[test]
    fn diagonal_touch_depends_on_connectivity() {
        let rows: &[&[(u16, u16, u8)]] = &[&[(0, 1, 1)], &[(2, 3, 1)]];
        assert_eq!(label(rows, Connectivity::Eight).len(), 1);
        assert_eq!(label(rows, Connectivity::Four).len(), 2);
    }

    #[test]
    fn classes_do_not_mix() {
        let blobs = label(&[&[(0, 3, 1)], &[(0, 3, 2)]], Connectivity::Eight);
        assert_eq!(blobs.len(), 2);
        assert!(blobs.iter().all(|(_, b)| b.area == 4));
    }

    #[test]
    fn finished_components_are_reported_as_they_end() {
        // A 2-row blob on top, then a long blob: labels are recycled, many blobs fit.
        let mut rows: Vec<Vec<(u16, u16, u8)>> = Vec::new();
        for i in 0..300u16 {
            rows.push(
                (0..100)
                    .map(|k| (k * 6, k * 6 + 1, 1 + (i % 3) as u8))
                    .collect(),
            );
            if i % 2 == 1 {
                rows.push(Vec::new());
            }
        }
        let refs: Vec<&[(u16, u16, u8)]> = rows.iter().map(|r| r.as_slice()).collect();
        let blobs = label(&refs, Connectivity::Eight);
        // Consecutive rows have different classes: every run is its own component.
        assert_eq!(blobs.len(), 300 * 100);
        assert!(blobs.iter().all(|(_, b)| b.area == 2));
    }

    #[test]
    fn staircase_chains_and_spirals_merge_correctly() {
        // A comb whose teeth are joined one by one from the right in later rows.
        let mut rows: Vec<Vec<(u16, u16, u8)>> = Vec::new();
        let teeth: Vec<(u16, u16, u8)> = (0..50).map(|k| (k * 4, k * 4 + 1, 1)).collect();
        for _ in 0..3 {
            rows.push(teeth.clone());
        }
        for t in (0..50u16).rev() {
            let mut r: Vec<(u16, u16, u8)> = (0..t).map(|k| (k * 4, k * 4 + 1, 1)).collect();
            r.push((t * 4, 199, 1));
            rows.push(r);
        }
        let refs: Vec<&[(u16, u16, u8)]> = rows.iter().map(|r| r.as_slice()).collect();
        let blobs = label(&refs, Connectivity::Four);
        assert_eq!(blobs.len(), 1, "{blobs:?}");
        let expected: u32 = rows
            .iter()
            .flatten()
            .map(|r| u32::from(r.1 - r.0) + 1)
            .sum();
        assert_eq!(blobs[0].1.area, expected);
    }
}
