//! The per-frame telemetry record: every decision of the controller, visible.
//!
//! Owns: [`Telemetry`] (a small `Copy` record, one per [`step`](crate::control::Controller::step)),
//! the controller [`State`] names, [`FaultReason`] with the WORD of the result line, the guard
//! report bits, and an optional JSON-lines writer over `core::fmt::Write` for the std side.
//! Never: formats on the hot path (the controller only fills fields; writing JSON is the
//! logging thread's job), allocates, or holds references.

use crate::control::evidence::Judged;
use crate::perception::EffectorCandidates;
use core::fmt::{self, Write};

use super::waiting::{marker_name, MarkerSet, Waiting};

/// The controller's states (DESIGN.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// Waiting for the start handshake and for all three markers.
    Acquire,
    /// Joint 1 steps towards the plane net's θ1.
    Plane,
    /// Joints 2..4 servo the image error to zero with the zone's nets.
    Approach,
    /// Converged: nothing is ever sent again.
    Done,
    /// A needed marker is lost: no motion; resume when it is seen again.
    Hold,
    /// Watchdog, arm error, link failure or refused command: nothing is ever sent again.
    Fault,
    /// Track mode, after a convergence: no motion; watching the object, planning again when it
    /// moves (see `control::track`).
    Watch,
}

impl State {
    pub fn as_str(&self) -> &'static str {
        match self {
            State::Acquire => "acquire",
            State::Plane => "plane",
            State::Approach => "approach",
            State::Done => "done",
            State::Hold => "hold",
            State::Fault => "fault",
            State::Watch => "watch",
        }
    }
}

/// Why the controller is in Fault. [`as_str`](FaultReason::as_str) is the WORD of
/// `result: failed reason=WORD`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultReason {
    /// Gap between consecutive frame timestamps above `frame_timeout_us` (or the binary's
    /// camera watchdog).
    FrameTimeout,
    /// A frame whose sequence number or timestamp did not increase.
    FrameOrder,
    /// No ER reply within the deadline of the outstanding batch.
    ReplyTimeout,
    /// A needed marker stayed lost longer than `marker_loss_timeout_us`.
    MarkerLost,
    /// The ER reply carried a non-zero code.
    ArmError,
    /// An ER reply arrived while none was outstanding (the link is out of step).
    UnexpectedReply,
    /// A policy/network produced a NaN or infinite increment or target.
    NonFinite,
    /// The guard refused a command (encode failed or the re-parsed line disagreed).
    Guard,
    /// Serial link failure (reported by the binary).
    Link,
    /// Camera failure other than a timeout (reported by the binary).
    Camera,
    /// Invalid settings or model (reported by the binary).
    Settings,
    /// `max_iterations` look-and-move iterations without converging.
    IterationLimit,
    /// After a move's reply the image never agreed that the arm had stopped (the effector kept
    /// moving) within the move's reply deadline.
    NoStop,
    /// Acquire never saw these markers within `acquire_timeout_ms` (once mode).
    /// `effector_candidates`: on the frame that timed out, how many blobs of the effector's
    /// colour were seen although the effector was not (several at once, or outside its
    /// gate: "seen, but not as one marker"); 0 = its colour was not seen at all.
    AcquireTimeout {
        missing: MarkerSet,
        effector_candidates: u8,
    },
    /// A commanded move took a needed marker out of the image, and the bounded undo of that
    /// move (`undo_limit`) did not bring it back within `marker_loss_timeout_us` (issue 14).
    MarkerLeftImage,
    /// The effector's marker is not evidence of the arm (DESIGN.md §4 invariant 10, issue
    /// 24): two moves in a row did not move it as the model predicted (it stayed still, went
    /// the wrong way or jumped: a decoy of its colour, a flood, a stale picture), or, for
    /// longer than `marker_loss_timeout_us`, only blobs of its colour were seen where it cannot
    /// be (outside its gate, or more than one at the start).
    MarkerImplausible,
    /// The floor guard (DESIGN.md §4 invariant 11, issue 23) left nothing of the controller's
    /// move on [`FLOOR_BLOCKED_DECISIONS`] decisions in a row: the way on goes below the
    /// taught floor plus margin (the goal is too low for the gripper as it is held).
    FloorBlocked,
}

/// Decisions in a row whose move the floor guard dropped before Fault `floor_blocked`.
pub const FLOOR_BLOCKED_DECISIONS: u8 = 3;

