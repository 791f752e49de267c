//! Motion evidence (DESIGN.md §4 invariant 10, issue 24): is the effector's marker still
//! evidence of the arm?
//!
//! Owns: [`MotionEvidence`] — the prediction of the effector's image motion for each move
//! released (from the model: the displacement the approach policy was asked for and the
//! joint-1 part's measured image rate, scaled down by what the guards left of the move), the
//! verdict on the first decision frame after the move that sees the effector ([`judge`]), the
//! count of moves in a row whose measured motion disagreed, and the effector's [`Gate`] for
//! the next frame (where its marker can be: near where it was last trusted, or along the
//! move's predicted path; its area within a band of the last trusted one).
//! Never: allocates, reads a clock, or judges a move it cannot predict (a first joint-1 step
//! before joint 1's image rate was measured, an undo): such a move counts neither way.
//!
//! The rule: a move predicted to move the effector by at least `evidence_min_px` must move it
//! at least `evidence_along_share` of that along the prediction, and not jump (differ from
//! the prediction by more than `evidence_jump_share` × its length + `evidence_min_px`). Two
//! such moves in a row that disagree, and the marker is not evidence of the arm any more (a
//! decoy of its colour, a flood, a stale picture, a marker that came off): the controller
//! faults (`marker_implausible`) before it moves again.

use crate::control::settings::EvidenceSettings;
use crate::perception::{Blob, Features, Gate, Marker};

/// Moves in a row whose measured motion disagreed with the prediction that end the run.
pub const DISAGREEING_MOVES: u8 = 2;

/// How a move's measured image motion compares with its prediction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Agrees,
    /// It moved less than `evidence_still_share` of the prediction (at all).
    Still,
    /// It moved more than 120° away from the prediction.
    WrongWay,
    /// It moved much further than predicted, or far off it.
    Jumped,
    /// On the first decision frame after the move, every candidate of its colour lay
    /// outside the gate (where the move could not take it): the move disagreed, and the gate
    /// opens to the whole image (area bound kept) until the marker is seen again.
    OutOfGate,
}

impl Verdict {
    pub fn as_str(&self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees",
            Verdict::Still => "still",
            Verdict::WrongWay => "wrong_way",
            Verdict::Jumped => "jumped",
            Verdict::OutOfGate => "out_of_gate",
        }
    }
}

/// What the model expects of a move: the image motion for the move as requested, and the
/// share of it the guards let out (a clamped joint shortens the move; by how much in the
/// image the model cannot say exactly, so "still" is judged against the shortened motion
/// and "jumped" against the whole).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    pub motion_px: [f32; 2],
    /// In 0..=1.
    pub share: f32,
}

/// The rule for one move: `None` when the prediction is too short (or not finite) to judge.
pub fn judge(p: &Prediction, measured: [f32; 2], s: &EvidenceSettings) -> Option<Verdict> {
    let [px, py] = p.motion_px;
    let whole = libm::hypotf(px, py);
    let released = whole * p.share;
    if released.is_nan() || released < s.evidence_min_px || !whole.is_finite() {
        return None;
    }
    let m = libm::hypotf(measured[0], measured[1]);
    if !m.is_finite() {
        return Some(Verdict::Jumped);
    }
    let along = (measured[0] * px + measured[1] * py) / whole;
    let off = libm::hypotf(measured[0] - px, measured[1] - py);
    Some(if m < s.evidence_still_share * released {
        Verdict::Still
    } else if along < -0.5 * m {
        Verdict::WrongWay
    } else if off > s.evidence_jump_share * whole + s.evidence_min_px {
        Verdict::Jumped
    } else {
        Verdict::Agrees
    })
}

/// One judged move, for telemetry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Judged {
    pub predicted: Prediction,
    pub measured_px: [f32; 2],
    pub verdict: Verdict,
    /// Disagreeing moves in a row after this one.
    pub in_a_row: u8,
}

/// A released move's prediction, waiting for its verdict.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pending {
    from_px: [f32; 2],
    /// `None`: the move cannot be predicted (not judged; the gate is the area bound only).
    predicted: Option<Prediction>,
}

/// Where the effector's marker was last trusted, and its area when last seen whole.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sighting {
    px: [f32; 2],
    /// The area of the last sighting that did not touch the image border (a marker cut by
    /// the border is smaller than it is: its area would make a bound that refuses the marker
    /// back in view whole).
    area: u32,
}

