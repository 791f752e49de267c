//! The runner against scripted seams (`servo_hal::mock`): every byte it writes and every read
//! it makes is scripted, so each test states the whole conversation of a run.

extern crate std;

use std::boxed::Box;
use std::string::ToString;
use std::vec::Vec;

use servo_hal::mock::{CameraStep, LinkStep, MockError, ScriptedCamera, ScriptedLink};
use servo_hal::reply::ErReply;

use super::*;
use crate::control::{ApproachContext, ControlSettings, PlaneContext};
use crate::perception::test_frames::{self, Canvas, BLUE_PAINT, GREEN_PAINT, GREY, RED_PAINT};
use crate::perception::PerceptionSettings;

pub(super) const W: usize = 160;
pub(super) const H: usize = 120;
pub(super) const PERIOD_US: u64 = 33_333;

/// Plane: stay where you are; approach: no motion. A run on frames where the effector sits on
/// the object converges without a move.
pub(super) struct Still;

impl PlanePolicy for Still {
    fn theta1_target(&mut self, ctx: &PlaneContext) -> f32 {
        ctx.theta1_deg
    }
}

/// Approach: 1° of shoulder per decision.
pub(super) struct Nudge;

impl ApproachPolicy for Nudge {
    fn displacement_range(&self, _zone: usize) -> [(f32, f32); 2] {
        [(-50.0, 50.0), (-50.0, 50.0)]
    }
    fn increments(&mut self, _ctx: &ApproachContext) -> [f32; 3] {
        [1.0, 0.0, 0.0]
    }
}

fn settings() -> ControlSettings {
    ControlSettings {
        settle_frames: 1,
        done_frames: 2,
        ..ControlSettings::PROGRAM
    }
}

pub(super) fn perception() -> Box<Perception> {
    test_frames::perception(&PerceptionSettings {
        width: W as u16,
        height: H as u16,
        ..PerceptionSettings::default()
    })
}

/// All three markers; the effector `offset` px right of the object's centre (69.5, 49.5).
pub(super) fn scene(offset: f64) -> Vec<u8> {
    let mut c = Canvas::new(W, H, GREY);
    c.rect(60, 40, 80, 60, GREEN_PAINT);
    c.disc(69.5 + offset, 49.5, 5.0, RED_PAINT);
    c.disc(20.0, 100.0, 7.0, BLUE_PAINT);
    c.yuyv()
}

pub(super) fn frames(n: u32, data: &[u8]) -> Vec<CameraStep> {
    (1..=n)
        .map(|k| CameraStep::Frame {
            seq: k,
            t_us: u64::from(k) * PERIOD_US,
            width: W as u16,
            height: H as u16,
            data: data.to_vec(),
        })
        .collect()
}

pub(super) fn runner<'p, A: ApproachPolicy>(
    camera: Vec<CameraStep>,
    link: Vec<LinkStep>,
    perception: &'p mut Perception,
    approach: A,
    max_frames: Option<u64>,
) -> Runner<'p, ScriptedCamera, ScriptedLink, A, Still> {
    runner_with(
        camera,
        link,
        perception,
        approach,
        max_frames,
        CameraLimits::STRICT,
    )
}

pub(super) fn runner_with<'p, A: ApproachPolicy>(
    camera: Vec<CameraStep>,
    link: Vec<LinkStep>,
    perception: &'p mut Perception,
    approach: A,
    max_frames: Option<u64>,
    limits: CameraLimits,
) -> Runner<'p, ScriptedCamera, ScriptedLink, A, Still> {
    let controller = Controller::with_policies(&settings(), approach, Still).unwrap();
    Runner::new(
        Seams::new(ScriptedCamera::new(camera), ScriptedLink::new(link)),
        perception,
        controller,
        RunOptions {
            camera_timeout_us: 1_000_000,
            max_frames,
            camera: limits,
        },
    )
}

/// Both scripts were used up exactly (panics with what was left or went wrong).
pub(super) fn used_up<A: ApproachPolicy>(r: Runner<'_, ScriptedCamera, ScriptedLink, A, Still>) {
    let (seams, _, _) = r.into_parts();
    let (camera, link) = seams.into_parts();
    camera.done();
    link.done();
}

pub(super) fn nothing() -> LinkStep {
    LinkStep::ReadNothing
}

