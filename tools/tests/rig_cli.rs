//! `servo-tools rig` end to end: the real binary, its two announced paths, a serial client
//! (serialport, 8E2 at 9600) and a camera client on them, then SIGTERM: exit 0 and the socket
//! gone. Waits are bounded reads (serial timeout, frame timeout), never sleeps.

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use servo_hal::camera_link::CameraLinkClient;
use servo_hal::link::FrameSource;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

struct Running {
    child: Child,
    serial: String,
    camera: PathBuf,
    /// The rest of standard output.
    out: std::io::Lines<BufReader<std::process::ChildStdout>>,
}

fn spawn(args: &[&str]) -> Running {
    let mut child = Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .arg("rig")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("servo-tools starts");
    let stdout = child.stdout.take().expect("piped stdout");
    let mut lines = BufReader::new(stdout).lines();
    // The rig prints both lines right after starting; if it died instead, stdout closes and
    // `next` returns None (no hang).
    let first = lines.next().and_then(Result::ok).unwrap_or_default();
    let second = lines.next().and_then(Result::ok).unwrap_or_default();
    let serial = first
        .strip_prefix("serial: ")
        .unwrap_or_else(|| panic!("first line {first:?}"))
        .to_string();
    let camera = PathBuf::from(
        second
            .strip_prefix("camera: ")
            .unwrap_or_else(|| panic!("second line {second:?}")),
    );
    Running {
        child,
        serial,
        camera,
        out: lines,
    }
}

/// A real client at the controller's settings (8E2 at 9600).
fn open_port(serial: &str) -> serialport::TTYPort {
    serialport::new(serial, 9600)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::Even)
        .stop_bits(serialport::StopBits::Two)
        .timeout(Duration::from_secs(5))
        .open_native()
        .expect("PTY opens as 8E2")
}

/// Writes `command` and reads one reply up to its CR (at most `max` bytes).
fn ask(port: &mut serialport::TTYPort, command: &[u8], max: usize) -> Vec<u8> {
    port.write_all(command).expect("write");
    let mut reply = Vec::new();
    let mut byte = [0u8; 1];
    while !reply.ends_with(b"\r") && reply.len() < max {
        match port.read(&mut byte) {
            Ok(1) => reply.push(byte[0]),
            other => panic!("reading the reply: {other:?} after {reply:?}"),
        }
    }
    reply
}

fn terminate(r: Running) -> (Option<i32>, String) {
    let (code, err, _) = terminate_reading(r);
    (code, err)
}

/// SIGTERM, then the exit code, standard error and the rest of standard output.
fn terminate_reading(mut r: Running) -> (Option<i32>, String, Vec<String>) {
    let pid = Pid::from_raw(i32::try_from(r.child.id()).expect("pid fits"));
    kill(pid, Signal::SIGTERM).expect("SIGTERM sent");
    // Read to the end: stdout closes when the rig exits.
    let rest: Vec<String> = r.out.by_ref().map_while(Result::ok).collect();
    let status = r.child.wait().expect("child waited for");
    let mut err = String::new();
    if let Some(mut e) = r.child.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    (status.code(), err, rest)
}

