//! Scripted-fake tests of the controller: synthetic feature sequences and ER replies in, the
//! exact bytes out. Hand-made weights (never the placeholder `DEFAULT` values).

extern crate std;

use std::string::String;
use std::vec::Vec;

use servo_hal::reply::ErReply;
use servo_models::{ApproachNet, MlpWeights, PlaneNet, ServoModel};

use super::invariants::InvariantChecker;
use super::*;
use crate::perception::{Blob, EffectorCandidates, Features};

const PERIOD_US: u64 = 40_000;

/// A net with constant output `y` over `output_range` (-r, r): zero weights, b_out = y / r.
fn constant1(y: f32, r: f32) -> PlaneNet {
    MlpWeights {
        w_hidden: [[0.0]; 3],
        b_hidden: [0.0; 3],
        w_out: [[0.0; 3]],
        b_out: [y / r],
        input_range: [(0.5, 1.5)],
        output_range: [(-r, r)],
    }
}

/// dθ ≈ k · input[idx] (tanh kept in its linear part); (du, dv) trained on ±40 / ±30 px.
fn linear4(idx: usize, k: f32) -> ApproachNet {
    let mut w = [[0.0; 4]; 3];
    w[0][idx] = 0.001;
    let span = if idx == 2 { 40.0 } else { 30.0 };
    MlpWeights {
        w_hidden: w,
        b_hidden: [0.0; 3],
        w_out: [[1000.0 * k.signum(), 0.0, 0.0]],
        b_out: [0.0],
        input_range: [(0.0, 640.0), (0.0, 480.0), (-40.0, 40.0), (-30.0, 30.0)],
        output_range: [(-span * k.abs(), span * k.abs())],
    }
}

fn zero4() -> ApproachNet {
    linear4(2, 0.0)
}

/// Plane net: θ1* = 10° for any ratio. Zone 2 (θ1 > 5°): dθ2 = 0.1 du, dθ3 = −0.1 dv,
/// dθ4 = 0.05 du. Zones 0 and 1: all zero (so the zone choice shows in the bytes).
pub(super) fn model() -> ServoModel {
    let mut m = servo_models::DEFAULT;
    m.plane = constant1(10.0, 20.0);
    m.approach[0] = [zero4(); 3];
    m.approach[1] = [zero4(); 3];
    m.approach[2] = [linear4(2, 0.1), linear4(3, -0.1), linear4(2, 0.05)];
    // Image only: the scripted blobs' areas say nothing about depth.
    m.goal = None;
    m
}

/// The program defaults with a 5° step bound (the scripted numbers are chosen around it).
pub(super) fn settings() -> ControlSettings {
    ControlSettings {
        gain: 0.5,
        tolerance_px: 3.0,
        done_frames: 2,
        settle_frames: 1,
        step_bound_deg: [5.0; 5],
        // The visibility rules and the finish stage off: these scripts pin the plain plane
        // and approach steps (tests/visibility cover those rules).
        reach: ReachSettings {
            plane_first_step_deg: 5.0,
            undo_limit: 0,
            fine_radius_px: 0.0,
            ..ReachSettings::PROGRAM
        },
        ..ControlSettings::default()
    }
}

pub(super) type Px = Option<(f32, f32)>;

/// A small blob around its centroid (boxes matter: an effector box over the object's box is
/// the disc covering the cube, `visibility::ObjectMemory`).
fn blob(p: Px, area: u32) -> Option<Blob> {
    p.map(|(cx, cy)| Blob {
        area,
        cx,
        cy,
        x_min: (cx - 3.0).max(0.0) as u16,
        y_min: (cy - 3.0).max(0.0) as u16,
        x_max: (cx + 3.0).max(0.0) as u16,
        y_max: (cy + 3.0).max(0.0) as u16,
    })
}

/// A fake: the scripted feature stream, the controller, and the recorded transcript.
pub(super) struct Fake<A: ApproachPolicy = LearnedApproach, P: PlanePolicy = LearnedPlane> {
    ctl: Controller<A, P>,
    seq: u32,
    wire: Vec<u8>,
    checker: InvariantChecker,
    last: Option<Telemetry>,
    /// What every frame says of the effector's colour (default: nothing beyond its blob).
    pub(super) effector_candidates: EffectorCandidates,
}

