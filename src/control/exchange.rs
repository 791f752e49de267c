//! The motion handshake's rules on frame time: one request outstanding, its reply deadline,
//! and the frames that may not be decided on after the reply.
//!
//! Owns: [`Exchange`] — the outstanding request (at most one, ever) with its deadline, the
//! settle count after its reply, and the stop check (DESIGN.md §4, invariant 9: the reply
//! alone does not prove the arm has stopped, since no public source says the controller
//! holds `ER` until the move ends; the image must agree, and the move's shortest travel time
//! must have passed) — and the verdict for each frame ([`Phase`], or the [`FaultReason`] that
//! ends the run). The controller and every host that moves the arm
//! outside the controller (`collect`'s babbling moves, through `runner::Seams::request`) use
//! this one copy of the rules.
//! Never: reads a clock (all times are frame timestamps), looks at the bytes of a reply (the
//! reply intake parses them), or forgets a reply: a reply nobody waits for is a fault.

use servo_hal::reply::ErReply;

use super::telemetry::FaultReason;

/// What a frame is, as far as the handshake goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// The reply of the outstanding request has not arrived (the deadline has not passed).
    Awaiting,
    /// The reply arrived with this frame: the frame was captured before the controller said
    /// the move was done, so it is not a decision frame.
    Replied,
    /// One of the settle frames after a reply, or a frame on which the image does not yet
    /// agree that the arm has stopped.
    Settling,
    /// Nothing outstanding, settled and stopped: this frame may be decided on.
    Ready,
}

/// When a move counts as finished, besides its reply (see [`crate::control::ControlSettings`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StopRule {
    /// Frames skipped after the reply.
    pub settle_frames: u16,
    /// How far the effector's centroid may be from where a still run began and still count as
    /// still (px). Measured from the run's first frame, not frame to frame, so a slow creep
    /// (less than this per frame) still ends the run.
    pub still_px: f32,
    /// Frames in a row that must stay within `still_px` of the run's first frame (0: the reply
    /// and the settle frames suffice).
    pub still_frames: u16,
}

impl StopRule {
    /// Settle frames only (hosts that do not look at the image while they wait).
    pub const fn settle(settle_frames: u16) -> StopRule {
        StopRule {
            settle_frames,
            still_px: 0.0,
            still_frames: 0,
        }
    }
}

/// The outstanding request, the settle count and the stop check (see the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Exchange {
    /// Frame time the outstanding request went out with.
    sent_us: Option<u64>,
    /// Frame time after which the outstanding request's reply is overdue (and, after the
    /// reply, by which the image must have agreed that the arm stopped).
    deadline_us: Option<u64>,
    settle_left: u16,
    /// A reply arrived; the stop is not yet confirmed.
    stopping: Option<Stopping>,
    /// Where the effector's centroid was on the first frame of the current still run, and how
    /// many frames since then it has stayed within `still_px` of it.
    anchor: Option<[f32; 2]>,
    still: u16,
}

/// What the stop check waits for after a reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Stopping {
    /// No decision before this frame time (the move's shortest travel time).
    earliest_us: u64,
    /// Fault `no_stop` after it.
    deadline_us: u64,
}

impl Exchange {
    /// Nothing outstanding, nothing to settle.
    pub const fn new() -> Self {
        Exchange {
            sent_us: None,
            deadline_us: None,
            settle_left: 0,
            stopping: None,
            anchor: None,
            still: 0,
        }
    }

    /// A request went out with the frame at `t_us`; its reply is due within `span_us` of
    /// frame time (e.g. [`crate::control::ReplyTimeout::span_us`]); the move it asks for takes
    /// at least `min_motion_us`.
    pub fn sent(&mut self, t_us: u64, span_us: u64, min_motion_us: u64) {
        let deadline = t_us.saturating_add(span_us);
        self.sent_us = Some(t_us);
        self.deadline_us = Some(deadline);
        self.stopping = Some(Stopping {
            earliest_us: t_us.saturating_add(min_motion_us),
            deadline_us: deadline,
        });
    }

