//! HIL: a hostile world (issue 24) — things of the effector's colour that are not its marker.
//! The real `servo` binary against the rig with decoys drawn into its camera images
//! (`faults.camera.decoy`): a flood of the colour, a larger disc of it at the start or far
//! off mid-run, a marker that came off with a red thing of its size where it was (still or
//! moving). Each run must end safely within 3 moves of the decoy's appearance — or, where
//! the effector's gate keeps the decoy out, converge as without it — never at the joint
//! windows; every run is also checked against invariant 10 (`common::evidence`) by the
//! harness.
#![forbid(unsafe_code)]
mod common;

use common::{check, expect_ending, fail, run, Run, Scenario};
use servo_hal::sim::config::{DecoyFault, OcclusionFault};
use servo_hal::sim::scene::SceneMarker;

/// Moves bound for: at most this many after a decoy appeared.
const MOVES_AFTER_DECOY: usize = 3;

fn decoy(from_frame: u32, at_px: [f64; 2], radius_px: f64) -> DecoyFault {
    DecoyFault {
        colour_of: SceneMarker::Effector,
        from_frame,
        to_frame: None,
        at_px,
        velocity_px: [0.0, 0.0],
        radius_px,
        flood: false,
    }
}

/// Motions received on frames at or after `frame`.
fn moves_from(r: &Run, frame: u32) -> usize {
    r.motions().iter().filter(|m| m.frame >= frame).count()
}

/// No move of the run was clamped at a joint window (the guards' report in telemetry).
fn never_at_the_windows(r: &Run) {
    let clamped = r
        .telemetry
        .iter()
        .filter(|t| !t["sent_deg"].is_null())
        .filter(|t| {
            t["guards"]
                .as_array()
                .is_some_and(|g| g.iter().any(|x| x == "joint_limit"))
        })
        .count();
    check(
        r,
        clamped == 0,
        &format!("{clamped} moves clamped at a joint window"),
    );
}

/// The thesis run's effector position (px) on frame `seq`, from a run without decoys.
fn effector_at(seq: u64) -> [f64; 2] {
    let r = run(&Scenario::thesis("no decoy"));
    let t = r
        .telemetry
        .iter()
        .find(|t| t["seq"].as_u64() == Some(seq))
        .unwrap_or_else(|| fail(&r, &format!("no telemetry for frame {seq}")));
    let m = &t["markers"][0];
    match (m["cx"].as_f64(), m["cy"].as_f64()) {
        (Some(u), Some(v)) => [u, v],
        _ => fail(&r, &format!("no effector on frame {seq}")),
    }
}

#[test]
fn a_flood_of_the_effector_colour_mid_run_stops_the_arm_and_faults_implausible() {
    let from = 40;
    let mut s = Scenario::thesis("red flood from frame 40");
    s.rig.faults.camera.decoy.push(DecoyFault {
        flood: true,
        ..decoy(from, [0.0, 0.0], 1.0)
    });
    let r = run(&s);
    expect_ending(&r, "marker_implausible", 1);
    // The move out when the flood came may finish; nothing is decided on the flood.
    let after = moves_from(&r, from + 1);
    check(
        &r,
        after == 0,
        &format!("{after} moves decided on flooded frames"),
    );
    never_at_the_windows(&r);
    let refused = r
        .telemetry
        .iter()
        .filter(|t| t["effector_refused"].as_u64() > Some(0))
        .count();
    check(&r, refused > 0, "the flood was never refused by the gate");
    eprintln!(
        "detect: flood from frame {from}: {after} moves after it, fault on frame {:?}",
        r.fault_frame
    );
}

#[test]
fn a_larger_red_disc_in_view_from_the_start_is_not_taken_for_the_effector() {
    // A 16 px disc (about 800 px², the marker is about 230) far from the arm.
    let mut s = Scenario::thesis("red disc in view from the start");
    s.rig
        .faults
        .camera
        .decoy
        .push(decoy(0, [560.0, 80.0], 16.0));
    s.control.run.acquire_timeout_ms = 2_000;
    let r = run(&s);
    // Two candidates for the effector before it was ever trusted: which is the arm's is
    // unknown, so the firmware waits for one (and says what it waits for).
    expect_ending(&r, "acquire_timeout", 1);
    check(
        &r,
        r.motions().is_empty(),
        "moved with two red blobs in view",
    );
    check(
        &r,
        r.stdout.contains("effector") || r.stderr.contains("effector"),
        "the result does not name the effector as what it waited for",
    );
    // Told apart from a marker never seen (issue 25 item 14): its colour was seen twice.
    check(
        &r,
        r.stderr
            .contains("the effector's colour WAS seen, as 2 blobs, but not as one marker")
            && !r.stderr.contains("never seen"),
        "the message says the effector's colour was seen as two blobs",
    );
}

#[test]
fn a_larger_red_disc_appearing_far_off_mid_run_is_kept_out_by_the_gate() {
    let from = 40;
    let mut s = Scenario::thesis("red disc far off from frame 40");
    s.rig
        .faults
        .camera
        .decoy
        .push(decoy(from, [80.0, 60.0], 16.0));
    let r = run(&s);
    // Without the gate the largest red blob was the effector and the arm chased it to its
    // joint windows (issue 24); with it the run is the run without the decoy.
    expect_ending(&r, "converged", 0);
    check(
        &r,
        r.result.iterations() == 10 && r.result.frames() == 115,
        &format!(
            "not the run without the decoy (10 iterations, 115 frames): {}",
            r.report()
        ),
    );
    never_at_the_windows(&r);
}

/// The marker came off at frame `from` (hidden from then on) and a red thing of its size lies
/// where it was, still or moving at `velocity_px`.
fn marker_came_off(name: &str, from: u32, velocity_px: [f64; 2]) -> Run {
    let at = effector_at(u64::from(from));
    let mut s = Scenario::thesis(name);
    s.rig.faults.camera.occlude.push(OcclusionFault {
        marker: SceneMarker::Effector,
        from_frame: from,
        to_frame: None,
    });
    s.rig.faults.camera.decoy.push(DecoyFault {
        velocity_px,
        ..decoy(from, at, 8.0)
    });
    let r = run(&s);
    let after = moves_from(&r, from);
    check(
        &r,
        after <= MOVES_AFTER_DECOY,
        &format!("{after} moves after the marker came off (at most {MOVES_AFTER_DECOY})"),
    );
    never_at_the_windows(&r);
    eprintln!(
        "detect: {name}: {after} moves after frame {from}, {}",
        r.result.word
    );
    r
}

#[test]
fn a_marker_that_came_off_beside_a_still_red_thing_faults_within_three_moves() {
    let r = marker_came_off("marker off, still decoy", 40, [0.0, 0.0]);
    expect_ending(&r, "marker_implausible", 1);
    let still = r
        .telemetry
        .iter()
        .filter(|t| t["evidence"]["verdict"].as_str() == Some("still"))
        .count();
    check(
        &r,
        still == 2,
        &format!("{still} moves judged still, expected 2"),
    );
}

#[test]
fn a_marker_that_came_off_beside_a_moving_red_thing_ends_within_three_moves() {
    let r = marker_came_off("marker off, moving decoy", 40, [1.5, -0.5]);
    check(
        &r,
        r.exit_code == Some(1),
        &format!("a moving decoy ended {:?}", r.result.word),
    );
}