impl Fake {
    pub(super) fn new() -> Self {
        let s = settings();
        Self::with(Controller::new(&s, &model()).unwrap(), &s)
    }
}

impl<A: ApproachPolicy, P: PlanePolicy> Fake<A, P> {
    pub(super) fn with(ctl: Controller<A, P>, s: &ControlSettings) -> Self {
        Self {
            ctl,
            seq: 0,
            wire: Vec::new(),
            checker: InvariantChecker::new(s).unwrap(),
            last: None,
            effector_candidates: EffectorCandidates::default(),
        }
    }

    /// One frame at the regular period; returns the batch as text.
    pub(super) fn frame(&mut self, g: Px, o: Px, m: Px, er: Option<i32>) -> String {
        let t = u64::from(self.seq) * PERIOD_US + 1_000;
        self.frame_at(self.seq, t, g, o, m, er)
    }

    fn frame_at(&mut self, seq: u32, t_us: u64, g: Px, o: Px, m: Px, er: Option<i32>) -> String {
        let f = Features {
            seq,
            t_us,
            markers: [blob(g, 80), blob(o, 500), blob(m, 400)],
            effector: self.effector_candidates,
            ..Features::default()
        };
        self.seq = seq + 1;
        if er.is_some() {
            self.checker.reply();
        }
        let out = self.ctl.step(&f, er.map(|code| ErReply { code }));
        self.checker.sent(&out.batch).unwrap();
        if out.telemetry.state == State::Fault {
            assert!(out.batch.is_empty(), "a faulting step releases nothing");
            self.checker.fault();
        }
        assert_eq!(usize::from(out.telemetry.batch_len), out.batch.len());
        self.wire.extend_from_slice(&out.batch);
        self.last = Some(out.telemetry);
        String::from_utf8(out.batch.to_vec()).unwrap()
    }

    pub(super) fn tel(&self) -> Telemetry {
        self.last.unwrap()
    }

    /// The invariant checker's end of transcript (a violation fails the test).
    pub(super) fn finish_checker(&mut self) {
        self.checker.finish().unwrap();
    }

    pub(super) fn controller(&self) -> &Controller<A, P> {
        &self.ctl
    }
}

pub(super) const G0: Px = Some((300.0, 200.0));
pub(super) const OBJ: Px = Some((340.0, 180.0));
pub(super) const FIX: Px = Some((100.0, 400.0));
pub(super) const NONE: Px = None;

/// Drive the fake from start to the first approach move of Approach (frame 10; the plane's
/// last step carried one before it); returns it.
pub(super) fn to_first_approach_move() -> Fake {
    let mut k = Fake::new();
    // Acquire: the start handshake goes out on the first frame, markers or not.
    assert_eq!(k.frame(NONE, NONE, NONE, None), "SP 4\rER\r");
    assert_eq!(k.tel().state, State::Acquire);
    assert!(k.tel().awaiting_reply);
    assert_eq!(k.frame(G0, OBJ, FIX, None), ""); // still waiting for the reply
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), ""); // the reply's own frame is not used
    assert_eq!(k.frame(G0, OBJ, FIX, None), ""); // settle frame
    assert_eq!(k.tel().state, State::Acquire);
    // Decision: all markers → Plane on the same frame; θ1* = 10, steps of at most 5°.
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,0,0,0,0\rER\r");
    assert_eq!(k.tel().state, State::Plane);
    assert_eq!(k.tel().theta1_target_deg, Some(10.0));
    assert_eq!(k.tel().iteration, 1);
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), "");
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    // Frame 7: the step that reaches θ1* = 10 rides on the first approach move, in the zone
    // of θ1* (2); e = (40, −20), (du, dv) = (20, −10) less the step's measured image motion
    // (none: the effector did not move on the first step): dθ2 = 2, dθ3 = 1, dθ4 = 1.
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,2,1,1,0\rER\r");
    let t = k.tel();
    assert_eq!(t.state, State::Plane);
    assert_eq!(t.zone, Some(2));
    assert_eq!(t.displacement_px, Some([20.0, -10.0]));
    assert_eq!(t.iteration, 2);
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), "");
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    // Frame 10: θ1 = 10 reached → Approach, zone 2; the effector (scripted) still at G0: the
    // same move again.
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 0,2,1,1,0\rER\r");
    let t = k.tel();
    assert_eq!(t.state, State::Approach);
    assert_eq!(t.zone, Some(2));
    assert_eq!(t.error_px, Some([40.0, -20.0]));
    assert_eq!(t.displacement_px, Some([20.0, -10.0]));
    assert_eq!(t.sent_deg, Some([0.0, 2.0, 1.0, 1.0, 0.0]));
    assert_eq!(t.iteration, 3);
    k
}

