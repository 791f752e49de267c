//! Scripted tests of the visibility rules (issue 14): the bounded undo of a move that took a
//! needed marker out of the image, and what follows it. The fakes and nets are the scripted
//! tests' own (θ1* = 10°, zone-2 nets linear). Also the plane's last step riding on the
//! first approach move, and the depth stage's joint-1 parts and its Done.

use super::scripted_tests::{model, settings, Fake, Px, Target, FIX, G0, NONE, OBJ};
use super::*;
use std::string::String;
use std::vec::Vec;

/// The effector seen near the right border while a move is out (before it leaves).
const EDGE: Px = Some((630.0, 200.0));

fn with_undo(undo_limit: u8) -> (Fake, ControlSettings) {
    let s = ControlSettings {
        reach: ReachSettings {
            undo_limit,
            ..settings().reach
        },
        ..settings()
    };
    (Fake::with(Controller::new(&s, &model()).unwrap(), &s), s)
}

/// Start handshake and its reply; the next frame is the first decision.
fn started(k: &mut Fake) {
    assert_eq!(k.frame(NONE, NONE, NONE, None), "SP 4\rER\r");
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
}

/// A decision frame with the effector at G0 that sends `line`, then its reply's frame and
/// a settle frame, the effector still at G0 (the move kept it in view).
fn sends_and_stays(k: &mut Fake, line: &str) {
    assert_eq!(k.frame(G0, OBJ, FIX, None), line);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
}

/// The move out takes the effector out of the image: seen at the border on the next frame,
/// then gone on its reply's frame and the settle frame.
fn leaves_at_the_border(k: &mut Fake) {
    k.frame(EDGE, OBJ, FIX, None);
    k.frame(NONE, OBJ, FIX, Some(0));
    k.frame(NONE, OBJ, FIX, None);
}

#[test]
fn a_plane_move_that_loses_the_effector_is_undone_once_then_a_smaller_step_follows() {
    let (mut k, s) = with_undo(1);
    started(&mut k);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,0,0,0,0\rER\r");
    leaves_at_the_border(&mut k);
    // First decision after the move, the effector gone, last seen at the border: the exact
    // negation, through the guards (an iteration like any move).
    assert_eq!(k.frame(NONE, OBJ, FIX, None), "MJ -5,0,0,0,0\rER\r");
    assert_eq!(k.tel().iteration, 2);
    assert_eq!(k.tel().theta_deg[0], 0.0);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    // Back in view: the next joint-1 step is at most half the undone one.
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 2.5,0,0,0,0\rER\r");
    leaves_at_the_border(&mut k);
    // Lost again, the undo used up: Hold, and its timeout names the cause.
    assert_eq!(k.frame(NONE, OBJ, FIX, None), "");
    assert_eq!(k.tel().state, State::Hold);
    let lost_at = k.tel().t_us;
    while k.tel().state == State::Hold {
        assert_eq!(k.frame(NONE, OBJ, FIX, None), "");
        assert!(k.tel().t_us - lost_at <= s.marker_loss_timeout_us + 40_000);
    }
    assert_eq!(k.tel().fault, Some(FaultReason::MarkerLeftImage));
}

#[test]
fn an_approach_move_that_loses_the_effector_is_undone_and_the_next_one_is_halved() {
    let (mut k, _) = with_undo(2);
    started(&mut k);
    sends_and_stays(&mut k, "MJ 5,0,0,0,0\rER\r");
    // The step that reaches the plane, with the first approach move: e = (40, −20) →
    // (20, −10) → 2, 1, 1 (the effector stays in view: nothing to undo).
    sends_and_stays(&mut k, "MJ 5,2,1,1,0\rER\r");
    // The same error again → the same move, which loses the effector.
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 0,2,1,1,0\rER\r");
    leaves_at_the_border(&mut k);
    assert_eq!(k.frame(NONE, OBJ, FIX, None), "MJ 0,-2,-1,-1,0\rER\r");
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    // Same error, half the displacement: (10, −5) → 1, 0.5, 0.5.
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 0,1,0.5,0.5,0\rER\r");
    assert_eq!(k.tel().state, State::Approach);
}

