//! `servo-tools arm probe|jog` end to end: the real binary against the simulated rig started
//! in-process in its default realtime clock (as `servo-tools rig` runs it), or against a bare
//! PTY pair for a port that answers without a line end. What reached the arm is read from the
//! rig's own transcript: every command the binary sends is followed by a reply it waits for,
//! so when it has exited the rig has received everything it sent.
//! Waits are bounded (the binary's own reply timeouts, a PTY read timeout), never sleeps.

use serialport::{SerialPort, TTYPort};
use servo_hal::sim::config::{ClockMode, RigConfig};
use servo_hal::sim::rig::Rig;
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

const TOOLS: &str = env!("CARGO_BIN_EXE_servo-tools");

fn start_rig(configure: impl FnOnce(&mut RigConfig)) -> Rig {
    let mut cfg = RigConfig {
        clock: ClockMode::Realtime,
        ..RigConfig::default()
    };
    configure(&mut cfg);
    Rig::start(cfg).expect("rig starts")
}

/// The firmware's config for a standalone rig on `serial`, plus `extra` TOML lines.
fn config(dir: &Path, serial: &str, socket: &Path, extra: &str) -> PathBuf {
    let p = dir.join("servo.toml");
    let text = format!(
        "[camera]\nbackend = \"sim\"\nsocket = {:?}\n[serial]\npath = {serial:?}\nhandshake_timeout_ms = 400\n{extra}",
        socket.display().to_string()
    );
    std::fs::write(&p, text).expect("write config");
    p
}

