//! HIL: the floor guard (DESIGN.md §4 invariant 11, issue 23). The real `servo` binary against
//! the rig with the floor taught higher than the thesis cube: the approach must stop above it
//! (every move's end pose is checked by the harness's invariant checker, which re-derives the
//! gripper's lowest point on its own) and end in `floor_blocked`, never pushing on.
#![forbid(unsafe_code)]
mod common;

use common::{check, expect_ending, run, Scenario};
use servo_hal::arm_geometry::GripperGeometry;

/// The floor 20 mm above the thesis cube's top (z = −106): the tool point must go to about
/// z = −126 to put the effector on the cube, so the guard must stop it on the way down.
const HIGH_FLOOR_MM: f32 = -86.0;

#[test]
fn a_floor_above_the_cube_stops_the_approach_above_it_and_faults_floor_blocked() {
    let mut s = Scenario::thesis("floor taught above the cube");
    s.control.floor.floor_mm = HIGH_FLOOR_MM;
    let r = run(&s);
    expect_ending(&r, "floor_blocked", 1);
    let floor_fired = r
        .telemetry
        .iter()
        .filter(|t| {
            t["guards"]
                .as_array()
                .is_some_and(|g| g.iter().any(|x| x == "floor"))
        })
        .count();
    check(
        &r,
        floor_fired >= 3,
        &format!("the floor guard fired on {floor_fired} frames"),
    );
    // Where the arm really ended (the rig's joints, not the firmware's dead reckoning).
    let g = GripperGeometry::DEFAULT;
    let lowest = g.lowest_z(&r.final_joints);
    let allowed = f64::from(HIGH_FLOOR_MM + s.control.floor.floor_margin_mm);
    check(
        &r,
        lowest >= allowed - 0.01,
        &format!("the gripper ended at {lowest:.1} mm, below {allowed:.1} mm"),
    );
    check(
        &r,
        lowest < allowed + 30.0,
        &format!(
            "the approach stopped {:.1} mm above the floor: it never came near",
            lowest - allowed
        ),
    );
}

#[test]
fn the_default_floor_lets_the_thesis_episode_converge() {
    let r = run(&Scenario::thesis("thesis, default floor"));
    check(&r, r.result.word == "converged", "converges");
    let lowest = GripperGeometry::DEFAULT.lowest_z(&r.final_joints);
    check(&r, lowest > -141.0, &format!("lowest point {lowest:.1} mm"));
}

/// The cube 254 mm below the table top (out of reach through the table): the approach goes
/// down to the floor and no further, and ends `floor_blocked` (it ended at the elbow's joint
/// limit or on the evidence rule before there was a floor).
#[test]
fn a_cube_below_the_table_is_not_reached_through_it() {
    let s = Scenario::thesis("cube below the table").with_cube([390.0, 0.0, -400.0]);
    let r = run(&s);
    expect_ending(&r, "floor_blocked", 1);
    let lowest = GripperGeometry::DEFAULT.lowest_z(&r.final_joints);
    let allowed = f64::from(s.control.floor.floor_mm + s.control.floor.floor_margin_mm);
    check(
        &r,
        lowest >= allowed - 0.01 && lowest < allowed + 30.0,
        &format!("the gripper ended at {lowest:.1} mm (the floor plus margin: {allowed:.1})"),
    );
}
