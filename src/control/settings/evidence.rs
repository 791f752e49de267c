//! The settings of the motion-evidence rule (DESIGN.md §4 invariant 10, issue 24): when a
//! move's measured image motion of the effector disagrees with the model's prediction, and
//! where the effector's marker can be on the next frame.
//!
//! Owns: [`EvidenceSettings`] (a `Copy` sub-struct of `ControlSettings`, keys flat under
//! `[control]` in the config file) and its validation, naming the field.
//! Never: holds run-time state (`control::evidence` does), or reads files.

use super::{err, finite, positive, Problem, SettingsError};

/// The motion-evidence rule's bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvidenceSettings {
    /// A move whose predicted image motion of the effector is shorter than this (px) is not
    /// judged (a few pixels are within the nets' error and the marker's noise).
    pub evidence_min_px: f32,
    /// The measured motion must be at least this share of the predicted motion's length
    /// (of the part the guards let out): else the marker did not move (a decoy, a flood, a
    /// stale picture). A motion more than 120° off the prediction is the wrong way.
    pub evidence_still_share: f32,
    /// The measured motion may differ from the predicted one by at most this many times the
    /// predicted length, plus `evidence_min_px`: else it jumped.
    pub evidence_jump_share: f32,
    /// The effector's gate: with no move outstanding its marker is looked for within this
    /// (px) of where it was last trusted; after a move, within this plus `(1 +
    /// evidence_jump_share)` × the predicted motion's length of where the move started.
    pub effector_gate_px: f32,
    /// The effector's area must be at most this factor of its last trusted area (a flood,
    /// a larger blob of its colour are not it).
    pub effector_area_band: f32,
}

impl EvidenceSettings {
    /// The program's defaults. Why these: over `servo-tools eval --episodes 500 --seed 1`
    /// on every controller, no clean episode has two disagreeing moves in a row (the measured
    /// share of the motion along the prediction and the jump are in the README's evidence
    /// section, measured with these bounds); a decoy, a flood or a marker that does not move
    /// with the arm breaks them by far.
    pub const PROGRAM: EvidenceSettings = EvidenceSettings {
        evidence_min_px: 8.0,
        evidence_still_share: 0.1,
        evidence_jump_share: 3.0,
        effector_gate_px: 40.0,
        effector_area_band: 3.0,
    };

    pub fn validate(&self) -> Result<(), SettingsError> {
        positive("evidence_min_px", self.evidence_min_px)?;
        finite("evidence_still_share", self.evidence_still_share)?;
        if !(self.evidence_still_share > 0.0 && self.evidence_still_share < 1.0) {
            return Err(err("evidence_still_share", Problem::OutOfRange));
        }
        positive("evidence_jump_share", self.evidence_jump_share)?;
        if self.evidence_jump_share > 10.0 {
            return Err(err("evidence_jump_share", Problem::OutOfRange));
        }
        positive("effector_gate_px", self.effector_gate_px)?;
        finite("effector_area_band", self.effector_area_band)?;
        if !(self.effector_area_band > 1.0 && self.effector_area_band <= 100.0) {
            return Err(err("effector_area_band", Problem::OutOfRange));
        }
        Ok(())
    }
}
