//! `servo --dry-run` and `servo --step` on the real binary against the rig started
//! in-process (lockstep clock, camera backend `sim`): what reached the arm is read from the
//! rig's own transcript. Every command the binary sends before it exits is answered and
//! waited for (the handshake's ER and WH, the controller's batches up to the last reply), so
//! when it has exited the rig has received everything it sent.
//! Never sleeps to synchronise: the child is run to completion with its stdin given up front
//! (one test pauses at the prompt as an operator would: the pause is its stimulus).
#![forbid(unsafe_code)]

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

use servo_hal::sim::config::{ClockMode, RigConfig};
use servo_hal::sim::rig::Rig;

const SERVO: &str = env!("CARGO_BIN_EXE_servo");

fn start_rig() -> Rig {
    Rig::start(RigConfig {
        clock: ClockMode::Lockstep,
        ..RigConfig::default()
    })
    .expect("rig starts")
}

fn config(dir: &Path, rig: &Rig, extra: &str) -> std::path::PathBuf {
    let p = dir.join("servo.toml");
    let text = format!(
        "[camera]\nbackend = \"sim\"\nsocket = {:?}\n[serial]\npath = {:?}\n{extra}",
        rig.camera_path().display().to_string(),
        rig.serial_path().display().to_string()
    );
    std::fs::write(&p, text).expect("write config");
    p
}

/// servo with every standard stream piped.
fn spawn(args: &[&str]) -> std::process::Child {
    Command::new(SERVO)
        .args(args)
        .env_remove("NOTIFY_SOCKET")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn servo")
}

fn servo(args: &[&str], stdin: &str) -> Output {
    let mut child = spawn(args);
    let mut input = child.stdin.take().expect("piped stdin");
    // A run that ends before reading it all closes the pipe: fine.
    let _ = input.write_all(stdin.as_bytes());
    drop(input);
    child.wait_with_output().expect("servo runs")
}

fn received(rig: &Rig) -> Vec<String> {
    rig.transcript().into_iter().map(|e| e.line).collect()
}

/// Invariant 6 holds with the prompt too: the `loop:` line (stderr) counts no allocation.
fn assert_no_loop_allocations(out: &Output) {
    let err = String::from_utf8_lossy(&out.stderr);
    let line = err
        .lines()
        .find(|l| l.starts_with("loop: "))
        .unwrap_or_else(|| panic!("no loop: line on stderr: {err}"));
    assert!(line.contains(" allocations=0 "), "{line}");
}

fn is_motion(line: &str) -> bool {
    servo_hal::command::Command::parse(line.as_bytes()).is_ok_and(|c| c.is_motion())
}

#[test]
fn dry_run_sends_only_er_and_wh_and_prints_the_first_motion_it_would_send() {
    let rig = start_rig();
    let dir = tempfile::tempdir().expect("temp dir");
    let cfg = config(dir.path(), &rig, "expected_wh = [657.01, 0.0, 340.2]\n");
    let out = servo(&["--config", cfg.to_str().expect("utf-8"), "--dry-run"], "");
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.status.code(), Some(0));
    // Start-up's ER and WH, then the controller's start batch without its SP: a bare ER.
    assert_eq!(received(&rig), ["ER", "WH", "ER"]);
    assert!(
        stdout.contains(r#"would send: "SP 4\rER\r" (the controller's start batch"#),
        "{stdout}"
    );
    let would: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("would send: \"MJ "))
        .collect();
    assert_eq!(would.len(), 1, "{stdout}");
    assert!(
        would[0].ends_with(r#"\rER\r" (dry run: not sent)"#),
        "{}",
        would[0]
    );
    assert!(
        stdout.contains("decision: iteration 1: plane"),
        "the decision behind it: {stdout}"
    );
    assert!(
        stdout.contains("result: stopped reason=dry_run iterations=0"),
        "{stdout}"
    );
    assert!(
        !stdout.contains("\niteration "),
        "no move was made: {stdout}"
    );
    assert_no_loop_allocations(&out);
}

