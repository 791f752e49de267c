//! `servo` on bad input (issue 5, "Bad input"): every bad config, device or argument ends with
//! exit code 2 and exactly one stderr line naming the key, file or path, and nothing reaches
//! the arm's serial port before every check has passed. A PTY pair held by the test stands in
//! for the arm: the binary is given the slave's path and the master must receive zero bytes.
//! A positive control (a config whose checks all pass) shows that the same master does see
//! the first `ER` when the binary gets that far, so the zero-byte checks can fail.
//!
//! Never: sleeps to wait for the binary (it is run to completion; the master is then polled
//! with a bound for bytes that can only already be there).
mod cli;

use cli::*;
use std::fs;
use std::os::unix::net::UnixListener;
// ---------------------------------------------------------------------------------------------
// The positive control: all checks pass, so the first byte ever sent (ER) reaches the master.

#[test]
fn control_case_valid_config_does_reach_the_arm() {
    let dir = tempdir();
    let pty = Pty::new();
    // A socket that exists and accepts connections (the kernel's backlog accepts them): the
    // camera opens, the handshake starts, the arm (the test) never answers.
    let socket = dir.path().join("camera.sock");
    let _listener = UnixListener::bind(&socket).expect("bind camera socket");
    let cfg = ConfigText::sim(&pty.path, &socket)
        .set("serial", "handshake_timeout_ms = 200")
        .write(dir.path(), "ok.toml");
    let out = servo(&["--config", path_str(&cfg)]);
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(
        err.contains("no reply to ER") && err.contains(&pty.path),
        "stderr: {err}"
    );
    assert_eq!(
        pty.received(),
        b"ER\r",
        "the handshake's ER is the first and only byte string sent"
    );
}

#[test]
fn stale_input_at_open_is_discarded_not_read_as_the_first_reply() {
    let dir = tempdir();
    let mut pty = Pty::new();
    let socket = dir.path().join("camera.sock");
    let _listener = UnixListener::bind(&socket).expect("bind camera socket");
    // An earlier run's ER reply, still waiting in the port when servo opens it.
    std::io::Write::write_all(&mut pty.master, b"0\r").expect("write to the PTY master");
    let cfg = ConfigText::sim(&pty.path, &socket)
        .set("serial", "handshake_timeout_ms = 200")
        .write(dir.path(), "stale.toml");
    let out = servo(&["--config", path_str(&cfg)]);
    let err = stderr_of(&out);
    assert!(
        err.contains("discarded 2 byte(s) waiting before the first command: \"0\\r\""),
        "stderr: {err}"
    );
    // The stale `0` was not taken as the answer to this run's ER: nobody answered it.
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains("no reply to ER"), "stderr: {err}");
    assert_eq!(pty.received(), b"ER\r");
}

// ---------------------------------------------------------------------------------------------
// The config file itself.

#[test]
fn missing_config_file_is_named() {
    let dir = tempdir();
    let missing = dir.path().join("no-such-config.toml");
    let out = servo(&["--config", path_str(&missing)]);
    assert_bad_input(&out, &[path_str(&missing), "cannot read", "No such file"]);
}

#[test]
fn unreadable_config_is_named() {
    let dir = tempdir();
    // A directory where the file should be: read fails whoever runs the test (permission bits
    // would not stop root, which is who runs these tests in CI containers).
    let as_dir = dir.path().join("config-is-a-dir.toml");
    fs::create_dir(&as_dir).expect("mkdir");
    let out = servo(&["--config", path_str(&as_dir)]);
    assert_bad_input(&out, &[path_str(&as_dir), "cannot read"]);

    // Bytes that are not UTF-8 (not a text file at all).
    let binary = dir.path().join("binary.toml");
    fs::write(&binary, [0x5b, 0xff, 0xfe, 0x00, 0x5d]).expect("write");
    let out = servo(&["--config", path_str(&binary)]);
    assert_bad_input(&out, &[path_str(&binary), "cannot read", "UTF-8"]);
}

