//! HIL: fault injection. For each fault: the exact reason word of the result line, the exit
//! code, what the firmware sent (nothing after the fault, by the shared invariant checker in
//! the harness and explicitly here), and how many frames it took to detect (printed; run
//! with `--nocapture` to see the `detect:` lines).
//!
//! The command indices used below are those of the thesis scenario: 0 ER (handshake), 1 SP 4,
//! 2 ER, 3 MJ (plane), 4 ER, 5 MJ, 6 ER, 7 MJ, 8 ER, … — each test asserts the line it aims at.
//!
//! Detection frames are derived from the transcript and the settings, not written in. The
//! scenarios that still converge assert exactly what was measured (the runs are deterministic)
//! with the compiled-in model of commit 1b39f1a, by
//! `cargo test -p servo --test hil_faults -- --nocapture`, twice, with identical results;
//! re-measure when the model or a default setting changes. The thesis scenario without a
//! fault: 10 iterations, 0.2 px, 115 frames (`hil_converge`; MJ at 0.1°, the default
//! `control.mj_decimals = 1`; before the plane step rode on the first approach move, issue 14,
//! commits 073f228 + eaba33f: 11, 0.4 px, 123; before the finish Jacobian, issue 14, commit 7740ea6: 13,
//! 0.4 px, 134; before issue 14's iteration settings: 11, 0.4 px, 123; before
//! its 1 px finish: 10, 3.7 px, 115).
#![forbid(unsafe_code)]
mod common;

use std::time::Duration;

use common::{check, expect_ending, fail, run, run_with, when_transcript, Run, Scenario};
use nix::sys::signal::{kill, Signal};
use servo_hal::sim::config::{LightingFault, OcclusionFault};
use servo_hal::sim::controller::Outcome;
use servo_hal::sim::scene::SceneMarker;

/// The approach MJ at index 7 and its ER at index 8.
const MJ_INDEX: usize = 7;
const ER_INDEX: usize = 8;

fn assert_line(r: &Run, index: usize, prefix: &str) {
    let line = r
        .transcript
        .get(index)
        .map(|e| e.line.as_str())
        .unwrap_or("<none>");
    check(
        r,
        line.starts_with(prefix),
        &format!("command {index} is {line:?}, expected {prefix}…"),
    );
}

/// Nothing received after transcript index `last`.
fn assert_nothing_after(r: &Run, last: usize) {
    check(
        r,
        r.transcript.len() == last + 1,
        &format!(
            "commands after index {last}: {:?}",
            &r.transcript[(last + 1).min(r.transcript.len())..]
        ),
    );
}

fn fault_frame(r: &Run) -> u32 {
    r.fault_frame
        .unwrap_or_else(|| fail(r, "no fault frame for a faulting run"))
}

/// The frame on which a reply executed at `at_us` is written (sync point 2).
fn landing_frame(r: &Run, at_us: u64) -> u32 {
    at_us.div_ceil(r.frame_period_us) as u32
}

fn frame_time(r: &Run, frame: u32) -> u64 {
    u64::from(frame) * r.frame_period_us
}

#[test]
fn serial_cable_pulled_mid_move_faults_link() {
    let mut s = Scenario::thesis("unplug");
    s.rig.faults.serial.unplug_at_command = Some(MJ_INDEX as u32);
    let r = run(&s);
    expect_ending(&r, "link", 1);
    assert_line(&r, MJ_INDEX, "MJ ");
    check(&r, r.unplugged, "the rig pulled the cable");
    // The MJ's ER travelled in the same write; nothing after it.
    assert_nothing_after(&r, ER_INDEX);
    let mj = &r.transcript[MJ_INDEX];
    let Outcome::Moved { end_us } = mj.outcome else {
        fail(&r, "the MJ did not start a motion")
    };
    let f = fault_frame(&r);
    check(
        &r,
        f < landing_frame(&r, end_us),
        &format!("detected at frame {f}, after the move had ended: not mid-move"),
    );
    check(
        &r,
        f == mj.frame + 1,
        "detected on the next frame's serial read",
    );
    check(
        &r,
        r.stderr.contains("disconnected"),
        "stderr names the hang-up",
    );
    eprintln!(
        "detect: unplug at command {MJ_INDEX} (frame {}): link fault at frame {f}, {} frame(s)",
        mj.frame,
        f - mj.frame
    );
}