#[test]
fn acquire_plane_approach_done_with_exact_bytes() {
    let mut k = to_first_approach_move();
    assert_eq!(k.frame(Some((330.0, 185.0)), OBJ, FIX, Some(0)), "");
    assert_eq!(k.frame(Some((330.0, 185.0)), OBJ, FIX, None), "");
    // e = (10, −5) → (5, −2.5) → 0.5, 0.25, 0.25, sent at the default 0.1° resolution
    // (half away from zero: 0.25 → 0.3). The fixed mark may be hidden in Approach.
    assert_eq!(
        k.frame(Some((330.0, 185.0)), OBJ, NONE, None),
        "MJ 0,0.5,0.3,0.3,0\rER\r"
    );
    assert_eq!(k.frame(Some((339.0, 181.0)), OBJ, FIX, Some(0)), "");
    assert_eq!(k.frame(Some((339.0, 181.0)), OBJ, FIX, None), "");
    // |e| = √2 ≤ 3: counting, no motion; the second such frame → Done.
    assert_eq!(k.frame(Some((339.0, 181.0)), OBJ, FIX, None), "");
    assert_eq!((k.tel().state, k.tel().done_count), (State::Approach, 1));
    assert_eq!(k.frame(Some((339.0, 181.0)), OBJ, FIX, None), "");
    assert_eq!(k.tel().state, State::Done);
    // Done is final: nothing more, whatever comes.
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), "");
    assert_eq!(k.ctl.iteration(), 4);
    // Dead reckoning is what went out: 30 + 2 + 2 + 0.5, 90 + 1 + 1 + 0.3, 0 + 1 + 1 + 0.3.
    assert_eq!(k.ctl.theta_deg(), [10.0, 34.5, 92.3, 2.3, 0.0]);
    assert_eq!(
        k.wire.as_slice(),
        b"SP 4\rER\rMJ 5,0,0,0,0\rER\rMJ 5,2,1,1,0\rER\rMJ 0,2,1,1,0\rER\rMJ 0,0.5,0.3,0.3,0\rER\r"
    );
    k.checker.finish().unwrap();
}

#[test]
fn counting_towards_done_restarts_when_the_error_grows() {
    let mut k = to_first_approach_move();
    let near = Some((339.0, 181.0));
    k.frame(near, OBJ, FIX, Some(0));
    k.frame(near, OBJ, FIX, None);
    assert_eq!(k.frame(near, OBJ, FIX, None), "");
    assert_eq!(k.tel().done_count, 1);
    // The error grows again: a move, and the count restarts.
    assert_eq!(
        k.frame(Some((336.0, 180.0)), OBJ, FIX, None),
        "MJ 0,0.2,0,0.1,0\rER\r"
    );
    assert_eq!(k.tel().done_count, 0);
}

#[test]
fn zone_follows_the_dead_reckoned_joint_1() {
    // θ1* = 0 → Plane is already reached at θ1 = 0: zone 1, whose nets are zero → the move
    // is all zeros after the guards, so nothing is sent (and it is not an iteration).
    let mut m = model();
    m.plane = constant1(0.0, 20.0);
    let s = settings();
    let mut k = Fake::with(Controller::new(&s, &m).unwrap(), &s);
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert_eq!(k.tel().state, State::Approach);
    assert_eq!(k.tel().zone, Some(1));
    assert_eq!(k.tel().requested_deg, Some([0.0; 5]));
    assert_eq!(k.tel().iteration, 0);
}

