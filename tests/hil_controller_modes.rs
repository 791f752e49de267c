//! HIL: the thesis scenario under the real controller's habits that the rig can rehearse
//! (DESIGN.md §5; issue 11), each a `[controller]` setting of the rig. The firmware must
//! behave the same under each: same bytes on the wire, same convergence.
//!
//! Sources for the habits (see the closing note): the RV-E3J drivers on GitHub read
//! replies up to CR (laniszew/E3J, Zuravvski/Movemaster-Studio), the RV-M1 ones wait for
//! CR LF (max-hans/movemaster-lib, Springwald/Movemaster-RV-M1-Library).
#![forbid(unsafe_code)]
mod common;

use common::{
    check, expect_converged_as_measured, expect_ending, expect_invariant_9_caught, run, Scenario,
};
use servo_hal::sim::controller::{Outcome, ReplyDelivery, ReplyTerminator, TaughtPosition};
use servo_hal::sim::kinematics::START_POSE;

#[test]
fn the_thesis_scenario_converges_the_same_with_cr_or_cr_lf_replies() {
    let cr = run(&Scenario::thesis("replies end in CR"));
    let mut s = Scenario::thesis("replies end in CR LF");
    s.rig.controller.reply_terminator = ReplyTerminator::CrLf;
    let crlf = run(&s);
    for r in [&cr, &crlf] {
        expect_ending(r, "converged", 0);
        eprintln!("{}", r.report());
    }
    check(
        &crlf,
        crlf.transcript_key() == cr.transcript_key(),
        "the same commands on the same frames",
    );
    check(
        &crlf,
        crlf.result == cr.result,
        &format!("the same result: {:?} vs {:?}", crlf.result, cr.result),
    );
}

/// No public source says the controller holds ER until the move ends. With a controller that
/// answers at once, the firmware's stop check (the effector still on `stop_still_frames`
/// frames in a row after the reply) keeps every decision off the frames taken while the arm
/// moves: the harness's invariant-9 check passes, and the run converges. Measured with
/// `cargo test -p servo --test hil_controller_modes -- --nocapture`: 10 iterations, 0.2 px,
/// 106 frames (before the plane step rode on the first approach move, issue 14, commits 073f228 + eaba33f: 11, 0.5 px, 110; before the finish Jacobian, issue 14, commit 7740ea6: 11, 0.6 px, 114; before issue 14's iteration settings: 0.4 px; before the depth stage: 0.3 px; ER held until the move ends: 10, 0.2 px, 115 frames: the replies come sooner;
/// before issue 14's 1 px finish: 10, 3.1 px, 105).
#[test]
fn an_er_answered_during_the_move_is_not_taken_for_the_end_of_the_move() {
    let mut s = Scenario::thesis("ER answered at once");
    s.rig.controller.er_answers_at_once = true;
    let r = run(&s);
    eprintln!("{}", r.report());
    expect_converged_as_measured(&r, 10, 106, 0.2);
}

/// The negative control of the check above: trusting ER alone (`stop_still_frames = 0`), the
/// firmware decides on frames taken while the arm still moves, and the harness catches it.
#[test]
fn trusting_an_early_er_alone_is_caught_by_the_motion_check() {
    let mut s = Scenario::thesis("ER answered at once, ER trusted");
    s.rig.controller.er_answers_at_once = true;
    s.control.stop_still_frames = 0;
    expect_invariant_9_caught(&s);
}

/// A trapezoidal speed profile with a settling overshoot (acceleration 100 °/s², 5 % of the
/// travel past the target, 150 ms of settling; ER held until the settling ends): the moves
/// take longer, the firmware's decisions stay off moving frames (the harness checks invariant
/// 9), and it converges. Measured with `cargo test -p servo --test hil_controller_modes --
/// --nocapture`: 10 iterations, 0.2 px, 237 frames (115 at constant speed; before the plane step rode on the first approach move, issue 14, commits 073f228 + eaba33f: 11,
/// 0.4 px, 256; before the finish
/// Jacobian, issue 14, commit 7740ea6: 11, 0.2 px, 251; before issue 14's
/// iteration settings: 0.3 px; before the depth
/// stage: 11, 0.4 px, 250; before issue 14:
/// 10, 3.6 px, 239).
///
#[test]
fn the_thesis_scenario_converges_under_a_trapezoidal_motion_with_overshoot() {
    let mut s = Scenario::thesis("trapezoid + overshoot");
    let m = &mut s.rig.controller.speed_model;
    m.accel_deg_per_s2 = 100.0;
    m.overshoot = 0.05;
    m.settle_us = 150_000;
    let r = run(&s);
    eprintln!("{}", r.report());
    expect_converged_as_measured(&r, 10, 237, 0.2);
}

