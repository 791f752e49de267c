//! Start-up safety on the real binary and the built-in rig (DESIGN.md §4): invariant 7 (no
//! motion, the start move included, before the configured speed was sent and acknowledged)
//! and invariant 8 (the fault latch keeps a run that faulted or was killed from being followed
//! by a start into motion until an operator clears it; an error the arm reports at start is
//! never reset unattended).
#![forbid(unsafe_code)]

use std::fs;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;

const SERVO: &str = env!("CARGO_BIN_EXE_servo");

struct Dir {
    dir: tempfile::TempDir,
}

impl Dir {
    fn new() -> Dir {
        Dir {
            dir: tempfile::tempdir().expect("temp dir"),
        }
    }
    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
    fn latch(&self) -> PathBuf {
        self.path("fault-latch")
    }
    /// `servo --config CONFIG --fast --transcript TRANSCRIPT`, CONFIG = the latch + `extra`.
    fn run(&self, name: &str, extra: &str, transcript: &Path) -> Output {
        let cfg = self.config(name, extra);
        servo(&["--config", s(&cfg), "--fast", "--transcript", s(transcript)])
    }
    /// A built-in rig config with the latch, plus `extra` TOML.
    fn config(&self, name: &str, extra: &str) -> PathBuf {
        let p = self.path(name);
        let text = format!(
            "[safety]\nfault_latch = {:?}\n{extra}",
            self.latch().to_str().expect("utf-8 path")
        );
        fs::write(&p, text).expect("write config");
        p
    }
}