#[test]
fn unknown_key_in_a_section_is_named_with_its_line() {
    let dir = tempdir();
    let pty = Pty::new();
    let cfg = ConfigText::sim(&pty.path, &dir.path().join("cam.sock"))
        .set("control", "gain = 0.5")
        .set("control", "tolerence_px = 3.0");
    let path = cfg.write(dir.path(), "typo.toml");
    let line = line_of(&cfg.render(), "tolerence_px");
    let out = servo(&["--config", path_str(&path)]);
    let msg = assert_bad_input(
        &out,
        &[
            path_str(&path),
            &format!("line {line}"),
            "tolerence_px",
            "unknown key",
        ],
    );
    // The nearest name, not the list of all 44 of [control].
    assert!(msg.contains("did you mean `tolerance_px`?"), "{msg}");
    assert!(!msg.contains("done_frames"), "{msg}");
    pty.assert_nothing_sent("unknown key in [control]");
}

#[test]
fn unknown_key_at_the_top_is_named() {
    let dir = tempdir();
    let pty = Pty::new();
    let cfg = ConfigText::sim(&pty.path, &dir.path().join("cam.sock")).top("colour = \"red\"");
    let path = cfg.write(dir.path(), "top.toml");
    let out = servo(&["--config", path_str(&path)]);
    assert_bad_input(&out, &[path_str(&path), "line 1", "colour", "unknown key"]);
    pty.assert_nothing_sent("unknown top-level key");

    // An unknown section is an unknown key at the top too.
    let cfg = ConfigText::sim(&pty.path, &dir.path().join("cam.sock")).set("arm", "speed = 4");
    let path = cfg.write(dir.path(), "section.toml");
    let out = servo(&["--config", path_str(&path)]);
    let msg = assert_bad_input(&out, &[path_str(&path), "arm", "unknown key"]);
    // Nothing near `arm`: the message says where every key is listed.
    assert!(
        msg.contains("`servo --print-config` lists every key"),
        "{msg}"
    );
    pty.assert_nothing_sent("unknown section");
}

#[test]
fn wrong_type_is_named() {
    let dir = tempdir();
    let pty = Pty::new();
    let cfg =
        ConfigText::sim(&pty.path, &dir.path().join("cam.sock")).set("serial", "baud = \"fast\"");
    let path = cfg.write(dir.path(), "type.toml");
    let line = line_of(&cfg.render(), "baud");
    let out = servo(&["--config", path_str(&path)]);
    assert_bad_input(
        &out,
        &[
            path_str(&path),
            &format!("line {line}"),
            "baud",
            "invalid type",
            "\"fast\"",
        ],
    );
    pty.assert_nothing_sent("baud = \"fast\"");

    // A number where a table's array is expected.
    let cfg = ConfigText::sim(&pty.path, &dir.path().join("cam.sock"))
        .set("control", "joint_limits_deg = 5");
    let path = cfg.write(dir.path(), "type2.toml");
    let out = servo(&["--config", path_str(&path)]);
    assert_bad_input(&out, &[path_str(&path), "joint_limits_deg", "invalid type"]);
    pty.assert_nothing_sent("joint_limits_deg = 5");
}

#[test]
fn mj_decimals_other_than_0_1_2_is_named() {
    let dir = tempdir();
    let pty = Pty::new();
    let socket = dir.path().join("cam.sock");
    for (i, v) in ["3", "255"].iter().enumerate() {
        let cfg = ConfigText::sim(&pty.path, &socket).set("control", &format!("mj_decimals = {v}"));
        let path = cfg.write(dir.path(), &format!("decimals{i}.toml"));
        let out = servo(&["--config", path_str(&path)]);
        assert_bad_input(
            &out,
            &[path_str(&path), "control.mj_decimals", "must be 0, 1 or 2"],
        );
        pty.assert_nothing_sent(&format!("mj_decimals = {v}"));
    }
    // Not even a u8: the TOML error names the key.
    let cfg = ConfigText::sim(&pty.path, &socket).set("control", "mj_decimals = -1");
    let path = cfg.write(dir.path(), "decimals_neg.toml");
    let out = servo(&["--config", path_str(&path)]);
    assert_bad_input(&out, &[path_str(&path), "mj_decimals"]);
    pty.assert_nothing_sent("mj_decimals = -1");
    // A step bound below the resolution could only round to no move.
    let cfg = ConfigText::sim(&pty.path, &socket)
        .set("control", "mj_decimals = 0")
        .set("control", "step_bound_deg = [3.0, 0.5, 3.0, 3.0, 3.0]");
    let path = cfg.write(dir.path(), "decimals_bound.toml");
    let out = servo(&["--config", path_str(&path)]);
    assert_bad_input(
        &out,
        &[
            path_str(&path),
            "control.step_bound_deg[1]",
            "below the MJ resolution",
        ],
    );
    pty.assert_nothing_sent("step bound below the resolution");
}

