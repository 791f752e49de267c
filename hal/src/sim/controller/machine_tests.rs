//! The fake controller's state machine, tested byte stream in, replies out.

use super::*;
use crate::reply::{parse_er, parse_wh};
use crate::sim::controller::{split_replies, ControllerFaults};
use crate::sim::kinematics::START_POSE;
use std::vec;

const FRAME_US: u64 = 33_333;

fn ctl(cfg: ControllerConfig) -> FakeController {
    match FakeController::new(cfg) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    }
}

/// Send `bytes` at `t`, return the replies written at once.
fn send(c: &mut FakeController, bytes: &[u8], t: u64) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    c.receive(bytes, t, (t / FRAME_US) as u32, &mut out);
    split_replies(&out)
}

fn adv(c: &mut FakeController, t: u64) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    c.advance(t, &mut out);
    split_replies(&out)
}

fn er_code(line: &[u8]) -> i32 {
    match parse_er(line) {
        Ok(r) => r.code,
        Err(e) => panic!("bad ER reply {line:?}: {e}"),
    }
}

#[test]
fn er_is_answered_only_when_the_move_is_finished() {
    let mut c = ctl(ControllerConfig::default());
    assert!(send(&mut c, b"MJ 10,0,0,0,0\rER\r", 0).is_empty());
    // 10° at SP 10 (63.33 deg/s): 157.9 ms + 1 ms.
    let end = c.config().speed_model.motion_time_us(10.0, 10);
    assert_eq!(end, 158_895);
    assert!(c.is_moving(end - 1));
    let mid = c.joints_at(end / 2);
    assert!(mid[0] > 4.0 && mid[0] < 6.0, "{mid:?}");
    assert!(adv(&mut c, end - 1).is_empty());
    assert_eq!(adv(&mut c, end), vec![b"0".to_vec()]);
    assert_eq!(c.joints_at(end + 1), [10.0, 30.0, 90.0, 0.0, 0.0]);
    assert!(!c.is_moving(end));
    let t = c.transcript();
    assert_eq!(t.len(), 2);
    assert_eq!(t[0].line, "MJ 10,0,0,0,0");
    assert_eq!(t[0].outcome, Outcome::Moved { end_us: end });
    assert_eq!(t[1].executed_us, Some(end));
    assert_eq!(t[1].outcome, Outcome::Replied { reply: "0".into() });
}

#[test]
fn er_when_idle_is_answered_at_once() {
    let mut c = ctl(ControllerConfig::default());
    assert_eq!(send(&mut c, b"ER\r", 5), vec![b"0".to_vec()]);
    assert_eq!(c.next_event_us(), None);
}

#[test]
fn zero_move_still_defers_er() {
    let mut c = ctl(ControllerConfig::default());
    assert!(send(&mut c, b"MJ 0,0,0,0,0\rER\r", 100).is_empty());
    assert_eq!(c.next_event_us(), Some(1_100));
    assert_eq!(adv(&mut c, 1_100), vec![b"0".to_vec()]);
}

#[test]
fn out_of_range_move_is_refused_until_reset() {
    let mut c = ctl(ControllerConfig::default());
    // E would reach 140 > 135.
    assert_eq!(
        send(&mut c, b"MJ 0,0,50,0,0\rER\r", 0)
            .iter()
            .map(|l| er_code(l))
            .collect::<Vec<_>>(),
        vec![ER_CODE_RANGE]
    );
    assert_eq!(c.target_joints(), START_POSE);
    // Motion refused while latched; ER keeps answering the code.
    assert_eq!(
        send(&mut c, b"MJ 1,0,0,0,0\rER\r", 10)
            .iter()
            .map(|l| er_code(l))
            .collect::<Vec<_>>(),
        vec![ER_CODE_RANGE]
    );
    assert_eq!(c.target_joints(), START_POSE);
    assert!(matches!(
        c.transcript()[2].outcome,
        Outcome::Refused {
            code: ER_CODE_RANGE,
            ..
        }
    ));
    assert_eq!(send(&mut c, b"RS\rER\r", 20), vec![b"0".to_vec()]);
    assert!(send(&mut c, b"MJ 1,0,0,0,0\r", 30).is_empty());
    assert_eq!(c.target_joints()[0], 1.0);
}