/// The hard case: the trapezoid with overshoot AND ER answered at once. The reply comes while
/// the arm is still accelerating out of rest, and the settling at the end moves the effector
/// by less than `stop_still_px`: the image cannot see either. The shortest-move-time rule
/// covers them, with values a lab would measure on its arm: for this rig's motion,
/// `T(d) = 1 ms + 2·sqrt(d / 100 °/s²) s + 150 ms` for a step of d ≤ 10° (triangular at SP 10),
/// and its tangent at d = 4° bounds it from above (sqrt is concave): `351 ms + 50 ms/°`.
/// Measured with `cargo test -p servo --test hil_controller_modes -- --nocapture`: 10
/// iterations, 0.2 px, 224 frames, no decision inside a move (before the plane step rode on the first approach move, issue 14, commits 073f228 + eaba33f: 11, 0.4 px,
/// 238; before the finish Jacobian,
/// issue 14, commit 7740ea6: 13, 0.5 px, 270; before issue 14's iteration
/// settings: 11, 0.4 px, 240; before the depth stage: 238
/// frames; before issue 14: 10, 3.6 px,
/// 224).
#[test]
fn an_early_er_with_a_trapezoidal_motion_waits_the_measured_shortest_move_time() {
    let mut s = trapezoid_with_early_er("trapezoid + overshoot, ER at once, move time set");
    s.control.motion_base_us = 360_000;
    s.control.motion_us_per_degree = 50_000;
    let r = run(&s);
    eprintln!("{}", r.report());
    expect_converged_as_measured(&r, 10, 224, 0.2);
}

/// Its negative control, the known limit of the image check: without the move time set, a
/// frame of the sub-pixel settling looks still and a decision falls inside the move; the
/// harness's invariant-9 check catches it. (This is why the lab config says to measure
/// `motion_base_us` and `motion_us_per_degree` if the arm answers ER before it has stopped.)
#[test]
fn an_early_er_with_a_trapezoidal_motion_and_no_move_time_is_caught() {
    let s = trapezoid_with_early_er("trapezoid + overshoot, ER at once, image only");
    expect_invariant_9_caught(&s);
}

fn trapezoid_with_early_er(name: &str) -> Scenario {
    let mut s = Scenario::thesis(name);
    let m = &mut s.rig.controller.speed_model;
    m.accel_deg_per_s2 = 100.0;
    m.overshoot = 0.05;
    m.settle_us = 150_000;
    s.rig.controller.er_answers_at_once = true;
    s
}

/// Replies that come late and in pieces: 3 ms after the controller made them (processing and
/// the UART: a byte takes ~1 ms at 9600 baud), split after the first byte with the rest 40 ms
/// later, more than a frame period (33 ms): the firmware reads a part on one frame and the
/// line's end on the next but one, through its one reply intake. The harness checks that it
/// saw each reply on the frame its last byte arrived, and every invariant. Measured with
/// `cargo test -p servo --test hil_controller_modes -- --nocapture`: 10 iterations, 0.2 px,
/// 130 frames (before the plane step rode on the first approach move, issue 14, commits 073f228 + eaba33f: 11, 0.4 px, 136; before the finish Jacobian, issue 14, commit 7740ea6: 11, 0.5 px, 137; before issue 14's iteration settings: 0.3 px; before the depth stage: 0.4 px, 135; 115 with replies at once (123 before the plane step rode on the first approach move): each reply costs about one frame more; before issue
/// 14: 10, 3.7 px, 128).
#[test]
fn the_thesis_scenario_converges_with_late_replies_split_across_frames() {
    let mut s = Scenario::thesis("replies 3 ms late, split across frames");
    s.rig.controller.reply_delivery = ReplyDelivery {
        latency_us: 3_000,
        split_after_bytes: 1,
        split_delay_us: 40_000,
    };
    s.rig.controller.reply_terminator = ReplyTerminator::CrLf;
    let r = run(&s);
    eprintln!("{}", r.report());
    let split = r
        .transcript
        .iter()
        .filter(|e| e.line == "ER" && e.frame > 0)
        .filter(|e| {
            let (Some(made), Some(out)) = (e.executed_us, e.reply_out_us) else {
                return false;
            };
            made / r.frame_period_us != out / r.frame_period_us
        })
        .count();
    check(
        &r,
        split > 0,
        "some replies' parts arrived on different frames",
    );
    expect_converged_as_measured(&r, 10, 130, 0.2);
}