impl FaultReason {
    pub fn as_str(&self) -> &'static str {
        match self {
            FaultReason::FrameTimeout => "frame_timeout",
            FaultReason::FrameOrder => "frame_order",
            FaultReason::ReplyTimeout => "reply_timeout",
            FaultReason::MarkerLost => "marker_lost",
            FaultReason::ArmError => "arm_error",
            FaultReason::UnexpectedReply => "unexpected_reply",
            FaultReason::NonFinite => "non_finite",
            FaultReason::Guard => "guard",
            FaultReason::Link => "link",
            FaultReason::Camera => "camera",
            FaultReason::Settings => "settings",
            FaultReason::IterationLimit => "iteration_limit",
            FaultReason::NoStop => "no_stop",
            FaultReason::AcquireTimeout { .. } => "acquire_timeout",
            FaultReason::MarkerLeftImage => "marker_left_image",
            FaultReason::MarkerImplausible => "marker_implausible",
            FaultReason::FloorBlocked => "floor_blocked",
        }
    }
}

/// Which guards fired on this frame's command (bit flags), and on which joints.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GuardReport {
    /// [`GuardReport::STEP_BOUND`] | [`GuardReport::JOINT_LIMIT`] | ...
    pub flags: u8,
    /// Bit j set: joint j+1's increment was clamped to the step bound.
    pub step_bound_joints: u8,
    /// Bit j set: joint j+1's increment was clamped at the joint limit minus margin.
    pub joint_limit_joints: u8,
}

impl GuardReport {
    /// An increment exceeded the per-step bound and was clamped.
    pub const STEP_BOUND: u8 = 1 << 0;
    /// The dead-reckoned vector would have left the limits minus margin: clamped.
    pub const JOINT_LIMIT: u8 = 1 << 1;
    /// A non-finite increment or target: refused, nothing sent.
    pub const NON_FINITE: u8 = 1 << 2;
    /// Encoding failed or the re-parsed line failed the checks: refused, nothing sent.
    pub const REPARSE: u8 = 1 << 3;
    /// The move would have put the gripper below the floor plus margin: shrunk or dropped.
    pub const FLOOR: u8 = 1 << 4;

    pub fn fired(&self, flag: u8) -> bool {
        self.flags & flag != 0
    }
    pub fn is_empty(&self) -> bool {
        self.flags == 0
    }

    /// Each guard's name as the iteration line and the output reference print it, with its
    /// bit.
    pub const NAMES: [(u8, &'static str); 5] = [
        (GuardReport::STEP_BOUND, "step_bound"),
        (GuardReport::JOINT_LIMIT, "joint_limit"),
        (GuardReport::NON_FINITE, "non_finite"),
        (GuardReport::REPARSE, "reparse"),
        (GuardReport::FLOOR, "floor"),
    ];
}

/// The guards that fired, by name, with the clamped joints (1..=5) of the two clamps:
/// `step_bound(2,3),joint_limit(3)`; empty when none fired. Writes without allocating.
impl fmt::Display for GuardReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for (flag, name) in GuardReport::NAMES {
            if !self.fired(flag) {
                continue;
            }
            if !first {
                f.write_char(',')?;
            }
            first = false;
            f.write_str(name)?;
            let joints = match flag {
                GuardReport::STEP_BOUND => self.step_bound_joints,
                GuardReport::JOINT_LIMIT => self.joint_limit_joints,
                _ => 0,
            };
            if joints != 0 {
                let mut sep = '(';
                for j in 0..8u8 {
                    if joints & (1 << j) != 0 {
                        write!(f, "{sep}{}", j + 1)?;
                        sep = ',';
                    }
                }
                f.write_char(')')?;
            }
        }
        Ok(())
    }
}

/// What the controller saw of one marker.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BlobSummary {
    pub cx: f32,
    pub cy: f32,
    pub area: u32,
}