fn arm(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(TOOLS)
        .arg("arm")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("servo-tools starts");
    let mut input = child.stdin.take().expect("piped stdin");
    // A child that refuses its arguments exits without reading: a broken pipe is fine.
    let _ = input.write_all(stdin.as_bytes());
    drop(input);
    child.wait_with_output().expect("servo-tools runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn received(rig: &Rig) -> Vec<String> {
    rig.transcript().into_iter().map(|e| e.line).collect()
}

/// Exit 2 and exactly one stderr line containing every one of `names`; returns it.
fn one_line_exit_2(out: &Output, names: &[&str]) -> String {
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one stderr line: {lines:#?}");
    eprintln!("exit 2: {}", lines[0]);
    for n in names {
        assert!(lines[0].contains(n), "{:?} does not name {n:?}", lines[0]);
    }
    lines[0].to_string()
}

#[test]
fn probe_prints_the_settings_the_raw_replies_the_status_by_name_and_the_pose() {
    let rig = start_rig(|_| {});
    let dir = tempfile::tempdir().expect("temp dir");
    let serial = rig.serial_path().display().to_string();
    let cfg = config(dir.path(), &serial, rig.camera_path(), "");
    let out = arm(&["probe", "--config", cfg.to_str().expect("utf-8")], "");
    let stdout = text(&out.stdout);
    eprintln!("{stdout}");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    for want in [
        format!("port: {serial} baud=9600 data_bits=8 parity=even stop_bits=2 flow_control=none"),
        "stale input: none".into(),
        r#"ER reply: "0\r""#.into(),
        "ER status: 0 (no error)".into(),
        r#"WH reply: "+657.01,+0.00,+340.20,-30.00,+0.00,R,A,O\r""#.into(),
        "pose: X=657.01 Y=0.00 Z=340.20 A=-30.00 B=0.00 flags=R(right),A(above),O(open)".into(),
    ] {
        assert!(stdout.contains(&want), "missing {want:?} in:\n{stdout}");
    }
    assert_eq!(received(&rig), ["ER", "WH"], "nothing but ER and WH");
}

#[test]
fn probe_of_a_port_that_answers_nothing_or_garbage_is_one_line_and_exit_2() {
    let dir = tempfile::tempdir().expect("temp dir");
    // Probes a rig with `fault` set: one line naming `names`, exit 2, nothing after the ER.
    let probe_faulty = |fault: fn(&mut RigConfig), names: &[&str]| {
        let rig = start_rig(fault);
        let cfg = config(
            dir.path(),
            &rig.serial_path().display().to_string(),
            rig.camera_path(),
            "",
        );
        let out = arm(&["probe", "--config", cfg.to_str().expect("utf-8")], "");
        one_line_exit_2(&out, names);
        assert_eq!(received(&rig), ["ER"], "nothing after the ER");
    };
    probe_faulty(
        |c| c.controller.faults.ignore_er_after_command = Some(0),
        &["no reply to ER", "within 400 ms", "expected an error code"],
    );
    probe_faulty(
        |c| c.controller.faults.garbage_reply_at_command = Some(0),
        &[r##"received "#?\xfe*E\r""##, "expected an error code"],
    );
}

#[test]
fn probe_of_a_port_that_answers_without_a_line_end_names_the_bytes() {
    let (mut master, slave) = TTYPort::pair().expect("PTY pair");
    for fd in [master.as_raw_fd(), slave.as_raw_fd()] {
        nix::fcntl::fcntl(
            fd,
            nix::fcntl::FcntlArg::F_SETFD(nix::fcntl::FdFlag::FD_CLOEXEC),
        )
        .expect("FD_CLOEXEC");
    }
    let path = slave.name().expect("slave path");
    let dir = tempfile::tempdir().expect("temp dir");
    let cfg = config(dir.path(), &path, Path::new("/nonexistent.sock"), "");
    let child = Command::new(TOOLS)
        .args(["arm", "probe", "--config", cfg.to_str().expect("utf-8")])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("servo-tools starts");
    // The arm's side: read the ER, answer "0" and no CR.
    master
        .set_timeout(Duration::from_secs(10))
        .expect("timeout");
    let mut got = [0u8; 3];
    master.read_exact(&mut got).expect("the probe sends ER");
    assert_eq!(&got, b"ER\r");
    master.write_all(b"0").expect("answer");
    let out = child.wait_with_output().expect("servo-tools runs");
    one_line_exit_2(
        &out,
        &[
            r#"received "0" without a line end"#,
            "expected an error code",
        ],
    );
}

#[test]
fn jog_moves_the_joint_asked_by_the_step_asked_after_sp_and_refuses_a_step_out_of_the_window() {
    let rig = start_rig(|_| {});
    let dir = tempfile::tempdir().expect("temp dir");
    let cfg = config(
        dir.path(),
        &rig.serial_path().display().to_string(),
        rig.camera_path(),
        "",
    );
    let before = rig.joints();
    // A move declined at the prompt, one sent, then quit.
    let out = arm(
        &["jog", "--config", cfg.to_str().expect("utf-8")],
        "1 -\nn\n2 +\ny\nq\n",
    );
    let stdout = text(&out.stdout);
    eprintln!("{stdout}");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(
        stdout.contains("joint 2 +2.00°: MJ 0,2,0,0,0 — send? [y/N]"),
        "{stdout}"
    );
    assert_eq!(
        received(&rig),
        ["ER", "WH", "SP 2", "ER", "MJ 0,2,0,0,0", "ER", "WH", "WH"],
        "SP acknowledged before the only motion; the declined move not sent; WH at the end"
    );
    let after = rig.joints();
    let moved: Vec<f64> = (0..5).map(|j| after[j] - before[j]).collect();
    for (j, d) in moved.iter().enumerate() {
        let want = if j == 1 { 2.0 } else { 0.0 };
        assert!((d - want).abs() < 1e-6, "joint {} moved {d}", j + 1);
    }

    // Joint 1's window is [-1, 1.5]° (limits minus the 5° margin): +2° would leave it.
    let tight = start_rig(|_| {});
    let cfg = config(
        dir.path(),
        &tight.serial_path().display().to_string(),
        tight.camera_path(),
        "[control]\njoint_limits_deg = [[-6.0, 6.5], [-130.0, 130.0], [-10.0, 170.0], [-110.0, 110.0], [-180.0, 180.0]]\n",
    );
    let out = arm(
        &["jog", "--config", cfg.to_str().expect("utf-8")],
        "1 +\ny\nq\n",
    );
    let stdout = text(&out.stdout);
    eprintln!("{stdout}");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(
        stdout.contains(
            "refused by the guards: joint 1 +2.00° would leave the joint window [-1.00, 1.50]°"
        ),
        "{stdout}"
    );
    assert_eq!(
        received(&tight),
        ["ER", "WH", "SP 2", "ER", "WH"],
        "no motion sent"
    );
}

/// The start pose (issue 25 item 2): probe and jog compare `WH` with `serial.expected_wh`
/// (jog at its start and at its end), or print the line to write when it is not set yet.
#[test]
fn probe_and_jog_compare_wh_with_the_expected_start_pose() {
    let rig = start_rig(|_| {});
    let dir = tempfile::tempdir().expect("temp dir");
    let serial = rig.serial_path().display().to_string();
    let unset = config(dir.path(), &serial, rig.camera_path(), "");
    let out = arm(&["probe", "--config", unset.to_str().expect("utf-8")], "");
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(
        stdout.contains(
            "start pose: serial.expected_wh is not written; with the arm at \
             control.start_pose_deg, write it as: serial.expected_wh = [657.01, 0.00, 340.20]"
        ),
        "{stdout}"
    );
    // A real arm's file before anything was measured (the lab template's state): probe runs
    // and says what it assumes instead; servo itself refuses the file.
    let hw = dir.path().join("hardware.toml");
    std::fs::write(
        &hw,
        format!(
            "[camera]\nbackend = \"v4l\"\n[serial]\npath = {serial:?}\n[safety]\n\
             fault_latch = {:?}\n",
            dir.path().join("latch").display().to_string()
        ),
    )
    .expect("write config");
    let out = arm(&["probe", "--config", hw.to_str().expect("utf-8")], "");
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    for want in [
        "config: control.joint_limits_deg is not written yet: the guards use the program's",
        "config: control.start_pose_deg is not written yet",
        "config: serial.expected_wh is not written yet",
    ] {
        assert!(stdout.contains(want), "{want}: {stdout}");
    }
    // Written: a jog that leaves the arm 2° off says so at its end; one back says it is back.
    let cfg = config(
        dir.path(),
        &serial,
        rig.camera_path(),
        "expected_wh = [657.01, 0.0, 340.2]\n",
    );
    let cfg = cfg.to_str().expect("utf-8");
    let out = arm(&["jog", "--config", cfg], "2 +\ny\nq\n");
    let stdout = text(&out.stdout);
    eprintln!("{stdout}");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let verdicts: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("start pose: "))
        .collect();
    assert_eq!(verdicts.len(), 2, "at the start and at the end: {stdout}");
    assert!(
        verdicts[0].ends_with("the arm is at the start pose"),
        "{}",
        verdicts[0]
    );
    assert!(
        verdicts[1].contains("mm from serial.expected_wh = 657.01,0.00,340.20")
            && verdicts[1].contains("the arm is NOT at the start pose"),
        "{}",
        verdicts[1]
    );
    let out = arm(&["jog", "--config", cfg], "2 -\ny\nq\n");
    let stdout = text(&out.stdout);
    let last = stdout.lines().rfind(|l| l.starts_with("start pose: "));
    assert!(
        last.is_some_and(|l| l.ends_with("the arm is at the start pose")),
        "{stdout}"
    );
}

#[test]
fn jog_refuses_a_step_above_the_step_bound_or_a_speed_above_the_config_before_sending() {
    let rig = start_rig(|_| {});
    let dir = tempfile::tempdir().expect("temp dir");
    let cfg = config(
        dir.path(),
        &rig.serial_path().display().to_string(),
        rig.camera_path(),
        "[control]\nstep_bound_deg = [3.0, 3.0, 3.0, 3.0, 3.0]\n",
    );
    let c = cfg.to_str().expect("utf-8");
    let out = arm(&["jog", "--config", c, "--step", "5"], "q\n");
    one_line_exit_2(&out, &["--step 5", "control.step_bound_deg", "3°"]);
    let out = arm(&["jog", "--config", c, "--speed", "9"], "q\n");
    one_line_exit_2(&out, &["--speed 9", "control.speed (4)"]);
    assert!(received(&rig).is_empty(), "nothing sent");
}

#[test]
fn probe_of_a_port_that_babbles_stops_reading_and_prints_a_capped_line() {
    let (mut master, slave) = TTYPort::pair().expect("PTY pair");
    for fd in [master.as_raw_fd(), slave.as_raw_fd()] {
        nix::fcntl::fcntl(
            fd,
            nix::fcntl::FcntlArg::F_SETFD(nix::fcntl::FdFlag::FD_CLOEXEC),
        )
        .expect("FD_CLOEXEC");
    }
    let path = slave.name().expect("slave path");
    let dir = tempfile::tempdir().expect("temp dir");
    // A long handshake timeout: the probe must stop on the reply's length, not on time.
    let cfg = dir.path().join("babble.toml");
    std::fs::write(
        &cfg,
        format!(
            "[camera]\nbackend = \"sim\"\nsocket = \"/nonexistent.sock\"\n[serial]\npath = \
             {path:?}\nhandshake_timeout_ms = 60000\n"
        ),
    )
    .expect("write config");
    let child = Command::new(TOOLS)
        .args(["arm", "probe", "--config", cfg.to_str().expect("utf-8")])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("servo-tools starts");
    master
        .set_timeout(Duration::from_secs(10))
        .expect("timeout");
    let mut got = [0u8; 3];
    master.read_exact(&mut got).expect("the probe sends ER");
    assert_eq!(&got, b"ER\r");
    // The arm's side answers up to 1 MB without a line end: as much as the PTY takes.
    nix::fcntl::fcntl(
        master.as_raw_fd(),
        nix::fcntl::FcntlArg::F_SETFL(nix::fcntl::OFlag::O_NONBLOCK),
    )
    .expect("O_NONBLOCK");
    let chunk = [b'x'; 4096];
    let mut sent = 0;
    while sent < 1 << 20 {
        match master.write(&chunk) {
            Ok(n) => sent += n,
            Err(_) => break,
        }
    }
    assert!(sent > 1024, "the PTY took {sent} bytes");
    let out = child.wait_with_output().expect("servo-tools runs");
    let line = one_line_exit_2(
        &out,
        &[
            "bytes without a line end, more than any reply (1024), so reading stopped",
            &format!("\"{}\"…", "x".repeat(80)),
            "more of",
            "expected an error code",
        ],
    );
    assert!(line.len() < 600, "{} characters", line.len());
}

/// The `servo` binary next to `servo-tools` (`cargo test` builds both).
fn servo_binary() -> PathBuf {
    let servo = Path::new(TOOLS).with_file_name("servo");
    assert!(
        servo.exists(),
        "{} missing: cargo build --bin servo first",
        servo.display()
    );
    servo
}

/// `servo --config cfg` plus `args`, run to completion.
fn servo(cfg: &Path, args: &[&str]) -> Output {
    Command::new(servo_binary())
        .arg("--config")
        .arg(cfg)
        .args(args)
        .env_remove("NOTIFY_SOCKET")
        .output()
        .expect("servo runs")
}

/// A jog moved the arm (or may have, mid-move): servo refuses the next start, naming the latch
/// and what it holds, and sends nothing.
fn assert_start_refused(rig: &Rig, cfg: &Path, latch: &Path) {
    let before = received(rig).len();
    let out = servo(cfg, &["--max-frames", "3"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    for want in [
        latch.to_str().expect("utf-8"),
        "jog: the arm was moved by hand",
        "--clear-fault",
    ] {
        assert!(err.contains(want), "{want:?} not in: {err}");
    }
    assert_eq!(received(rig).len(), before, "servo sent nothing");
}

#[test]
fn a_jog_sets_the_fault_latch_and_servo_refuses_to_start_until_it_is_cleared() {
    let rig = start_rig(|_| {});
    let dir = tempfile::tempdir().expect("temp dir");
    let latch = dir.path().join("fault-latch");
    let cfg = config(
        dir.path(),
        &rig.serial_path().display().to_string(),
        rig.camera_path(),
        &format!(
            "[safety]\nfault_latch = {:?}\n",
            latch.display().to_string()
        ),
    );
    // Declined and read-only commands set nothing: no move went out.
    let out = arm(
        &["jog", "--config", cfg.to_str().expect("utf-8")],
        "2 +\nn\nwh\nq\n",
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(!latch.exists(), "no move, no latch");

    let out = arm(
        &["jog", "--config", cfg.to_str().expect("utf-8")],
        "2 +\ny\nq\n",
    );
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(
        stdout.contains(&format!("fault latch {}: set", latch.display())),
        "{stdout}"
    );
    assert!(received(&rig).contains(&"MJ 0,2,0,0,0".to_string()));
    assert_start_refused(&rig, &cfg, &latch);

    let out = servo(&cfg, &["--clear-fault"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(!latch.exists(), "cleared");
    // Cleared: the start goes through (three frames, a clean stop, the latch removed again).
    let before = received(&rig).len();
    let out = servo(&cfg, &["--max-frames", "3"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(received(&rig).len() > before, "servo talked to the arm");
    assert!(!latch.exists());
}

#[test]
fn a_jog_that_fails_mid_move_leaves_the_fault_latch_set() {
    // The ER after the jog's MJ (command 5: ER, WH, SP 2, ER, MJ, ER) is never answered: the
    // arm moved, the jog cannot know where it stopped.
    let rig = start_rig(|c| c.controller.faults.ignore_er_after_command = Some(5));
    let dir = tempfile::tempdir().expect("temp dir");
    let latch = dir.path().join("fault-latch");
    let cfg = config(
        dir.path(),
        &rig.serial_path().display().to_string(),
        rig.camera_path(),
        &format!(
            "[safety]\nfault_latch = {:?}\n",
            latch.display().to_string()
        ),
    );
    let out = arm(
        &["jog", "--config", cfg.to_str().expect("utf-8")],
        "2 +\ny\nq\n",
    );
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    assert_eq!(
        received(&rig),
        ["ER", "WH", "SP 2", "ER", "MJ 0,2,0,0,0", "ER"]
    );
    let held = std::fs::read_to_string(&latch).expect("the latch is set");
    assert!(held.starts_with("jog: the arm was moved by hand"), "{held}");
    assert_start_refused(&rig, &cfg, &latch);
}

/// Issue 23 item 3: `floor` teaches the table's height where the jog brought the gripper
/// (WH's Z minus the gripper's reach below the tool point) and writes `control.floor_mm`
/// into the config, keeping the rest of the file; with a floor above, a step down is refused.
#[test]
fn jog_floor_teaches_the_table_height_and_writes_it_and_the_guard_refuses_a_step_below() {
    use servo_hal::arm_geometry::GripperGeometry;
    let start = [0.0, 80.0, 90.0, 0.0, 0.0];
    let rig = start_rig(|c| c.controller.start_pose = start);
    let dir = tempfile::tempdir().expect("temp dir");
    let cfg = config(
        dir.path(),
        &rig.serial_path().display().to_string(),
        rig.camera_path(),
        "[control]\n# the installation's start pose\nstart_pose_deg = [0.0, 80.0, 90.0, 0.0, 0.0]\n",
    );
    let out = arm(
        &["jog", "--config", cfg.to_str().expect("utf-8")],
        "2 +\ny\n2 +\ny\n2 +\ny\nfloor\ny\nq\n",
    );
    let stdout = text(&out.stdout);
    eprintln!("{stdout}");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(stdout.contains("control.floor_mm = "), "{stdout}");
    let written = std::fs::read_to_string(&cfg).expect("config");
    assert!(
        written.contains("# the installation's start pose"),
        "{written}"
    );
    let loaded = servo::config::load(&cfg).expect("the written config loads");
    let taught = f64::from(loaded.control.floor_mm.expect("floor_mm written"));
    let want = GripperGeometry::DEFAULT.lowest_z(&[0.0, 86.0, 90.0, 0.0, 0.0]);
    assert!((taught - want).abs() < 0.1, "taught {taught}, want {want}");

    // The floor just below the gripper at the start: a shoulder step forward (down) is
    // refused by name, nothing sent.
    let low = GripperGeometry::DEFAULT.lowest_z(&start);
    let high = start_rig(|c| c.controller.start_pose = start);
    let cfg = config(
        dir.path(),
        &high.serial_path().display().to_string(),
        high.camera_path(),
        &format!(
            "[control]\nstart_pose_deg = [0.0, 80.0, 90.0, 0.0, 0.0]\nfloor_mm = {:.1}\nfloor_margin_mm = 1.0\n",
            low - 2.0
        ),
    );
    let out = arm(
        &["jog", "--config", cfg.to_str().expect("utf-8")],
        "2 +\ny\nq\n",
    );
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(stdout.contains("below the floor"), "{stdout}");
    assert_eq!(
        received(&high),
        ["ER", "WH", "SP 2", "ER", "WH"],
        "no motion sent (the last WH: jog's end, against the start pose)"
    );
}
