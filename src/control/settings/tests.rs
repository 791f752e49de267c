//! The settings' validation tests: every bad field is named, the defaults are safe.

use super::*;

#[test]
fn defaults_are_valid_and_safe() {
    let s = ControlSettings::default();
    assert_eq!(s.validate(), Ok(()));
    assert_eq!(s.start_pose_deg, [0.0, 30.0, 90.0, 0.0, 0.0]);
    assert_eq!(s.zone_thresholds_deg, (-5.0, 5.0));
    assert_eq!(s.mj_fields, 5);
    // The program's 10° (see PROGRAM): the thesis scenario's shoulder travel in few moves.
    assert!(s.step_bound_deg.iter().all(|&b| b > 0.0 && b <= 10.0));
    assert_eq!(s.joint_window_centideg()[2], (500, 13000));
}

#[test]
fn min_not_below_max_limits_are_rejected_naming_the_joint() {
    let mut s = ControlSettings::default();
    s.joint_limits_deg[3] = (10.0, 10.0);
    assert_eq!(
        s.validate(),
        Err(SettingsError {
            field: "joint_limits_deg[3]",
            problem: Problem::MinNotBelowMax
        })
    );
    s.joint_limits_deg[3] = (20.0, 10.0);
    assert_eq!(s.validate().unwrap_err().field, "joint_limits_deg[3]");
}

type Case = (fn(&mut ControlSettings), &'static str, Problem);

#[test]
fn mj_decimals_is_checked_and_sets_the_resolution() {
    let at = |d: u8| ControlSettings {
        mj_decimals: d,
        step_bound_deg: [2.345; 5],
        ..ControlSettings::default()
    };
    assert_eq!(ControlSettings::default().mj_decimals, 1);
    for (d, res, bound) in [(0u8, 100, 200), (1, 10, 230), (2, 1, 234)] {
        assert_eq!(at(d).validate(), Ok(()), "{d}");
        assert_eq!(at(d).mj_resolution_centideg(), res);
        assert_eq!(at(d).step_bound_centideg()[0], bound, "rounded down, {d}");
    }
    for bad in [3u8, 9, 255] {
        let e = at(bad).validate().unwrap_err();
        assert_eq!(e.field, "mj_decimals");
        assert_eq!(e.problem, Problem::NotADecimalCount);
        extern crate std;
        use std::string::ToString;
        assert!(e.to_string().contains("must be 0, 1 or 2"), "{e}");
    }
    // At whole degrees a 0.5° bound or a 0.4° plane tolerance could only stall.
    let mut s = at(0);
    s.step_bound_deg[3] = 0.5;
    assert_eq!(
        s.validate(),
        Err(SettingsError {
            field: "step_bound_deg[3]",
            problem: Problem::BelowResolution
        })
    );
    let mut s = at(0);
    s.plane_tolerance_deg = 0.4;
    assert_eq!(s.validate().unwrap_err().field, "plane_tolerance_deg");
    let mut s = at(0);
    s.plane_step_bound_deg = 0.9;
    assert_eq!(s.validate().unwrap_err().field, "plane_step_bound_deg");
    let mut s = at(2);
    s.plane_tolerance_deg = 0.01;
    assert_eq!(s.validate(), Ok(()));
}

#[test]
fn each_bad_field_is_named() {
    let cases: [Case; 16] = [
        (|s| s.gain = f32::NAN, "gain", Problem::NotFinite),
        (|s| s.gain = 0.0, "gain", Problem::NotPositive),
        (
            |s| s.tolerance_px = -1.0,
            "tolerance_px",
            Problem::NotPositive,
        ),
        (|s| s.done_frames = 0, "done_frames", Problem::NotPositive),
        (
            |s| s.zone_thresholds_deg = (5.0, -5.0),
            "zone_thresholds_deg",
            Problem::MinNotBelowMax,
        ),
        (
            |s| s.step_bound_deg[2] = 0.0,
            "step_bound_deg[2]",
            Problem::NotPositive,
        ),
        (
            |s| s.step_bound_deg[4] = 1000.0,
            "step_bound_deg[4]",
            Problem::OutOfRange,
        ),
        (
            |s| s.joint_margin_deg = 70.0,
            "joint_margin_deg",
            Problem::NoRoomInsideMargin,
        ),
        (
            |s| s.start_pose_deg[2] = 132.0,
            "start_pose_deg[2]",
            Problem::OutsideLimits,
        ),
        (
            |s| s.plane_tolerance_deg = 0.001,
            "plane_tolerance_deg",
            Problem::OutOfRange,
        ),
        (|s| s.mj_fields = 4, "mj_fields", Problem::OutOfRange),
        (
            |s| s.frame_timeout_us = 0,
            "frame_timeout_us",
            Problem::NotPositive,
        ),
        (
            |s| s.reply_timeout.base_us = 0,
            "reply_timeout.base_us",
            Problem::NotPositive,
        ),
        (
            |s| s.marker_loss_timeout_us = 0,
            "marker_loss_timeout_us",
            Problem::NotPositive,
        ),
        (
            |s| s.motion_base_us = s.reply_timeout.base_us,
            "motion_base_us",
            Problem::NotBelowReplyDeadline,
        ),
        (
            |s| {
                s.motion_us_per_degree = s.reply_timeout.per_degree_us + s.reply_timeout.base_us / 5
            },
            "motion_us_per_degree",
            Problem::NotBelowReplyDeadline,
        ),
    ];
    for (mutate, field, problem) in cases {
        let mut s = ControlSettings::default();
        mutate(&mut s);
        assert_eq!(
            s.validate(),
            Err(SettingsError { field, problem }),
            "{field}"
        );
    }
}

#[test]
fn windows_round_inwards() {
    let mut s = ControlSettings::default();
    s.joint_limits_deg[0] = (-10.004, 10.006);
    s.joint_margin_deg = 0.0;
    s.step_bound_deg[0] = 2.345;
    s.mj_decimals = 2;
    assert_eq!(s.joint_window_centideg()[0], (-1000, 1000));
    assert_eq!(s.step_bound_centideg()[0], 234);
}

#[test]
fn reply_deadline_grows_with_the_move() {
    let t = ReplyTimeout {
        base_us: 1000,
        per_degree_us: 200,
    };
    assert_eq!(t.span_us(0), 1000);
    assert_eq!(t.span_us(250), 1500); // 2.5° → +500 µs
    let huge = ReplyTimeout {
        base_us: u64::MAX,
        per_degree_us: u64::MAX,
    };
    assert_eq!(huge.span_us(u32::MAX), u64::MAX);
}
