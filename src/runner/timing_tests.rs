//! The runner's handshake and camera timing against scripted seams (issue 24): one reply per
//! `ER` however the bytes are split, a reply waiting before a request, and the camera's
//! start-up grace, and the gap an operator's pause leaves in the frame numbers.

extern crate std;

use std::string::ToString;
use std::vec::Vec;

use servo_hal::mock::{CameraStep, LinkStep, ScriptedCamera, ScriptedLink};

use super::tests::*;
use super::*;

/// Exactly one reply per `ER`: a second `0\r` (a stray, or a duplicate) is
/// `unexpected_reply` whether it comes in the same read as the expected one, in the next
/// read, or split across both — the same verdict for every way the bytes arrive.
#[test]
fn a_second_reply_to_one_er_is_unexpected_however_the_bytes_are_split() {
    let splits: [&[&str]; 5] = [
        &["0\r0\r"],
        &["0\r", "0\r"],
        &["0\r0", "\r"],
        &["0", "\r0\r"],
        &["0\r", "", "0\r"],
    ];
    for reads in splits {
        let mut p = perception();
        let mut link = std::vec![nothing(), LinkStep::write("SP 4\rER\r")];
        link.extend(reads.iter().map(|r| LinkStep::read(*r)));
        let frames_needed = 1 + reads.len() as u32;
        let mut r = runner(
            frames(frames_needed, &scene(0.0)),
            link,
            &mut p,
            Nudge,
            None,
        );
        while let Step::Frame(_) = r.step() {}
        assert_eq!(
            r.ending(),
            Some(Ending::Fault(FaultReason::UnexpectedReply)),
            "{reads:?}"
        );
        let text = r.failure().map(|f| f.to_string()).unwrap_or_default();
        assert!(
            text.starts_with("serial: unexpected reply"),
            "{reads:?}: {text}"
        );
        assert_eq!(r.controller().state(), State::Fault);
        used_up(r);
    }
}

/// A reply waiting on the link before a request goes out was asked by nobody: the request
/// refuses it instead of taking it for its own answer, and writes nothing.
#[test]
fn a_request_does_not_take_a_reply_that_was_waiting_before_it() {
    let link = std::vec![LinkStep::read("0\r")];
    let mut s = Seams::new(ScriptedCamera::new(frames(1, &[])), ScriptedLink::new(link));
    assert_eq!(
        s.request(b"MJ 0,2,0,0,0\r", 1_000_000, 0, 0, 1000),
        Err(FaultReason::UnexpectedReply)
    );
    assert_eq!(
        s.failure().map(|f| f.to_string()).unwrap_or_default(),
        "serial: unexpected reply: 0 with no ER outstanding (one reply per ER: a stray or duplicated reply)"
    );
    let (camera, link) = s.into_parts();
    assert_eq!(camera.remaining(), 1, "no frame pulled");
    link.done();
}

/// Every `ER` written asks for one reply, and each reply answers one.
#[test]
fn the_seams_count_each_er_written_and_each_reply() {
    let link = std::vec![
        LinkStep::write("SP 4\rER\r"),
        LinkStep::read("0\r"),
        LinkStep::write("MJ 0,1,0,0,0\rER\r"),
    ];
    let mut s = Seams::new(ScriptedCamera::new(Vec::new()), ScriptedLink::new(link));
    assert_eq!(s.write(b"SP 4\rER\r"), Ok(()));
    assert_eq!(s.replies_due(), 1);
    assert_eq!(
        s.poll_reply(),
        Ok(Some(servo_hal::reply::ErReply { code: 0 }))
    );
    assert_eq!(s.replies_due(), 0);
    assert_eq!(s.write(b"MJ 0,1,0,0,0\rER\r"), Ok(()));
    assert_eq!(s.replies_due(), 1);
}

/// Frames of the goal scene: the first at one period, the second `gap_us` after it, then one
/// period apart.
fn frames_with_late_second(n: u32, gap_us: u64) -> Vec<CameraStep> {
    let goal = scene(0.0);
    let mut t = PERIOD_US;
    (1..=n)
        .map(|k| {
            if k == 2 {
                t += gap_us;
            } else if k > 2 {
                t += PERIOD_US;
            }
            CameraStep::Frame {
                seq: k,
                t_us: t,
                width: W as u16,
                height: H as u16,
                data: goal.clone(),
            }
        })
        .collect()
}

fn grace(frames: u16) -> CameraLimits {
    CameraLimits {
        first_frame_timeout_us: 5_000_000,
        startup_grace_frames: frames,
        ..CameraLimits::STRICT
    }
}

