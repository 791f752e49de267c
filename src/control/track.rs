//! Track mode's Watch: after a convergence, has the object moved? (issue 14, item 5)
//!
//! Owns: [`MoveWatch`], the move detection of the Watch state: the object's image centroid on
//! the frame the controller converged is the reference; the object has moved when its
//! centroid is more than `track_move_px` from it on `track_move_frames` consecutive Watch
//! frames. A frame without the object neither counts nor breaks the count's reference (a
//! hand reaching in may hide it; where it reappears is what counts); it resets the count of
//! consecutive frames.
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
        self.frames = 0;
    }

    /// One Watch frame with the object at `object_px` (`None`: not seen).
    pub fn observe(&mut self, object_px: Option<[f32; 2]>, s: &RunSettings) -> Observed {
        let (Some(p), Some(r)) = (object_px, self.reference_px) else {
            if self.reference_px.is_none() {
                self.reference_px = object_px;
            }
            self.frames = 0;
            return Observed {
                moved_px: None,
                replan: false,
            };
        };
        let d = libm::hypotf(p[0] - r[0], p[1] - r[1]);
        // A NaN distance (never from a usable blob) counts as no move.
        if d > s.track_move_px {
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
        assert!(!w.observe(Some([106.0, 100.0]), &s).replan);
        assert!(!w.observe(Some([106.0, 100.0]), &s).replan);
        // Unseen: the count restarts, the reference stays.
        assert!(!w.observe(None, &s).replan);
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
}