#[test]
fn joint_limits_with_min_not_below_max_are_named() {
    let dir = tempdir();
    let pty = Pty::new();
    let socket = dir.path().join("cam.sock");
    // min > max on W (index 0), min == max on E (index 2), min > max on R (index 4) in
    // hardware mode.
    let cases = [
        ("sim", "joint_limits_deg = [[10.0, -10.0], [-60.0, 100.0], [0.0, 130.0], [-110.0, 110.0], [-180.0, 180.0]]", "[0]"),
        ("sim", "joint_limits_deg = [[-150.0, 150.0], [-60.0, 100.0], [90.0, 90.0], [-110.0, 110.0], [-180.0, 180.0]]", "[2]"),
        ("v4l", "joint_limits_deg = [[-150.0, 150.0], [-60.0, 100.0], [0.0, 130.0], [-110.0, 110.0], [200.0, -200.0]]", "[4]"),
    ];
    for (i, (backend, limits, index)) in cases.iter().enumerate() {
        let cfg = match *backend {
            "sim" => ConfigText::sim(&pty.path, &socket),
            _ => ConfigText::default()
                .set("camera", "backend = \"v4l\"")
                .set("serial", &format!("path = {:?}", pty.path)),
        }
        .set("control", limits);
        let path = cfg.write(dir.path(), &format!("limits{i}.toml"));
        let out = servo(&["--config", path_str(&path)]);
        assert_bad_input(
            &out,
            &[
                path_str(&path),
                &format!("control.joint_limits_deg{index}"),
                "min must be below max",
            ],
        );
        pty.assert_nothing_sent(&format!("limits case {i}"));
    }
}

#[test]
fn hardware_mode_requires_a_fault_latch() {
    let dir = tempdir();
    let pty = Pty::new();
    let cfg = ConfigText::default()
        .set("camera", "backend = \"v4l\"")
        .set("serial", &format!("path = {:?}", pty.path))
        .set("control", LAB_LIMITS)
        .write(dir.path(), "nolatch.toml");
    let out = servo(&["--config", path_str(&cfg)]);
    assert_bad_input(&out, &[path_str(&cfg), "safety.fault_latch", "required"]);
    pty.assert_nothing_sent("hardware mode without a fault latch");
}

/// A real arm's config must write what was measured at that arm (issue 25 items 1, 2): each
/// value left out is named with how to measure it, and nothing is sent.
#[test]
fn hardware_mode_requires_the_values_measured_at_the_arm() {
    let dir = tempdir();
    let pty = Pty::new();
    let latch = format!("fault_latch = {:?}", path_str(&dir.path().join("latch")));
    let base = || {
        ConfigText::default()
            .set("camera", "backend = \"v4l\"")
            .set("serial", &format!("path = {:?}", pty.path))
            .set("safety", &latch)
    };
    let path = base().write(dir.path(), "hw.toml");
    let out = servo(&["--config", path_str(&path)]);
    assert_bad_input(
        &out,
        &[
            path_str(&path),
            "must be measured at the arm",
            "control.joint_limits_deg = ",
            "control.start_pose_deg = ",
            "serial.expected_wh = ",
            "servo-tools arm probe",
        ],
    );
    // The limits and the pose written, but no start pose check: refused, naming only it.
    let path = base()
        .set("control", LAB_LIMITS)
        .set("control", LAB_START_POSE)
        .write(dir.path(), "no-wh.toml");
    let out = servo(&["--print-config", "--config", path_str(&path)]);
    let msg = assert_bad_input(&out, &["serial.expected_wh = ", "serial.start_position"]);
    assert!(!msg.contains("control.joint_limits_deg = "), "{msg}");
    // With WH (or a taught start position) it loads.
    for (key, value) in [
        ("serial", LAB_EXPECTED_WH),
        ("serial", "start_position = 1"),
    ] {
        let path = base()
            .set("control", LAB_LIMITS)
            .set("control", LAB_START_POSE)
            .set("control", LAB_FLOOR)
            .set(key, value)
            .write(dir.path(), "ok.toml");
        let out = servo(&["--print-config", "--config", path_str(&path)]);
        assert_eq!(out.status.code(), Some(0), "{value}: {}", stderr_of(&out));
    }
    pty.assert_nothing_sent("v4l without the measured values");
}

