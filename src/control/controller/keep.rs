//! The controller's track mode and its waiting for markers (issue 14, items 5 and 6; the rules
//! are in the parent module's doc): the convergence count, the Watch state's move detection,
//! and the wait that Acquire and Watch report.
//! Never: sends anything (Watch moves nothing; a replan hands over to Plane).

use super::{Blob, Controller, Marker, RunMode, State, Telemetry};
use crate::control::policy::{ApproachPolicy, PlanePolicy};
use crate::control::track::MoveWatch;
use crate::control::visibility::ObjectMemory;
use crate::control::waiting::{MarkerSet, Waiting};

/// The controller's state of track mode and of waiting for markers.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Keep {
    pub(super) convergences: u32,
    pub(super) replans: u32,
    /// `iteration` when the current episode began (0, or at the last replan).
    pub(super) episode_start: u32,
    pub(super) watch: MoveWatch,
    /// The current wait for missing markers began on this frame (Acquire or Watch).
    pub(super) waiting_since_us: Option<u64>,
}

impl<A: ApproachPolicy, P: PlanePolicy> Controller<A, P> {
    /// Approach converged with the object at `object_px`: Done (once), or Watch (track).
    pub(super) fn converged(&mut self, object_px: [f32; 2]) {
        self.keep.convergences = self.keep.convergences.saturating_add(1);
        match self.settings.run.mode {
            RunMode::Once => self.state = State::Done,
            RunMode::Track => {
                self.state = State::Watch;
                self.keep.watch.arm(object_px);
                self.keep.waiting_since_us = None;
            }
        }
    }

    /// Records the markers of `seen` that are missing as this frame's wait (none: the wait
    /// ends) and returns them.
    pub(super) fn report_waiting(
        &mut self,
        seen: [Option<&Blob>; 3],
        t_us: u64,
        tel: &mut Telemetry,
    ) -> MarkerSet {
        let mut missing = MarkerSet::EMPTY;
        for (m, b) in crate::perception::MARKERS.into_iter().zip(seen) {
            if b.is_none() {
                missing = missing.with(m);
            }
        }
        if missing.is_empty() {
            self.keep.waiting_since_us = None;
        } else {
            let since_us = *self.keep.waiting_since_us.get_or_insert(t_us);
            tel.track.waiting = Some(Waiting { missing, since_us });
        }
        missing
    }

    /// One Watch decision frame: true when the object moved and the controller plans again
    /// (the state is then Plane, to decide on this same frame).
    pub(super) fn watch_frame(
        &mut self,
        seen: [Option<&Blob>; 3],
        t_us: u64,
        tel: &mut Telemetry,
    ) -> bool {
        self.report_waiting(seen, t_us, tel);
        let object = seen[Marker::Object as usize].map(|o| [o.cx, o.cy]);
        let observed = self.keep.watch.observe(object, &self.settings.run);
        tel.track.moved_px = observed.moved_px;
        if !observed.replan {
            return false;
        }
        self.keep.replans = self.keep.replans.saturating_add(1);
        // The object moved: where it was last seen clear of the effector is stale.
        self.reach.object_memory = ObjectMemory::default();
        self.reach.depth_moves = 0;
        self.reach.finish.forget_pending();
        self.keep.episode_start = self.iteration;
        self.keep.waiting_since_us = None;
        self.stalled_decisions = 0;
        self.floor_blocked = 0;
        self.done_count = 0;
        self.state = State::Plane;
        true
    }
}