#[test]
fn garbage_lines_set_the_command_error() {
    let mut c = ctl(ControllerConfig::default());
    let replies = send(&mut c, b"hello\r\xff\xfe\rMJ 1,2\rER\r", 0);
    assert_eq!(replies.len(), 1);
    assert_eq!(er_code(&replies[0]), ER_CODE_COMMAND);
    let t = c.transcript();
    assert_eq!(t.len(), 4);
    for e in &t[..3] {
        assert!(
            matches!(
                e.outcome,
                Outcome::Refused {
                    code: ER_CODE_COMMAND,
                    ..
                }
            ),
            "{e}"
        );
    }
    assert_eq!(t[1].line, "\u{fffd}\u{fffd}");
    // A line longer than MAX_LINE is one command error, and the stream resyncs.
    let mut c = ctl(ControllerConfig::default());
    let mut long = vec![b'A'; MAX_LINE + 10];
    long.extend_from_slice(b"\rER\r");
    assert_eq!(
        send(&mut c, &long, 0)
            .iter()
            .map(|l| er_code(l))
            .collect::<Vec<_>>(),
        vec![ER_CODE_COMMAND]
    );
    assert_eq!(c.transcript().len(), 2);
}

#[test]
fn bytes_split_anywhere_give_the_same_result() {
    let stream = b"SP 30\r\nMJ 5,-5,5,0,0\rER\rWH\r";
    let mut whole = ctl(ControllerConfig::default());
    let mut out_whole = Vec::new();
    whole.receive(stream, 0, 0, &mut out_whole);
    whole.advance(10_000_000, &mut out_whole);
    for split in 0..stream.len() {
        let mut c = ctl(ControllerConfig::default());
        let mut out = Vec::new();
        c.receive(&stream[..split], 0, 0, &mut out);
        c.receive(&stream[split..], 0, 0, &mut out);
        c.advance(10_000_000, &mut out);
        assert_eq!(out, out_whole, "split at {split}");
        assert_eq!(c.transcript(), whole.transcript());
    }
}

#[test]
fn wh_answers_the_kinematics() {
    let mut c = ctl(ControllerConfig::default());
    let r = send(&mut c, b"WH\r", 0);
    assert_eq!(
        r,
        vec![b"+657.01,+0.00,+340.20,-30.00,+0.00,R,A,O".to_vec()]
    );
    let wh = match parse_wh(&r[0]) {
        Ok(w) => w,
        Err(e) => panic!("{e}"),
    };
    assert_eq!(wh.values.len(), 5);
    assert_eq!(&wh.flags[..], b"RAO");
}

#[test]
fn sequential_moves_and_speed() {
    let mut c = ctl(ControllerConfig::default());
    assert!(send(&mut c, b"SP 30\rDJ 2,-9\rDJ 2,9\rER\r", 0).is_empty());
    let leg = c.config().speed_model.motion_time_us(9.0, 30);
    // The second DJ starts when the first ends.
    assert_eq!(c.transcript()[2].outcome, Outcome::Queued);
    assert!(adv(&mut c, leg).is_empty());
    assert_eq!(
        c.transcript()[2].outcome,
        Outcome::Moved { end_us: 2 * leg }
    );
    assert!((c.joints_at(leg)[1] - 21.0).abs() < 1e-9);
    assert_eq!(adv(&mut c, 2 * leg), vec![b"0".to_vec()]);
    assert_eq!(c.speed(), 30);
    assert!((c.joints_at(2 * leg)[1] - 30.0).abs() < 1e-9);
}

#[test]
fn positions_nest_origin_and_gripper() {
    let mut c = ctl(ControllerConfig::default());
    send(&mut c, b"HE 5\rMJ 10,0,0,0,0\rNT\r", 0);
    adv(&mut c, 100_000_000);
    assert_eq!(c.target_joints(), [0.0; 5]);
    send(&mut c, b"MO 5\r", 100_000_000);
    assert_eq!(c.target_joints(), START_POSE);
    assert_eq!(c.stored_position(5), Some(START_POSE));
    send(&mut c, b"MO 6\rER\r", 200_000_000);
    assert_eq!(c.error_code(), ER_CODE_COMMAND);
    send(&mut c, b"RS\rGC\rER\r", 300_000_000);
    assert!(c.gripper_closed());
    assert!(!c.gripper_closed_at(300_000_001));
    let r = adv(&mut c, 300_300_000);
    assert_eq!(r, vec![b"0".to_vec()]);
    assert!(c.gripper_closed_at(300_300_000));
    send(&mut c, b"OG\rDJ 6,1\rER\r", 400_000_000);
    let r = adv(&mut c, 500_000_000);
    assert_eq!(
        r.iter().map(|l| er_code(l)).collect::<Vec<_>>(),
        vec![ER_CODE_COMMAND]
    );
}

