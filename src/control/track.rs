//! Track mode's Watch: after a convergence, has the object moved? (issue 14, item 5)
//!
//! Owns: [`MoveWatch`], the move detection of the Watch state: the object's image centroid on
//! the frame the controller converged is the reference; the object has moved, and come to
//! rest, when its centroid is more than `track_move_px` from it and within `track_still_px` of
//! the previous frame's on `track_move_frames` consecutive Watch frames. A frame without the
//! object keeps the reference (a hand reaching in may hide it; where it reappears is what
//! counts) and restarts the count. Waiting for rest: a look-and-move step assumes a still
//! target, and the plane net judges a cube that slides away from under the effector from an
//! area the effector still partly covers.
//! Why the object's own displacement and not the image error: at convergence the effector may
//! cover part of the cube, and the error's noise is the sum of two centroids'; the object's
//! displacement from where it was is what "the object moved" means, whatever the tolerance.
//! Never: moves anything (the controller plans again through Plane and the guards), allocates,
//! or reads a clock.

use super::settings::RunSettings;

/// The reference and the count of consecutive frames beyond the threshold.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MoveWatch {
    reference_px: Option<[f32; 2]>,
    /// The object on the previous Watch frame (`None`: not seen there).
    last_px: Option<[f32; 2]>,
    frames: u16,
}

/// What one Watch frame saw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observed {
    /// The object's distance (px) from the reference, if both are known.
    pub moved_px: Option<f32>,
    /// It moved: plan again.
    pub replan: bool,
}

impl MoveWatch {
    /// A convergence: the object was at `object_px`.
    pub fn arm(&mut self, object_px: [f32; 2]) {
        self.reference_px = Some(object_px);
        self.last_px = Some(object_px);
        self.frames = 0;
    }

    /// One Watch frame with the object at `object_px` (`None`: not seen).
    pub fn observe(&mut self, object_px: Option<[f32; 2]>, s: &RunSettings) -> Observed {
        let (Some(p), Some(r)) = (object_px, self.reference_px) else {
            if self.reference_px.is_none() {
                self.reference_px = object_px;
            }
            self.last_px = object_px;
            self.frames = 0;
            return Observed {
                moved_px: None,
                replan: false,
            };
        };
        let d = libm::hypotf(p[0] - r[0], p[1] - r[1]);
        let still = self
            .last_px
            .is_some_and(|l| libm::hypotf(p[0] - l[0], p[1] - l[1]) <= s.track_still_px);
        self.last_px = Some(p);
        // A NaN distance (never from a usable blob) counts as no move.
        if d > s.track_move_px && still {
            self.frames = self.frames.saturating_add(1);
        } else {
            self.frames = 0;
        }
        Observed {
            moved_px: Some(d),
            replan: self.frames >= s.track_move_frames,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_move_needs_the_threshold_on_consecutive_frames() {
        let s = RunSettings {
            track_move_px: 5.0,
            track_move_frames: 3,
            ..RunSettings::PROGRAM
        };
        let mut w = MoveWatch::default();
        w.arm([100.0, 100.0]);
        assert!(!w.observe(Some([104.0, 100.0]), &s).replan);
        // Beyond the threshold but still moving (2 px since the last frame): not counted.
        assert!(!w.observe(Some([106.0, 100.0]), &s).replan);
        assert!(!w.observe(Some([106.0, 100.0]), &s).replan);
        assert!(!w.observe(Some([106.1, 100.0]), &s).replan);
        // Unseen: the count restarts, the reference stays.
        assert!(!w.observe(None, &s).replan);
        assert!(!w.observe(Some([100.0, 110.0]), &s).replan);
        assert!(!w.observe(Some([100.0, 110.0]), &s).replan);
        assert!(!w.observe(Some([100.0, 110.0]), &s).replan);
        let o = w.observe(Some([100.0, 110.0]), &s);
        assert!(o.replan);
        assert_eq!(o.moved_px, Some(10.0));
        // Back within the threshold: no move.
        w.arm([100.0, 110.0]);
        for _ in 0..5 {
            assert!(!w.observe(Some([101.0, 111.0]), &s).replan);
        }
    }

    #[test]
    fn a_sliding_object_is_planned_for_once_it_rests() {
        let s = RunSettings {
            track_move_px: 5.0,
            track_move_frames: 3,
            track_still_px: 0.25,
            ..RunSettings::PROGRAM
        };
        let mut w = MoveWatch::default();
        w.arm([100.0, 100.0]);
        for k in 1..=60 {
            let o = w.observe(Some([100.0 + 0.5 * k as f32, 100.0]), &s);
            assert!(!o.replan, "frame {k}: still sliding");
        }
        // It stopped where the last slide frame put it: three frames at rest.
        let rest = Some([130.0, 100.0]);
        assert!(!w.observe(rest, &s).replan);
        assert!(!w.observe(rest, &s).replan);
        assert!(w.observe(rest, &s).replan);
    }
}
