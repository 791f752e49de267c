//! HIL: the serial handshake and the clocks in a hostile world (issue 24, items 2–4): a busy
//! controller that answers `ER` at once and starts its move 100 ms later, a camera whose
//! second frame comes 367 ms after its first, a camera whose clock crawls (1 µs a frame)
//! while an `ER` is never answered, and an `ER` answered twice. The real `servo` binary against the rig; every check of
//! the harness on every run (invariant 9 on the rig's own motion intervals, which run from
//! the command's execution: a busy controller's start delay is inside them).
#![forbid(unsafe_code)]
mod common;

use common::{
    check, decisions_off_motion, expect_ending, expect_invariant_9_caught, run, Scenario, Stream,
};
use servo::control::ControlSettings;
use servo_hal::sim::config::SlowFrame;
use servo_hal::sim::controller::{Outcome, TranscriptEntry};

/// The busy controller: `ER` answered on reception, the arm starting 100 ms (three frames at
/// 30 Hz) after the command, then accelerating at 100 °/s² (a real arm does not jump to its
/// speed: the first frames of the move show less than the stop check's 0.5 px).
fn busy_controller(name: &str) -> Scenario {
    let mut s = Scenario::thesis(name);
    s.rig.controller.er_answers_at_once = true;
    s.rig.controller.motion_start_delay_us = 100_000;
    s.rig.controller.speed_model.accel_deg_per_s2 = 100.0;
    s
}

/// The shortest move time the lab config ships (tools/deploy/lab.toml: a real arm).
fn lab_motion_base_us() -> u64 {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/deploy/lab.toml");
    // The template leaves the values measured at the arm out: they do not matter here.
    let (cfg, _) = servo::config::load_for_measuring(&path).unwrap_or_else(|e| panic!("{e}"));
    cfg.control_settings().motion_base_us
}

/// With the lab config's shortest move time (200 ms, the real arm's floor: lab.toml shipped
/// 0), no decision is taken before the busy controller's move is under way, and the stop check
/// then waits for its end: the run converges and the harness finds no decision inside a
/// motion. Measured with `cargo test -p servo --test hil_timing -- --nocapture`: 10
/// iterations, 0.2 px, 200 frames.
#[test]
fn a_busy_controller_is_waited_for_with_the_lab_configs_shortest_move_time() {
    let mut s = busy_controller("busy controller, lab move time");
    s.control.motion_base_us = lab_motion_base_us();
    assert!(s.control.motion_base_us >= ControlSettings::HARDWARE_MOTION_BASE_US);
    let r = run(&s);
    eprintln!("{}", r.report());
    expect_ending(&r, "converged", 0);
    check(
        &r,
        r.result.iterations() == 10 && r.result.frames() == 200,
        "10 iterations in 200 frames, as measured",
    );
    // Each move's ER was answered before the arm started moving: the reply said nothing.
    let answered_before_the_start = r
        .transcript
        .windows(2)
        .filter(|w| matches!(w[0].outcome, Outcome::Moved { .. }) && w[0].line.starts_with("MJ"))
        .filter(|w| {
            let start = w[0].executed_us.unwrap_or(0) + 100_000;
            w[1].line == "ER" && w[1].reply_out_us.is_some_and(|t| t < start)
        })
        .count();
    check(
        &r,
        answered_before_the_start == 10,
        &format!("{answered_before_the_start} of 10 moves' ER answered before the move started"),
    );
}

/// Its negative control: with no shortest move time (what lab.toml shipped), the reply comes
/// at once, the picture shows an arm that has not moved, or barely, and a decision falls
/// inside the move; the harness's invariant-9 check catches it.
#[test]
fn a_busy_controller_without_a_shortest_move_time_is_caught_by_the_motion_check() {
    let mut s = busy_controller("busy controller, no move time");
    s.control.motion_base_us = 0;
    expect_invariant_9_caught(&s);
}

/// The check sees a decision taken during a busy controller's start delay (the arm committed
/// but still): the motion interval runs from the command's execution, not from the first
/// movement; and it judges a frame by the rig's time of its sequence number, not by the
/// timestamp the firmware read.
#[test]
fn the_motion_check_counts_the_start_delay_and_the_rigs_own_frame_times() {
    let period = 33_333;
    // MJ executed at 100 ms (frame 3), the arm moving from 200 ms (delay) to 500 ms.
    let transcript = vec![TranscriptEntry {
        index: 0,
        t_us: 100_000,
        frame: 3,
        line: "MJ 0,1,0,0,0".into(),
        executed_us: Some(100_000),
        reply_out_us: None,
        outcome: Outcome::Moved { end_us: 500_000 },
    }];
    let decision = |seq: u64, t_us: u64| serde_json::json!({ "seq": seq, "t_us": t_us, "sent_deg": [0.0, 1.0, 0.0, 0.0, 0.0] });
    let stream = Stream::ideal(period);
    // Frame 5 (166.7 ms): inside the delay.
    let e = decisions_off_motion(&transcript, &[decision(5, 166_665)], &stream).unwrap_err();
    assert!(e.contains("frame 5") && e.contains("100000..500000"), "{e}");
    // Frame 5 with a crawling camera's timestamp (5 µs): judged by the rig's time all the same.
    assert!(decisions_off_motion(&transcript, &[decision(5, 5)], &stream).is_err());
    // Frames 2 and 16: before the command and after the move.
    let off = [decision(2, 66_666), decision(16, 533_328)];
    assert_eq!(decisions_off_motion(&transcript, &off, &stream), Ok(()));
}