/// The rule's run-time state (see the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotionEvidence {
    pending: Option<Pending>,
    last: Option<Sighting>,
    in_a_row: u8,
    /// After [`Verdict::OutOfGate`]: the gate is open until the marker is seen again.
    reacquire: bool,
}

impl MotionEvidence {
    /// The effector was seen (through the gate) on a frame of `image_size_px`: it is where
    /// it is trusted now.
    pub fn seen(&mut self, effector: &Blob, image_size_px: [u32; 2]) {
        self.reacquire = false;
        let [w, h] = image_size_px;
        let cut = effector.x_min == 0
            || effector.y_min == 0
            || u32::from(effector.x_max) + 1 >= w
            || u32::from(effector.y_max) + 1 >= h;
        let area = match self.last {
            Some(l) if cut => l.area.max(effector.area),
            _ => effector.area,
        };
        self.last = Some(Sighting {
            px: [effector.cx, effector.cy],
            area,
        });
    }

    /// A frame's features as the controller may use them: before the effector was first
    /// trusted, more than one candidate of its colour is no effector (which is the arm's
    /// marker cannot be told: wait for one).
    pub fn trusted(&self, f: &Features) -> Features {
        let mut f = *f;
        if !self.tracking() && f.effector.seen > 1 {
            f.markers[Marker::Effector as usize] = None;
        }
        f
    }

    /// True once the effector was trusted at least once (the gate is on from then).
    pub fn tracking(&self) -> bool {
        self.last.is_some()
    }

    /// A move went out from the decision frame where the effector was at `from_px`, with the
    /// image motion the model predicts for it (`None`: no prediction).
    pub fn sent(&mut self, from_px: [f32; 2], predicted: Option<Prediction>) {
        let ok = |p: &Prediction| {
            p.motion_px.iter().all(|v| v.is_finite()) && (0.0..=1.0).contains(&p.share)
        };
        self.pending = Some(Pending {
            from_px,
            predicted: predicted.filter(ok),
        });
    }

    /// The first decision frame after a move sees the effector at `at_px`: the verdict on the
    /// move, if it was judged. A move not judged leaves the count as it was.
    pub fn decide(&mut self, at_px: [f32; 2], s: &EvidenceSettings) -> Option<Judged> {
        let pending = self.pending.take()?;
        let predicted = pending.predicted?;
        let measured = [at_px[0] - pending.from_px[0], at_px[1] - pending.from_px[1]];
        let verdict = judge(&predicted, measured, s)?;
        self.in_a_row = if verdict == Verdict::Agrees {
            0
        } else {
            self.in_a_row.saturating_add(1)
        };
        Some(Judged {
            predicted,
            measured_px: measured,
            verdict,
            in_a_row: self.in_a_row,
        })
    }

    /// The first decision frame after a move found candidates of the effector's colour,
    /// all refused by the gate: if the move was predicted, it disagreed
    /// ([`Verdict::OutOfGate`]; measured: not finite) and the gate opens.
    pub fn refused(&mut self) -> Option<Judged> {
        let predicted = self.pending?.predicted?;
        self.pending = None;
        self.in_a_row = self.in_a_row.saturating_add(1);
        self.reacquire = true;
        Some(Judged {
            predicted,
            measured_px: [f32::NAN; 2],
            verdict: Verdict::OutOfGate,
            in_a_row: self.in_a_row,
        })
    }

    /// Disagreeing moves in a row so far.
    pub fn in_a_row(&self) -> u8 {
        self.in_a_row
    }

    /// Too many moves in a row disagreed: no further motion.
    pub fn exhausted(&self) -> bool {
        self.in_a_row >= DISAGREEING_MOVES
    }