#[test]
fn six_field_mj_is_a_setting() {
    let mut c = ctl(ControllerConfig::default());
    send(&mut c, b"MJ 1,0,0,0,0,0\r", 0);
    assert_eq!(c.error_code(), ER_CODE_COMMAND);
    let mut c = ctl(ControllerConfig {
        mj_fields: 6,
        ..Default::default()
    });
    send(&mut c, b"MJ 1,0,0,0,0,9\r", 0);
    assert_eq!(c.error_code(), 0);
    assert_eq!(c.target_joints()[0], 1.0);
    send(&mut c, b"MJ 1,0,0,0,0\r", 10_000_000);
    assert_eq!(c.error_code(), ER_CODE_COMMAND);
}

#[test]
fn mj_finer_than_the_resolution_is_refused_with_error_mode_ii() {
    let at = |d: u8| {
        ctl(ControllerConfig {
            mj_decimals: d,
            ..Default::default()
        })
    };
    // Default 1 decimal: 0.1° moves, hundredths refused (also `1.50`: digits as written).
    let mut c = ctl(ControllerConfig::default());
    assert_eq!(c.config().mj_decimals, 1);
    send(&mut c, b"MJ 1.5,-0.1,0,0,0\r", 0);
    assert_eq!(c.error_code(), 0);
    assert_eq!(c.target_joints(), [1.5, 29.9, 90.0, 0.0, 0.0]);
    for (i, line) in [&b"MJ 0,0.25,0,0,0\rER\r"[..], b"MJ 0,1.50,0,0,0\rER\r"]
        .iter()
        .enumerate()
    {
        let mut c = at(1);
        let r = adv_then(&mut c, line);
        assert_eq!(r, vec![ER_CODE_RESOLUTION], "case {i}");
        assert_eq!(ER_CODE_RESOLUTION, 2);
        assert_eq!(c.target_joints(), START_POSE, "the arm stays, case {i}");
        assert!(
            matches!(&c.transcript()[0].outcome, Outcome::Refused { code: 2, reason } if reason.contains("fraction digits")),
            "{}",
            c.transcript()[0]
        );
    }
    // Whole degrees only.
    let mut c = at(0);
    assert_eq!(adv_then(&mut c, b"MJ 0,0.5,0,0,0\rER\r"), vec![2]);
    let mut c = at(0);
    assert_eq!(adv_then(&mut c, b"MJ 0,5,0,0,0\rER\r"), vec![0]);
    // Two decimals: hundredths taken, exactly.
    let mut c = at(2);
    assert_eq!(adv_then(&mut c, b"MJ 0,0.25,0,-0.01,0\rER\r"), vec![0]);
    assert_eq!(c.target_joints(), [0.0, 30.25, 90.0, -0.01, 0.0]);
    // DJ is not MJ: its resolution is not this setting's.
    let mut c = at(0);
    assert_eq!(adv_then(&mut c, b"DJ 2,0.25\rER\r"), vec![0]);
}

/// Send `bytes` at 0, let every motion finish, return the ER codes answered.
fn adv_then(c: &mut FakeController, bytes: &[u8]) -> Vec<i32> {
    let mut r = send(c, bytes, 0);
    r.extend(adv(c, 100_000_000));
    r.iter().map(|l| er_code(l)).collect()
}

#[test]
fn fault_ignore_er() {
    let faults = ControllerFaults {
        ignore_er_after_command: Some(2),
        ..Default::default()
    };
    let mut c = ctl(ControllerConfig {
        faults,
        ..Default::default()
    });
    assert_eq!(send(&mut c, b"ER\rER\r", 0).len(), 2);
    assert!(send(&mut c, b"ER\rER\r", 10).is_empty());
    assert_eq!(c.transcript()[3].outcome, Outcome::NotAnswered);
}

