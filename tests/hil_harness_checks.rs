//! The HIL harness's own checks, on hand-made controller-side transcripts: each can fail
//! (its wiring of the shared invariant checker, where Reply and Fault events go; invariant 7;
//! the cut of the start moves). The scenarios rely on them, so they are tested apart from any
//! run.
#![forbid(unsafe_code)]
mod common;

use servo_hal::sim::controller::Outcome;

/// The harness's wiring of the shared checker (where Reply and Fault events go) catches what
/// it must, on hand-made controller-side transcripts.
#[test]
fn harness_checker_catches_violations() {
    use common::{check_received, FaultAt};
    use servo::control::invariants::{CheckError, ViolationKind};
    use servo::control::ControlSettings;
    use servo_hal::sim::controller::TranscriptEntry;

    const P: u64 = 33_333;
    // (frame, line, executed_us, outcome); reception time = frame · P.
    fn transcript(rows: &[(u32, &str, Option<u64>, Outcome)]) -> Vec<TranscriptEntry> {
        rows.iter()
            .enumerate()
            .map(|(i, (frame, line, executed_us, outcome))| TranscriptEntry {
                index: i as u32,
                t_us: u64::from(*frame) * P,
                frame: *frame,
                line: (*line).into(),
                executed_us: *executed_us,
                reply_out_us: match outcome {
                    Outcome::Replied { .. } | Outcome::GarbageReplied => *executed_us,
                    _ => None,
                },
                outcome: outcome.clone(),
            })
            .collect()
    }
    let ok = || Outcome::Replied { reply: "0".into() };
    // Handshake ER (answered at once), SP + ER on frame 1 (read on frame 2), an MJ on
    // frame 3 whose ER is answered when the move ends at 140 ms (written on frame 5).
    let mut rows = vec![
        (0, "ER", Some(0), ok()),
        (1, "SP 4", Some(P), Outcome::Applied),
        (1, "ER", Some(P), ok()),
        (
            3,
            "MJ 1,0,0,0,0",
            Some(3 * P),
            Outcome::Moved { end_us: 140_000 },
        ),
        (3, "ER", Some(140_000), ok()),
    ];
    let settings = ControlSettings::default();
    let kind = |rows: &[(u32, &str, Option<u64>, Outcome)], fault| match check_received(
        &settings,
        &transcript(rows),
        P,
        fault,
    ) {
        Err(CheckError::Violation(v)) => Some(v.kind),
        Err(e) => panic!("{e:?}"),
        Ok(_) => None,
    };
    let mj = |frame| {
        (
            frame,
            "MJ 0,1,0,0,0",
            Some(u64::from(frame) * P),
            Outcome::Moved {
                end_us: u64::from(frame) * P + 30_000,
            },
        )
    };

    assert_eq!(kind(&rows, None), None, "the clean transcript passes");
    rows.push(mj(5));
    assert_eq!(
        kind(&rows, None),
        None,
        "a move on the reply's frame is allowed"
    );
    rows.pop();
    rows.push(mj(4));
    assert_eq!(
        kind(&rows, None),
        Some(ViolationKind::CommandWhileAwaitingReply),
        "a move before the reply landed"
    );
    rows.pop();
    rows.push(mj(5));
    assert_eq!(
        kind(&rows, Some(FaultAt::Before(5))),
        Some(ViolationKind::CommandAfterFault),
        "a move on the frame that faulted"
    );
    assert_eq!(kind(&rows, Some(FaultAt::After(5))), None);
    rows.pop();
    let mut same_frame = rows[..3].to_vec();
    same_frame.push(mj(1));
    assert_eq!(
        kind(&same_frame, None),
        Some(ViolationKind::CommandWhileAwaitingReply),
        "a move in the same frame as an ER answered on reception"
    );
    // Just over the shoulder's step bound, at the MJ resolution (0.1°).
    let over = format!("MJ 0,{:.1},0,0,0", settings.step_bound_deg[1] + 0.1);
    rows.push((5, &over, Some(5 * P), Outcome::Moved { end_us: 200_000 }));
    assert!(matches!(
        kind(&rows, None),
        Some(ViolationKind::StepBound { joint: 1, .. })
    ));
    rows.pop();
    // Invariant 11: the floor raised to just under the gripper at the start pose; a shoulder
    // step forward (the tool goes down and out) puts it below.
    let start: [f64; 5] = settings.start_pose_deg.map(f64::from);
    let low = settings.floor.gripper.lowest_z(&start);
    let mut high_floor = settings;
    high_floor.floor.floor_mm = (low - 2.0 - f64::from(settings.floor.floor_margin_mm)) as f32;
    let forward = (
        5,
        "MJ 0,5,0,0,0",
        Some(5 * P),
        Outcome::Moved { end_us: 200_000 },
    );
    rows.push(forward);
    assert_eq!(kind(&rows, None), None, "the default floor is far below");
    let with = |s: &ControlSettings| match check_received(s, &transcript(&rows), P, None) {
        Err(CheckError::Violation(v)) => Some(v.kind),
        Err(e) => panic!("{e:?}"),
        Ok(_) => None,
    };
    assert!(matches!(
        with(&high_floor),
        Some(ViolationKind::BelowFloor { .. })
    ));
}