#[test]
fn a_run_on_the_goal_sends_the_start_handshake_then_converges_without_a_move() {
    let mut p = perception();
    // Frame 1: nothing to read, the start handshake goes out. Frame 2: its reply (split over
    // frames 2 and 3: one intake for the whole run). Frame 4: settle. 5, 6: done frames.
    let link = std::vec![
        nothing(),
        LinkStep::write("SP 4\rER\r"),
        LinkStep::read("0"),
        LinkStep::read("\r"),
        nothing(),
        nothing(),
        nothing(),
    ];
    let mut r = runner(frames(6, &scene(0.0)), link, &mut p, Nudge, None);
    let mut endings = Vec::new();
    while let Step::Frame(report) = r.step() {
        endings.push(report.ending);
    }
    assert_eq!(
        endings.last(),
        Some(&Some(Ending::Converged)),
        "{endings:?}"
    );
    let result = r.result();
    assert_eq!(
        (result.ending, result.iterations, result.frames),
        (Ending::Converged, 0, 6)
    );
    assert!(
        result.error_norm_px().is_some_and(|e| e < 1.0),
        "{result:?}"
    );
    assert_eq!(
        result.to_string(),
        "result: converged iterations=0 error_px=0.0 frames=6"
    );
    used_up(r);
}

#[test]
fn a_move_is_written_once_and_the_next_decision_waits_for_reply_and_settle() {
    let mut p = perception();
    let link = std::vec![
        nothing(),
        LinkStep::write("SP 4\rER\r"),
        LinkStep::read("0\r"), // frame 2: reply, not a decision frame
        nothing(),             // frame 3: settle
        nothing(),             // frame 4: decision → the first move
        LinkStep::write("MJ 0,1,0,0,0\rER\r"),
        nothing(),               // frame 5: awaiting
        LinkStep::read("0\r\n"), // frame 6: reply (CR LF)
        nothing(),               // frame 7: settle
        nothing(),               // frame 8: decision → the second move
        LinkStep::write("MJ 0,1,0,0,0\rER\r"),
    ];
    let mut r = runner(frames(8, &scene(30.0)), link, &mut p, Nudge, Some(8));
    let mut written = Vec::new();
    while let Step::Frame(report) = r.step() {
        written.push((report.telemetry.seq, report.written.len()));
    }
    assert_eq!(r.ending(), Some(Ending::MaxFrames));
    let moves: Vec<u32> = written
        .iter()
        .filter(|(_, n)| *n > 0)
        .map(|(seq, _)| *seq)
        .collect();
    assert_eq!(moves, [1, 4, 8]);
    assert_eq!(r.result().iterations, 2);
    used_up(r);
}

/// Edges that let the first `send` batches through and stop at the next one, keeping every
/// batch they were shown.
struct Gate {
    send: usize,
    shown: Vec<Vec<u8>>,
    written: usize,
}

impl Edges for Gate {
    fn release(&mut self, batch: &[u8], telemetry: &Telemetry) -> Release {
        // A motion batch comes with the decision that released it.
        assert_eq!(telemetry.sent_deg.is_some(), batch.starts_with(b"MJ"));
        self.shown.push(batch.to_vec());
        if self.shown.len() > self.send {
            Release::Stop(StopReason::Operator)
        } else {
            Release::Send
        }
    }
    fn batch_written(&mut self) {
        self.written += 1;
    }
}

#[test]
fn a_batch_the_host_holds_back_is_not_written_and_the_run_ends_stopped() {
    let mut p = perception();
    // The same conversation as above up to the first move, which the host holds back: the
    // link script has no write for it (a write would fail the script), and nothing follows.
    let link = std::vec![
        nothing(),
        LinkStep::write("SP 4\rER\r"),
        LinkStep::read("0\r"),
        nothing(),
        nothing(),
    ];
    let mut r = runner(frames(4, &scene(30.0)), link, &mut p, Nudge, None);
    let mut gate = Gate {
        send: 1,
        shown: Vec::new(),
        written: 0,
    };
    let mut last = None;
    while let Step::Frame(report) = r.step_with(&mut gate) {
        last = Some((report.telemetry.seq, report.written.len(), report.ending));
    }
    let stopped = Ending::Stopped(StopReason::Operator);
    assert_eq!(last, Some((4, 0, Some(stopped))));
    assert_eq!(r.ending(), Some(stopped));
    assert_eq!(r.step_with(&mut gate), Step::Ended(stopped));
    assert_eq!(
        gate.shown,
        [b"SP 4\rER\r".to_vec(), b"MJ 0,1,0,0,0\rER\r".to_vec()]
    );
    assert_eq!(gate.written, 1, "only the start batch was written");
    // The held move was never sent: it is not an iteration.
    assert_eq!(
        r.result().to_string(),
        "result: stopped reason=operator iterations=0 error_px=30.0 error_uv=-30.0,0.0 frames=4"
    );
    used_up(r);
}