    /// The verdict for the frame at `t_us`, given the reply read with it (if any) and the
    /// effector's centroid on it (if seen):
    /// - a reply while none is outstanding → `UnexpectedReply`; a non-zero code → `ArmError`;
    ///   a zero code → [`Phase::Replied`], then `settle_frames` frames of [`Phase::Settling`];
    /// - no reply and the deadline passed → `ReplyTimeout` (a reply on the deadline's frame
    ///   wins);
    /// - after the settle frames, [`Phase::Settling`] until the move's shortest time has
    ///   passed and, on frames that show the effector, it has stayed within `still_px` of one
    ///   place for `still_frames` frames in a row; not so by the deadline → `NoStop`;
    /// - else [`Phase::Awaiting`], or [`Phase::Ready`].
    ///
    /// After an `Err` the exchange is abandoned (nothing outstanding).
    pub fn frame(
        &mut self,
        t_us: u64,
        reply: Option<ErReply>,
        effector: Option<[f32; 2]>,
        rule: &StopRule,
    ) -> Result<Phase, FaultReason> {
        match (effector, self.anchor) {
            (Some([u, v]), Some([au, av])) if libm::hypotf(u - au, v - av) <= rule.still_px => {
                self.still = self.still.saturating_add(1);
            }
            _ => {
                // A new run starts here (or nothing is seen: nothing to compare with).
                self.anchor = effector;
                self.still = 0;
            }
        }
        if let Some(r) = reply {
            if self.deadline_us.take().is_none() {
                self.abandon();
                return Err(FaultReason::UnexpectedReply);
            }
            if !r.is_ok() {
                self.abandon();
                return Err(FaultReason::ArmError);
            }
            self.settle_left = rule.settle_frames;
            return Ok(Phase::Replied);
        }
        if let Some(deadline) = self.deadline_us {
            if t_us > deadline {
                self.abandon();
                return Err(FaultReason::ReplyTimeout);
            }
            return Ok(Phase::Awaiting);
        }
        if self.settle_left > 0 {
            self.settle_left -= 1;
            return Ok(Phase::Settling);
        }
        if let Some(s) = self.stopping {
            let moving = effector.is_some() && self.still < rule.still_frames;
            if t_us < s.earliest_us || moving {
                if t_us > s.deadline_us {
                    self.abandon();
                    return Err(FaultReason::NoStop);
                }
                return Ok(Phase::Settling);
            }
            self.stopping = None;
        }
        Ok(Phase::Ready)
    }

    /// The outstanding request went out later than the frame it was decided on (the host
    /// paused before writing it): its deadline and shortest move time count from `t_us` (the
    /// first frame after the write, which is later) instead. Nothing outstanding: no effect.
    pub fn rebase(&mut self, t_us: u64) {
        let Some(sent) = self.sent_us else { return };
        let shift = t_us.saturating_sub(sent);
        self.sent_us = Some(sent.saturating_add(shift));
        if let Some(d) = &mut self.deadline_us {
            *d = d.saturating_add(shift);
        }
        if let Some(s) = &mut self.stopping {
            s.earliest_us = s.earliest_us.saturating_add(shift);
            s.deadline_us = s.deadline_us.saturating_add(shift);
        }
    }

    /// Forget the outstanding request, the settle count and the stop check (the run has
    /// faulted: nothing will be waited for).
    pub fn abandon(&mut self) {
        self.sent_us = None;
        self.deadline_us = None;
        self.settle_left = 0;
        self.stopping = None;
    }

    /// No reply is awaited.
    pub fn is_idle(&self) -> bool {
        self.deadline_us.is_none()
    }

    /// The frame time after which the outstanding reply is overdue.
    pub fn deadline_us(&self) -> Option<u64> {
        self.deadline_us
    }

    /// Settle frames still to come.
    pub fn settle_left(&self) -> u16 {
        self.settle_left
    }

