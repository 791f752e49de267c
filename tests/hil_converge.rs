//! HIL: the real `servo` binary converges on the simulated rig — both thesis cube positions
//! (start W,S,E,P,R = 0,30,90,0,0), one target in each outer zone, and a zone-3 cube on the
//! camera's side that the joint-1 step used to swing the effector out of the image for
//! (issue 14).
//!
//! Numbers: the runs are deterministic (lockstep rig, same scene and seed: the same bytes on
//! every run, see `hil_determinism`), so each scenario asserts exactly what was measured with
//! the compiled-in model (`models/src/default_model.rs` of commit 153f283, with the depth goal) and the firmware's
//! default settings (MJ at 0.1°, `control.mj_decimals = 1`): the iteration count, the frame count, and the final error at the result
//! line's resolution (0.1 px). A bound such as "error ≤ 1 px" could not fail: Done already
//! means the last `done_frames` errors were within the 1 px tolerance (issue 14; was 5 px). Measured with
//! `cargo test -p servo --test hil_converge -- --nocapture` (the `measured:` lines), twice,
//! with identical results. The final error is below the thesis's (DIGEST.md: 11 iterations /
//! 21 px at B(390, 0, −126), 16 iterations / 14 px at B(500, 0, −126)); the iterations at 500
//! too, at 390 one fewer (10; before the plane step rode on the first approach move, issue 14
//! commits 073f228 + eaba33f: 11; before the finish Jacobian of issue 14, commit 7740ea6: 13,
//! the depth stage's moves). Re-measure when the model or a default setting changes.
#![forbid(unsafe_code)]
mod common;

use common::{check, expect_converged_as_measured, expect_ending, run, Run, Scenario};
use servo_hal::sim::kinematics::tool_point;

/// What a converging scenario must show: what was measured, asserted exactly (see the
/// module doc).
struct Expect {
    iterations: u32,
    frames: u32,
    /// Final |e| of the result line (printed to 0.1 px).
    error_px: f32,
    /// Zone (1..=3) the approach must run in (`None`: checked by `..._in_their_plane`).
    zone: Option<u8>,
    /// The cube's centre (mm), and the tool point's final distance from it, as measured (to
    /// 0.1 mm): the 3D miss that only the simulator knows (the depth stage's result).
    cube: [f64; 3],
    miss_mm: f64,
}