#[test]
fn a_reply_nobody_can_place_faults_link_and_nothing_is_written_after() {
    let mut p = perception();
    let link = std::vec![
        nothing(),
        LinkStep::write("SP 4\rER\r"),
        LinkStep::read(b"#?\xfe*E\r"),
    ];
    let mut r = runner(frames(3, &scene(0.0)), link, &mut p, Nudge, None);
    while let Step::Frame(_) = r.step() {}
    assert_eq!(r.ending(), Some(Ending::Fault(FaultReason::Link)));
    assert!(matches!(r.failure(), Some(Failure::Reply(_))));
    assert!(r
        .failure()
        .unwrap()
        .to_string()
        .starts_with("serial: reply not understood: \"#?\\xfe*E\""));
    assert_eq!(r.controller().state(), State::Fault);
    // Ended for good: another step touches neither seam.
    assert_eq!(r.step(), Step::Ended(Ending::Fault(FaultReason::Link)));
    let (seams, _, _) = r.into_parts();
    let (camera, link) = seams.into_parts();
    assert_eq!(camera.remaining(), 1);
    link.done();
}

#[test]
fn camera_timeout_and_camera_error_end_with_their_own_reasons() {
    for (step, reason) in [
        (CameraStep::Timeout, FaultReason::FrameTimeout),
        (CameraStep::Error, FaultReason::Camera),
    ] {
        let mut p = perception();
        let mut camera = frames(1, &scene(0.0));
        camera.push(step);
        let link = std::vec![nothing(), LinkStep::write("SP 4\rER\r")];
        let mut r = runner(camera, link, &mut p, Nudge, None);
        assert!(matches!(r.step(), Step::Frame(_)));
        assert_eq!(r.step(), Step::Ended(Ending::Fault(reason)));
        assert!(
            matches!(r.failure(), Some(Failure::Camera(e)) if e.is_timeout() == (reason == FaultReason::FrameTimeout))
        );
        assert_eq!(r.controller().fault_reason(), Some(reason));
        assert_eq!(r.seams().camera().last_timeout_us(), Some(1_000_000));
        used_up(r);
    }
}

#[test]
fn a_wrong_size_frame_is_refused_by_name() {
    let mut p = perception();
    let camera = std::vec![CameraStep::Frame {
        seq: 1,
        t_us: PERIOD_US,
        width: W as u16,
        height: H as u16,
        data: std::vec![0u8; W * H],
    }];
    let mut r = runner(camera, std::vec![], &mut p, Nudge, None);
    assert_eq!(r.step(), Step::Ended(Ending::Fault(FaultReason::Camera)));
    let text = r.failure().unwrap().to_string();
    assert!(text.starts_with("frame 1: frame payload is"), "{text}");
}

#[test]
fn a_failed_write_faults_link_and_reports_nothing_written() {
    let mut p = perception();
    let link = std::vec![nothing(), LinkStep::WriteError];
    let mut r = runner(frames(2, &scene(0.0)), link, &mut p, Nudge, None);
    match r.step() {
        Step::Frame(report) => {
            assert!(report.written.is_empty());
            assert_eq!(report.telemetry.batch_len, 8, "the batch was released");
            assert_eq!(report.ending, Some(Ending::Fault(FaultReason::Link)));
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        r.failure(),
        Some(Failure::Link(MockError::Scripted { .. }))
    ));
}