/// A controller that does not know its origin after power-on (an RV-M1 driver's doc: NT
/// "must be performed immediately after power on"; unconfirmed for the E3J) refuses joint
/// moves until `NT`. With `serial.origin_on_start` and `serial.start_position` the start-up
/// sends NT, then the move to the taught start pose, each after SP (invariant 7, checked by
/// the harness on every run) and waited for like any move; the run then converges as from
/// power-on. The harness's final check (the rig's joints equal the dead reckoning from
/// `control.start_pose_deg`) shows the start moves put the arm where the firmware assumes.
#[test]
fn a_controller_without_its_origin_converges_after_the_start_moves() {
    let mut s = no_origin("origin set at start: NT, MO 1");
    s.origin_on_start = true;
    s.start_position = Some(1);
    let r = run(&s);
    eprintln!("{}", r.report());
    let lines: Vec<&str> = r
        .transcript
        .iter()
        .map(|e| e.line.as_str())
        .take(7)
        .collect();
    check(
        &r,
        lines == ["ER", "SP 4", "ER", "NT", "ER", "MO 1", "ER"],
        &format!("start-up: {lines:?}"),
    );
    // Measured with `cargo test -p servo --test hil_controller_modes -- --nocapture`: the
    // start moves (to the nest and back, at SP 4) take the first 200-odd frames; 10, 311,
    // 0.2 px (before the plane step rode on the first approach move, issue 14, commits 073f228 + eaba33f: 11, 320, 0.5 px; before the finish Jacobian, issue 14, commit 7740ea6: 11, 319, 0.7 px; before issue 14's iteration settings: 0.4 px; before issue 14: 10, 311, 3.2 px).
    expect_converged_as_measured(&r, 10, 311, 0.2);
}

/// Without the setting, the first move is refused (ER 2, a command error) and the run ends in
/// a safe fault named by the code: nothing moved, nothing sent after.
#[test]
fn a_controller_without_its_origin_and_no_nt_at_start_faults_on_the_first_move() {
    let r = run(&no_origin("origin not set, no NT at start"));
    eprintln!("{}", r.report());
    expect_ending(&r, "arm_error", 1);
    check(
        &r,
        r.transcript
            .iter()
            .all(|e| !matches!(e.outcome, Outcome::Moved { .. })),
        "nothing moved",
    );
    check(
        &r,
        r.stderr.contains("answers ER with 2 (error mode II"),
        "the operator is told the code and what it means",
    );
}

fn no_origin(name: &str) -> Scenario {
    let mut s = Scenario::thesis(name);
    s.rig.controller.origin_set_at_power_on = false;
    s.rig.controller.taught = Some(TaughtPosition {
        number: 1,
        joints: START_POSE,
    });
    s
}

/// Every habit at once, the way a real controller might combine them: CR LF replies 3 ms late
/// and split across frames, ER answered at once, a trapezoidal motion with overshoot, no
/// origin until NT (sent at start, then the move to the taught start pose), and 0.1° MJ
/// resolution (the default of both sides). With the shortest move time measured for this
/// motion (see the trapezoid test above) the run converges with every check of the harness.
/// Measured with `cargo test -p servo --test hil_controller_modes -- --nocapture`: 10
/// iterations, 0.2 px, 1448 frames (before the plane step rode on the first approach move, issue 14, commits 073f228 + eaba33f: 11, 0.5 px, 1464; before the finish Jacobian, issue 14, commit 7740ea6:
/// 0.7 px, 1465; before issue 14's iteration settings: 0.5 px, 1464; before
/// the depth stage: 0.4 px, 1462; before issue 14:
/// 10, 3.6 px, 1448) — of which about 1220 are the start moves: their travel is
/// unknown to the firmware, so each waits the shortest time of the widest joint range
/// (0.36 s + 50 ms/° × 400°, the roll joint's range) before start-up goes on.
#[test]
fn the_thesis_scenario_converges_with_every_habit_at_once() {
    let mut s = trapezoid_with_early_er("every habit at once");
    s.name = "every habit at once".into();
    s.rig.controller.reply_terminator = ReplyTerminator::CrLf;
    s.rig.controller.reply_delivery = ReplyDelivery {
        latency_us: 3_000,
        split_after_bytes: 1,
        split_delay_us: 40_000,
    };
    s.rig.controller.origin_set_at_power_on = false;
    s.rig.controller.taught = Some(TaughtPosition {
        number: 1,
        joints: START_POSE,
    });
    s.origin_on_start = true;
    s.start_position = Some(1);
    s.control.motion_base_us = 360_000;
    s.control.motion_us_per_degree = 50_000;
    let r = run(&s);
    eprintln!("{}", r.report());
    expect_converged_as_measured(&r, 10, 1448, 0.2);
}