fn assert_converged(r: &Run, e: &Expect) {
    expect_converged_as_measured(r, e.iterations, e.frames, e.error_px);
    let iterations = r.result.iterations();

    // One iteration line per MJ batch, one MJ per iteration, each answered with 0.
    check(
        r,
        r.iteration_lines.len() == iterations as usize,
        "one iteration line per iteration",
    );
    let motions = r.motions();
    check(
        r,
        motions.len() == iterations as usize && motions.iter().all(|m| m.line.starts_with("MJ ")),
        "one MJ per iteration, nothing else that moves",
    );
    let lines: Vec<&str> = r.transcript.iter().map(|e| e.line.as_str()).collect();
    check(
        r,
        lines.starts_with(&["ER", "SP 4", "ER"]),
        &format!(
            "handshake ER, then SP 4 + ER: {:?}",
            &lines[..lines.len().min(3)]
        ),
    );
    check(
        r,
        r.deliveries.len() == lines.iter().filter(|l| **l == "ER").count()
            && r.deliveries.iter().all(|d| d.code == 0),
        "every ER answered with 0",
    );

    // Every move is a plane move (joint 1 only, or the step that reaches the plane riding on
    // the first approach move: joint 1 with joints 2..4, decided in the plane state, issue 14
    // commit 073f228) or an approach move (joints 2..4, with a joint-1 part for the depth
    // near the goal). The plane moves come first; approach moves may be interleaved with them
    // (issue 14: one pulls the effector back towards the cube when the next joint-1 step
    // would take it out of the image); after the last plane move only approach moves follow.
    let fields: Vec<Vec<f64>> = motions
        .iter()
        .map(|m| {
            m.line[3..]
                .split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let in_plane_state: Vec<bool> = r
        .iteration_lines
        .iter()
        .map(|l| l.split_whitespace().nth(2) == Some("plane"))
        .collect();
    let is_plane = |i: usize| {
        let f = &fields[i];
        f[0] != 0.0 && f[4] == 0.0 && (f[1..4].iter().all(|v| *v == 0.0) || in_plane_state[i])
    };
    check(r, !fields.is_empty() && is_plane(0), "a plane move first");
    let plane = (0..fields.len()).rposition(is_plane).map_or(0, |i| i + 1);
    check(
        r,
        (0..plane).all(|i| is_plane(i) || (fields[i][0] == 0.0 && fields[i][4] == 0.0)),
        "until the last plane move: plane moves or approach moves",
    );
    check(
        r,
        fields[plane..]
            .iter()
            .all(|f| f[4] == 0.0 && f[1..4].iter().any(|v| *v != 0.0)),
        "after the plane moves only approach moves (joints 2..4, joint 1 for the depth)",
    );
    // The depth stage's joint-1 parts come with the last approach moves only: each such move
    // was decided with a depth error in the telemetry.
    let depth_moves = fields[plane..].iter().filter(|f| f[0] != 0.0).count();
    let depth_decisions = r
        .telemetry
        .iter()
        .filter(|t| {
            t["depth_error"].is_number()
                && t["sent_deg"]
                    .as_array()
                    .is_some_and(|a| a.first().and_then(|v| v.as_f64()) != Some(0.0))
        })
        .count();
    check(
        r,
        depth_moves <= depth_decisions,
        &format!("{depth_moves} depth moves, {depth_decisions} decided on a depth error"),
    );
    let p = tool_point(&r.final_joints);
    let miss =
        ((p[0] - e.cube[0]).powi(2) + (p[1] - e.cube[1]).powi(2) + (p[2] - e.cube[2]).powi(2))
            .sqrt();
    eprintln!(
        "[{}] measured: miss_mm={miss:.1} depth_moves={depth_moves}",
        r.name
    );
    check(
        r,
        (miss - e.miss_mm).abs() < 0.05,
        &format!("3D miss {miss:.1} mm, measured {:.1} mm", e.miss_mm),
    );

    // The zone follows the dead-reckoned θ1 and shows on the iteration lines.
    let zone = zone_of(r.checked.theta_deg[0]);
    if let Some(expected) = e.zone {
        check(
            r,
            zone == expected,
            &format!(
                "θ1 = {}° is zone {zone}, expected {expected}",
                r.checked.theta_deg[0]
            ),
        );
    }
    let tag = format!(" zone={zone} ");
    check(
        r,
        r.iteration_lines[plane..].iter().all(|l| l.contains(&tag)),
        &format!("approach iteration lines show{tag}"),
    );

    // Done: the last `done_frames` decision frames were within tolerance, and the firmware
    // sent nothing after its last MJ's reply.
    let last = r
        .telemetry
        .last()
        .unwrap_or_else(|| common::fail(r, "no telemetry"));
    check(
        r,
        last["state"] == "done" && last["done_count"].as_u64() == Some(3),
        "telemetry ends in Done after 3 frames within tolerance",
    );
    let p = tool_point(&r.final_joints);
    eprintln!(
        "[{}] final joints {:?}, tool point ({:.0}, {:.0}, {:.0}) mm, zone {zone}",
        r.name, r.final_joints, p[0], p[1], p[2]
    );
}

/// The capture-to-write latency of the `loop:` line, printed for the log (`--nocapture`) and
/// checked for what holds without a wall-clock limit: one sample per batch written (the
/// start-up SP + ER on frame 1, then one MJ + ER per iteration), by the result line and by
/// the firmware's telemetry alike, and p50 ≤ p99 ≤ max, all finite and > 0.
fn assert_latency(r: &Run) {
    let l = r.loop_line.latency;
    eprintln!("[{}] measured: {l}", r.name);
    let batches = r
        .telemetry
        .iter()
        .filter(|t| t["batch_len"].as_u64().is_some_and(|n| n > 0))
        .count() as u64;
    check(
        r,
        l.samples == 1 + u64::from(r.result.iterations()) && l.samples == batches,
        &format!(
            "{} latency samples, {} iterations (+1 for the start-up batch), {batches} frames with a batch",
            l.samples,
            r.result.iterations()
        ),
    );
    check(
        r,
        l.measured(),
        &format!("latency p50 ≤ p99 ≤ max, all finite and > 0: {l}"),
    );
}

fn zone_of(theta1_deg: f64) -> u8 {
    if theta1_deg < -5.0 {
        1
    } else if theta1_deg > 5.0 {
        3
    } else {
        2
    }
}

#[test]
fn thesis_cube_at_390_converges() {
    let r = run(&Scenario::thesis("thesis 390").with_cube([390.0, 0.0, -126.0]));
    assert_latency(&r);
    assert_converged(
        &r,
        // Measured (see the module doc): 10 iterations, 0.2 px, 115 frames, tool 2.9 mm from
        // the cube centre (thesis: 11, 21 px). Before the plane step rode on the first approach move (issue 14, commits 073f228 + eaba33f): 11, 0.4 px, 123, 1.2 mm. Before the finish Jacobian (issue 14, commit
        // 7740ea6): 13, 0.4 px, 134, 1.7 mm. Before issue 14's iteration settings: 11, 0.4 px,
        // 123, 4.9 mm. Before the depth stage: 11, 0.4 px, 123, 14.2 mm.
        // Before issue 14 (5 px tolerance, 5° plane steps): 10, 3.7 px, 115.
        &Expect {
            iterations: 10,
            frames: 115,
            error_px: 0.2,
            zone: None,
            cube: [390.0, 0.0, -126.0],
            miss_mm: 2.9,
        },
    );
}

#[test]
fn thesis_cube_at_500_converges() {
    let r = run(&Scenario::thesis("thesis 500").with_cube([500.0, 0.0, -126.0]));
    assert_latency(&r);
    assert_converged(
        &r,
        // Measured (see the module doc): 9 iterations, 0.9 px, 118 frames, tool 4.0 mm from
        // the cube centre (thesis: 16, 14 px): the floor guard (issue 23) shrank the 8th move,
        // which dipped towards the table. Before the floor guard: 10, 0.5 px, 122, 3.5 mm.
        // Before the plane step rode on the first approach move (issue 14, commits 073f228 + eaba33f): 11, 0.6 px, 128, 1.5 mm. Before the finish Jacobian (issue 14, commit
        // 7740ea6): 11, 0.8 px, 124, 3.1 mm. Before issue 14's iteration settings: 13, 0.9 px,
        // 133, 1.9 mm. Before the depth stage: 10, 0.6 px, 118, 18.1 mm.
        // Before issue 14: 10, 3.3 px, 117.
        &Expect {
            iterations: 9,
            frames: 118,
            error_px: 0.9,
            zone: None,
            cube: [500.0, 0.0, -126.0],
            miss_mm: 4.0,
        },
    );
}

/// Both thesis cubes lie on the Y = 0 plane: the plane step must put joint 1 in zone 2
/// (|θ1| ≤ 5°), else the approach servos the image error to zero in the wrong plane, with the
/// tool off the cube in depth (the thesis's Fig. 5.19 failure). Measured (see the module doc):
/// θ1 = −0.4° at 390 mm and −0.4° at 500 mm (after the joint-1 step, the depth stage's
/// joint-1 parts; before the plane step rode on the first approach move (issue 14, commits 073f228 + eaba33f): 0° and −0.1°; before the finish Jacobian, issue 14, commit 7740ea6: 0.2° and −0.3°; with a first joint-1 step of at most 2°: −0.7° and −0.1°; before the depth
/// stage: −2.0° and 2.0°), both zone 2; the
/// model before commit 1b39f1a put the 500 mm cube at 6.90°, zone 3, and failed here.
#[test]
fn thesis_cubes_are_approached_in_their_plane() {
    for x in [390.0, 500.0] {
        let r = run(&Scenario::thesis(&format!("plane {x}")).with_cube([x, 0.0, -126.0]));
        expect_ending(&r, "converged", 0);
        let theta1 = r.checked.theta_deg[0];
        let p = tool_point(&r.final_joints);
        eprintln!(
            "[{}] measured: theta1={theta1}° zone {}",
            r.name,
            zone_of(theta1)
        );
        check(
            &r,
            zone_of(theta1) == 2,
            &format!(
                "cube at B({x}, 0, -126): θ1 = {theta1}° (zone {}), tool ends at Y = {:.0} mm",
                zone_of(theta1),
                p[1]
            ),
        );
    }
}

#[test]
fn zone_1_target_converges() {
    // θ1 = atan2(−80, 420) = −10.8°.
    let r = run(&Scenario::thesis("zone 1").with_cube([420.0, -80.0, -126.0]));
    assert_converged(
        &r,
        // Measured (see the module doc): 11 iterations, 0.3 px, 128 frames, miss 2.5 mm.
        // Before the plane step rode on the first approach move (issue 14, commits 073f228 + eaba33f): 12, 0.4 px, 136, 4.5 mm. Before
        // the finish Jacobian (issue 14, commit 7740ea6): 11, 0.8 px, 132, 1.9 mm. Before
        // issue 14's iteration settings: 17, 0.3 px, 159, 2.2 mm. Before the depth stage: 14,
        // 0.6 px, 145. Before issue 14: 13, 2.0 px, 140.
        &Expect {
            iterations: 11,
            frames: 128,
            error_px: 0.3,
            zone: Some(1),
            cube: [420.0, -80.0, -126.0],
            miss_mm: 2.5,
        },
    );
}

#[test]
fn zone_3_target_converges() {
    // θ1 = atan2(80, 420) = +10.8°.
    let r = run(&Scenario::thesis("zone 3").with_cube([420.0, 80.0, -126.0]));
    assert_converged(
        &r,
        // Measured (see the module doc): 9 iterations, 0.9 px, 110 frames, miss 1.2 mm.
        // Before the plane step rode on the first approach move (issue 14, commits 073f228 + eaba33f): 10, 0.5 px, 115, 3.1 mm. Before
        // the finish Jacobian (issue 14, commit 7740ea6): 13, 0.6 px, 131, 4.8 mm. Before
        // issue 14's iteration settings: 12, 0.4 px, 133, 4.8 mm. Before the depth stage: 12,
        // 0.4 px, 134. Before issue 14: 11, 2.8 px, 120.
        &Expect {
            iterations: 9,
            frames: 110,
            error_px: 0.9,
            zone: Some(3),
            cube: [420.0, 80.0, -126.0],
            miss_mm: 1.2,
        },
    );
}

/// A cube on the camera's side, θ1 = atan2(150, 390) = 21°, from the thesis start pose: the
/// joint-1 step turns the effector towards the camera and out of the bottom of the image
/// (before issue 14: `failed reason=marker_lost iterations=4`). Now the joint-1 steps are
/// shortened from their measured image motion and approach moves pull the effector back
/// towards the cube in between: every decision frame sees all three markers (no Hold, no
/// undo), at least one approach move runs before the last plane move, and the approach ends
/// in zone 3. Measured: 11 iterations, 0.6 px, 128 frames, miss 3.0 mm (before the plane step
/// rode on the first approach move, issue 14, commits 073f228 + eaba33f: 16, 0.4 px, 153,
/// 3.8 mm; before the finish
/// Jacobian, issue 14, commit 7740ea6: 15, 0.2 px, 157, 2.1 mm; before issue 14's
/// iteration settings: 19, 1.0 px, 177, 5.3 mm; before the depth stage: 16, 0.6 px, 160).
#[test]
fn zone_3_cube_on_the_camera_side_converges_from_the_thesis_start_pose() {
    let r = run(&Scenario::thesis("zone 3 camera side").with_cube([390.0, 150.0, -126.0]));
    assert_converged(
        &r,
        &Expect {
            iterations: 11,
            frames: 128,
            error_px: 0.6,
            zone: Some(3),
            cube: [390.0, 150.0, -126.0],
            miss_mm: 3.0,
        },
    );
    check(
        &r,
        r.telemetry.iter().all(|t| t["state"] != "hold"),
        "no frame in Hold: the effector never left the image",
    );
    let fields: Vec<Vec<f64>> = r
        .motions()
        .iter()
        .map(|m| {
            m.line[3..]
                .split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    check(
        &r,
        fields
            .windows(2)
            .all(|w| w[0].iter().zip(&w[1]).any(|(a, b)| *a != -*b)),
        "no move is the undo of the one before",
    );
    let last_plane = fields.iter().rposition(|f| f[0] != 0.0).unwrap_or(0);
    check(
        &r,
        fields[..last_plane].iter().any(|f| f[0] == 0.0),
        "an approach move pulled the effector back before the last joint-1 step",
    );
    let p = tool_point(&r.final_joints);
    let miss = ((p[0] - 390.0).powi(2) + (p[1] - 150.0).powi(2) + (p[2] + 126.0).powi(2)).sqrt();
    eprintln!("[{}] measured: miss {miss:.1} mm", r.name);
}
