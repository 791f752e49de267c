//! Scripted-fake tests of track mode and of waiting for markers (issue 14, items 5 and 6), on
//! the fake and the hand-made model of `scripted_tests` (θ1* = 10°; zone 2 moves joints 2–4).

use super::*;
use std::string::ToString;

fn track(max_iterations: u32) -> ControlSettings {
    ControlSettings {
        max_iterations,
        run: RunSettings {
            mode: RunMode::Track,
            track_move_px: 5.0,
            track_move_frames: 2,
            ..RunSettings::PROGRAM
        },
        ..settings()
    }
}

fn fake(s: &ControlSettings) -> Fake {
    Fake::with(Controller::new(s, &model()).unwrap(), s)
}

/// Start handshake, two plane steps to θ1 = 10° (the second with the first approach move),
/// one more approach move, convergence (frame 14).
fn to_first_convergence(k: &mut Fake) {
    assert_eq!(k.frame(NONE, NONE, NONE, None), "SP 4\rER\r");
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), "");
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,0,0,0,0\rER\r");
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), "");
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,2,1,1,0\rER\r");
    assert_eq!(k.frame(G0, OBJ, FIX, Some(0)), "");
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
    assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 0,2,1,1,0\rER\r");
    let at = Some((339.0, 181.0));
    assert_eq!(k.frame(at, OBJ, FIX, Some(0)), "");
    assert_eq!(k.frame(at, OBJ, FIX, None), "");
    assert_eq!(k.frame(at, OBJ, FIX, None), "");
    assert_eq!(k.frame(at, OBJ, FIX, None), "");
}

#[test]
fn track_mode_watches_after_converging_and_plans_again_when_the_object_moves() {
    // max_iterations = 3: the first episode uses all three; the replan's move is allowed
    // because the bound is per episode.
    let s = track(3);
    let mut k = fake(&s);
    to_first_convergence(&mut k);
    let t = k.tel();
    assert_eq!(
        (t.state, t.track.convergences, t.iteration),
        (State::Watch, 1, 3)
    );
    assert_eq!(t.track.episode_iteration, 3);
    let at = Some((339.0, 181.0));
    // Still: watching, nothing sent.
    assert_eq!(k.frame(at, OBJ, FIX, None), "");
    assert_eq!(k.tel().track.moved_px, Some(0.0));
    // Within the threshold (4 px) on many frames: no move.
    for _ in 0..5 {
        assert_eq!(k.frame(at, Some((344.0, 180.0)), FIX, None), "");
        assert_eq!(k.tel().state, State::Watch);
    }
    // Hidden for 4 s (beyond marker_loss_timeout_us): waiting, no fault, nothing sent.
    for _ in 0..100 {
        assert_eq!(k.frame(at, NONE, FIX, None), "");
    }
    let t = k.tel();
    assert_eq!(t.state, State::Watch);
    let w = t.track.waiting.expect("the wait is reported");
    assert_eq!(
        w.missing,
        MarkerSet::EMPTY.with(crate::perception::Marker::Object)
    );
    // Seen again 20 px away: the first frame cannot tell it rests, the second counts once
    // (track_move_frames = 2) ...
    let moved = Some((360.0, 180.0));
    for _ in 0..2 {
        assert_eq!(k.frame(at, moved, FIX, None), "");
        assert_eq!(k.tel().track.waiting, None);
        assert_eq!(k.tel().track.moved_px, Some(20.0));
        assert_eq!(k.tel().state, State::Watch);
    }
    // ... the third is the second at rest: Plane (θ1 = θ1* = 10: no joint-1 step) → Approach on this frame.
    let mj = k.frame(at, moved, FIX, None);
    assert!(mj.starts_with("MJ 0,") && mj.ends_with("\rER\r"), "{mj:?}");
    let t = k.tel();
    assert_eq!((t.state, t.track.replans), (State::Approach, 1));
    assert_eq!((t.iteration, t.track.episode_iteration), (4, 1));
    // The effector follows; the second convergence.
    let there = Some((359.0, 181.0));
    assert_eq!(k.frame(there, moved, FIX, Some(0)), "");
    assert_eq!(k.frame(there, moved, FIX, None), "");
    assert_eq!(k.frame(there, moved, FIX, None), "");
    assert_eq!(k.frame(there, moved, FIX, None), "");
    assert_eq!(
        (k.tel().state, k.tel().track.convergences),
        (State::Watch, 2)
    );
    // A stop: nothing more, whatever the object does.
    k.ctl.request_stop();
    for _ in 0..4 {
        assert_eq!(k.frame(there, Some((200.0, 100.0)), FIX, None), "");
    }
    assert!(k.ctl.is_idle());
    assert_eq!(k.ctl.convergences(), 2);
}

#[test]
fn once_mode_bounds_iterations_over_the_whole_run_and_stops_at_done() {
    let s = ControlSettings {
        max_iterations: 3,
        ..settings()
    };
    let mut k = fake(&s);
    to_first_convergence(&mut k);
    assert_eq!(
        (k.tel().state, k.tel().track.convergences),
        (State::Done, 1)
    );
    assert_eq!(k.frame(G0, Some((360.0, 180.0)), FIX, None), "");
    assert_eq!(k.frame(G0, Some((360.0, 180.0)), FIX, None), "");
    assert_eq!(k.tel().state, State::Done);
}