/// A webcam settling after STREAMON: its second frame comes 367 ms (11 periods) after the
/// first, more than the frame watchdog's 250 ms. Within the camera's start-up grace
/// (`camera.startup_grace_frames`, default 5) that gap is not a fault: the run converges as
/// without it. Measured with `cargo test -p servo --test hil_timing -- --nocapture`: 10
/// iterations, 0.2 px, 115 frames (the ideal camera's).
#[test]
fn a_slow_second_frame_is_the_cameras_start_up() {
    let mut s = Scenario::thesis("second frame 367 ms late");
    s.rig.faults.camera.slow_frames.push(SlowFrame {
        frame: 2,
        periods: 11,
    });
    let r = run(&s);
    eprintln!("{}", r.report());
    expect_ending(&r, "converged", 0);
    check(
        &r,
        r.result.iterations() == 10 && r.result.frames() == 115,
        "10 iterations in 115 frames, as measured",
    );
}

/// Its negative control, the behaviour before the grace: `camera.startup_grace_frames = 1`
/// (only the first frame may be slow) ends the run on the second frame with
/// `frame_timeout`, nothing moved.
#[test]
fn without_the_start_up_grace_a_slow_second_frame_ends_the_run() {
    let mut s = Scenario::thesis("second frame 367 ms late, no grace");
    s.rig.faults.camera.slow_frames.push(SlowFrame {
        frame: 2,
        periods: 11,
    });
    s.firmware_camera
        .insert("startup_grace_frames".into(), toml::Value::Integer(1));
    let r = run(&s);
    eprintln!("{}", r.report());
    expect_ending(&r, "frame_timeout", 1);
    check(&r, r.result.frames() == 2, "after 2 frames");
    check(
        &r,
        r.transcript.iter().all(|e| !common::is_motion(&e.line)),
        "nothing moved",
    );
}

/// A camera whose clock crawls (timestamps 1 µs apart, 33 ms of real time per frame) and an
/// `ER` never answered: on frame time the 2.0 s reply deadline would be ~18.5 hours of real time away. The
/// firmware bounds frame time by the PC's monotonic clock (`camera.max_clock_lag_ms`, here
/// 20 ms): once the timestamps are that far behind, the camera is refused (Fault `camera`,
/// exit 1, naming the clock), long before the frame limit (300 frames: a second or more of
/// real time for the rig to render and serve, far beyond 20 ms). Measured with `cargo test -p
/// servo --test hil_timing -- --nocapture` (debug build): refused on the 2nd frame (the first
/// 20 ms of PC time passed before it). Nothing moved.
#[test]
fn a_crawling_camera_clock_is_a_camera_fault_bounded_on_the_pcs_clock() {
    let r = run(&crawling_clock(
        "crawling camera clock, ER never answered",
        Some(20),
    ));
    eprintln!("{}", r.report());
    expect_ending(&r, "camera", 1);
    check(
        &r,
        r.stderr
            .contains("the camera's clock falls behind the PC's")
            && r.stderr.contains("camera.max_clock_lag_ms = 20"),
        "the operator is told it is the camera's clock",
    );
    check(&r, r.result.frames() < 300, "before the frame limit");
    check(
        &r,
        r.transcript.iter().all(|e| !common::is_motion(&e.line)),
        "nothing moved",
    );
}

/// Its negative control, the behaviour without the bound (the rig's default: its lockstep
/// time is not a clock): the deadline never comes and only the frame limit ends the run.
#[test]
fn without_the_clock_bound_a_crawling_camera_runs_to_the_frame_limit() {
    let r = run(&crawling_clock("crawling camera clock, unbounded", None));
    eprintln!("{}", r.report());
    expect_ending(&r, "max_frames", 0);
    check(&r, r.result.frames() == 300, "to the frame limit");
}

fn crawling_clock(name: &str, max_lag_ms: Option<i64>) -> Scenario {
    let mut s = Scenario::thesis(name);
    s.rig.faults.camera.timestamp_us_per_frame = Some(1);
    // Transcript: 0 ER (start-up), 1 SP 4, 2 ER (the start batch's): never answered.
    s.rig.controller.faults.ignore_er_after_command = Some(2);
    s.max_frames = Some(300);
    if let Some(ms) = max_lag_ms {
        s.firmware_camera
            .insert("max_clock_lag_ms".into(), toml::Value::Integer(ms));
    }
    s
}

/// A stray reply: the controller answers the start batch's `ER` (transcript index 2, after
/// the start-up's `ER` and `SP 4`) twice. One reply per `ER`: the second is
/// `unexpected_reply` (exit 1; it was `link`, "two replies", when both came in one read),
/// and nothing moves.
#[test]
fn a_duplicated_reply_is_unexpected_and_nothing_moves() {
    let mut s = Scenario::thesis("ER answered twice");
    s.rig.controller.faults.duplicate_reply_at_command = Some(2);
    let r = run(&s);
    eprintln!("{}", r.report());
    expect_ending(&r, "unexpected_reply", 1);
    check(
        &r,
        r.stderr.contains("unexpected reply"),
        "the operator is told of the reply nobody asked for",
    );
    check(
        &r,
        r.transcript.iter().all(|e| !common::is_motion(&e.line)),
        "nothing moved",
    );
}