fn servo(args: &[&str]) -> Output {
    Command::new(SERVO)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("run servo: {e}"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn latch_content(d: &Dir) -> Option<String> {
    fs::read_to_string(d.latch()).ok()
}

/// A start refused by the latch: exit 2, the message names the file and the way out, and
/// nothing reached the arm (the transcript file was never even opened).
fn assert_refused(d: &Dir, cfg: &Path, holding: &str) {
    let transcript = d.path("refused-transcript.txt");
    let out = servo(&["--config", s(cfg), "--fast", "--transcript", s(&transcript)]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(
        err.contains(s(&d.latch())) && err.contains("--clear-fault") && err.contains(holding),
        "stderr: {err}"
    );
    assert!(!transcript.exists(), "nothing may be sent: {err}");
}

#[test]
fn a_clean_run_leaves_no_latch_and_a_faulted_one_refuses_the_next_start_until_cleared() {
    let d = Dir::new();
    let clean = d.config("clean.toml", "");
    let out = servo(&["--config", s(&clean), "--fast"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_eq!(latch_content(&d), None, "a converged run removes the latch");

    // ER answers 1 (a hardware alarm) from command 5 on: Fault arm_error, exit 1.
    let faulty = d.config(
        "faulty.toml",
        "[sim.rig.controller.faults]\ner_error_code_at_command = [5, 1]\n",
    );
    let out = servo(&["--config", s(&faulty), "--fast"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("reason=arm_error"));
    let held = latch_content(&d).expect("the fault is latched");
    assert!(held.starts_with("fault: reason arm_error"), "{held}");

    // Even a start with a good config is refused now, and sends nothing.
    assert_refused(&d, &clean, "fault: reason arm_error");

    let out = servo(&["--config", s(&clean), "--clear-fault"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("cleared by the operator") && err.contains("fault: reason arm_error"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "--clear-fault runs nothing");
    assert_eq!(latch_content(&d), None);
    let out = servo(&["--config", s(&clean), "--fast"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
}

#[test]
fn a_killed_run_leaves_the_latch_set() {
    let d = Dir::new();
    let cfg = d.config("paced.toml", "");
    // Paced at the simulated 30 Hz: the run takes seconds, time to kill it mid-way.
    let mut child = Command::new(SERVO)
        .args(["--config", s(&cfg)])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn servo");
    let stdout = child.stdout.take().expect("stdout");
    // Sync point: the first iteration line (the latch is set before the first byte).
    let first = BufReader::new(stdout)
        .lines()
        .map_while(Result::ok)
        .find(|l| l.starts_with("iteration 1:"));
    assert!(first.is_some(), "servo printed no iteration");
    let pid = child.id();
    kill(Pid::from_raw(pid as i32), Signal::SIGKILL).expect("kill servo");
    let status = child.wait().expect("wait");
    assert!(!status.success());
    let held = latch_content(&d).expect("the killed run's latch stays");
    assert!(held.starts_with(&format!("running: pid {pid} ")), "{held}");
    assert_refused(&d, &cfg, "running: pid");
}

#[test]
fn an_error_at_start_is_not_reset_unattended() {
    let d = Dir::new();
    // The controller reports error mode II from the very first command (index 0, the ER).
    let transcript = d.path("t.txt");
    let out = d.run(
        "error.toml",
        "[sim.rig.controller.faults]\ner_error_code_at_command = [0, 2]\n",
        &transcript,
    );
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("answers ER with 2 at start (error mode II")
            && err.contains("nothing was moved")
            && err.contains("serial.reset_on_start = false"),
        "{err}"
    );
    assert_eq!(fs::read_to_string(&transcript).unwrap_or_default(), "ER\n");
    assert_eq!(latch_content(&d), None, "nothing moved: the latch is clear");

    // With the reset allowed, RS clears it and the run goes on.
    let out = d.run(
        "reset.toml",
        "[serial]\nreset_on_start = true\n[sim.rig.controller.faults]\ner_error_code_at_command = [0, 2]\n",
        &transcript,
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let lines = fs::read_to_string(&transcript).unwrap_or_default();
    let first: Vec<&str> = lines.lines().take(3).collect();
    assert_eq!(first, ["ER", "RS", "ER"]);
}

#[test]
fn the_start_move_goes_out_after_the_speed_and_waits_for_its_reply_in_frame_time() {
    let d = Dir::new();
    // The arm is powered on elsewhere; position 1 holds the thesis start pose (taught earlier).
    let transcript = d.path("t.txt");
    let out = d.run(
        "mo.toml",
        "[serial]\nstart_position = 1\n\
         [sim.rig.controller]\nstart_pose = [0.0, 45.0, 75.0, 0.0, 0.0]\n\
         [sim.rig.controller.taught]\nnumber = 1\njoints = [0.0, 30.0, 90.0, 0.0, 0.0]\n",
        &transcript,
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("result: converged"));
    let lines = fs::read_to_string(&transcript).unwrap_or_default();
    let first: Vec<&str> = lines.lines().take(7).collect();
    // ER (state), SP + ER (speed acknowledged), MO 1 + ER (the start move), then the core's
    // own start handshake and its moves.
    assert_eq!(first, ["ER", "SP 4", "ER", "MO 1", "ER", "SP 4", "ER"]);
    let mo = lines
        .lines()
        .position(|l| l.starts_with("MO "))
        .unwrap_or(0);
    let sp = lines
        .lines()
        .position(|l| l.starts_with("SP "))
        .unwrap_or(usize::MAX);
    assert!(sp < mo, "SP before MO: {lines}");
}

#[test]
fn the_start_pose_is_checked_with_wh_before_the_first_move() {
    let d = Dir::new();
    let transcript = d.path("t.txt");
    let run = |name: &str, extra: &str| d.run(name, extra, &transcript);
    // The rig answers WH with +657.01,+0.00,+340.20,… at the thesis start pose.
    let out = run("ok.toml", "[serial]\nexpected_wh = [657.0, 0.0, 340.0]\n");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let lines = fs::read_to_string(&transcript).unwrap_or_default();
    assert_eq!(
        lines.lines().take(3).collect::<Vec<_>>(),
        ["ER", "WH", "SP 4"]
    );

    let out = run("far.toml", "[serial]\nexpected_wh = [600.0, 0.0, 340.0]\n");
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("WH answers X,Y,Z = 657.01,0.00,340.20 mm")
            && err.contains("600.00,0.00,340.00")
            && err.contains("nothing was moved"),
        "{err}"
    );
    assert_eq!(
        fs::read_to_string(&transcript).unwrap_or_default(),
        "ER\nWH\n"
    );

    // The controller answers WH with garbage: named, exit 2, nothing moved.
    let out = run(
        "garbage.toml",
        "[serial]\nexpected_wh = [657.0, 0.0, 340.0]\n[sim.rig.controller.faults]\ngarbage_reply_at_command = 1\n",
    );
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("reply to WH not understood: \"#?\\xfe*E\""),
        "{err}"
    );
    assert_eq!(
        fs::read_to_string(&transcript).unwrap_or_default(),
        "ER\nWH\n"
    );
}

#[test]
fn a_controller_without_its_origin_refuses_the_first_move_unless_nt_is_sent_at_start() {
    let d = Dir::new();
    let transcript = d.path("t.txt");
    let run = |name: &str, extra: &str| d.run(name, extra, &transcript);
    let no_origin = "[sim.rig.controller]\norigin_set_at_power_on = false\n\
                     [sim.rig.controller.taught]\nnumber = 1\njoints = [0.0, 30.0, 90.0, 0.0, 0.0]\n";
    // Without the setting: the first move is refused (ER 2), a safe fault named by its code.
    let out = run("plain.toml", no_origin);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        text(&out.stdout).contains("reason=arm_error"),
        "{}",
        text(&out.stdout)
    );
    assert!(err.contains("answers ER with 2 (error mode II"), "{err}");
    let lines = fs::read_to_string(&transcript).unwrap_or_default();
    let lines: Vec<&str> = lines.lines().collect();
    assert_eq!(
        lines.len(),
        5,
        "ER, SP + ER, one refused MJ + ER, nothing after: {lines:?}"
    );
    assert!(lines[3].starts_with("MJ "), "{lines:?}");
    fs::remove_file(d.latch()).expect("the fault was latched");

    // With it: NT, then the start move, then the run converges.
    let out = run(
        "origin.toml",
        &format!("[serial]\norigin_on_start = true\nstart_position = 1\n{no_origin}"),
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let lines = fs::read_to_string(&transcript).unwrap_or_default();
    let first: Vec<&str> = lines.lines().take(7).collect();
    assert_eq!(first, ["ER", "SP 4", "ER", "NT", "ER", "MO 1", "ER"]);
}

/// A controller that answers the first ER with garbage, or not at all: one line naming what
/// came (escaped) and what was expected, exit 2, nothing sent but that ER, and no fault
/// latched (nothing moved).
#[test]
fn a_start_er_answered_with_garbage_or_not_at_all_is_refused_naming_it() {
    let d = Dir::new();
    let transcript = d.path("t.txt");
    let out = d.run(
        "garbage.toml",
        "[sim.rig.controller.faults]\ngarbage_reply_at_command = 0\n",
        &transcript,
    );
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("reply not understood: \"#?\\xfe*E\"")
            && err.contains("expected one ER code per request")
            && err.contains("nothing was moved"),
        "{err}"
    );
    assert_eq!(fs::read_to_string(&transcript).unwrap_or_default(), "ER\n");
    assert_eq!(latch_content(&d), None, "nothing moved: no fault latched");

    let out = d.run(
        "silent.toml",
        "[serial]\nhandshake_timeout_ms = 300\n[sim.rig.controller.faults]\nignore_er_after_command = 0\n",
        &transcript,
    );
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no reply to ER")
            && err.contains("within 300 ms")
            && err.contains("expected an error code (decimal digits, 0 = no error) ending in CR"),
        "{err}"
    );
    assert_eq!(fs::read_to_string(&transcript).unwrap_or_default(), "ER\n");
    assert_eq!(latch_content(&d), None);
}
