//! The config loader's tests (moved out of `mod.rs`, which passed 700 lines).
use super::*;
use servo_hal::camera_controls::ControlRequest;

fn controls(text: &str) -> Result<Vec<ControlRequest>, String> {
    let cfg = parse(text, "t.toml").map_err(|e| e.0)?;
    cfg.camera.controls.requests()
}

#[test]
fn camera_controls_are_required_unless_marked_optional() {
    let r = controls(
        "[camera.controls]\nexposure_auto = 1\nGain = { value = 4, optional = true }\n\
         white_balance_automatic = false\n",
    )
    .expect("valid");
    let by = |n: &str| r.iter().find(|c| c.name == n).expect(n).clone();
    assert_eq!(
        (by("exposure_auto").value, by("exposure_auto").optional),
        (1, false)
    );
    assert_eq!((by("Gain").value, by("Gain").optional), (4, true));
    assert_eq!(by("white_balance_automatic").value, 0);
    assert!(controls("").expect("none").is_empty());
}

#[test]
fn bad_camera_controls_are_named() {
    for (text, needle) in [
        (
            "exposure_absolute = 3000000000",
            "camera.controls.exposure_absolute: 3000000000 is outside",
        ),
        (
            "\"exposure (absolute)\" = 3",
            "camera.controls.exposure (absolute): a control name has only",
        ),
        (
            "gain = \"high\"",
            "camera.controls.gain: expected an integer",
        ),
        (
            "gain = { value = 1, optinal = true }",
            "unknown key `optinal`",
        ),
        (
            "gain = { value = 1, optional = 1 }",
            "camera.controls.gain.optional",
        ),
        (
            "gain = { optional = true }",
            "camera.controls.gain: `value` missing",
        ),
        ("gain = { value = { x = 1 } }", "got a TOML table"),
        ("gain = [1, 2]", "got a TOML array"),
        ("\"a\\nb\" = 1", "camera.controls.a\\nb: a control name"),
        (
            "auto_exposure = 1\nexposure_auto = 1",
            "the same control as camera.controls.auto_exposure",
        ),
    ] {
        let e = controls(&format!("[camera.controls]\n{text}\n")).unwrap_err();
        assert!(e.contains(needle), "{text}: {e}");
        assert!(e.starts_with("config t.toml: "), "{e}");
        assert!(!e.contains('\n'), "one line: {e:?}");
    }
}

#[test]
fn track_mode_and_acquire_keys_are_read_and_bad_values_named() {
    let cfg = parse(
        "[control]\nmode = \"track\"\ntrack_move_px = 8.0\ntrack_move_frames = 4\n\
         track_still_px = 0.5\nacquire_timeout_ms = 0\n\
         [[sim.rig.scene_events]]\nframe = 10\ncube = [300.0, 0.0, -126.0]\n",
        "t.toml",
    )
    .expect("valid");
    cfg.check().expect("checks");
    let run = cfg.control_settings().run;
    assert_eq!(run.mode, RunMode::Track);
    assert_eq!(
        (run.track_move_px, run.track_move_frames, run.track_still_px),
        (8.0, 4, 0.5)
    );
    assert_eq!(run.acquire_timeout_us(), None);
    assert_eq!(cfg.sim.rig.scene_events.len(), 1);
    let e = parse("[control]\nmode = \"forever\"\n", "t.toml")
        .unwrap_err()
        .0;
    assert!(e.contains("mode") && e.contains("forever"), "{e}");
    for (text, key) in [
        ("track_move_px = 0.0", "control.track_move_px"),
        ("track_move_frames = 0", "control.track_move_frames"),
        ("track_still_px = 9.0", "control.track_still_px"),
        (
            "acquire_timeout_ms = 10000000",
            "control.acquire_timeout_ms",
        ),
    ] {
        let e = match parse(&format!("[control]\n{text}\n"), "t.toml") {
            Err(e) => e.0,
            Ok(c) => c.check().unwrap_err(),
        };
        assert!(e.contains(&format!("{key}: ")), "{text}: {e}");
    }
    let cfg = parse(
        "[[sim.rig.scene_events]]\nfrom_frame = 5\nto_frame = 5\nto = [0.0, 0.0, 0.0]\n",
        "t.toml",
    );
    let e = match cfg {
        Err(e) => e.0,
        Ok(c) => c.check().unwrap_err(),
    };
    assert!(e.contains("sim.rig.scene_events[0].to_frame"), "{e}");
}

#[test]
fn a_bad_rig_value_is_named_by_its_full_key() {
    let e = parse("[sim.rig.camera]\nfx = -5\n", "t.toml")
        .map_err(|e| e.0)
        .and_then(|c| c.check().map(|_| ()))
        .unwrap_err();
    assert_eq!(
        e,
        "config t.toml: sim.rig.camera.fx: must be a finite number > 0, got -5"
    );
}