#[test]
fn a_stop_waits_for_the_outstanding_reply_then_ends_stopped() {
    let mut p = perception();
    let link = std::vec![
        nothing(),
        LinkStep::write("SP 4\rER\r"),
        nothing(),
        LinkStep::read("0\r"),
    ];
    let mut r = runner(frames(4, &scene(0.0)), link, &mut p, Nudge, None);
    assert!(matches!(r.step(), Step::Frame(_)));
    r.request_stop(StopReason::Signal);
    // A second request (the output failing after the signal) keeps the first reason.
    r.request_stop(StopReason::OutputLost);
    assert!(matches!(r.step(), Step::Frame(f) if f.written.is_empty()));
    assert!(matches!(r.step(), Step::Frame(f) if f.reply == Some(ErReply { code: 0 })));
    assert_eq!(r.step(), Step::Ended(Ending::Stopped(StopReason::Signal)));
    let (seams, _, _) = r.into_parts();
    let (camera, link) = seams.into_parts();
    assert_eq!(camera.remaining(), 1, "no frame is pulled once stopped");
    link.done();
}

#[test]
fn a_request_outside_the_controller_waits_for_its_reply_and_the_settle_frames() {
    // The first frame after the reply frame and 2 settle frames is the host's to measure on.
    let camera = frames(4, &[]);
    let link = std::vec![
        nothing(), // nothing waiting before the request
        LinkStep::write("MJ 0,2,0,0,0\rER\r"),
        nothing(),
        LinkStep::read("0\r"),
        nothing(),
        nothing(),
    ];
    let mut s = Seams::new(ScriptedCamera::new(camera), ScriptedLink::new(link));
    assert_eq!(s.request(b"MJ 0,2,0,0,0\r", 1_000_000, 2, 0, 1000), Ok(()));
    assert_eq!(s.frames(), 4);
    let (camera, link) = s.into_parts();
    camera.done();
    link.done();
}

#[test]
fn a_request_answered_with_an_error_or_not_at_all_is_a_fault_naming_it() {
    let link = std::vec![nothing(), LinkStep::write("ER\r"), LinkStep::read("2\r")];
    let mut s = Seams::new(ScriptedCamera::new(frames(1, &[])), ScriptedLink::new(link));
    assert_eq!(
        s.request(b"", 1_000_000, 0, 0, 1000),
        Err(FaultReason::ArmError)
    );
    assert_eq!(
        s.failure().unwrap().to_string(),
        "the arm controller answers ER with 2 (error mode II: a command or position error (a line not understood, a move refused))"
    );

    let mut link = std::vec![nothing(), LinkStep::write("ER\r")];
    link.extend((0..4).map(|_| nothing()));
    let mut s = Seams::new(ScriptedCamera::new(frames(4, &[])), ScriptedLink::new(link));
    // Deadline 2 frame periods after the first frame: frame 4 is past it.
    assert_eq!(
        s.request(b"", 2 * PERIOD_US, 0, 0, 1000),
        Err(FaultReason::ReplyTimeout)
    );
    assert!(s
        .failure()
        .unwrap()
        .to_string()
        .starts_with("no reply to ER from the arm controller within 99 ms"));
    let (camera, link) = s.into_parts();
    camera.done();
    link.done();
}

/// Edges that confirm every batch after an operator's pause ([`Release::SendAfterPause`]).
pub(super) struct Paused;

impl Edges for Paused {
    fn release(&mut self, _batch: &[u8], _telemetry: &Telemetry) -> Release {
        Release::SendAfterPause
    }
}