/// Issue 23 item 3: a real arm needs its taught floor, like its joint limits; nothing is sent
/// without it, and the message says how to teach it. A start pose that puts the gripper below
/// the floor is refused by name.
#[test]
fn hardware_mode_requires_a_taught_floor_above_the_start_pose() {
    let dir = tempdir();
    let pty = Pty::new();
    let cfg = ConfigText::default()
        .set("camera", "backend = \"v4l\"")
        .set("serial", &format!("path = {:?}", pty.path))
        .set("serial", LAB_EXPECTED_WH)
        .set(
            "safety",
            &format!("fault_latch = {:?}", path_str(&dir.path().join("latch"))),
        )
        .set("control", LAB_LIMITS)
        .set("control", LAB_START_POSE);
    let path = cfg.write(dir.path(), "nofloor.toml");
    let out = servo(&["--config", path_str(&path)]);
    let msg = assert_bad_input(&out, &[path_str(&path), "control.floor_mm = ", "floor"]);
    assert!(!msg.contains("control.joint_limits_deg = "), "{msg}");
    pty.assert_nothing_sent("v4l without a floor");
    // The floor above the gripper at the start pose (the tool point is at z = 340 mm there).
    let high = ConfigText::default()
        .set("control", "floor_mm = 400.0")
        .write(dir.path(), "high.toml");
    let out = servo(&["--config", path_str(&high), "--print-config"]);
    assert_bad_input(
        &out,
        &[path_str(&high), "start_pose_deg", "below the floor"],
    );
}

// ---------------------------------------------------------------------------------------------
// Devices.

#[test]
fn nonexistent_serial_path_is_named_before_the_camera() {
    let dir = tempdir();
    let serial = dir.path().join("ttyNOPE0");
    let socket = dir.path().join("no-camera.sock");
    let cfg = ConfigText::sim(path_str(&serial), &socket).write(dir.path(), "serial.toml");
    let out = servo(&["--config", path_str(&cfg)]);
    let msg = assert_bad_input(&out, &[path_str(&serial), "cannot open", "No such file"]);
    assert!(
        !msg.contains(path_str(&socket)),
        "the serial port is checked first, the camera is not reached: {msg}"
    );
}

#[test]
fn busy_serial_port_is_named() {
    let dir = tempdir();
    let mut pty = Pty::new();
    // Another program holds the port exclusively, as serialport does: TIOCEXCL (which stops
    // a second open(2) unless the opener has CAP_SYS_ADMIN) plus an exclusive flock (which
    // stops root too). Either way the binary's own exclusive open must fail.
    pty.slave.set_exclusive(true).expect("TIOCEXCL + flock");
    let socket = dir.path().join("cam.sock");
    let _listener = UnixListener::bind(&socket).expect("bind camera socket");
    let cfg = ConfigText::sim(&pty.path, &socket).write(dir.path(), "busy.toml");
    let out = servo(&["--config", path_str(&cfg)]);
    assert_bad_input(&out, &[&pty.path, "cannot open"]);
    pty.assert_nothing_sent("busy serial port");
}

#[test]
fn missing_camera_is_named_and_nothing_is_sent() {
    let dir = tempdir();
    let pty = Pty::new();

    // No socket file at all.
    let socket = dir.path().join("no-rig.sock");
    let cfg = ConfigText::sim(&pty.path, &socket).write(dir.path(), "cam.toml");
    let out = servo(&["--config", path_str(&cfg)]);
    assert_bad_input(&out, &["camera.socket", path_str(&socket)]);
    pty.assert_nothing_sent("camera socket missing");

    // A stale socket file left by a rig that is gone: connection refused.
    let stale = dir.path().join("stale.sock");
    drop(UnixListener::bind(&stale).expect("bind"));
    assert!(stale.exists());
    let cfg = ConfigText::sim(&pty.path, &stale).write(dir.path(), "stale.toml");
    let out = servo(&["--config", path_str(&cfg)]);
    assert_bad_input(&out, &["camera.socket", path_str(&stale)]);
    pty.assert_nothing_sent("camera socket stale");
}