#[test]
fn garbage_reply_faults_link() {
    let mut s = Scenario::thesis("garbage reply");
    s.rig.controller.faults.garbage_reply_at_command = Some(ER_INDEX as u32);
    let r = run(&s);
    expect_ending(&r, "link", 1);
    assert_line(&r, ER_INDEX, "ER");
    let er = &r.transcript[ER_INDEX];
    check(
        &r,
        er.outcome == Outcome::GarbageReplied,
        "the rig answered garbage",
    );
    assert_nothing_after(&r, ER_INDEX);
    let landed = landing_frame(&r, er.executed_us.unwrap_or(u64::MAX));
    let f = fault_frame(&r);
    check(
        &r,
        f == landed,
        &format!("garbage landed on frame {landed}, fault on {f}"),
    );
    check(
        &r,
        r.stderr.contains("reply not understood"),
        "stderr says why",
    );
    eprintln!("detect: garbage reply landed on frame {landed}: link fault on frame {f} (0 frames)");
}

#[test]
fn er_reply_that_never_comes_trips_the_reply_watchdog() {
    let mut s = Scenario::thesis("ER withheld");
    s.rig.controller.faults.ignore_er_after_command = Some(ER_INDEX as u32);
    let r = run(&s);
    expect_ending(&r, "reply_timeout", 1);
    assert_line(&r, MJ_INDEX, "MJ ");
    let er = &r.transcript[ER_INDEX];
    check(
        &r,
        er.outcome == Outcome::NotAnswered,
        "the ER was withheld",
    );
    assert_nothing_after(&r, ER_INDEX);
    // Deadline: base + per-degree × the MJ's largest |increment|, from the frame it went out.
    let mj = &r.transcript[MJ_INDEX];
    let largest = mj.line[3..]
        .split(',')
        .filter_map(|v| v.parse::<f64>().ok())
        .fold(0.0, |m: f64, v| m.max(v.abs()));
    let rt = s.control.reply_timeout;
    let centideg = (largest * 100.0).round() as u64;
    let deadline = mj.t_us + rt.base_us + rt.per_degree_us * centideg / 100;
    let expected = (deadline / r.frame_period_us + 1) as u32;
    let f = fault_frame(&r);
    check(
        &r,
        f == expected && frame_time(&r, f) > deadline && frame_time(&r, f - 1) <= deadline,
        &format!("fault on frame {f}, the first frame past the deadline is {expected}"),
    );
    let Outcome::Moved { end_us } = mj.outcome else {
        fail(&r, "the MJ did not start a motion")
    };
    eprintln!(
        "detect: ER sent on frame {}, reply due on frame {}, reply_timeout on frame {f}: {} frames after sending ({} after it was due)",
        mj.frame,
        landing_frame(&r, end_us),
        f - mj.frame,
        f - landing_frame(&r, end_us)
    );
}

#[test]
fn er_answering_an_error_code_faults_arm_error() {
    let mut s = Scenario::thesis("ER error code");
    s.rig.controller.faults.er_error_code_at_command = Some((ER_INDEX as u32, 7));
    let r = run(&s);
    expect_ending(&r, "arm_error", 1);
    assert_line(&r, ER_INDEX, "ER");
    let er = &r.transcript[ER_INDEX];
    check(
        &r,
        er.outcome == Outcome::Replied { reply: "7".into() },
        "the rig answered 7",
    );
    assert_nothing_after(&r, ER_INDEX);
    let landed = landing_frame(&r, er.executed_us.unwrap_or(u64::MAX));
    let f = fault_frame(&r);
    check(
        &r,
        f == landed,
        &format!("reply on frame {landed}, fault on {f}"),
    );
    let rec = &r.telemetry[f as usize - 1];
    check(
        &r,
        rec["reply_code"] == 7 && rec["fault"] == "arm_error",
        "telemetry shows the code and the fault on that frame",
    );
    check(
        &r,
        r.stderr
            .contains("answers ER with 7 (an error code the RV-M1 family does not document)"),
        "the operator is told the code and what it means",
    );
    eprintln!("detect: ER answered 7 on frame {landed}: arm_error on frame {f} (0 frames)");
}

