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