#[test]
fn acquire_says_what_it_waits_for_and_times_out_in_once_mode() {
    let s = ControlSettings {
        run: RunSettings {
            acquire_timeout_ms: 200,
            ..RunSettings::PROGRAM
        },
        ..settings()
    };
    let mut k = fake(&s);
    assert_eq!(k.frame(G0, NONE, FIX, None), "SP 4\rER\r");
    assert_eq!(
        k.tel().track.waiting,
        None,
        "the handshake's frame waits for nothing"
    );
    assert_eq!(k.frame(G0, NONE, FIX, Some(0)), "");
    assert_eq!(k.frame(G0, NONE, FIX, None), "");
    // Frame 3 is the first decision frame: the wait starts here (t = 3 · 40 ms + 1 ms).
    let since = 3 * PERIOD_US + 1_000;
    for _ in 0..5 {
        assert_eq!(k.frame(G0, NONE, FIX, None), "");
        let t = k.tel();
        assert_eq!(t.state, State::Acquire);
        let w = t.track.waiting.unwrap();
        assert_eq!(w.since_us, since);
        assert_eq!(w.missing.to_string(), "object");
    }
    // Frame 8 waited exactly 200 ms: not more; frame 9 waited 240 ms → Fault.
    assert_eq!(k.frame(G0, NONE, FIX, None), "");
    assert_eq!(k.tel().state, State::Acquire);
    assert_eq!(k.frame(G0, NONE, FIX, None), "");
    let missing = MarkerSet::EMPTY.with(crate::perception::Marker::Object);
    assert_eq!(
        k.tel().fault,
        Some(FaultReason::AcquireTimeout {
            missing,
            effector_candidates: 0
        })
    );
    assert_eq!(k.tel().state, State::Fault);
    assert_eq!(k.frame(G0, OBJ, FIX, None), "");
}

/// An effector never seen because two blobs of its colour were (a decoy, a reflection): the
/// fault says how many, so the message can tell it from a marker whose colour is not seen.
#[test]
fn an_acquire_timeout_tells_an_effector_seen_twice_from_one_never_seen() {
    let s = ControlSettings {
        run: RunSettings {
            acquire_timeout_ms: 200,
            ..RunSettings::PROGRAM
        },
        ..settings()
    };
    for (candidates, expected) in [(0u8, 0u8), (2, 2)] {
        let mut k = fake(&s);
        k.effector_candidates = crate::perception::EffectorCandidates {
            seen: candidates,
            refused: 0,
        };
        assert_eq!(k.frame(NONE, OBJ, FIX, None), "SP 4\rER\r");
        assert_eq!(k.frame(NONE, OBJ, FIX, Some(0)), "");
        // 200 ms at 40 ms a frame: the fault comes within a few frames, never a move.
        for _ in 0..10 {
            assert_eq!(k.frame(NONE, OBJ, FIX, None), "");
        }
        assert_eq!(k.tel().state, State::Fault);
        let missing = MarkerSet::EMPTY.with(crate::perception::Marker::Effector);
        assert_eq!(
            k.tel().fault,
            Some(FaultReason::AcquireTimeout {
                missing,
                effector_candidates: expected
            })
        );
    }
}

#[test]
fn track_mode_and_a_zero_timeout_wait_for_ever() {
    for run in [
        RunSettings {
            mode: RunMode::Track,
            acquire_timeout_ms: 200,
            ..RunSettings::PROGRAM
        },
        RunSettings {
            acquire_timeout_ms: 0,
            ..RunSettings::PROGRAM
        },
    ] {
        let s = ControlSettings { run, ..settings() };
        let mut k = fake(&s);
        assert_eq!(k.frame(NONE, NONE, NONE, None), "SP 4\rER\r");
        assert_eq!(k.frame(NONE, NONE, NONE, Some(0)), "");
        for _ in 0..500 {
            assert_eq!(k.frame(NONE, NONE, FIX, None), "");
        }
        let t = k.tel();
        assert_eq!(t.state, State::Acquire, "{run:?}");
        assert_eq!(
            t.track.waiting.unwrap().missing.to_string(),
            "effector,object"
        );
        // Seen at last: the wait ends and the plane step goes out.
        assert_eq!(k.frame(G0, OBJ, FIX, None), "MJ 5,0,0,0,0\rER\r");
        assert_eq!(k.tel().track.waiting, None);
    }
}

#[test]
fn a_cube_that_moves_a_little_under_the_disc_is_seen_to_move() {
    // After the convergence the disc's box overlaps the cube's, so the approach takes the
    // cube as last seen clear of it. Watch must compare the cube as seen: a 6 px move that
    // keeps the boxes overlapping is a move, and the replan forgets the stale clear sighting.
    let s = track(10);
    let mut k = fake(&s);
    to_first_convergence(&mut k);
    assert_eq!(k.tel().state, State::Watch);
    let at = Some((339.0, 181.0));
    let nudged = Some((346.0, 180.0));
    let mut sent = None;
    for i in 0..6 {
        let out = k.frame(at, nudged, FIX, None);
        if !out.is_empty() {
            sent = Some((i, out));
            break;
        }
    }
    let (i, line) = sent.expect("the nudged cube is planned for");
    assert!(i <= 3, "planned on frame {i}");
    assert!(line.starts_with("MJ "), "{line:?}");
    assert_eq!(k.tel().track.replans, 1);
    // The move goes towards where the cube is now (+u), not where it was seen clear.
    assert!(
        k.tel().error_px.expect("error")[0] > 5.0,
        "{:?}",
        k.tel().error_px
    );
}