/// The plane's last step rides on the first approach move (one MJ); undone, both its halves
/// are made smaller: the next joint-1 step (at most half the undone one, so it no longer
/// reaches the plane and goes out alone) and the next approach displacement (halved).
#[test]
fn a_plane_step_with_the_first_approach_move_that_loses_the_effector_shrinks_both() {
    let (mut k, _) = with_undo(2);
    started(&mut k);
    sends_and_stays(&mut k, "MJ 5,0,0,0,0\rER\r");
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,2,1,1,0\rER\r");
    assert_eq!(k.tel().state, State::Plane);
    leaves_at_the_border(&mut k);
    assert_eq!(k.frame(NONE, OBJ, FIX, None), "MJ -5,-2,-1,-1,0\rER\r");
    assert_eq!(k.tel().theta_deg, [5.0, 30.0, 90.0, 0.0, 0.0]);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    // 2.5° of the 5 left: joint 1 alone.
    sends_and_stays(&mut k, "MJ 2.5,0,0,0,0\rER\r");
    // The rest reaches the plane: with the approach move at half the displacement, (10, −5)
    // → 1, 0.5, 0.5.
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 2.5,1,0.5,0.5,0\rER\r");
    assert_eq!(k.tel().zone, Some(2));
    assert_eq!(k.tel().iteration, 5);
}

/// An approach policy that moves joints 2–4 by 1° and records what each call was told.
#[derive(Default)]
struct Recorder(Vec<(usize, Option<[f32; 3]>)>);
impl ApproachPolicy for Recorder {
    fn displacement_range(&self, _zone: usize) -> [(f32, f32); 2] {
        [(-1e3, 1e3); 2]
    }
    fn increments(&mut self, ctx: &ApproachContext) -> [f32; 3] {
        self.0.push((ctx.zone, ctx.last_sent_deg));
        [1.0; 3]
    }
    // The script's frames do not follow its moves: no prediction to judge them by.
    fn expected_motion(&self, _ctx: &ApproachContext, _increments: &[f32; 3]) -> Option<[f32; 2]> {
        None
    }
}

#[test]
fn the_plane_step_with_the_first_approach_move_is_not_the_policys_own_move() {
    // θ1* = −7: the first step (at most 5°) goes alone, the second (2°) reaches the plane and
    // carries the first approach move, in the zone of θ1* (0: below −5°) although θ1 = −5 (zone
    // 1) when it is decided. A policy that learns from its own moves (Broyden) is told of a
    // move only after one of its joints 2–4 alone: not after the one with the plane step.
    let s = settings();
    let mut k = Fake::with(
        Controller::with_policies(&s, Recorder::default(), Target(-7.0)).unwrap(),
        &s,
    );
    k.frame(NONE, NONE, NONE, None);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    let mut wire = String::new();
    for _ in 0..4 {
        wire.push_str(&k.frame(G0, OBJ, FIX, None));
        k.frame(G0, OBJ, FIX, Some(0));
        k.frame(G0, OBJ, FIX, None);
    }
    assert_eq!(
        wire,
        "MJ -5,0,0,0,0\rER\rMJ -2,1,1,1,0\rER\rMJ 0,1,1,1,0\rER\rMJ 0,1,1,1,0\rER\r"
    );
    assert_eq!(
        k.controller().approach_policy().0,
        [(0, None), (0, None), (0, Some([1.0; 3]))]
    );
}