/// A live camera's time runs on while the host waits for the operator: the frame after the
/// pause is 10 s later. With [`Release::SendAfterPause`] that is neither a stalled camera
/// nor a late reply; with a plain `Send` it is the frame watchdog's fault.
#[test]
fn a_pause_before_the_write_is_not_a_camera_or_reply_fault() {
    let pause_us = 10_000_000;
    let camera = |n: u32| -> Vec<CameraStep> {
        frames(n, &scene(30.0))
            .into_iter()
            .map(|mut s| {
                if let CameraStep::Frame { seq, t_us, .. } = &mut s {
                    if *seq >= 5 {
                        *t_us += pause_us;
                    }
                }
                s
            })
            .collect()
    };
    let mut p = perception();
    let link = std::vec![
        nothing(),
        LinkStep::write("SP 4\rER\r"),
        LinkStep::read("0\r"),
        nothing(),
        nothing(), // frame 4: the first move, confirmed after the pause
        LinkStep::write("MJ 0,1,0,0,0\rER\r"),
        nothing(),             // frame 5 (10 s later): awaiting
        LinkStep::read("0\r"), // frame 6: reply
        nothing(),             // frame 7: settle
        nothing(),             // frame 8: decision → the second move
        LinkStep::write("MJ 0,1,0,0,0\rER\r"),
    ];
    let mut r = runner(camera(8), link, &mut p, Nudge, Some(8));
    while let Step::Frame(_) = r.step_with(&mut Paused) {}
    assert_eq!(r.ending(), Some(Ending::MaxFrames));
    assert_eq!(r.result().iterations, 2);
    used_up(r);

    // The negative control: the same frames, the batch sent as if no time had passed.
    let link = std::vec![
        nothing(),
        LinkStep::write("SP 4\rER\r"),
        LinkStep::read("0\r"),
        nothing(),
        nothing(),
        LinkStep::write("MJ 0,1,0,0,0\rER\r"),
        nothing(), // frame 5 (10 s later): the watchdog trips
    ];
    let mut r = runner(camera(5), link, &mut p, Nudge, Some(8));
    while let Step::Frame(_) = r.step() {}
    assert_eq!(r.ending(), Some(Ending::Fault(FaultReason::FrameTimeout)));
}

/// Frames `seqs` (all of the goal scene), at `seq · PERIOD_US`.
pub(super) fn frames_at(seqs: &[u32], data: &[u8]) -> Vec<CameraStep> {
    seqs.iter()
        .map(|&k| CameraStep::Frame {
            seq: k,
            t_us: u64::from(k) * PERIOD_US,
            width: W as u16,
            height: H as u16,
            data: data.to_vec(),
        })
        .collect()
}

/// The link of a run on the goal scene: the start handshake, its reply, then 3 frames of
/// settle and done (5 frames in all).
pub(super) fn goal_link() -> Vec<LinkStep> {
    std::vec![
        nothing(),
        LinkStep::write("SP 4\rER\r"),
        LinkStep::read("0\r"),
        nothing(),
        nothing(),
        nothing(),
    ]
}

fn limits(max: u16, window: u16) -> CameraLimits {
    CameraLimits {
        bad_frames: BadFrameLimit { max, window },
        first_frame_timeout_us: 0,
        startup_grace_frames: 1,
    }
}

#[test]
fn bad_frames_within_the_limit_are_skipped_and_counted_and_the_run_converges() {
    let mut p = perception();
    let goal = scene(0.0);
    // Two bad frames among the five good ones of the converging run (limit: 2 in 4 pulls).
    let mut camera = frames_at(&[1, 2], &goal);
    camera.push(CameraStep::BadFrame);
    camera.extend(frames_at(&[4, 5], &goal));
    camera.push(CameraStep::BadFrame);
    camera.extend(frames_at(&[7], &goal));
    let mut r = runner_with(camera, goal_link(), &mut p, Nudge, None, limits(2, 4));
    let mut seqs = Vec::new();
    while let Step::Frame(report) = r.step() {
        seqs.push(report.telemetry.seq);
    }
    // The bad frames never reached perception or the controller.
    assert_eq!(seqs, [1, 2, 4, 5, 7]);
    let result = r.result();
    assert_eq!((result.ending, result.frames), (Ending::Converged, 5));
    // Seq 2 → 4 and 5 → 7 are not gaps: the camera sent those frames, flagged (one sequence
    // number each).
    assert_eq!(
        r.camera_counts(),
        CameraCounts {
            bad_frames: 2,
            gaps: 0,
            dropped: 0
        }
    );
    assert!(r.failure().is_none());
    used_up(r);
}