#[test]
fn camera_stall_trips_the_camera_watchdog() {
    let mut s = Scenario::thesis("camera stall");
    s.rig.faults.camera.stall_at_frame = Some(40);
    // The default watchdog (1 s of wall time): shorter would risk tripping on a loaded
    // machine in the frames before the stall.
    s.camera_timeout_ms = 1000;
    let r = run(&s);
    expect_ending(&r, "frame_timeout", 1);
    check(&r, r.result.frames() == 39, "39 frames, then none");
    check(
        &r,
        r.transcript.iter().all(|e| e.frame <= 39),
        "nothing sent after the last frame",
    );
    check(
        &r,
        r.stderr.contains("no frame within 1000000 µs"),
        "stderr names the watchdog",
    );
    eprintln!(
        "detect: camera stalled from frame 40: frame_timeout after camera.timeout_ms = 1000 ms of wall time, 0 frames"
    );
}

#[test]
fn truncated_frame_faults_camera() {
    let mut s = Scenario::thesis("truncated frame");
    s.rig.faults.camera.truncated_frame_at = Some(30);
    let r = run(&s);
    expect_ending(&r, "camera", 1);
    check(&r, r.result.frames() == 29, "the 30th frame is not used");
    check(
        &r,
        r.transcript.iter().all(|e| e.frame <= 29),
        "nothing sent after the last whole frame",
    );
    check(&r, r.stderr.contains("truncated"), "stderr names it");
    eprintln!("detect: frame 30 truncated: camera fault on that frame (0 frames)");
}

#[test]
fn wrong_size_frame_faults_camera() {
    let mut s = Scenario::thesis("wrong-size frame");
    s.rig.camera.width = 320;
    s.rig.camera.height = 240;
    s.rig.camera.cx = 160.0;
    s.rig.camera.cy = 120.0;
    s.firmware_camera_size = Some((640, 480));
    let r = run(&s);
    expect_ending(&r, "camera", 1);
    check(&r, r.result.frames() == 1, "the first frame is refused");
    let lines: Vec<&str> = r.transcript.iter().map(|e| e.line.as_str()).collect();
    check(&r, lines == ["ER"], "only the start-up handshake was sent");
    check(
        &r,
        r.stderr
            .contains("frame width 320 differs from the configured 640"),
        "stderr names the size",
    );
    eprintln!("detect: 320x240 frames for a 640x480 config: camera fault on frame 1 (0 frames)");
}

#[test]
fn marker_occluded_for_some_frames_holds_then_converges() {
    let (from, to) = (60, 80);
    let mut s = Scenario::thesis("occluded 60..=80");
    s.rig.faults.camera.occlude.push(OcclusionFault {
        marker: SceneMarker::Object,
        from_frame: from,
        to_frame: Some(to),
    });
    let r = run(&s);
    expect_ending(&r, "converged", 0);
    let hold: Vec<u32> = r
        .telemetry_where("state", "hold")
        .iter()
        .filter_map(|t| t["seq"].as_u64())
        .map(|s| s as u32)
        .collect();
    let (first, last) = match (hold.first(), hold.last()) {
        (Some(&a), Some(&b)) => (a, b),
        _ => fail(&r, "never in Hold"),
    };
    check(
        &r,
        first >= from && last == to && hold.len() as u32 == last - first + 1,
        &format!("Hold on frames {first}..={last}, occlusion {from}..={to}"),
    );
    check(
        &r,
        r.motions()
            .iter()
            .all(|m| m.frame < first || m.frame > last),
        "no motion while holding",
    );
    check(
        &r,
        r.motions().iter().any(|m| m.frame > last),
        "moves again after the marker is back",
    );
    // Measured: 10 iterations, 0.2 px, 136 frames: 115 frames, the run without the occlusion,
    // plus its 21 frames of Hold (the object vanishes while the firmware decides, Hold from
    // frame 60). Before the plane step rode on the first approach move (issue 14, commits 073f228 + eaba33f): 11, 0.4 px, 138 = 123 + 15 frames of Hold. Before the finish Jacobian (issue 14, commit 7740ea6): 11,
    // 0.2 px, 137 = 123 + 14 frames of Hold, while the run without the occlusion took 13
    // iterations, 134 frames (the Hold changed which frames decide). Before the iteration
    // settings of issue 14: 0.3 px, 123 + 14 (the final error
    // differs: the depth stage's moves see the cube's clear sighting from later frames; before
    // the depth stage 0.4 px; before issue 14: 10, 4.0 px, 115 + 14). The effector is not the
    // hidden marker, so no undo.
    check(
        &r,
        r.result.iterations() == 10
            && (r.result.error_px() - 0.2).abs() < 0.05
            && hold.len() == 21
            && r.result.frames() == 115 + hold.len() as u32,
        &format!(
            "converges as without the occlusion, {} frames of Hold later (measured: 10 iterations, 0.2 px, 115 + 21 frames)",
            hold.len()
        ),
    );
    eprintln!(
        "detect: object hidden on frames {from}..={to}: Hold on frames {first}..={last} ({} frame(s) after it vanished), resumed on frame {}; converged iterations={} error_px={}",
        first - from,
        last + 1,
        r.result.iterations(),
        r.result.error_px()
    );
}