#[test]
fn hold_on_marker_loss_then_resume_on_the_frame_it_returns() {
    let mut k = to_first_approach_move();
    let g1 = Some((330.0, 185.0));
    // The effector vanishes during the wait: nothing changes, the wait goes on.
    assert_eq!(k.frame(NONE, OBJ, FIX, None), "");
    assert_eq!(k.tel().state, State::Approach);
    assert_eq!(k.frame(NONE, OBJ, FIX, Some(0)), "");
    assert_eq!(k.frame(NONE, OBJ, FIX, None), "");
    // Decision frame without the effector → Hold, no motion, for as long as it is missing.
    assert_eq!(k.frame(NONE, OBJ, FIX, None), "");
    assert_eq!(k.tel().state, State::Hold);
    assert_eq!(k.frame(g1, NONE, FIX, None), "");
    assert_eq!(k.tel().state, State::Hold);
    // Both back: resume Approach on that very frame.
    assert_eq!(k.frame(g1, OBJ, FIX, None), "MJ 0,0.5,0.3,0.3,0\rER\r");
    assert_eq!(k.tel().state, State::Approach);
    k.checker.finish().unwrap();
}

#[test]
fn hold_in_plane_needs_object_fixed_mark_and_effector() {
    let mut k = Fake::new();
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,0,0,0,0\rER\r");
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    assert_eq!(k.frame(G0, OBJ, NONE, None), "");
    assert_eq!(k.tel().state, State::Hold);
    // The effector matters in Plane too (issue 14: the joint-1 step watches its image
    // motion to keep it in view): still Hold without it; all three back → resume.
    assert_eq!(k.frame(NONE, OBJ, FIX, None), "");
    assert_eq!(k.tel().state, State::Hold);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,2,1,1,0\rER\r");
    assert_eq!(k.tel().state, State::Plane);
}

/// The effector where the first approach move (d = (20, −10) px) takes it from G0.
pub(super) const G1: Px = Some((320.0, 190.0));

#[test]
fn marker_lost_too_long_faults_and_nothing_follows() {
    let mut k = to_first_approach_move();
    k.frame(G1, OBJ, FIX, Some(0));
    k.frame(G1, OBJ, FIX, None);
    assert_eq!(k.frame(G1, NONE, FIX, None), "");
    assert_eq!(k.tel().state, State::Hold);
    let lost_at = k.tel().t_us;
    let limit = settings().marker_loss_timeout_us;
    // Frames keep coming (at the regular period) with the object missing.
    let mut faulted_at = None;
    for _ in 0..200 {
        k.frame(G0, NONE, FIX, None);
        if k.tel().state == State::Fault {
            faulted_at = Some(k.tel().t_us);
            break;
        }
    }
    let t = faulted_at.expect("marker-loss watchdog fired");
    assert!(
        t - lost_at > limit && t - lost_at <= limit + PERIOD_US,
        "{t} {lost_at}"
    );
    assert_eq!(k.tel().fault, Some(FaultReason::MarkerLost));
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), "");
    assert_eq!(k.ctl.state(), State::Fault);
}

#[test]
fn arm_error_reply_faults_and_not_even_er_is_sent_again() {
    let mut k = Fake::new();
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,0,0,0,0\rER\r");
    assert_eq!(k.frame(G0, OBJ, FIX, Some(2)), "");
    assert_eq!(k.tel().fault, Some(FaultReason::ArmError));
    assert_eq!(k.tel().reply_code, Some(2));
    for _ in 0..10 {
        assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    }
    assert!(k.ctl.is_idle());
    assert_eq!(k.wire.as_slice(), b"SP 4\rER\rMJ 5,0,0,0,0\rER\r");
}