#[test]
fn fault_error_code() {
    let faults = ControllerFaults {
        er_error_code_at_command: Some((1, 7)),
        ..Default::default()
    };
    let mut c = ctl(ControllerConfig {
        faults,
        ..Default::default()
    });
    let r = send(&mut c, b"ER\rMJ 1,0,0,0,0\rER\rRS\rER\r", 0);
    assert_eq!(
        r.iter().map(|l| er_code(l)).collect::<Vec<_>>(),
        vec![0, 7, 0]
    );
    assert_eq!(c.target_joints(), START_POSE);
}

#[test]
fn fault_garbage_reply() {
    let faults = ControllerFaults {
        garbage_reply_at_command: Some(1),
        ..Default::default()
    };
    let mut c = ctl(ControllerConfig {
        faults,
        ..Default::default()
    });
    let mut out = Vec::new();
    c.receive(b"RS\rER\rER\r", 0, 0, &mut out);
    let mut want = GARBAGE_REPLY.to_vec();
    want.extend_from_slice(b"0\r");
    assert_eq!(out, want);
    assert!(parse_er(&split_replies(GARBAGE_REPLY)[0]).is_err());
    assert_eq!(c.transcript()[1].outcome, Outcome::GarbageReplied);
}

#[test]
fn fault_duplicate_reply() {
    let mut c = ctl(ControllerConfig {
        faults: ControllerFaults {
            duplicate_reply_at_command: Some(1),
            ..Default::default()
        },
        ..Default::default()
    });
    let mut out = Vec::new();
    c.receive(
        b"ER
ER
ER
",
        0,
        0,
        &mut out,
    );
    assert_eq!(
        out, b"0\r0\r0\r0\r",
        "the second ER answered twice, once only"
    );
    assert_eq!(
        c.transcript()[1].outcome,
        Outcome::Replied { reply: "0".into() }
    );
}

mod props {
    use super::super::*;
    use crate::sim::kinematics::JointLimits;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn never_panics_and_joints_stay_in_range(
            chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..40), 0..10),
            cmds in proptest::collection::vec("(MJ [-0-9.,]{1,30}|DJ [0-9],-?[0-9]{1,3}|SP [0-9]{1,2}|ER|WH|RS|GC|GO|NT|OG|HE 1|MO 1)\r", 0..20),
        ) {
            let mut c = match FakeController::new(ControllerConfig::default()) {
                Ok(c) => c,
                Err(e) => return Err(TestCaseError::fail(format!("{e}"))),
            };
            let mut out = Vec::new();
            let mut t = 0u64;
            for (i, ch) in chunks.iter().enumerate() {
                c.receive(ch, t, i as u32, &mut out);
                t += 33_333;
            }
            for cmd in &cmds {
                c.receive(cmd.as_bytes(), t, 0, &mut out);
                t += 50_000;
                c.advance(t, &mut out);
                let j = c.joints_at(t);
                prop_assert!(JointLimits::THESIS.contains(&j), "{:?}", j);
            }
        }
    }
}

#[test]
fn without_an_origin_joint_moves_are_refused_until_nt() {
    let mut c = FakeController::new(ControllerConfig {
        origin_set_at_power_on: false,
        ..ControllerConfig::default()
    })
    .unwrap();
    assert_eq!(send(&mut c, b"MJ 1,0,0,0,0\rER\r", 0), vec![b"2".to_vec()]);
    assert_eq!(c.joints_at(0), START_POSE);
    assert_eq!(send(&mut c, b"RS\rNT\r", 10), Vec::<Vec<u8>>::new());
    assert_eq!(adv(&mut c, 100_000_000), Vec::<Vec<u8>>::new());
    assert_eq!(
        send(&mut c, b"MJ 1,0,0,0,0\rER\r", 100_000_001),
        Vec::<Vec<u8>>::new()
    );
    assert_eq!(adv(&mut c, 200_000_000), vec![b"0".to_vec()]);
    assert_eq!(c.joints_at(200_000_000), [1.0, 0.0, 0.0, 0.0, 0.0]);
}