/// The harness's invariant-7 check and its cut of the start moves can fail: a motion before an
/// acknowledged `SP` is caught, an `SP` answered with an error does not count, and the start
/// moves end after the ER of the last `NT`/`MO` before the first `MJ`.
#[test]
fn harness_checks_speed_before_motion_and_finds_the_start_moves() {
    use common::{speed_acknowledged_before_motion, start_moves_end};
    use servo_hal::sim::controller::TranscriptEntry;
    let entry = |i: usize, line: &str, reply: Option<&str>| TranscriptEntry {
        index: i as u32,
        t_us: 0,
        frame: 0,
        line: line.into(),
        executed_us: Some(0),
        reply_out_us: reply.map(|_| 0),
        outcome: match reply {
            Some(r) => Outcome::Replied { reply: r.into() },
            None => Outcome::Applied,
        },
    };
    let t = |rows: &[(&str, Option<&str>)]| -> Vec<TranscriptEntry> {
        rows.iter()
            .enumerate()
            .map(|(i, (l, r))| entry(i, l, *r))
            .collect()
    };
    let good = t(&[
        ("ER", Some("0")),
        ("SP 4", None),
        ("ER", Some("0")),
        ("NT", None),
        ("ER", Some("0")),
        ("MO 1", None),
        ("ER", Some("0")),
        ("SP 4", None),
        ("ER", Some("0")),
        ("MJ 1,0,0,0,0", None),
        ("ER", Some("0")),
    ]);
    assert_eq!(speed_acknowledged_before_motion(&good, 4), Ok(()));
    assert_eq!(start_moves_end(&good), 7);
    assert!(
        speed_acknowledged_before_motion(&good, 5).is_err(),
        "another speed"
    );
    let early = t(&[
        ("ER", Some("0")),
        ("NT", None),
        ("ER", Some("0")),
        ("SP 4", None),
    ]);
    let e = speed_acknowledged_before_motion(&early, 4).unwrap_err();
    assert!(e.contains("invariant 7") && e.contains("\"NT\""), "{e}");
    let refused = t(&[("SP 4", None), ("ER", Some("2")), ("MJ 1,0,0,0,0", None)]);
    assert!(speed_acknowledged_before_motion(&refused, 4).is_err());
    assert_eq!(start_moves_end(&refused), 0, "no start moves");
}