/// One frame's record. Angles in degrees, image quantities in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Telemetry {
    pub seq: u32,
    pub t_us: u64,
    /// State after this step.
    pub state: State,
    /// Indexed by `Marker as usize` (effector, object, fixed); `None` = not seen (or unusable).
    pub markers: [Option<BlobSummary>; 3],
    /// e = c_obj − c_g when both are seen.
    pub error_px: Option<[f32; 2]>,
    /// Dead-reckoned joint vector after this step (start pose + sum of released increments).
    pub theta_deg: [f32; 5],
    /// Zone index (0, 1, 2) used by Approach on this frame.
    pub zone: Option<u8>,
    /// θ1 target of the plane net on this frame.
    pub theta1_target_deg: Option<f32>,
    /// The depth stage's error on this frame: ln(effector area / the area expected at the
    /// object's depth) (`control::depth`; positive = the effector nearer the camera).
    pub depth_error: Option<f32>,
    /// The wanted (du, dv) after gain and clamping, fed to the approach policy.
    pub displacement_px: Option<[f32; 2]>,
    /// Increments asked for by the policy, before the guards.
    pub requested_deg: Option<[f32; 5]>,
    /// Increments released on the wire, as re-parsed from the encoded line.
    pub sent_deg: Option<[f32; 5]>,
    pub guards: GuardReport,
    /// ER reply code handed to this step.
    pub reply_code: Option<i32>,
    /// An ER reply is outstanding after this step.
    pub awaiting_reply: bool,
    /// Frames still to skip before the next decision.
    pub settle_left: u16,
    /// Consecutive decision frames within tolerance (towards `done_frames`).
    pub done_count: u16,
    /// Look-and-move iterations so far (MJ batches released: plane moves + approach moves).
    pub iteration: u32,
    pub fault: Option<FaultReason>,
    pub stop_requested: bool,
    /// Number of bytes released on this step.
    pub batch_len: u8,
    /// Keep servoing and waiting (issue 14): see [`TrackTelemetry`].
    pub track: TrackTelemetry,
    /// The effector's candidates on this frame and how many its gate refused (issue 24).
    pub effector_candidates: EffectorCandidates,
    /// The verdict on the last move, on the frame that judged it (issue 24).
    pub evidence: Option<Judged>,
}

/// The record's fields of track mode and of waiting for markers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrackTelemetry {
    /// Convergences so far (once mode: 0, or 1 on the Done frame).
    pub convergences: u32,
    /// Times the controller planned again after a convergence (the object moved).
    pub replans: u32,
    /// Iterations since the last replan (the start, in once mode): what `max_iterations` bounds.
    pub episode_iteration: u32,
    /// Watch: the object's distance (px) from where it was at the convergence.
    pub moved_px: Option<f32>,
    /// Acquire (or Watch) decided without these markers, waiting since then.
    pub waiting: Option<Waiting>,
}

impl Telemetry {
    /// An empty record for a frame (no markers, no command).
    pub fn new(seq: u32, t_us: u64, state: State, theta_deg: [f32; 5]) -> Self {
        Self {
            seq,
            t_us,
            state,
            markers: [None; 3],
            error_px: None,
            theta_deg,
            zone: None,
            theta1_target_deg: None,
            depth_error: None,
            displacement_px: None,
            requested_deg: None,
            sent_deg: None,
            guards: GuardReport::default(),
            reply_code: None,
            awaiting_reply: false,
            settle_left: 0,
            done_count: 0,
            iteration: 0,
            fault: None,
            stop_requested: false,
            batch_len: 0,
            track: TrackTelemetry {
                convergences: 0,
                replans: 0,
                episode_iteration: 0,
                moved_px: None,
                waiting: None,
            },
            effector_candidates: EffectorCandidates {
                seen: 0,
                refused: 0,
            },
            evidence: None,
        }
    }