#[test]
fn a_burst_of_bad_frames_beyond_the_limit_is_a_camera_fault_naming_the_count_and_the_error() {
    let mut p = perception();
    let goal = scene(0.0);
    let mut camera = frames_at(&[1], &goal);
    camera.extend([
        CameraStep::BadFrame,
        CameraStep::BadFrame,
        CameraStep::BadFrame,
    ]);
    let link = std::vec![nothing(), LinkStep::write("SP 4\rER\r")];
    let limits = CameraLimits {
        bad_frames: BadFrameLimit { max: 2, window: 4 },
        first_frame_timeout_us: 0,
        startup_grace_frames: 1,
    };
    let mut r = runner_with(camera, link, &mut p, Nudge, None, limits);
    assert!(matches!(r.step(), Step::Frame(_)));
    // The third bad pull of the window of 4 ends the run, on that pull.
    assert_eq!(r.step(), Step::Ended(Ending::Fault(FaultReason::Camera)));
    assert_eq!(r.controller().fault_reason(), Some(FaultReason::Camera));
    assert_eq!(r.camera_counts().bad_frames, 3);
    let failure = r.failure().map(|f| f.to_string());
    assert_eq!(
        failure.as_deref(),
        Some(
            "camera: 3 bad frames in the last 4 pulled (at most 2 allowed); the last: mock: scripted bad frame (flagged buffer, step 3)"
        )
    );
    assert_eq!(r.result().frames, 1);
    used_up(r);
}

#[test]
fn the_window_slides_bad_frames_further_apart_than_it_spans_never_add_up() {
    // Bad at pulls 2 and 5 of 7: never 2 in any 3 consecutive pulls, but 2 in pulls 2..=5.
    let camera = || {
        let goal = scene(0.0);
        let mut c = frames_at(&[1], &goal);
        c.push(CameraStep::BadFrame);
        c.extend(frames_at(&[3, 4], &goal));
        c.push(CameraStep::BadFrame);
        c.extend(frames_at(&[6, 7], &goal));
        c
    };
    let mut p = perception();
    let mut r = runner_with(camera(), goal_link(), &mut p, Nudge, None, limits(1, 3));
    assert_eq!(r.run_to_end().ending, Ending::Converged);
    assert_eq!(r.camera_counts().bad_frames, 2);
    used_up(r);
    // Negative control: a window of 4 holds both, the fifth pull ends the run.
    let mut p = perception();
    let mut r = runner_with(camera(), goal_link(), &mut p, Nudge, None, limits(1, 4));
    let result = r.run_to_end();
    assert_eq!(
        (result.ending, result.frames),
        (Ending::Fault(FaultReason::Camera), 3)
    );
    assert_eq!(r.seams().camera().remaining(), 2);
}

#[test]
fn sequence_gaps_are_counted_not_faults() {
    let mut p = perception();
    let goal = scene(0.0);
    // Seq 3 and 6, 7 dropped by the camera.
    let camera = frames_at(&[1, 2, 4, 5, 8], &goal);
    let mut r = runner(camera, goal_link(), &mut p, Nudge, None);
    assert_eq!(r.run_to_end().ending, Ending::Converged);
    assert_eq!(
        r.camera_counts(),
        CameraCounts {
            bad_frames: 0,
            gaps: 2,
            dropped: 3
        }
    );
    used_up(r);
}

#[test]
fn the_first_frame_waits_the_longer_warm_up_timeout_and_later_frames_the_watchdog() {
    let mut p = perception();
    let goal = scene(0.0);
    let mut camera = frames_at(&[1], &goal);
    camera.push(CameraStep::Timeout);
    let link = std::vec![nothing(), LinkStep::write("SP 4\rER\r")];
    let limits = CameraLimits {
        bad_frames: BadFrameLimit::NONE,
        first_frame_timeout_us: 5_000_000,
        startup_grace_frames: 1,
    };
    let mut r = runner_with(camera, link, &mut p, Nudge, None, limits);
    assert!(matches!(r.step(), Step::Frame(_)));
    assert_eq!(r.seams().camera().last_timeout_us(), Some(5_000_000));
    assert_eq!(
        r.step(),
        Step::Ended(Ending::Fault(FaultReason::FrameTimeout))
    );
    assert_eq!(r.seams().camera().last_timeout_us(), Some(1_000_000));
    used_up(r);
    // A first-frame timeout shorter than the watchdog is not taken.
    let mut p = perception();
    let camera = frames_at(&[1], &goal);
    let limits = CameraLimits {
        bad_frames: BadFrameLimit::NONE,
        first_frame_timeout_us: 10,
        startup_grace_frames: 1,
    };
    let mut r = runner_with(
        camera,
        std::vec![nothing(), LinkStep::write("SP 4\rER\r")],
        &mut p,
        Nudge,
        Some(1),
        limits,
    );
    assert!(matches!(r.step(), Step::Frame(_)));
    assert_eq!(r.seams().camera().last_timeout_us(), Some(1_000_000));
}
