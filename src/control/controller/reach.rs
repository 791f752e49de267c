//! The controller's visibility state and its bounded undo (issue 14; the rules are in the
//! parent module's doc, "Plane" and "Undo").
//!
//! Owns: [`Reach`] (the joint-1 image-motion estimate, the local Jacobian, the object as last
//! seen clear of the effector, the last move for the undo, the undos left) and the undo
//! decision on the first decision frame after a move.
//! Never: sends anything but through the controller's `release` (the guards), or undoes a
//! move more than once.

use super::{Batch, ControlSettings, Controller, State, Telemetry};
use crate::control::finish::LocalJacobian;
use crate::control::policy::{ApproachPolicy, PlanePolicy};
use crate::control::visibility::{ObjectMemory, PlaneMotion};
use crate::perception::Blob;

/// What kind of move went out last.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum MoveKind {
    Plane,
    Approach,
    /// The plane step that reaches the plane, with the first approach move.
    PlaneApproach,
    Undo,
}

/// The controller's visibility state (issue 14): the joint-1 image-motion estimate, the last
/// move (its re-parsed increments, for a bounded undo), the undos left, and the shrink of the
/// approach displacement after an approach move had to be undone.
#[derive(Clone, Copy, Debug)]
pub(super) struct Reach {
    pub(super) plane_motion: PlaneMotion,
    /// The move released before the current decision, until a decision frame sees every
    /// needed marker.
    pub(super) last_move: Option<([f32; 5], MoveKind)>,
    pub(super) undos_left: u8,
    pub(super) approach_scale: f32,
    /// The last plane-state move was an approach move pulling the effector back into view.
    pub(super) pulled_back: bool,
    /// Hold was entered because a move took a needed marker out of the image.
    pub(super) lost_by_move: bool,
    /// The local Jacobian of the effector's image position and ℓ over joints 1–4.
    pub(super) finish: LocalJacobian,
    pub(super) object_memory: ObjectMemory,
    /// Where the effector was last seen (any frame, moving or not): a move took it out of the
    /// image only if that was near the border; elsewhere it is occluded (plain Hold).
    pub(super) last_effector_px: Option<[f32; 2]>,
    /// Moves with a joint-1 part for the depth this episode (at most `depth_max_moves`).
    pub(super) depth_moves: u8,
}

impl Reach {
    pub(super) fn new(settings: &ControlSettings) -> Self {
        Self {
            plane_motion: PlaneMotion::default(),
            last_move: None,
            undos_left: settings.reach.undo_limit,
            approach_scale: 1.0,
            pulled_back: false,
            lost_by_move: false,
            finish: LocalJacobian::default(),
            object_memory: ObjectMemory::default(),
            last_effector_px: None,
            depth_moves: 0,
        }
    }
}

/// A joint-1 step shortened below this (degrees, or below the wanted step if that is
/// smaller) is not worth an iteration: the approach pulls the effector back first.
pub(super) const MIN_PLANE_STEP_DEG: f32 = 1.0;

impl<A: ApproachPolicy, P: PlanePolicy> Controller<A, P> {
    /// The first decision frame after a move: if a marker the state needs is missing, the
    /// move took it out of the image. Undo it once (the exact negation of its re-parsed
    /// increments, through the guards like any move) while `undo_limit` allows, and make the
    /// next such move smaller; otherwise (or after an undo that did not bring it back) Hold,
    /// whose timeout is then Fault `marker_left_image`. Returns whether it sent the undo.
    pub(super) fn undo_if_lost(
        &mut self,
        effector: Option<&Blob>,
        object: Option<&Blob>,
        fixed: Option<&Blob>,
        t_us: u64,
        tel: &mut Telemetry,
        batch: &mut Batch,
    ) -> bool {
        let others = match self.state {
            State::Plane => object.is_some() && fixed.is_some(),
            State::Approach => object.is_some(),
            _ => return false,
        };
        let Some((sent, kind)) = self.reach.last_move.take() else {
            return false;
        };
        // Only the effector moves: a move can take it (and nothing else) out of the image,
        // and then it was last seen near the border. Missing anywhere else, or another marker
        // missing, is an occlusion: the plain Hold.
        if effector.is_some() || !others || !self.effector_left_near_border() {
            return false;
        }
        // Lost after an undo, or after a move with the undos used up: the timeout says so.
        // (With `undo_limit` 0 a lost marker is the plain Hold of DESIGN.md §3.)
        if kind == MoveKind::Undo || self.reach.undos_left == 0 {
            self.reach.lost_by_move = self.settings.reach.undo_limit > 0;
            return false;
        }
        self.reach.undos_left -= 1;
        match kind {
            MoveKind::Plane => {
                self.reach.plane_motion.undone(sent[0]);
                if let Some(d) = self.effector_border_distance() {
                    self.reach.plane_motion.lost_at(d);
                }
            }
            MoveKind::PlaneApproach => {
                self.reach.plane_motion.undone(sent[0]);
                if let Some(d) = self.effector_border_distance() {
                    self.reach.plane_motion.lost_at(d);
                }
                self.reach.approach_scale *= 0.5;
            }
            _ => self.reach.approach_scale *= 0.5,
        }
        let undo = sent.map(|v| -v);
        // An undo is not judged: the move it undoes took the marker out of sight.
        self.release(undo, None, MoveKind::Undo, t_us, tel, batch);
        true
    }

    /// The effector was last seen within twice `border_margin_px` of the image border.
    fn effector_left_near_border(&self) -> bool {
        self.effector_border_distance()
            .is_some_and(|d| d < 2.0 * self.settings.reach.border_margin_px)
    }

    /// Distance (px) from where the effector was last seen to the nearest image border.
    fn effector_border_distance(&self) -> Option<f32> {
        let r = &self.settings.reach;
        let [u, v] = self.reach.last_effector_px?;
        let [w, h] = [r.image_size_px[0] as f32, r.image_size_px[1] as f32];
        Some(u.min(v).min(w - u).min(h - v))
    }
}