#[test]
fn marker_occluded_for_good_trips_the_loss_watchdog() {
    let from = 60;
    let mut s = Scenario::thesis("occluded for good");
    s.rig.faults.camera.occlude.push(OcclusionFault {
        marker: SceneMarker::Effector,
        from_frame: from,
        to_frame: None,
    });
    let r = run(&s);
    expect_ending(&r, "marker_lost", 1);
    let first = r
        .first_frame_in("hold")
        .unwrap_or_else(|| fail(&r, "never in Hold"));
    let f = fault_frame(&r);
    let timeout = s.control.marker_loss_timeout_us;
    check(
        &r,
        first >= from
            && frame_time(&r, f) - frame_time(&r, first) > timeout
            && frame_time(&r, f - 1) - frame_time(&r, first) <= timeout,
        &format!("Hold from frame {first}, marker_lost on frame {f}: not the first frame past {timeout} µs"),
    );
    check(
        &r,
        r.motions().iter().all(|m| m.frame < first),
        "no motion from Hold on",
    );
    check(
        &r,
        r.transcript.iter().all(|e| e.frame < f),
        "nothing sent after the fault",
    );
    eprintln!(
        "detect: effector hidden from frame {from}: Hold on frame {first}, marker_lost on frame {f} ({} frames)",
        f - first
    );
}

fn lighting(factor: f64, name: &str) -> Run {
    let mut s = Scenario::thesis(name);
    s.rig.faults.camera.lighting.push(LightingFault {
        factor,
        from_frame: 0,
        to_frame: None,
    });
    run(&s)
}

#[test]
fn dim_lighting_still_converges() {
    let r = lighting(0.6, "lighting x0.6");
    expect_ending(&r, "converged", 0);
    // Measured: 10 iterations, 0.1 px, 115 frames (normal light: 10, 0.2 px, 115; before the
    // plane step rode on the first approach move, issue 14, commits 073f228 + eaba33f: 11,
    // 0.4 px, 123, as in normal light; before the finish
    // Jacobian, issue 14, commit 7740ea6: 11, 0.7 px, 123; before the iteration settings of issue 14:
    // 12, 0.2 px, 131; normal light then: 11, 0.4 px, 123: the effector's
    // area, which the depth stage reads, loses edge pixels in dim light; before the depth
    // stage: 11, 0.4 px, 123; before issue 14: 10, 3.6 px, 115).
    check(
        &r,
        r.result.iterations() == 10
            && (r.result.error_px() - 0.1).abs() < 0.05
            && r.result.frames() == 115,
        "converges as measured in dim light: 10 iterations, 0.1 px, 115 frames",
    );
    eprintln!(
        "lighting x0.6: converged iterations={} error_px={}",
        r.result.iterations(),
        r.result.error_px()
    );
}

#[test]
fn bright_lighting_still_converges() {
    let r = lighting(1.4, "lighting x1.4");
    expect_ending(&r, "converged", 0);
    // Measured: 10 iterations, 0.2 px, 115 frames, as in normal light (before the plane step
    // rode on the first approach move, issue 14, commits 073f228 + eaba33f: 11, 0.4 px, 123,
    // as in normal light; before the finish
    // Jacobian, issue 14, commit 7740ea6: 0.7 px; before the iteration settings of issue
    // 14: 0.3 px; normal light then: 0.4 px; before the depth
    // stage: 11, 0.4 px, 123; before issue 14: 10, 3.7 px, 115).
    check(
        &r,
        r.result.iterations() == 10
            && (r.result.error_px() - 0.2).abs() < 0.05
            && r.result.frames() == 115,
        "converges as measured in bright light: 10 iterations, 0.2 px, 115 frames",
    );
    eprintln!(
        "lighting x1.4: converged iterations={} error_px={}",
        r.result.iterations(),
        r.result.error_px()
    );
}