    /// One JSON object (no trailing newline). Non-finite numbers are written as `null`.
    pub fn write_json<W: Write>(&self, w: &mut W) -> fmt::Result {
        write!(
            w,
            "{{\"seq\":{},\"t_us\":{},\"state\":\"{}\"",
            self.seq,
            self.t_us,
            self.state.as_str()
        )?;
        w.write_str(",\"markers\":[")?;
        for (i, m) in self.markers.iter().enumerate() {
            if i > 0 {
                w.write_char(',')?;
            }
            match m {
                Some(b) => {
                    w.write_str("{\"cx\":")?;
                    num(w, b.cx)?;
                    w.write_str(",\"cy\":")?;
                    num(w, b.cy)?;
                    write!(w, ",\"area\":{}}}", b.area)?;
                }
                None => w.write_str("null")?,
            }
        }
        w.write_char(']')?;
        opt_arr(w, "error_px", self.error_px.as_ref().map(|a| &a[..]))?;
        opt_arr(w, "theta_deg", Some(&self.theta_deg[..]))?;
        match self.zone {
            Some(z) => write!(w, ",\"zone\":{z}")?,
            None => w.write_str(",\"zone\":null")?,
        }
        w.write_str(",\"theta1_target_deg\":")?;
        match self.theta1_target_deg {
            Some(t) => num(w, t)?,
            None => w.write_str("null")?,
        }
        w.write_str(",\"depth_error\":")?;
        match self.depth_error {
            Some(t) => num(w, t)?,
            None => w.write_str("null")?,
        }
        opt_arr(
            w,
            "displacement_px",
            self.displacement_px.as_ref().map(|a| &a[..]),
        )?;
        opt_arr(
            w,
            "requested_deg",
            self.requested_deg.as_ref().map(|a| &a[..]),
        )?;
        opt_arr(w, "sent_deg", self.sent_deg.as_ref().map(|a| &a[..]))?;
        w.write_str(",\"guards\":[")?;
        let mut first = true;
        for (bit, name) in GuardReport::NAMES {
            if self.guards.fired(bit) {
                if !first {
                    w.write_char(',')?;
                }
                first = false;
                write!(w, "\"{name}\"")?;
            }
        }
        write!(
            w,
            "],\"step_bound_joints\":{},\"joint_limit_joints\":{}",
            self.guards.step_bound_joints, self.guards.joint_limit_joints
        )?;
        match self.reply_code {
            Some(c) => write!(w, ",\"reply_code\":{c}")?,
            None => w.write_str(",\"reply_code\":null")?,
        }
        write!(
            w,
            ",\"awaiting_reply\":{},\"settle_left\":{},\"done_count\":{},\"iteration\":{}",
            self.awaiting_reply, self.settle_left, self.done_count, self.iteration
        )?;
        match self.fault {
            Some(f) => write!(w, ",\"fault\":\"{}\"", f.as_str())?,
            None => w.write_str(",\"fault\":null")?,
        }
        write!(
            w,
            ",\"stop_requested\":{},\"batch_len\":{}",
            self.stop_requested, self.batch_len
        )?;
        self.track.write_json(w)?;
        write!(
            w,
            ",\"effector_candidates\":{},\"effector_refused\":{},\"evidence\":",
            self.effector_candidates.seen, self.effector_candidates.refused
        )?;
        match &self.evidence {
            Some(j) => {
                w.write_str("{\"predicted_px\":[")?;
                num(w, j.predicted.motion_px[0])?;
                w.write_char(',')?;
                num(w, j.predicted.motion_px[1])?;
                w.write_str("],\"share\":")?;
                num(w, j.predicted.share)?;
                opt_arr(w, "measured_px", Some(&j.measured_px[..]))?;
                write!(
                    w,
                    ",\"verdict\":\"{}\",\"in_a_row\":{}}}",
                    j.verdict.as_str(),
                    j.in_a_row
                )?;
            }
            None => w.write_str("null")?,
        }
        w.write_char('}')
    }
}

impl TrackTelemetry {
    /// `,"convergences":N,"replans":N,"episode_iteration":N,"moved_px":X|null,
    /// "waiting":{"missing":["object"],"since_us":N}|null`.
    fn write_json<W: Write>(&self, w: &mut W) -> fmt::Result {
        write!(
            w,
            ",\"convergences\":{},\"replans\":{},\"episode_iteration\":{},\"moved_px\":",
            self.convergences, self.replans, self.episode_iteration
        )?;
        match self.moved_px {
            Some(d) => num(w, d)?,
            None => w.write_str("null")?,
        }
        w.write_str(",\"waiting\":")?;
        match self.waiting {
            Some(wt) => {
                w.write_str("{\"missing\":[")?;
                for (k, m) in wt.missing.iter().enumerate() {
                    if k > 0 {
                        w.write_char(',')?;
                    }
                    write!(w, "\"{}\"", marker_name(m))?;
                }
                write!(w, "],\"since_us\":{}}}", wt.since_us)
            }
            None => w.write_str("null"),
        }
    }
}

fn num<W: Write>(w: &mut W, v: f32) -> fmt::Result {
    if v.is_finite() {
        write!(w, "{v}")
    } else {
        w.write_str("null")
    }
}