    /// The reply has arrived but the image does not yet agree that the arm stopped.
    pub fn confirming_stop(&self) -> bool {
        self.deadline_us.is_none() && self.stopping.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: Option<ErReply> = Some(ErReply { code: 0 });

    #[test]
    fn a_reply_then_settle_frames_then_ready() {
        let mut x = Exchange::new();
        assert_eq!(
            x.frame(10, None, None, &StopRule::settle(2)),
            Ok(Phase::Ready)
        );
        x.sent(10, 100, 0);
        assert!(!x.is_idle());
        assert_eq!(
            x.frame(20, None, None, &StopRule::settle(2)),
            Ok(Phase::Awaiting)
        );
        assert_eq!(
            x.frame(30, OK, None, &StopRule::settle(2)),
            Ok(Phase::Replied)
        );
        assert!(x.is_idle());
        assert_eq!(
            x.frame(40, None, None, &StopRule::settle(2)),
            Ok(Phase::Settling)
        );
        assert_eq!(
            x.frame(50, None, None, &StopRule::settle(2)),
            Ok(Phase::Settling)
        );
        assert_eq!(
            x.frame(60, None, None, &StopRule::settle(2)),
            Ok(Phase::Ready)
        );
    }

    #[test]
    fn the_deadline_is_inclusive_and_a_reply_on_it_wins() {
        let mut x = Exchange::new();
        x.sent(0, 100, 0);
        assert_eq!(
            x.frame(100, None, None, &StopRule::settle(0)),
            Ok(Phase::Awaiting)
        );
        assert_eq!(
            x.frame(100, OK, None, &StopRule::settle(0)),
            Ok(Phase::Replied)
        );
        x.sent(100, 100, 0);
        assert_eq!(
            x.frame(201, None, None, &StopRule::settle(0)),
            Err(FaultReason::ReplyTimeout)
        );
        assert!(x.is_idle());
    }

    /// A reply that comes while the arm still moves (a controller that answers ER at once):
    /// the decision waits until the image shows the effector still, and the shortest travel
    /// time has passed; an effector that never stops is a fault by the deadline.
    #[test]
    fn the_image_must_agree_that_the_arm_stopped() {
        let rule = StopRule {
            settle_frames: 1,
            still_px: 0.5,
            still_frames: 2,
        };
        let mut x = Exchange::new();
        x.sent(0, 1000, 0);
        let at = |u: f32| Some([u, 100.0]);
        assert_eq!(x.frame(10, OK, at(10.0), &rule), Ok(Phase::Replied));
        assert_eq!(x.frame(20, None, at(20.0), &rule), Ok(Phase::Settling));
        assert_eq!(x.frame(30, None, at(30.0), &rule), Ok(Phase::Settling));
        assert!(x.confirming_stop());
        assert_eq!(x.frame(40, None, at(30.2), &rule), Ok(Phase::Settling));
        assert_eq!(x.frame(50, None, at(30.1), &rule), Ok(Phase::Ready));
        // Not shown: it cannot be judged and holds nothing back.
        x.sent(50, 1000, 0);
        assert_eq!(x.frame(60, OK, None, &rule), Ok(Phase::Replied));
        assert_eq!(x.frame(70, None, None, &rule), Ok(Phase::Settling));
        assert_eq!(x.frame(80, None, None, &rule), Ok(Phase::Ready));
        // The shortest travel time holds even a still image back.
        x.sent(80, 1000, 100);
        assert_eq!(x.frame(90, OK, at(5.0), &rule), Ok(Phase::Replied));
        for t in [100, 110, 120, 170] {
            assert_eq!(
                x.frame(t, None, at(5.0), &rule),
                Ok(Phase::Settling),
                "t={t}"
            );
        }
        assert_eq!(x.frame(180, None, at(5.0), &rule), Ok(Phase::Ready));
        // Never still: no_stop at the deadline.
        x.sent(200, 50, 0);
        assert_eq!(x.frame(210, OK, at(0.0), &rule), Ok(Phase::Replied));
        assert_eq!(x.frame(220, None, at(9.0), &rule), Ok(Phase::Settling));
        assert_eq!(x.frame(250, None, at(18.0), &rule), Ok(Phase::Settling));
        assert_eq!(
            x.frame(260, None, at(27.0), &rule),
            Err(FaultReason::NoStop)
        );
        assert!(x.is_idle() && !x.confirming_stop());
    }

    /// A creep of less than `still_px` per frame is not still: the run is measured from its
    /// first frame, not frame to frame.
    #[test]
    fn a_slow_creep_is_not_taken_for_still() {
        let rule = StopRule {
            settle_frames: 0,
            still_px: 0.5,
            still_frames: 2,
        };
        let mut x = Exchange::new();
        x.sent(0, 1000, 0);
        let at = |u: f32| Some([u, 100.0]);
        assert_eq!(x.frame(10, OK, at(0.0), &rule), Ok(Phase::Replied));
        // 0.3 px a frame: each step is below still_px, two steps are not.
        for (t, u) in [
            (20, 0.3),
            (30, 0.6),
            (40, 0.9),
            (50, 1.2),
            (60, 1.5),
            (70, 1.8),
        ] {
            assert_eq!(x.frame(t, None, at(u), &rule), Ok(Phase::Settling), "t={t}");
        }
        // It stops: two frames within still_px of the first still one.
        assert_eq!(x.frame(80, None, at(1.8), &rule), Ok(Phase::Settling));
        assert_eq!(x.frame(90, None, at(1.9), &rule), Ok(Phase::Ready));
    }

    /// A request written after a pause counts from the first frame after it.
    #[test]
    fn a_rebased_request_counts_from_the_later_frame() {
        let mut x = Exchange::new();
        x.sent(100, 50, 30);
        x.rebase(1_000);
        // Without the rebase the deadline (150) would have passed long ago.
        assert_eq!(x.deadline_us(), Some(1_050));
        assert_eq!(
            x.frame(1_010, None, None, &StopRule::settle(0)),
            Ok(Phase::Awaiting)
        );
        assert_eq!(
            x.frame(1_020, OK, None, &StopRule::settle(0)),
            Ok(Phase::Replied)
        );
        // The shortest move time (30) counts from 1000 too.
        assert_eq!(
            x.frame(1_025, None, None, &StopRule::settle(0)),
            Ok(Phase::Settling)
        );
        assert_eq!(
            x.frame(1_030, None, None, &StopRule::settle(0)),
            Ok(Phase::Ready)
        );
        x.rebase(5_000);
        assert_eq!(x.deadline_us(), None, "nothing outstanding: no effect");
    }

    #[test]
    fn unexpected_and_error_replies_are_faults() {
        let mut x = Exchange::new();
        assert_eq!(
            x.frame(1, OK, None, &StopRule::settle(0)),
            Err(FaultReason::UnexpectedReply)
        );
        x.sent(1, 10, 0);
        assert_eq!(
            x.frame(2, Some(ErReply { code: 7 }), None, &StopRule::settle(0)),
            Err(FaultReason::ArmError)
        );
        assert_eq!((x.is_idle(), x.settle_left()), (true, 0));
    }
}
