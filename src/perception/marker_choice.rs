//! The choice of one blob per marker among the finished components of a frame.
//!
//! Owns: the rule (see [`MarkerSpec`]): a component is a candidate for a marker when it is of
//! the marker's colour class, has `area ≥ min_area`, and its centroid is inside the marker's
//! ROI — or, for a marker without ROI, outside the ROIs of the other markers of the same
//! class; the largest candidate wins, the first finished on ties. Components are considered
//! one by one as they finish, so no list of components is needed for the choice.
//! The effector's candidates are also counted, and may be held to a [`Gate`] (where the
//! controller says the marker can be on this frame, issue 24): a candidate outside it is
//! refused (and counted), so a larger blob of the marker's colour elsewhere in view (a red
//! sleeve, a reflection, a flood of the colour) is never taken for it.
//! Never: allocates, or looks at pixels.

use super::features::{Blob, EffectorCandidates, MARKERS};
use super::settings::{MarkerSpec, PerceptionSettings, Roi};

/// Where the effector's marker can be on the next frame: its centroid within `radius_px` of
/// `center_px`, its area within `area_min..=area_max` pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gate {
    pub center_px: [f32; 2],
    pub radius_px: f32,
    pub area_min: u32,
    pub area_max: u32,
}

impl Gate {
    /// True when `blob` lies in the gate (a non-finite gate admits nothing).
    pub fn admits(&self, blob: &Blob) -> bool {
        let (dx, dy) = (blob.cx - self.center_px[0], blob.cy - self.center_px[1]);
        dx * dx + dy * dy <= self.radius_px * self.radius_px
            && blob.area >= self.area_min
            && blob.area <= self.area_max
    }
}

/// Per-frame best candidates and the fixed rule data.
#[derive(Clone, Copy, Debug)]
pub struct MarkerChoice {
    class_of_marker: [u8; 3],
    min_area: [u32; 3],
    roi: [Option<Roi>; 3],
    /// For each marker, the ROIs it must stay out of (those of other markers of its class
    /// when it has no ROI itself).
    excluded: [[Option<Roi>; 2]; 3],
    best: [Option<Blob>; 3],
    /// The effector's gate for the next frames (`None`: any candidate).
    gate: Option<Gate>,
    effector: EffectorCandidates,
}

impl MarkerChoice {
    /// The rule for `settings` (validated), with markers mapped to classes by the table.
    pub fn new(settings: &PerceptionSettings, class_of_marker: [u8; 3]) -> Self {
        let spec = |i: usize| -> &MarkerSpec { &settings.markers[i] };
        let mut excluded = [[None; 2]; 3];
        for m in MARKERS {
            let i = m as usize;
            if spec(i).roi.is_some() {
                continue;
            }
            let mut k = 0;
            for n in MARKERS {
                let j = n as usize;
                if j != i && class_of_marker[j] == class_of_marker[i] {
                    if let (Some(r), Some(slot)) = (spec(j).roi, excluded[i].get_mut(k)) {
                        *slot = Some(r);
                        k += 1;
                    }
                }
            }
        }
        MarkerChoice {
            class_of_marker,
            min_area: [spec(0).min_area, spec(1).min_area, spec(2).min_area],
            roi: [spec(0).roi, spec(1).roi, spec(2).roi],
            excluded,
            best: [None; 3],
            gate: None,
            effector: EffectorCandidates::default(),
        }
    }

    /// Holds the effector's candidates to `gate` from the next frame on (`None`: no gate).
    pub fn set_effector_gate(&mut self, gate: Option<Gate>) {
        self.gate = gate;
    }

    /// Forgets the previous frame's candidates.
    pub fn start_frame(&mut self) {
        self.best = [None; 3];
        self.effector = EffectorCandidates::default();
    }

    /// Offers one finished component of class `class`.
    pub fn consider(&mut self, class: u8, blob: &Blob) {
        for i in 0..3 {
            if self.class_of_marker[i] != class || blob.area < self.min_area[i] {
                continue;
            }
            let inside = match self.roi[i] {
                Some(r) => r.contains(blob.cx, blob.cy),
                None => !self.excluded[i]
                    .iter()
                    .flatten()
                    .any(|r| r.contains(blob.cx, blob.cy)),
            };
            if !inside {
                continue;
            }
            if i == 0 {
                self.effector.seen = self.effector.seen.saturating_add(1);
                if self.gate.is_some_and(|g| !g.admits(blob)) {
                    self.effector.refused = self.effector.refused.saturating_add(1);
                    continue;
                }
            }
            if self.best[i].is_none_or(|b| blob.area > b.area) {
                self.best[i] = Some(*blob);
            }
        }
    }