#[test]
fn step_sends_one_motion_batch_per_enter_and_nothing_after_q() {
    for k in [0usize, 2] {
        let rig = start_rig();
        let dir = tempfile::tempdir().expect("temp dir");
        let cfg = config(dir.path(), &rig, "");
        let stdin = format!("{}q\n", "\n".repeat(k));
        let out = servo(
            &["--config", cfg.to_str().expect("utf-8"), "--step"],
            &stdin,
        );
        let stdout = String::from_utf8_lossy(&out.stdout);
        eprintln!("{stdout}");
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let lines = received(&rig);
        let motions: Vec<usize> = (0..lines.len()).filter(|&i| is_motion(&lines[i])).collect();
        assert_eq!(motions.len(), k, "{k} Enter(s): {lines:?}");
        // Invariant 7: SP before the first motion; each motion followed by its ER.
        let sp = lines.iter().position(|l| l.starts_with("SP "));
        assert!(
            sp.is_some_and(|sp| motions.iter().all(|&m| m > sp)),
            "{lines:?}"
        );
        assert!(motions
            .iter()
            .all(|&m| lines.get(m + 1).map(String::as_str) == Some("ER")));
        assert_eq!(
            stdout.matches("step: \"MJ ").count(),
            k + 1,
            "every motion shown first, the last one held: {stdout}"
        );
        assert!(stdout.contains("step: stopped by the operator"), "{stdout}");
        assert_no_loop_allocations(&out);
        assert!(
            stdout.contains(&format!("result: stopped reason=operator iterations={k} ")),
            "{stdout}"
        );
    }
}

/// `--step` says each decision once: the `decision:` line before the prompt, never again as
/// an iteration line after the move was sent.
#[test]
fn step_prints_each_decision_once() {
    let rig = start_rig();
    let dir = tempfile::tempdir().expect("temp dir");
    let cfg = config(dir.path(), &rig, "");
    let out = servo(
        &["--config", cfg.to_str().expect("utf-8"), "--step"],
        "\n\nq\n",
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    for n in 1..=3 {
        let said = stdout
            .lines()
            .filter(|l| l.contains(&format!("iteration {n}: ")))
            .count();
        assert_eq!(said, 1, "iteration {n} said {said} times: {stdout}");
    }
    assert!(
        !stdout.lines().any(|l| l.starts_with("iteration ")),
        "{stdout}"
    );
}

/// The operator's pause before Enter is not the loop's latency: a 1.5 s pause at the prompt
/// and the `loop:` line's largest capture-to-write latency stays below it. (The sleep is the
/// stimulus, an operator thinking, not a synchronisation: the prompt line is the sync point.)
#[test]
fn the_operators_pause_in_step_is_not_counted_as_latency() {
    use std::io::{BufRead, BufReader};
    let rig = start_rig();
    let dir = tempfile::tempdir().expect("temp dir");
    let cfg = config(dir.path(), &rig, "");
    let mut child = spawn(&["--config", cfg.to_str().expect("utf-8"), "--step"]);
    let mut input = child.stdin.take().expect("piped stdin");
    let mut lines = BufReader::new(child.stdout.take().expect("piped stdout")).lines();
    let mut prompts = 0;
    let mut stdout = String::new();
    for line in lines.by_ref() {
        let line = line.expect("stdout line");
        stdout.push_str(&line);
        stdout.push('\n');
        if line.starts_with("step: \"MJ ") {
            prompts += 1;
            if prompts == 1 {
                std::thread::sleep(std::time::Duration::from_millis(1500));
                input.write_all(b"\n").expect("Enter");
            } else {
                input.write_all(b"q\n").expect("q");
                break;
            }
        }
    }
    drop(input);
    stdout.extend(lines.map_while(Result::ok).map(|l| l + "\n"));
    let out = child.wait_with_output().expect("servo runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stdout}{stderr}");
    let loop_line = stderr
        .lines()
        .find(|l| l.starts_with("loop: "))
        .unwrap_or_else(|| panic!("no loop: line: {stderr}"));
    let max_us: f64 = loop_line
        .split_whitespace()
        .find_map(|f| f.strip_prefix("latency_max_us="))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no latency_max_us: {loop_line}"));
    assert!(max_us < 1_500_000.0, "the pause was counted: {loop_line}");
    assert!(loop_line.contains(" frames_dropped=0"), "{loop_line}");
}