fn opt_arr<W: Write>(w: &mut W, key: &str, v: Option<&[f32]>) -> fmt::Result {
    write!(w, ",\"{key}\":")?;
    match v {
        Some(a) => {
            w.write_char('[')?;
            for (i, &x) in a.iter().enumerate() {
                if i > 0 {
                    w.write_char(',')?;
                }
                num(w, x)?;
            }
            w.write_char(']')
        }
        None => w.write_str("null"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Buf {
        b: [u8; 2048],
        n: usize,
    }
    impl Write for Buf {
        fn write_str(&mut self, s: &str) -> fmt::Result {
            let end = self.n + s.len();
            if end > self.b.len() {
                return Err(fmt::Error);
            }
            self.b[self.n..end].copy_from_slice(s.as_bytes());
            self.n = end;
            Ok(())
        }
    }

    #[test]
    fn fault_words_are_the_result_line_words() {
        assert_eq!(FaultReason::FrameTimeout.as_str(), "frame_timeout");
        assert_eq!(FaultReason::ReplyTimeout.as_str(), "reply_timeout");
        assert_eq!(FaultReason::MarkerLost.as_str(), "marker_lost");
        assert_eq!(FaultReason::ArmError.as_str(), "arm_error");
        assert_eq!(FaultReason::Link.as_str(), "link");
        assert_eq!(FaultReason::Settings.as_str(), "settings");
    }

    #[test]
    fn telemetry_is_small_and_copy() {
        fn is_copy<T: Copy>() {}
        is_copy::<Telemetry>();
        assert!(
            // 272 with the evidence record (issue 24); the logger queue holds 256 records.
            core::mem::size_of::<Telemetry>() <= 320,
            "{}",
            core::mem::size_of::<Telemetry>()
        );
    }

    /// The iteration line says which guard fired by name (and on which joints), never as a
    /// bit mask a person would have to decode.
    #[test]
    fn guard_report_prints_names_and_clamped_joints() {
        extern crate std;
        use std::string::ToString;
        let none = GuardReport::default();
        assert_eq!(none.to_string(), "");
        let step = GuardReport {
            flags: GuardReport::STEP_BOUND,
            step_bound_joints: 0b0_0110,
            joint_limit_joints: 0,
        };
        assert_eq!(step.to_string(), "step_bound(2,3)");
        let both = GuardReport {
            flags: GuardReport::STEP_BOUND | GuardReport::JOINT_LIMIT,
            step_bound_joints: 0b0_0010,
            joint_limit_joints: 0b1_0000,
        };
        assert_eq!(both.to_string(), "step_bound(2),joint_limit(5)");
        let refused = GuardReport {
            flags: GuardReport::NON_FINITE | GuardReport::REPARSE,
            ..GuardReport::default()
        };
        assert_eq!(refused.to_string(), "non_finite,reparse");
    }

    #[test]
    fn json_line_has_the_fields_and_nulls_for_non_finite() {
        let mut t = Telemetry::new(7, 1234, State::Approach, [0.0, 30.0, 90.0, 0.0, 0.0]);
        t.markers[0] = Some(BlobSummary {
            cx: 1.5,
            cy: 2.0,
            area: 30,
        });
        t.error_px = Some([3.0, -4.0]);
        t.requested_deg = Some([0.0, f32::NAN, 1.0, 0.0, 0.0]);
        t.guards.flags = GuardReport::STEP_BOUND | GuardReport::JOINT_LIMIT;
        t.fault = Some(FaultReason::ArmError);
        let mut b = Buf { b: [0; 2048], n: 0 };
        t.write_json(&mut b).unwrap();
        let s = core::str::from_utf8(&b.b[..b.n]).unwrap();
        assert!(
            s.starts_with("{\"seq\":7,\"t_us\":1234,\"state\":\"approach\""),
            "{s}"
        );
        assert!(
            s.contains("\"markers\":[{\"cx\":1.5,\"cy\":2,\"area\":30},null,null]"),
            "{s}"
        );
        assert!(s.contains("\"error_px\":[3,-4]"), "{s}");
        assert!(s.contains("\"requested_deg\":[0,null,1,0,0]"), "{s}");
        assert!(
            s.contains("\"guards\":[\"step_bound\",\"joint_limit\"]"),
            "{s}"
        );
        assert!(s.contains("\"fault\":\"arm_error\""), "{s}");
        assert!(s.ends_with('}'), "{s}");
        assert!(
            s.ends_with(",\"convergences\":0,\"replans\":0,\"episode_iteration\":0,\"moved_px\":null,\"waiting\":null,\"effector_candidates\":0,\"effector_refused\":0,\"evidence\":null}"),
            "{s}"
        );
        t.track.waiting = Some(Waiting {
            missing: MarkerSet::EMPTY
                .with(crate::perception::Marker::Object)
                .with(crate::perception::Marker::Fixed),
            since_us: 99,
        });
        t.track.moved_px = Some(2.5);
        let mut b = Buf { b: [0; 2048], n: 0 };
        t.write_json(&mut b).unwrap();
        let s = core::str::from_utf8(&b.b[..b.n]).unwrap();
        assert!(
            s.contains("\"moved_px\":2.5,\"waiting\":{\"missing\":[\"object\",\"fixed\"],\"since_us\":99},"),
            "{s}"
        );
    }
}