    /// The chosen blob per marker (indexed by `Marker as usize`).
    pub fn chosen(&self) -> [Option<Blob>; 3] {
        self.best
    }

    /// What the choice saw of the effector's colour on this frame.
    pub fn effector_candidates(&self) -> EffectorCandidates {
        self.effector
    }

    /// The smallest `min_area` over the markers of `class` (`u32::MAX` if none).
    pub fn min_area_of_class(&self, class: u8) -> u32 {
        (0..3)
            .filter(|&i| self.class_of_marker[i] == class)
            .map(|i| self.min_area[i])
            .min()
            .unwrap_or(u32::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::settings::THESIS_FIXED_ROI;

    fn blob(area: u32, cx: f32, cy: f32) -> Blob {
        Blob {
            area,
            cx,
            cy,
            ..Blob::default()
        }
    }

    #[test]
    fn largest_above_min_area_wins_first_on_ties() {
        let mut c = MarkerChoice::new(&PerceptionSettings::default(), [1, 2, 3]);
        c.start_frame();
        c.consider(1, &blob(10, 1.0, 1.0)); // below min area
        c.consider(1, &blob(100, 2.0, 2.0));
        c.consider(1, &blob(300, 3.0, 3.0));
        c.consider(1, &blob(300, 4.0, 4.0));
        c.consider(2, &blob(50, 5.0, 5.0));
        let chosen = c.chosen();
        assert_eq!(chosen[0].map(|b| b.cx), Some(3.0));
        assert_eq!(chosen[1].map(|b| b.area), Some(50));
        assert_eq!(chosen[2], None);
        c.start_frame();
        assert_eq!(c.chosen(), [None; 3]);
    }

    #[test]
    fn red_red_split_by_roi() {
        let s = PerceptionSettings::thesis_red_red();
        let mut c = MarkerChoice::new(&s, [1, 2, 1]);
        c.start_frame();
        // The fixed mark is the larger red blob, inside its ROI.
        c.consider(1, &blob(1400, 174.0, 134.0));
        c.consider(1, &blob(230, 495.0, 434.0));
        c.consider(1, &blob(40, 600.0, 20.0));
        let chosen = c.chosen();
        assert_eq!(
            chosen[0].map(|b| b.area),
            Some(230),
            "effector ignores the fixed ROI"
        );
        assert_eq!(chosen[2].map(|b| b.area), Some(1400));
        assert!(THESIS_FIXED_ROI.contains(174.0, 134.0));
        assert_eq!(
            c.effector_candidates(),
            EffectorCandidates {
                seen: 2,
                refused: 0
            },
            "the fixed mark in its ROI is no candidate for the effector"
        );
        assert_eq!(c.min_area_of_class(1), 20);
        assert_eq!(c.min_area_of_class(3), u32::MAX);
    }

    #[test]
    fn gate_refuses_a_larger_blob_elsewhere_and_a_flood() {
        let mut c = MarkerChoice::new(&PerceptionSettings::default(), [1, 2, 3]);
        c.set_effector_gate(Some(Gate {
            center_px: [100.0, 100.0],
            radius_px: 30.0,
            area_min: 100,
            area_max: 400,
        }));
        c.start_frame();
        c.consider(1, &blob(230, 110.0, 95.0)); // the marker, in the gate
        c.consider(1, &blob(900, 400.0, 300.0)); // a larger red blob elsewhere
        c.consider(1, &blob(307_200, 105.0, 100.0)); // a flood: in place, far too large
        assert_eq!(c.chosen()[0].map(|b| b.area), Some(230));
        assert_eq!(
            c.effector_candidates(),
            EffectorCandidates {
                seen: 3,
                refused: 2
            }
        );
        // Without the gate the largest wins, as before.
        c.set_effector_gate(None);
        c.start_frame();
        c.consider(1, &blob(230, 110.0, 95.0));
        c.consider(1, &blob(900, 400.0, 300.0));
        assert_eq!(c.chosen()[0].map(|b| b.area), Some(900));
        assert_eq!(c.effector_candidates().refused, 0);
    }

    #[test]
    fn a_non_finite_gate_admits_nothing() {
        let g = Gate {
            center_px: [f32::NAN, 0.0],
            radius_px: 10.0,
            area_min: 0,
            area_max: u32::MAX,
        };
        assert!(!g.admits(&blob(100, 0.0, 0.0)));
    }
}