#[test]
fn camera_that_cannot_stream_is_named_and_nothing_is_sent() {
    let dir = tempdir();
    let pty = Pty::new();
    let device = dir.path().join("video9");
    let cfg = ConfigText::default()
        .set("camera", "backend = \"v4l\"")
        .set("camera", &format!("device = {:?}", path_str(&device)))
        .set("serial", &format!("path = {:?}", pty.path))
        .set("serial", LAB_EXPECTED_WH)
        .set("control", LAB_LIMITS)
        .set("control", LAB_START_POSE)
        .set("control", LAB_FLOOR)
        .set(
            "safety",
            &format!("fault_latch = {:?}", path_str(&dir.path().join("latch"))),
        )
        .write(dir.path(), "v4l.toml");
    let out = servo(&["--config", path_str(&cfg)]);
    if cfg!(feature = "v4l") {
        assert_bad_input(&out, &["camera.device", path_str(&device)]);
    } else {
        assert_bad_input(&out, &["camera.backend", "--features v4l"]);
    }
    pty.assert_nothing_sent("v4l camera unavailable");
}

#[test]
fn unwritable_output_file_is_named_and_nothing_is_sent() {
    let dir = tempdir();
    let pty = Pty::new();
    let socket = dir.path().join("cam.sock");
    let _listener = UnixListener::bind(&socket).expect("bind camera socket");
    let cfg = ConfigText::sim(&pty.path, &socket).write(dir.path(), "t.toml");
    let transcript = dir.path().join("no-such-dir").join("transcript.txt");
    let out = servo(&[
        "--config",
        path_str(&cfg),
        "--transcript",
        path_str(&transcript),
    ]);
    assert_bad_input(
        &out,
        &["transcript", path_str(&transcript), "cannot create"],
    );
    pty.assert_nothing_sent("transcript not writable");
}

// ---------------------------------------------------------------------------------------------
// The command line.

#[test]
fn garbage_cube_is_named() {
    for bad in [
        "1,2",
        "a,b,c",
        "390,0,-126,4",
        "390,,-126",
        "390,0,inf",
        "NaN,0,0",
        "",
    ] {
        let out = servo(&["--cube", bad, "--print-config"]);
        let msg = assert_bad_input(&out, &["--cube"]);
        assert!(
            msg.contains(&format!("'{bad}'")),
            "names the value {bad:?}: {msg}"
        );
    }
    // The same flag given with `=` and a leading minus (a valid value) is accepted.
    let out = servo(&["--cube=-1,0,-126", "--print-config"]);
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr_of(&out));
}

#[test]
fn cube_without_the_builtin_rig_is_refused() {
    let dir = tempdir();
    let pty = Pty::new();
    let socket = dir.path().join("cam.sock");
    let _listener = UnixListener::bind(&socket).expect("bind camera socket");
    let cfg = ConfigText::sim(&pty.path, &socket).write(dir.path(), "c.toml");
    let out = servo(&["--config", path_str(&cfg), "--cube", "390,0,-126"]);
    assert_bad_input(&out, &["--cube", "builtin"]);
    pty.assert_nothing_sent("--cube with camera.backend = sim");
}

#[test]
fn unknown_flag_and_bad_number_are_one_line() {
    let out = servo(&["--frobnicate"]);
    assert_bad_input(&out, &["--frobnicate"]);
    let out = servo(&["--max-frames", "lots"]);
    assert_bad_input(&out, &["--max-frames", "lots"]);
}

#[test]
fn camera_bad_frame_limits_and_first_frame_timeout_are_checked_by_name() {
    let dir = tempdir();
    let pty = Pty::new();
    for (key_values, names) in [
        (
            ["max_bad_frames = 10", "bad_frame_window = 10"],
            &[
                "camera.max_bad_frames",
                "less than camera.bad_frame_window (10)",
                "not 10",
            ][..],
        ),
        (
            ["max_bad_frames = 0", "bad_frame_window = 300"],
            &["camera.bad_frame_window", "1..=256", "not 300"][..],
        ),
        (
            ["timeout_ms = 2000", "first_frame_timeout_ms = 1000"],
            &[
                "camera.first_frame_timeout_ms",
                "at least camera.timeout_ms (2000)",
                "not 1000",
            ][..],
        ),
    ] {
        let cfg = ConfigText::sim(&pty.path, &dir.path().join("cam.sock"))
            .set("camera", key_values[0])
            .set("camera", key_values[1]);
        let path = cfg.write(dir.path(), "camera.toml");
        let out = servo(&["--config", path_str(&path)]);
        assert_bad_input(&out, names);
        pty.assert_nothing_sent(names[0]);
    }
}