/// A hardware config's essentials (the checks that need a real arm pass with them).
const HARDWARE: &str = "[camera]\nbackend = \"v4l\"\n[serial]\npath = \"/dev/ttyUSB0\"\n\
    expected_wh = [657.01, 0.0, 340.2]\n\
    [safety]\nfault_latch = \"/tmp/latch\"\n[control]\njoint_limits_deg = [[-150.0, 150.0], \
    [-60.0, 100.0], [0.0, 130.0], [-110.0, 110.0], [-180.0, 180.0]]\n\
    start_pose_deg = [0.0, 30.0, 90.0, 0.0, 0.0]\nfloor_mm = -146.0\n";

/// With a real arm the shortest move time cannot be 0 (issue 24 item 2): unset it is the
/// floor, below it the config is refused naming the key and the floor; the rig keeps 0.
#[test]
fn the_shortest_move_time_with_a_real_arm_has_a_floor_and_defaults_to_it() {
    let floor = ControlSettings::HARDWARE_MOTION_BASE_US;
    let cfg = parse(HARDWARE, "t.toml").expect("valid");
    assert_eq!(cfg.control_settings().motion_base_us, floor);
    let printed = cfg.to_toml().expect("prints");
    assert!(
        printed.contains(&format!("motion_base_us = {floor}")),
        "{printed}"
    );
    for v in [0, floor - 1] {
        let e = parse(&format!("{HARDWARE}motion_base_us = {v}\n"), "t.toml")
            .unwrap_err()
            .0;
        assert!(
            e.contains(&format!(
                "control.motion_base_us: must be at least {floor} µs with a real arm"
            )) && e.contains(&format!("not {v}")),
            "{e}"
        );
    }
    let more = parse(&format!("{HARDWARE}motion_base_us = 350000\n"), "t.toml").expect("valid");
    assert_eq!(more.control_settings().motion_base_us, 350_000);
    let rig = parse("", "t.toml").expect("valid");
    assert_eq!(rig.control_settings().motion_base_us, 0);
    let rig0 = parse("[control]\nmotion_base_us = 0\n", "t.toml").expect("valid");
    assert_eq!(rig0.control_settings().motion_base_us, 0);
}

/// The lab config (tools/deploy/lab.toml) loads (its values to measure at the arm aside),
/// and its shortest move time is not 0.
#[test]
fn the_lab_config_ships_a_shortest_move_time_of_at_least_the_floor() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/deploy/lab.toml");
    let (cfg, _) = load_for_measuring(&path).unwrap_or_else(|e| std::panic!("{e}"));
    assert!(
        cfg.control_settings().motion_base_us >= ControlSettings::HARDWARE_MOTION_BASE_US,
        "{:?}",
        cfg.control.motion_base_us
    );
    assert_eq!(
        cfg.camera.max_clock_lag_us(),
        Some(u64::from(DEFAULT_MAX_CLOCK_LAG_MS) * 1000)
    );
    assert!(cfg.camera.startup_grace_frames > 1);
}

/// `camera.startup_grace_frames` (issue 24 item 3) and `camera.max_clock_lag_ms` (item 4):
/// their defaults, and bad values named.
#[test]
fn the_camera_start_up_grace_and_clock_bound_have_defaults_and_bad_values_are_named() {
    let rig = parse("", "t.toml").expect("valid");
    assert_eq!(rig.camera.limits().startup_grace_frames, 5);
    assert_eq!(
        rig.camera.max_clock_lag_us(),
        None,
        "the rig's time is not a clock"
    );
    let hw = parse(HARDWARE, "t.toml").expect("valid");
    assert_eq!(hw.camera.max_clock_lag_us(), Some(500_000));
    assert!(hw
        .to_toml()
        .expect("prints")
        .contains("max_clock_lag_ms = 500"));
    let set = parse(
        "[camera]\nmax_clock_lag_ms = 40\nstartup_grace_frames = 1\n",
        "t.toml",
    )
    .expect("valid");
    assert_eq!(set.camera.max_clock_lag_us(), Some(40_000));
    assert_eq!(set.camera.limits().startup_grace_frames, 1);
    for (text, needle) in [
        (
            "startup_grace_frames = 0",
            "camera.startup_grace_frames: must be 1..=100",
        ),
        (
            "startup_grace_frames = 101",
            "camera.startup_grace_frames: must be 1..=100",
        ),
        (
            "max_clock_lag_ms = 0",
            "camera.max_clock_lag_ms: must be 1..=60000 ms",
        ),
        (
            "max_clock_lag_ms = 60001",
            "camera.max_clock_lag_ms: must be 1..=60000 ms",
        ),
    ] {
        let e = parse(&format!("[camera]\n{text}\n"), "t.toml")
            .unwrap_err()
            .0;
        assert!(e.contains(needle), "{text}: {e}");
    }
}