    /// Where the effector's marker can be on the next frame (`None` before it was first
    /// trusted: the largest candidate, and the controller asks for it to be the only one).
    /// Its area at most `effector_area_band` × the last trusted one (a flood, a larger blob
    /// of its colour); its centroid within `effector_gate_px` of where it was last trusted
    /// or, after a move, of where the move started plus what a move that did not jump can
    /// travel, `(1 + evidence_jump_share)` × the predicted motion (a move the model cannot
    /// predict: anywhere in view).
    pub fn gate(&self, s: &EvidenceSettings) -> Option<Gate> {
        let last = self.last?;
        let area_max = (last.area as f32 * s.effector_area_band).min(u32::MAX as f32) as u32;
        let (center_px, radius_px) = match self.pending {
            _ if self.reacquire => (last.px, f32::INFINITY),
            None => (last.px, s.effector_gate_px),
            Some(Pending {
                from_px,
                predicted: Some(p),
            }) => {
                let whole = libm::hypotf(p.motion_px[0], p.motion_px[1]);
                (
                    from_px,
                    s.effector_gate_px + (1.0 + s.evidence_jump_share) * whole,
                )
            }
            Some(Pending {
                predicted: None, ..
            }) => (last.px, f32::INFINITY),
        };
        Some(Gate {
            center_px,
            radius_px,
            area_min: 0,
            area_max,
        })
    }
}