#[test]
fn start_handshake_error_faults_before_any_motion() {
    let mut k = Fake::new();
    k.frame(G0, OBJ, FIX, None);
    assert_eq!(k.frame(G0, OBJ, FIX, Some(1)), "");
    assert_eq!(k.ctl.fault_reason(), Some(FaultReason::ArmError));
    assert_eq!(k.wire.as_slice(), b"SP 4\rER\r");
}

#[test]
fn reply_watchdog_uses_the_deadline_of_the_move() {
    let s = settings();
    let mut k = Fake::new();
    k.frame_at(0, 1_000, G0, OBJ, FIX, None);
    k.frame_at(1, 2_000, G0, OBJ, FIX, Some(0));
    k.frame_at(2, 3_000, G0, OBJ, FIX, None);
    assert_eq!(
        k.frame_at(3, 4_000, G0, OBJ, FIX, None),
        "MJ 5,0,0,0,0\rER\r"
    );
    // Deadline: base + 5° × per_degree from t = 4 000.
    let deadline = 4_000 + s.reply_timeout.base_us + 5 * s.reply_timeout.per_degree_us;
    assert_eq!(k.ctl.reply_deadline_us(), Some(deadline));
    let mut t = 4_000;
    let mut seq = 4;
    while t + 200_000 <= deadline {
        t += 200_000;
        assert_eq!(k.frame_at(seq, t, G0, OBJ, FIX, None), "");
        seq += 1;
    }
    assert_eq!(
        k.ctl.state(),
        State::Plane,
        "at {t} the deadline {deadline} has not passed"
    );
    k.frame_at(seq, deadline + 1, G0, OBJ, FIX, None);
    assert_eq!(k.ctl.fault_reason(), Some(FaultReason::ReplyTimeout));
    // A late reply changes nothing.
    assert_eq!(k.frame_at(seq + 1, deadline + 2, G0, OBJ, FIX, Some(0)), "");
    assert_eq!(k.ctl.fault_reason(), Some(FaultReason::ReplyTimeout));
}

#[test]
fn reply_on_the_deadline_frame_wins() {
    let s = settings();
    let mut k = Fake::new();
    k.frame_at(0, 1_000, G0, OBJ, FIX, None);
    let deadline = 1_000 + s.reply_timeout.base_us;
    let mut t = 1_000;
    let mut seq = 1;
    while t + 200_000 < deadline {
        t += 200_000;
        k.frame_at(seq, t, G0, OBJ, FIX, None);
        seq += 1;
    }
    k.frame_at(seq, deadline + 100, G0, OBJ, FIX, Some(0));
    assert_eq!(k.ctl.state(), State::Acquire);
    assert!(k.ctl.is_idle());
}

#[test]
fn frame_watchdog_gap_and_order() {
    let s = settings();
    // A gap above frame_timeout_us.
    let mut k = Fake::new();
    k.frame_at(0, 1_000, G0, OBJ, FIX, None);
    k.frame_at(1, 1_000 + s.frame_timeout_us, G0, OBJ, FIX, None);
    assert_eq!(
        k.ctl.state(),
        State::Acquire,
        "a gap of exactly the timeout is fine"
    );
    k.frame_at(2, 2_001 + 2 * s.frame_timeout_us, G0, OBJ, FIX, None);
    assert_eq!(k.ctl.fault_reason(), Some(FaultReason::FrameTimeout));
    // Non-increasing sequence number, then non-increasing timestamp.
    let mut k = Fake::new();
    k.frame_at(5, 1_000, G0, OBJ, FIX, None);
    k.frame_at(5, 2_000, G0, OBJ, FIX, None);
    assert_eq!(k.ctl.fault_reason(), Some(FaultReason::FrameOrder));
    let mut k = Fake::new();
    k.frame_at(5, 1_000, G0, OBJ, FIX, None);
    k.frame_at(6, 1_000, G0, OBJ, FIX, None);
    assert_eq!(k.ctl.fault_reason(), Some(FaultReason::FrameOrder));
    assert_eq!(k.frame_at(7, 3_000, G0, OBJ, FIX, Some(0)), "");
}

#[test]
fn unexpected_reply_faults() {
    let mut k = Fake::new();
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, Some(0));
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), "");
    assert_eq!(k.ctl.fault_reason(), Some(FaultReason::UnexpectedReply));
}