/// Invariant 10's checker (the motion-evidence rule, re-derived from the telemetry) passes a
/// run that stops after two disagreeing moves and catches one that moves again, a verdict the
/// rule would not give, and a measured motion that is not the centroids' difference.
#[test]
fn evidence_checker_catches_motion_after_two_disagreeing_moves() {
    use common::{check_evidence, EvidenceBreach};
    use serde_json::{json, Value};
    use servo::control::EvidenceSettings;

    let s = EvidenceSettings::PROGRAM;
    // A frame: the effector at (u, v); a move released (sent) or not; a verdict on the last
    // move with the prediction (30, 0) px.
    let frame =
        |seq: u64, u: f64, v: f64, sent: bool, verdict: Option<(&str, [f64; 2])>| -> Value {
            json!({
                "seq": seq,
                "markers": [{"cx": u, "cy": v, "area": 230}, null, null],
                "sent_deg": if sent { json!([0.0, 5.0, -5.0, 0.0, 0.0]) } else { Value::Null },
                "evidence": match verdict {
                    Some((w, m)) => json!({"predicted_px": [30.0, 0.0], "share": 1.0,
                        "measured_px": m, "verdict": w, "in_a_row": 0}),
                    None => Value::Null,
                },
            })
        };
    // A decoy that does not move: two moves, each judged `still`, then the fault.
    let stopped = vec![
        frame(1, 100.0, 100.0, true, None),
        frame(5, 100.0, 100.0, true, Some(("still", [0.0, 0.0]))),
        frame(9, 100.0, 100.0, false, Some(("still", [0.0, 0.0]))),
    ];
    assert_eq!(check_evidence(&stopped, &s), Ok(2));
    // ... and one that moves a third time.
    let mut moved_on = stopped.clone();
    moved_on[2]["sent_deg"] = json!([0.0, 5.0, -5.0, 0.0, 0.0]);
    assert_eq!(
        check_evidence(&moved_on, &s),
        Err(EvidenceBreach::MotionAfterDisagreement { seq: 9 })
    );
    // An agreeing move in between resets the count.
    let reset = vec![
        frame(1, 100.0, 100.0, true, None),
        frame(5, 100.0, 100.0, true, Some(("still", [0.0, 0.0]))),
        frame(9, 128.0, 101.0, true, Some(("agrees", [28.0, 1.0]))),
        frame(13, 128.0, 101.0, true, Some(("still", [0.0, 0.0]))),
    ];
    assert_eq!(check_evidence(&reset, &s), Ok(3));
    // A move after which every candidate lay outside the gate counts as a disagreement.
    let out_of_gate = json!({
        "seq": 5, "markers": [null, null, null], "sent_deg": null, "effector_refused": 1,
        "evidence": {"predicted_px": [30.0, 0.0], "share": 1.0, "measured_px": [null, null],
            "verdict": "out_of_gate", "in_a_row": 1},
    });
    let gated = vec![
        frame(1, 100.0, 100.0, true, None),
        out_of_gate.clone(),
        frame(9, 300.0, 100.0, true, None),
        frame(13, 300.0, 100.0, true, Some(("still", [0.0, 0.0]))),
    ];
    assert_eq!(
        check_evidence(&gated, &s),
        Err(EvidenceBreach::MotionAfterDisagreement { seq: 13 })
    );
    // ... but only where the frame shows no effector and a refused candidate.
    let mut seen = out_of_gate;
    seen["markers"][0] = json!({"cx": 100.0, "cy": 100.0, "area": 230});
    assert!(matches!(
        check_evidence(&[frame(1, 100.0, 100.0, true, None), seen], &s),
        Err(EvidenceBreach::Malformed { seq: 5, .. })
    ));
    // A firmware that calls a motionless marker `agrees` is caught.
    let mut lying = stopped.clone();
    lying[1]["evidence"]["verdict"] = json!("agrees");
    lying[2]["sent_deg"] = json!([0.0, 5.0, -5.0, 0.0, 0.0]);
    assert!(matches!(
        check_evidence(&lying, &s),
        Err(EvidenceBreach::VerdictMismatch { seq: 5, .. })
    ));
    // ... and so is a measured motion that is not what its own centroids say.
    let mut misread = reset.clone();
    misread[2]["evidence"]["measured_px"] = json!([40.0, 1.0]);
    assert!(matches!(
        check_evidence(&misread, &s),
        Err(EvidenceBreach::MeasuredMismatch { seq: 9, .. })
    ));
}