#[test]
fn target_out_of_reach_ends_when_the_image_stops_following() {
    // The same cube with the default evidence rule: at full stretch the effector's image
    // stops following the moves the nets predict (issue 24): two such moves in a row and the
    // run ends `marker_implausible`, before any joint reached its window.
    // The cube lies 254 mm below the table: the floor guard would stop the approach first
    // (`hil_floor`); here the floor is out of reach so that the evidence rule is what shows.
    let mut s = Scenario::thesis("out of reach, evidence").with_cube([390.0, 0.0, -400.0]);
    s.control.floor.floor_mm = -servo::control::FLOOR_MAX_ABS_MM;
    let r = run(&s);
    expect_ending(&r, "marker_implausible", 1);
    let clamped = r
        .telemetry
        .iter()
        .filter(|t| {
            t["guards"]
                .as_array()
                .is_some_and(|g| g.iter().any(|x| x == "joint_limit"))
        })
        .count();
    let verdicts: Vec<&str> = r
        .telemetry
        .iter()
        .filter_map(|t| t["evidence"]["verdict"].as_str())
        .collect();
    // Measured: 16 iterations, the last two judged `still`.
    check(
        &r,
        clamped == 0
            && r.result.iterations() == 16
            && verdicts.ends_with(&["still", "still"]),
        &format!(
            "{} iterations, {clamped} clamped at a window, verdicts {verdicts:?} (measured: 16, 0, …still, still)",
            r.result.iterations()
        ),
    );
}

#[test]
fn target_out_of_reach_stops_at_the_joint_limits() {
    // 254 mm below the table top: the approach drives the elbow into its lower limit. At full
    // stretch a move hardly moves the image, and the motion-evidence rule ends the run first
    // (`target_out_of_reach_ends_when_the_image_stops_following`): its still share at its
    // floor and its jump share at its ceiling here, so that the joint-limit clamp is what
    // this run shows.
    // The floor out of reach (it would stop the approach at the table first, `hil_floor`).
    let mut s = Scenario::thesis("out of reach").with_cube([390.0, 0.0, -400.0]);
    s.control.floor.floor_mm = -servo::control::FLOOR_MAX_ABS_MM;
    s.control.evidence.evidence_still_share = 0.001;
    s.control.evidence.evidence_jump_share = 10.0;
    let r = run(&s);
    // Never converges. Even with those bounds the evidence rule ends it before the
    // iteration limit: pinned at the elbow's limit, the effector goes the wrong way on a
    // predicted move (measured: iteration 138, frame 704; it was `iteration_limit` after 200
    // before issue 24).
    expect_ending(&r, "marker_implausible", 1);
    check(
        &r,
        r.result.iterations() == 138,
        &format!("{} iterations (measured: 138)", r.result.iterations()),
    );
    let (lo, _) = s.control.joint_limits_deg[2];
    let elbow_floor = f64::from(lo) + f64::from(s.control.joint_margin_deg);
    // Moves clamped at the elbow's limit, reported in telemetry and on the iteration lines.
    let clamped: Vec<&serde_json::Value> = r
        .telemetry
        .iter()
        .filter(|t| {
            t["batch_len"].as_u64() > Some(0)
                && t["guards"]
                    .as_array()
                    .is_some_and(|g| g.iter().any(|x| x == "joint_limit"))
        })
        .collect();
    // The elbow first; then (gain 0.7, issue 14) the shoulder too reaches its upper limit
    // (measured before issue 24: first elbow clamp on iteration 17, shoulder from 145; the run
    // now ends at 138, with the elbow alone clamped). Never another joint.
    let joints = |t: &serde_json::Value| t["joint_limit_joints"].as_u64().unwrap_or(0);
    check(
        &r,
        !clamped.is_empty()
            && joints(clamped[0]) == 0b100
            && clamped
                .iter()
                .all(|t| joints(t) != 0 && joints(t) & !0b110 == 0),
        "the joint-limit clamp fired on sent moves, on the elbow first, then the shoulder",
    );
    check(
        &r,
        r.iteration_lines
            .iter()
            .filter(|l| l.contains(" guard=") && l.contains("joint_limit("))
            .count()
            == clamped.len(),
        "each clamped move's iteration line reports the clamp",
    );
    // At the limit (minus margin), never beyond: in the firmware's dead reckoning (the checker
    // also failed the run otherwise), in every telemetry record and in the rig. The nets of
    // the model with the depth goal (commit 153f283) lift the elbow off the limit now and then
    // between clamped moves (it ends at 5.8°; the model before pinned it at 5°): reached, and
    // where the rig's elbow is, the firmware's dead reckoning says.
    check(
        &r,
        r.telemetry
            .iter()
            .filter_map(|t| t["theta_deg"][2].as_f64())
            .any(|e| (e - elbow_floor).abs() < 1e-6),
        &format!("the elbow reached {elbow_floor}°"),
    );
    check(
        &r,
        r.telemetry
            .iter()
            .filter_map(|t| t["theta_deg"][2].as_f64())
            .all(|e| e >= elbow_floor - 1e-6),
        "the elbow never went below its limit minus margin",
    );
    check(
        &r,
        (r.final_target_joints[2] - r.checked.theta_deg[2]).abs() < 1e-3,
        "the rig's elbow is where the firmware's dead reckoning has it",
    );
    let first = clamped[0]["iteration"].as_u64().unwrap_or(0);
    eprintln!(
        "out of reach: elbow pinned at {elbow_floor}° from iteration {first}; {} of {} moves clamped; marker_implausible on frame {}",
        clamped.len(),
        r.result.iterations(),
        r.result.frames()
    );
}

