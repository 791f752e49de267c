//! The release of one move: the guards, its line and `ER` in the batch, the move's
//! prediction for the motion-evidence rule, the stall and floor-block counts, the handshake's
//! deadlines.
//! Never: sends what the guards did not release, or a move after Fault.

use super::*;

impl<A: ApproachPolicy, P: PlanePolicy> Controller<A, P> {
    /// Guards `requested` and releases it with its ER. `predicted` is the effector's image
    /// motion the model expects of the move as requested (`None`: it cannot say); what the
    /// guards leave of the move is its share ([`released_share`]).
    pub(super) fn release(
        &mut self,
        requested: [f32; 5],
        predicted: Option<[f32; 2]>,
        kind: MoveKind,
        t_us: u64,
        tel: &mut Telemetry,
        batch: &mut Batch,
    ) {
        tel.requested_deg = Some(requested);
        if self.iteration.saturating_sub(self.keep.episode_start) >= self.settings.max_iterations {
            return self.fault(FaultReason::IterationLimit);
        }
        let released: Released = match self.guards.guard_move(&requested, &mut tel.guards) {
            Ok(Some(r)) => r,
            Ok(None) => {
                self.stalled_decisions = self.stalled_decisions.saturating_add(1);
                self.floor_blocked = if tel.guards.fired(GuardReport::FLOOR) {
                    self.floor_blocked.saturating_add(1)
                } else {
                    0
                };
                if self.floor_blocked >= FLOOR_BLOCKED_DECISIONS {
                    self.fault(FaultReason::FloorBlocked);
                } else if self.stalled_decisions >= self.settings.max_iterations {
                    self.fault(FaultReason::IterationLimit);
                }
                return;
            }
            Err(Refusal::NonFinite { .. }) => return self.fault(FaultReason::NonFinite),
            Err(_) => return self.fault(FaultReason::Guard),
        };
        if batch.extend_from_slice(&released.line).is_err()
            || batch.extend_from_slice(&self.er_line).is_err()
        {
            batch.clear();
            return self.fault(FaultReason::Guard);
        }
        self.stalled_decisions = 0;
        self.floor_blocked = 0;
        let sent = released.sent_deg();
        tel.sent_deg = Some(sent);
        if let Some(from) = self.reach.last_effector_px {
            let share = released_share(&requested, &sent);
            let p = predicted.map(|motion_px| Prediction { motion_px, share });
            self.evidence.sent(from, p);
        }
        // Set again by `approach_move` when the policy made this move alone.
        self.last_sent_approach = None;
        self.reach.last_move = Some((sent, kind));
        if kind != MoveKind::Plane {
            self.reach.plane_motion.forget_pending();
        }
        self.reach.finish.forget_pending();
        self.iteration = self.iteration.saturating_add(1);
        let span = self.settings.reply_timeout.span_us(released.max_centideg);
        let min_motion_us = self.settings.shortest_motion_us(released.max_centideg);
        self.exchange.sent(t_us, span, min_motion_us);
    }
}
