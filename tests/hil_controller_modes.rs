//! HIL: the thesis scenario under the real controller's habits that the rig can rehearse
//! (DESIGN.md §5; issue 11), each a `[controller]` setting of the rig. The firmware must
//! behave the same under each: same bytes on the wire, same convergence.
//!
//! Sources for the habits (see the closing note): the RV-E3J drivers on GitHub read
//! replies up to CR (laniszew/E3J, Zuravvski/Movemaster-Studio), the RV-M1 ones wait for
//! CR LF (max-hans/movemaster-lib, Springwald/Movemaster-RV-M1-Library).
#![forbid(unsafe_code)]
mod common;

use common::{check, expect_converged_as_measured, expect_ending, run, Scenario};
use servo_hal::sim::controller::ReplyTerminator;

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
/// `cargo test -p servo --test hil_controller_modes -- --nocapture`: 10 iterations, 3.1 px,
/// 105 frames (ER held until the move ends: 10, 3.7 px, 115 frames: the replies come sooner);
/// at 0.01° MJ resolution (before `control.mj_decimals`, default 1): 10, 3.7 px, 105 frames.
#[test]
fn an_er_answered_during_the_move_is_not_taken_for_the_end_of_the_move() {
    let mut s = Scenario::thesis("ER answered at once");
    s.rig.controller.er_answers_at_once = true;
    let r = run(&s);
    eprintln!("{}", r.report());
    expect_converged_as_measured(&r, 10, 105, 3.1);
}

/// The negative control of the check above: trusting ER alone (`stop_still_frames = 0`), the
/// firmware decides on frames taken while the arm still moves, and the harness catches it.
#[test]
fn trusting_an_early_er_alone_is_caught_by_the_motion_check() {
    let mut s = Scenario::thesis("ER answered at once, ER trusted");
    s.rig.controller.er_answers_at_once = true;
    s.control.stop_still_frames = 0;
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&s)));
    let message = match caught {
        Ok(r) => panic!("not caught: {}", r.report()),
        Err(p) => p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default(),
    };
    assert!(
        message.contains("invariant 9") && message.contains("while the arm moved"),
        "{message}"
    );
}

/// A trapezoidal speed profile with a settling overshoot (acceleration 100 °/s², 5 % of the
/// travel past the target, 150 ms of settling; ER held until the settling ends): the moves
/// take longer, the firmware's decisions stay off moving frames (the harness checks invariant
/// 9), and it converges. Measured with `cargo test -p servo --test hil_controller_modes --
/// --nocapture`: 10 iterations, 3.6 px, 239 frames (115 at constant speed; 3.7 px at 0.01° MJ
/// resolution).
///
/// Not covered yet: the same profile with ER answered at once. The stop check then took a
/// frame of the settling overshoot for "still" (the effector moved less than `stop_still_px`
/// per frame) and decided at frame 15 inside a move (166..629 ms): a known limit of the image
/// check, for the next step of issue 11 (a settle-time rule).
#[test]
fn the_thesis_scenario_converges_under_a_trapezoidal_motion_with_overshoot() {
    let mut s = Scenario::thesis("trapezoid + overshoot");
    let m = &mut s.rig.controller.speed_model;
    m.accel_deg_per_s2 = 100.0;
    m.overshoot = 0.05;
    m.settle_us = 150_000;
    let r = run(&s);
    eprintln!("{}", r.report());
    expect_converged_as_measured(&r, 10, 239, 3.6);
}