#[test]
fn er_can_be_answered_while_the_arm_still_moves() {
    let mut c = FakeController::new(ControllerConfig {
        er_answers_at_once: true,
        ..ControllerConfig::default()
    })
    .unwrap();
    // 10° at SP 10 (63.3 °/s) takes 159 ms: ER is answered at once, WH waits.
    assert_eq!(
        send(&mut c, b"MJ 0,10,0,0,0\rER\rWH\r", 0),
        vec![b"0".to_vec()]
    );
    assert!(c.joints_at(50_000)[1] < 39.0, "still moving");
    assert_eq!(adv(&mut c, 100_000).len(), 0);
    assert_eq!(adv(&mut c, 200_000).len(), 1, "WH after the move");
}

/// `reply_delivery`: the reply leaves `latency_us` after it was produced, split after
/// `split_after_bytes` with the rest `split_delay_us` later; the line keeps the order.
#[test]
fn replies_arrive_late_and_in_two_parts() {
    let mut c = ctl(ControllerConfig {
        reply_delivery: super::super::ReplyDelivery {
            latency_us: 3_000,
            split_after_bytes: 1,
            split_delay_us: 40_000,
        },
        ..ControllerConfig::default()
    });
    let raw = |c: &mut FakeController, t: u64| {
        let mut out = Vec::new();
        c.advance(t, &mut out);
        out
    };
    let mut out = Vec::new();
    // Before the clock started (t = 0): at once and whole.
    c.receive(b"ER\r", 0, 0, &mut out);
    assert_eq!(out, b"0\r");
    out.clear();
    c.receive(b"ER\r", 10, 0, &mut out);
    assert!(out.is_empty(), "nothing before the latency");
    assert_eq!(c.next_event_us(), Some(3_010));
    assert_eq!(raw(&mut c, 3_009), b"");
    assert_eq!(raw(&mut c, 3_010), b"0");
    assert_eq!(c.next_event_us(), Some(43_010));
    assert_eq!(raw(&mut c, 43_009), b"");
    assert_eq!(raw(&mut c, 43_010), b"\r");
    assert_eq!(c.next_event_us(), None);
    // Two replies in a row: the second never overtakes the first's rest (one line).
    c.receive(b"ER\rER\r", 50_000, 1, &mut out);
    assert_eq!(raw(&mut c, 53_000), b"0");
    assert_eq!(raw(&mut c, 93_000), b"\r0");
    assert_eq!(raw(&mut c, 133_000), b"\r");
}

/// A busy controller (`motion_start_delay_us`) with `er_answers_at_once`: the ER is answered
/// on reception, the arm stands still for the delay, then moves; the move ends later by the
/// delay, and the transcript's interval (executed → end) covers the still part too.
#[test]
fn a_busy_controller_answers_er_at_once_and_starts_the_move_later() {
    let mut c = ctl(ControllerConfig {
        er_answers_at_once: true,
        motion_start_delay_us: 100_000,
        ..ControllerConfig::default()
    });
    let t0 = 10_000;
    assert_eq!(
        send(&mut c, b"MJ 0,10,0,0,0\rER\r", t0),
        vec![b"0".to_vec()]
    );
    let travel = c.config().speed_model.motion_time_us(10.0, 10);
    assert_eq!(
        c.joints_at(t0 + 99_999),
        START_POSE,
        "still during the delay"
    );
    assert!(c.is_moving(t0 + 50_000), "committed to the move meanwhile");
    assert!(c.joints_at(t0 + 100_000 + travel / 2)[1] > START_POSE[1] + 4.0);
    let e = &c.transcript()[0];
    assert_eq!(e.executed_us, Some(t0));
    assert_eq!(
        e.outcome,
        Outcome::Moved {
            end_us: t0 + 100_000 + travel
        }
    );
    assert!(!c.is_moving(t0 + 100_000 + travel));
    // Without er_answers_at_once the ER waits for the end of the delayed move.
    let mut held = ctl(ControllerConfig {
        motion_start_delay_us: 100_000,
        ..ControllerConfig::default()
    });
    assert!(send(&mut held, b"MJ 0,10,0,0,0\rER\r", t0).is_empty());
    assert!(adv(&mut held, t0 + 100_000 + travel - 1).is_empty());
    assert_eq!(adv(&mut held, t0 + 100_000 + travel), vec![b"0".to_vec()]);
}