#[test]
fn sigterm_during_a_move_stops_cleanly() {
    signal_during_a_move_stops_cleanly(Signal::SIGTERM);
}

/// Ctrl-C at a terminal: the same clean stop as SIGTERM, and its result line says so
/// (issue 25: it said `result: failed reason=stopped`).
#[test]
fn sigint_during_a_move_stops_cleanly() {
    signal_during_a_move_stops_cleanly(Signal::SIGINT);
}

fn signal_during_a_move_stops_cleanly(signal: Signal) {
    let s = Scenario::thesis(signal.as_str());
    let mut signalled: Option<(usize, u32, bool)> = None;
    let r = run_with(&s, |rig, pid| {
        // The world stays locked from the MJ's receipt until the signal is sent: the rig
        // serves no frame meanwhile, so the move is certainly in progress.
        signalled = when_transcript(
            rig,
            Duration::from_secs(60),
            |t| t.len() > MJ_INDEX,
            |w| {
                let moving = w.controller().is_moving(w.t_us());
                let sent = kill(pid, signal).is_ok();
                (
                    w.transcript().len(),
                    w.transcript()[MJ_INDEX].frame,
                    moving && sent,
                )
            },
        );
    });
    let Some((len_at_signal, frame_at_signal, ok)) = signalled else {
        fail(&r, "the rig never received the MJ")
    };
    check(&r, ok, "the signal was sent while the MJ was moving");
    expect_ending(&r, "signal", 0);
    check(
        &r,
        r.stdout
            .lines()
            .last()
            .is_some_and(|l| l.starts_with("result: stopped reason=signal iterations=")),
        "the result line says the run was stopped by the signal, not that it failed",
    );
    assert_line(&r, MJ_INDEX, "MJ ");
    // No motion after the signal; the outstanding ER was sent and answered.
    check(
        &r,
        r.transcript[len_at_signal..].iter().all(|e| e.line == "ER"),
        "only the outstanding ER after the signal",
    );
    assert_nothing_after(&r, ER_INDEX);
    check(
        &r,
        r.transcript[ER_INDEX].outcome == Outcome::Replied { reply: "0".into() },
        "the outstanding ER was answered",
    );
    let stop_seen = r
        .telemetry
        .iter()
        .find(|t| t["stop_requested"] == true)
        .and_then(|t| t["seq"].as_u64())
        .unwrap_or_else(|| fail(&r, "telemetry never shows the stop request"));
    eprintln!(
        "{signal} on frame {frame_at_signal} mid-move: stop seen on frame {stop_seen}, exit 0 after {} frames",
        r.result.frames()
    );
}