/// A webcam settling after STREAMON: its first two frames 367 ms apart (the frame watchdog
/// is 250 ms). Within the start-up grace the gap is the camera's warm-up: the run goes on
/// and converges, each grace frame having been waited for with the first-frame timeout.
/// Without the grace (1 frame: the first only, as before) the second frame is a fault.
#[test]
fn a_slow_second_frame_is_the_cameras_start_up_not_a_fault() {
    let mut p = perception();
    let mut r = runner_with(
        frames_with_late_second(5, 367_000),
        goal_link(),
        &mut p,
        Nudge,
        None,
        grace(CameraLimits::DEFAULT_STARTUP_GRACE_FRAMES),
    );
    let mut timeouts = Vec::new();
    let mut last = None;
    while let Step::Frame(report) = r.step() {
        last = Some(report.ending);
        timeouts.push(r.seams().camera().last_timeout_us());
    }
    assert_eq!(last, Some(Some(Ending::Converged)));
    assert_eq!(
        timeouts,
        [Some(5_000_000); 5].to_vec(),
        "each of the first 5 frames waited with the warm-up timeout"
    );
    used_up(r);

    let mut p = perception();
    let mut r = runner_with(
        frames_with_late_second(2, 367_000),
        std::vec![nothing(), LinkStep::write("SP 4\rER\r"), nothing()],
        &mut p,
        Nudge,
        None,
        grace(1),
    );
    assert!(matches!(r.step(), Step::Frame(_)));
    assert!(
        matches!(r.step(), Step::Frame(f) if f.ending == Some(Ending::Fault(FaultReason::FrameTimeout)))
    );
    assert_eq!(r.seams().camera().last_timeout_us(), Some(1_000_000));
}

/// After the grace, the normal watchdogs: the same 367 ms gap before the 6th frame is a
/// fault, and the 6th frame was waited for with the normal camera timeout.
#[test]
fn after_the_start_up_grace_a_slow_frame_is_a_fault() {
    let goal = scene(0.0);
    let mut camera = frames_at(&[1, 2, 3, 4, 5], &goal);
    camera.push(CameraStep::Frame {
        seq: 6,
        t_us: 5 * PERIOD_US + 367_000,
        width: W as u16,
        height: H as u16,
        data: goal.clone(),
    });
    // The effector 30 px off the goal: the first decision (frame 4) sends a move, which is
    // still awaited when the late 6th frame comes.
    let mut p = perception();
    // The start handshake, its reply and the settle frame (the goal run's first 5 steps),
    // then the move, awaited on frame 5 and on frame 6, 367 ms late: the watchdog's.
    let mut link = goal_link();
    link.truncate(5);
    link.extend([LinkStep::write("MJ 0,1,0,0,0\rER\r"), nothing(), nothing()]);
    let camera: Vec<CameraStep> = camera
        .into_iter()
        .map(|mut s| {
            if let CameraStep::Frame { data, .. } = &mut s {
                *data = scene(30.0);
            }
            s
        })
        .collect();
    let mut r = runner_with(
        camera,
        link,
        &mut p,
        Nudge,
        None,
        grace(CameraLimits::DEFAULT_STARTUP_GRACE_FRAMES),
    );
    while let Step::Frame(_) = r.step() {}
    assert_eq!(r.ending(), Some(Ending::Fault(FaultReason::FrameTimeout)));
    assert_eq!(r.result().frames, 6);
    assert_eq!(r.seams().camera().last_timeout_us(), Some(1_000_000));
    used_up(r);
}

/// While the operator decides (`--step`), a live camera goes on: its driver queues what its
/// buffers hold and skips the rest, so a few frames after the pause `seq` jumps. That gap is
/// the pause's, not dropped frames; the same gap without a pause is counted.
#[test]
fn the_gap_after_an_operators_pause_is_not_counted_as_dropped_frames() {
    // Frames 1..=4, then the move is confirmed; frames 5 and 6 were queued during the pause,
    // the next ones come 40 numbers later (timestamps as captured, one period apart here so
    // that only the numbering differs).
    let camera = || -> Vec<CameraStep> {
        frames(8, &scene(30.0))
            .into_iter()
            .map(|mut s| {
                if let CameraStep::Frame { seq, .. } = &mut s {
                    if *seq >= 7 {
                        *seq += 40;
                    }
                }
                s
            })
            .collect()
    };
    let link = || {
        std::vec![
            nothing(),
            LinkStep::write("SP 4\rER\r"),
            LinkStep::read("0\r"),
            nothing(),
            nothing(), // frame 4: the first move
            LinkStep::write("MJ 0,1,0,0,0\rER\r"),
            nothing(),             // frame 5: awaiting
            LinkStep::read("0\r"), // frame 6: reply
            nothing(),             // frame 7 (after the gap): settle
            nothing(),             // frame 8: decision → the second move
            LinkStep::write("MJ 0,1,0,0,0\rER\r"),
        ]
    };
    let mut p = perception();
    let mut r = runner(camera(), link(), &mut p, Nudge, Some(8));
    while let Step::Frame(_) = r.step_with(&mut Paused) {}
    assert_eq!(r.ending(), Some(Ending::MaxFrames));
    assert_eq!(r.camera_counts().gaps, 0);
    assert_eq!(r.camera_counts().dropped, 0);
    used_up(r);

    // The negative control: the same frames without a pause: the camera dropped 40.
    let mut p = perception();
    let mut r = runner(camera(), link(), &mut p, Nudge, Some(8));
    while let Step::Frame(_) = r.step() {}
    assert_eq!(r.ending(), Some(Ending::MaxFrames));
    assert_eq!(r.camera_counts().gaps, 1);
    assert_eq!(r.camera_counts().dropped, 40);
    used_up(r);
}