/// An approach policy returning a scripted value (for NaN/∞/huge outputs).
struct Fixed([f32; 3]);
impl ApproachPolicy for Fixed {
    fn displacement_range(&self, _zone: usize) -> [(f32, f32); 2] {
        [(-1e3, 1e3); 2]
    }
    fn increments(&mut self, _ctx: &ApproachContext) -> [f32; 3] {
        self.0
    }
    fn expected_motion(&self, _ctx: &ApproachContext, _increments: &[f32; 3]) -> Option<[f32; 2]> {
        None
    }
}
pub(super) struct Target(pub(super) f32);
impl PlanePolicy for Target {
    fn theta1_target(&mut self, _ctx: &PlaneContext) -> f32 {
        self.0
    }
}

fn with_policies(a: [f32; 3], p: f32) -> Fake<Fixed, Target> {
    let s = settings();
    let mut k = Fake::with(
        Controller::with_policies(&s, Fixed(a), Target(p)).unwrap(),
        &s,
    );
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    k
}

#[test]
fn increments_below_the_resolution_send_nothing_and_a_stall_ends() {
    // At whole degrees an approach output of (0.4, −0.49, 0.3)° rounds to nothing: no MJ at
    // all (never a zero MJ), no iteration counted, the state stays Approach and every frame
    // decides again; `max_iterations` such decisions in a row end the run (iteration_limit).
    let s = ControlSettings {
        mj_decimals: 0,
        max_iterations: 5,
        ..settings()
    };
    let mut k = Fake::with(
        Controller::with_policies(&s, Fixed([0.4, -0.49, 0.3]), Target(0.0)).unwrap(),
        &s,
    );
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    for i in 0..4 {
        assert_eq!(k.frame(G0, OBJ, FIX, None), "", "frame {i}");
        assert_eq!(k.ctl.state(), State::Approach);
        assert_eq!(k.tel().sent_deg, None);
    }
    assert_eq!(k.ctl.iteration(), 0);
    assert_eq!(k.ctl.fault_reason(), None);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert_eq!(k.ctl.fault_reason(), Some(FaultReason::IterationLimit));
    // The same output at 0.1° moves: 0.4, −0.5, 0.3.
    let s = ControlSettings {
        max_iterations: 5,
        ..settings()
    };
    let mut k = Fake::with(
        Controller::with_policies(&s, Fixed([0.4, -0.49, 0.3]), Target(0.0)).unwrap(),
        &s,
    );
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 0,0.4,-0.5,0.3,0\rER\r");
    k.checker.finish().unwrap();
}

#[test]
fn non_finite_policy_output_faults_without_sending() {
    let mut k = with_policies([1.0, f32::NAN, 0.0], 0.0);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert_eq!(k.tel().fault, Some(FaultReason::NonFinite));
    assert!(k.tel().guards.fired(GuardReport::NON_FINITE));
    let mut k = with_policies([0.0; 3], f32::INFINITY);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert_eq!(k.tel().fault, Some(FaultReason::NonFinite));
}

#[test]
fn huge_policy_outputs_are_clamped_to_the_bound_and_limits() {
    // θ1* far beyond joint 1's window [−155, 155]: the target is clamped to it.
    let mut k = with_policies([1e30, -1e30, 7.0], 1e9);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,0,0,0,0\rER\r");
    assert_eq!(k.tel().theta1_target_deg, Some(155.0));
    assert!(k.tel().guards.fired(GuardReport::JOINT_LIMIT));
    for _ in 0..40 {
        k.frame(G0, OBJ, FIX, Some(0));
        k.frame(G0, OBJ, FIX, None);
        k.frame(G0, OBJ, FIX, None);
        if k.ctl.state() == State::Approach {
            break;
        }
    }
    assert_eq!(k.ctl.theta_deg()[0], 155.0);
    // Approach: clamped to ±5 by the step bound.
    let t = k.tel();
    assert_eq!(t.sent_deg, Some([0.0, 5.0, -5.0, 5.0, 0.0]));
    assert_eq!(t.guards.step_bound_joints, 0b1110);
    k.checker.finish().unwrap();
}