#[test]
fn an_effector_missing_after_a_move_but_last_seen_inside_the_image_is_occluded_not_undone() {
    let (mut k, _) = with_undo(3);
    started(&mut k);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,0,0,0,0\rER\r");
    k.frame(NONE, OBJ, FIX, Some(0));
    k.frame(NONE, OBJ, FIX, None);
    // Last seen at (300, 200), far from every border: something covers it. No undo: Hold,
    // and the plain marker-loss watchdog.
    assert_eq!(k.frame(NONE, OBJ, FIX, None), "");
    assert_eq!(k.tel().state, State::Hold);
    while k.tel().state == State::Hold {
        assert_eq!(k.frame(NONE, OBJ, FIX, None), "");
    }
    assert_eq!(k.tel().fault, Some(FaultReason::MarkerLost));
}

/// The depth stage (issue 14 item 2) with a goal fit that expects the effector's area to be
/// 100 px where the scripted one is 80 px (too far): within `depth_radius_px` the approach
/// move carries a joint-1 probe of `depth_probe_deg` towards the learned area; the scripted
/// area never changes, so no response is measured and the stage probes again, up to
/// `depth_max_moves`; Done waits for that, then needs the image error only.
#[test]
fn the_depth_stage_adds_joint_one_parts_near_the_goal_and_done_waits_for_it() {
    let near: Px = Some((335.0, 182.0));
    let at: Px = Some((341.0, 180.0));
    let run = |depth_tolerance: f32| {
        let s = ControlSettings {
            reach: ReachSettings {
                undo_limit: 0,
                fine_radius_px: 30.0,
                depth_radius_px: 30.0,
                depth_tolerance,
                depth_max_moves: 2,
                ..settings().reach
            },
            ..settings()
        };
        let mut m = model();
        let mut coef = [[0.0; servo_models::GOAL_TERMS]; 3];
        coef[0][0] = libm::logf(100.0);
        m.goal = Some(servo_models::GoalFit {
            input_range: [(0.0, 640.0), (0.0, 480.0)],
            coef,
        });
        let mut k = Fake::with(Controller::new(&s, &m).unwrap(), &s);
        started(&mut k);
        // The second plane step carries the first approach move (e = (40, −20): beyond
        // `fine_radius_px`).
        for line in ["MJ 5,0,0,0,0\rER\r", "MJ 5,2,1,1,0\rER\r"] {
            assert_eq!(k.frame(G0, OBJ, FIX, None), line);
            k.frame(G0, OBJ, FIX, Some(0));
            k.frame(G0, OBJ, FIX, None);
        }
        let mut lines = std::vec::Vec::new();
        // The effector jumps to `near`: the stop check waits until it is still there.
        let mut first = std::string::String::new();
        for _ in 0..5 {
            first = k.frame(near, OBJ, FIX, None);
            if !first.is_empty() {
                break;
            }
        }
        lines.push(first);
        let depth = k.tel().depth_error;
        k.frame(near, OBJ, FIX, Some(0));
        k.frame(near, OBJ, FIX, None);
        for _ in 0..12 {
            let line = k.frame(at, OBJ, FIX, None);
            if !line.is_empty() {
                lines.push(line);
                k.frame(at, OBJ, FIX, Some(0));
                k.frame(at, OBJ, FIX, None);
            }
            if k.tel().state == State::Done {
                break;
            }
        }
        (lines, depth, k.tel().state)
    };
    // Image only: no depth error, no joint-1 part, Done within the 3 px tolerance at once.
    let (lines, depth, state) = run(0.0);
    assert_eq!(depth, None);
    assert_eq!(lines.len(), 1);
    assert!(lines[0].starts_with("MJ 0,"), "{lines:?}");
    assert_eq!(state, State::Done);
    // With the depth stage: ln 80 − ln 100 = −0.223 (too far), two probes of +1°, then Done.
    let (lines, depth, state) = run(0.02);
    let d = depth.unwrap();
    assert!((d - libm::logf(0.8)).abs() < 1e-4, "{d}");
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert!(lines.iter().all(|l| l.starts_with("MJ 1,")), "{lines:?}");
    assert_eq!(state, State::Done);
}