#[test]
fn a_move_into_the_raised_table_answers_er_1_and_the_rig_prints_the_contact() {
    let dir = std::env::temp_dir().join(format!("servo-rig-cli-contact-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let cfg = dir.join("rig.toml");
    // The table 20 mm under the gripper's lowest corner at the start pose.
    std::fs::write(&cfg, "[scene]\ncontacts = true\ntable_z_mm = 300.0\n").expect("config");
    let r = spawn(&["--config", cfg.to_str().expect("utf-8 path")]);
    let mut port = open_port(&r.serial);
    assert_eq!(ask(&mut port, b"SP 30\rMJ 0,10,0,0,0\rER\r", 16), b"1\r");
    assert_eq!(ask(&mut port, b"RS\rER\r", 16), b"0\r");
    drop(port);
    let (code, err, rest) = terminate_reading(r);
    assert_eq!(code, Some(0), "stderr: {err}");
    assert_eq!(rest.len(), 1, "{rest:?}");
    assert!(rest[0].starts_with("contact: table ("), "{rest:?}");
    assert!(rest[0].contains("command 1"), "{rest:?}");
    assert!(
        err.contains("contacts: 1 (table 1, cube 0)"),
        "stderr: {err}"
    );
}

#[test]
fn rig_announces_serves_both_links_and_stops_cleanly_on_sigterm() {
    let r = spawn(&[]);
    assert!(r.serial.starts_with("/dev/pts/"), "{}", r.serial);
    assert!(r.camera.exists(), "{} exists", r.camera.display());

    // Serial: a real client at the controller's settings. The default clock is realtime, so
    // the move finishes and ER is answered with nobody pulling frames.
    let mut port = open_port(&r.serial);
    let reply = ask(&mut port, b"SP 30\rMJ 1,0,0,0,0\rER\r", 16);
    assert_eq!(reply, b"0\r");

    // Camera: two frames, numbered and timed by the frame period.
    let mut cam = CameraLinkClient::connect(&r.camera).expect("camera connects");
    let a = cam
        .next_frame(5_000_000)
        .map(|f| (f.seq, f.t_us, f.data.len()));
    let b = cam
        .next_frame(5_000_000)
        .map(|f| (f.seq, f.t_us, f.data.len()));
    let (a, b) = (a.expect("frame"), b.expect("frame"));
    assert_eq!(a.2, 640 * 480 * 2);
    assert!(b.0 > a.0 && b.1 > a.1);
    drop(cam);
    drop(port);

    let camera = r.camera.clone();
    let (code, err) = terminate(r);
    assert_eq!(code, Some(0), "stderr: {err}");
    assert!(!camera.exists(), "socket removed");
    assert!(
        !camera.parent().is_some_and(|d| d.exists()),
        "directory removed"
    );
}

#[test]
fn rig_with_a_lockstep_config_file_serves_frame_one_first() {
    let dir = std::env::temp_dir().join(format!("servo-rig-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let cfg = dir.join("rig.toml");
    std::fs::write(&cfg, "clock = \"lockstep\"\nframe_rate = 25.0\n").expect("config written");
    let r = spawn(&["--config", cfg.to_str().expect("utf-8 path")]);
    let mut cam = CameraLinkClient::connect(&r.camera).expect("camera connects");
    let f = cam.next_frame(5_000_000).map(|f| (f.seq, f.t_us));
    assert_eq!(f.expect("frame"), (1, 40_000));
    drop(cam);
    let (code, err) = terminate(r);
    assert_eq!(code, Some(0), "stderr: {err}");
}

#[test]
fn a_bad_config_exits_2_naming_the_key() {
    let dir = std::env::temp_dir().join(format!("servo-rig-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "[render]\nnoise = 200\n").expect("config written");
    let out = Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .args(["rig", "--config"])
        .arg(&cfg)
        .output()
        .expect("servo-tools runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("render.noise") && err.contains("bad.toml"),
        "{err}"
    );
    assert!(out.stdout.is_empty());

    std::fs::write(&cfg, "[render]\nnoize = 1\n").expect("config written");
    let out = Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .args(["rig", "--config"])
        .arg(&cfg)
        .output()
        .expect("servo-tools runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("noize"));
}

/// `--write-config FILE` (issue 25 item 13): a ready `servo` config for this start's paths,
/// on disk before the two path lines (still the first two), which servo's loader takes and
/// whose measured values are the rig arm's own (its WH at the start pose is `expected_wh`).
#[test]
fn rig_writes_a_ready_servo_config_for_the_paths_of_this_start() {
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("servo.toml");
    let r = spawn(&["--write-config", file.to_str().expect("utf-8 path")]);
    let cfg = servo::config::load(&file).expect("servo loads it");
    assert_eq!(cfg.camera.backend, servo::config::CameraBackend::Sim);
    assert_eq!(cfg.camera.socket.as_deref(), Some(r.camera.as_path()));
    assert_eq!(cfg.serial.path.as_deref(), Some(r.serial.as_str()));
    assert_eq!(cfg.control.start_pose_deg, [0.0, 30.0, 90.0, 0.0, 0.0]);
    assert!(cfg.control.joint_limits_deg.is_some());
    // What the rig's controller answers to WH is the written expected_wh.
    let mut port = open_port(&r.serial);
    let reply = ask(&mut port, b"WH\r", 80);
    let wh = servo_hal::reply::parse_wh(&reply[..reply.len() - 1]).expect("a WH reply");
    let pose = servo::config::StartPose::of(&cfg, &wh.values).expect("3 numbers");
    assert!(
        pose.miss_mm().expect("expected_wh written") < 0.01,
        "{pose:?}"
    );
    drop(port);
    let (code, err) = terminate(r);
    assert_eq!(code, Some(0), "stderr: {err}");
}