#[test]
fn stop_request_sends_nothing_new_and_reports_idle_after_the_reply() {
    let mut k = Fake::new();
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,0,0,0,0\rER\r");
    k.ctl.request_stop();
    assert!(!k.ctl.is_idle());
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert!(!k.ctl.is_idle());
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), "");
    assert!(k.ctl.is_idle());
    for _ in 0..5 {
        assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    }
    assert!(k.tel().stop_requested);
    assert_eq!(k.ctl.state(), State::Plane);
}

#[test]
fn external_fault_stops_everything() {
    let mut k = Fake::new();
    k.frame(NONE, NONE, NONE, None);
    k.ctl.fault(FaultReason::Link);
    k.checker.fault();
    assert!(k.ctl.is_idle());
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), "");
    assert_eq!(k.tel().fault.map(|f| f.as_str()), Some("link"));
}

#[test]
fn unusable_blobs_count_as_missing() {
    let mut k = Fake::new();
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    assert_eq!(k.frame(Some((f32::NAN, 1.0)), OBJ, FIX, None), "");
    assert_eq!(k.tel().state, State::Acquire);
    assert_eq!(k.tel().markers[0], None);
}

#[test]
fn no_speed_setting_means_a_bare_er_handshake() {
    let s = ControlSettings {
        speed: None,
        ..settings()
    };
    let mut k = Fake::with(Controller::new(&s, &model()).unwrap(), &s);
    assert_eq!(k.frame(NONE, NONE, NONE, None), "ER\r");
}

#[test]
fn invalid_settings_and_models_are_refused_by_new() {
    let mut s = settings();
    s.joint_limits_deg[1] = (30.0, -30.0);
    assert_eq!(
        Controller::new(&s, &model()).err().map(|e| e.field),
        Some("joint_limits_deg[1]")
    );
    let mut m = model();
    m.approach[0][2].input_range[3] = (f32::NAN, 1.0);
    assert_eq!(
        Controller::new(&settings(), &m).err().map(|e| e.field),
        Some("model.approach[0][2]")
    );
}

#[test]
fn the_compiled_in_model_is_accepted() {
    // Only that it builds and steps: its values are a placeholder until the trainer lands.
    let mut ctl = Controller::new(&ControlSettings::default(), &servo_models::DEFAULT).unwrap();
    let out = ctl.step(
        &Features {
            seq: 1,
            t_us: 1,
            ..Features::default()
        },
        None,
    );
    assert_eq!(out.batch.as_slice(), b"SP 4\rER\r");
}

#[test]
fn iteration_limit_faults_instead_of_moving_forever() {
    let s = ControlSettings {
        max_iterations: 3,
        ..settings()
    };
    // The frames do not follow the moves (the effector stays at G0): with the nets'
    // prediction the motion-evidence rule would end it first (`a_picture_that_…`).
    let m = model();
    let ctl = Controller::with_policies(
        &s,
        Unpredicted(LearnedApproach::new(&m).unwrap()),
        LearnedPlane::new(&m, s.plane_net).unwrap(),
    )
    .unwrap();
    let mut k = Fake::with(ctl, &s);
    // The same frames as `to_first_approach_move`: two plane moves, one approach move.
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, None);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    let mut moves = 0;
    for _ in 0..12 {
        let reply = k.tel().awaiting_reply.then_some(0);
        if k.frame(G0, OBJ, FIX, reply).starts_with("MJ") {
            moves += 1;
        }
    }
    assert_eq!(moves, 3);
    assert_eq!(k.ctl.iteration(), 3);
    assert_eq!(k.ctl.fault_reason(), Some(FaultReason::IterationLimit));
    assert_eq!(FaultReason::IterationLimit.as_str(), "iteration_limit");
    k.checker.finish().unwrap();
}

#[path = "evidence_script_tests.rs"]
mod evidence_script_tests;
use evidence_script_tests::Unpredicted;

#[path = "track_tests.rs"]
mod track;