/// The share of a move the guards let out: the smallest ratio sent/requested over the joints
/// that were asked to move (1 when nothing was cut; a clamped joint shortens the move, and
/// the image motion predicted for it with it).
pub fn released_share(requested: &[f32; 5], sent: &[f32; 5]) -> f32 {
    let mut share = 1.0f32;
    for (&r, &s) in requested.iter().zip(sent.iter()) {
        if libm::fabsf(r) > 1e-3 {
            let k = s / r;
            share = share.min(if k.is_finite() { k.max(0.0) } else { 0.0 });
        }
    }
    share.min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: EvidenceSettings = EvidenceSettings::PROGRAM;

    const SIZE: [u32; 2] = [640, 480];

    fn blob(area: u32, cx: f32, cy: f32) -> Blob {
        Blob {
            area,
            cx,
            cy,
            x_min: 10,
            y_min: 10,
            x_max: 20,
            y_max: 20,
        }
    }

    fn p(x: f32, y: f32) -> Option<Prediction> {
        Some(Prediction {
            motion_px: [x, y],
            share: 1.0,
        })
    }

    #[test]
    fn the_rule_names_each_way_of_disagreeing() {
        let j = |m: [f32; 2]| judge(&p(40.0, 0.0).unwrap(), m, &S);
        assert_eq!(j([36.0, 5.0]), Some(Verdict::Agrees));
        assert_eq!(j([12.0, -15.0]), Some(Verdict::Agrees), "the nets' error");
        assert_eq!(j([0.5, 0.2]), Some(Verdict::Still));
        assert_eq!(j([-30.0, 0.0]), Some(Verdict::WrongWay));
        assert_eq!(j([-10.0, 12.0]), Some(Verdict::WrongWay));
        assert_eq!(j([170.0, 0.0]), Some(Verdict::Jumped));
        assert_eq!(j([f32::NAN, 0.0]), Some(Verdict::Jumped));
        // Too short a prediction is not judged, whatever was measured.
        let short = |x: f32, share: f32| Prediction {
            motion_px: [x, 0.0],
            share,
        };
        assert_eq!(judge(&short(5.0, 1.0), [-100.0, 0.0], &S), None);
        assert_eq!(
            judge(&short(40.0, 0.1), [0.0, 0.0], &S),
            None,
            "clamped to 4 px"
        );
        assert_eq!(judge(&short(f32::NAN, 1.0), [0.0, 0.0], &S), None);
        // A clamped move: still against what was let out, a jump against the whole.
        assert_eq!(
            judge(&short(100.0, 0.5), [4.0, 0.0], &S),
            Some(Verdict::Still)
        );
        assert_eq!(
            judge(&short(100.0, 0.5), [6.0, 0.0], &S),
            Some(Verdict::Agrees)
        );
        assert_eq!(
            judge(&short(100.0, 0.5), [300.0, 0.0], &S),
            Some(Verdict::Agrees)
        );
    }

    #[test]
    fn two_disagreeing_moves_in_a_row_exhaust_it_and_an_agreeing_one_resets() {
        let mut ev = MotionEvidence::default();
        ev.seen(&blob(230, 100.0, 100.0), SIZE);
        ev.sent([100.0, 100.0], p(30.0, 0.0));
        let j = ev.decide([100.2, 100.0], &S).unwrap();
        assert_eq!((j.verdict, j.in_a_row), (Verdict::Still, 1));
        assert!(!ev.exhausted());
        // A move that cannot be predicted counts neither way.
        ev.sent([100.2, 100.0], None);
        assert_eq!(ev.decide([140.0, 100.0], &S), None);
        assert_eq!(ev.in_a_row(), 1);
        ev.sent([140.0, 100.0], p(30.0, 0.0));
        assert_eq!(
            ev.decide([168.0, 101.0], &S).unwrap().verdict,
            Verdict::Agrees
        );
        assert_eq!(ev.in_a_row(), 0);
        for k in 1..=2 {
            ev.sent([168.0, 101.0], p(0.0, 25.0));
            assert_eq!(ev.decide([168.0, 101.3], &S).unwrap().in_a_row, k);
        }
        assert!(ev.exhausted());
        // No pending move: nothing to decide.
        assert_eq!(ev.decide([0.0, 0.0], &S), None);
    }

    #[test]
    fn the_gate_follows_the_prediction_and_the_area() {
        let mut ev = MotionEvidence::default();
        assert_eq!(ev.gate(&S), None, "no gate before the effector was trusted");
        ev.seen(&blob(200, 100.0, 100.0), SIZE);
        let g = ev.gate(&S).unwrap();
        assert_eq!((g.center_px, g.radius_px), ([100.0, 100.0], 40.0));
        assert_eq!((g.area_min, g.area_max), (0, 600));
        ev.sent([100.0, 100.0], p(30.0, 40.0));
        let g = ev.gate(&S).unwrap();
        assert_eq!(g.center_px, [100.0, 100.0]);
        assert_eq!(g.radius_px, 40.0 + 4.0 * 50.0);
        assert!(g.admits(&blob(250, 130.0, 140.0)), "where it was predicted");
        assert!(!g.admits(&blob(250, 500.0, 300.0)), "a blob far off");
        assert!(
            !g.admits(&blob(307_200, 130.0, 140.0)),
            "a flood of the colour"
        );
        assert!(
            !g.admits(&blob(804, 130.0, 140.0)),
            "a larger disc of the colour"
        );
        ev.sent([100.0, 100.0], None);
        let g = ev.gate(&S).unwrap();
        assert!(g.admits(&blob(250, 600.0, 400.0)) && !g.admits(&blob(900, 100.0, 100.0)));
        // Refused after an unpredicted move: the gate was open already, nothing is judged.
        assert_eq!(ev.refused(), None);
    }

    #[test]
    fn a_marker_cut_by_the_border_keeps_the_area_it_had_whole() {
        let mut ev = MotionEvidence::default();
        ev.seen(&blob(230, 100.0, 100.0), SIZE);
        let sliver = Blob {
            y_max: 479,
            ..blob(20, 100.0, 476.0)
        };
        ev.seen(&sliver, SIZE);
        let g = ev.gate(&S).unwrap();
        assert_eq!(g.center_px, [100.0, 476.0]);
        assert_eq!(
            g.area_max, 690,
            "3 × the whole marker's 230, not the sliver's 20"
        );
        // Seen whole again, smaller (further away): the bound follows it.
        ev.seen(&blob(150, 100.0, 400.0), SIZE);
        assert_eq!(ev.gate(&S).unwrap().area_max, 450);
    }

    #[test]
    fn everything_out_of_the_gate_after_a_move_is_a_disagreement_and_opens_the_gate() {
        let mut ev = MotionEvidence::default();
        ev.seen(&blob(200, 100.0, 100.0), SIZE);
        ev.sent([100.0, 100.0], p(10.0, 0.0));
        let j = ev.refused().unwrap();
        assert_eq!((j.verdict, j.in_a_row), (Verdict::OutOfGate, 1));
        assert!(j.measured_px[0].is_nan());
        let g = ev.gate(&S).unwrap();
        assert!(
            g.admits(&blob(250, 600.0, 400.0)),
            "open to the whole image"
        );
        assert!(
            !g.admits(&blob(900, 600.0, 400.0)),
            "the area bound is kept"
        );
        // Seen again: the gate closes around it; the next move out of it ends the rule.
        ev.seen(&blob(250, 600.0, 400.0), SIZE);
        assert_eq!(ev.gate(&S).unwrap().radius_px, 40.0);
        ev.sent([600.0, 400.0], p(10.0, 0.0));
        assert_eq!(ev.refused().unwrap().in_a_row, 2);
        assert!(ev.exhausted());
        // No move waiting: nothing to judge.
        assert_eq!(ev.refused(), None);
    }
}
