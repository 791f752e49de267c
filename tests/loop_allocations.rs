//! The zero-allocation proof of DESIGN.md §4 invariant 6: the real `servo` binary runs its
//! per-frame loop on the built-in rig for 1200 frames while servoing the whole time, and its
//! counting global allocator reports zero heap allocations on the loop thread.
//!
//! The run is made to keep moving: the cube at the thesis's second position
//! (500, 0, −126) with `control.tolerance_px` far below what the rig's pixels can reach, so
//! the controller never converges and keeps sending `MJ` + `ER` and reading ER replies until
//! `--max-frames` stops it. The transcript and the telemetry show that the measured frames
//! did include serial writes and replies, up to the end of the run.
//!
//! Never: trusts the allocation count of a run that did not move the arm.
#![forbid(unsafe_code)]
mod feed_client;

use std::fs;
use std::process::Command;

const SERVO: &str = env!("CARGO_BIN_EXE_servo");
const FRAMES: u64 = 1200;
/// Frames of the console run: the out-of-reach run, with the evidence bounds at their widest,
/// ends `marker_implausible` on frame 704 (pinned at the elbow's limit, the effector goes the
/// wrong way; tests/hil_faults.rs).
const CONSOLE_FRAMES: u64 = 600;

/// `loop: frames=N allocations=A dropped_records=D` → (N, A, D).
fn loop_line(stderr: &str) -> (u64, u64, u64) {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("loop: "))
        .unwrap_or_else(|| panic!("no `loop:` line in stderr:\n{stderr}"));
    let field = |name: &str| -> u64 {
        line.split_whitespace()
            .find_map(|w| w.strip_prefix(name))
            .and_then(|v| v.strip_prefix('='))
            .unwrap_or_else(|| panic!("no {name}= in {line:?}"))
            .parse()
            .unwrap_or_else(|e| panic!("{name} in {line:?}: {e}"))
    };
    (
        field("frames"),
        field("allocations"),
        field("dropped_records"),
    )
}

#[test]
fn servoing_loop_makes_no_heap_allocation_over_1200_frames() {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = dir.path().join("never-converge.toml");
    fs::write(
        &config,
        "# Never within tolerance: the loop keeps looking and moving for every frame. No\n\
         # finish stage: its solved moves round to nothing (0.1 deg) near 0.2 px and the\n\
         # loop would stop moving; the policy's moves keep dithering by 0.1 deg.\n\
         [control]\n\
         tolerance_px = 0.01\n\
         fine_radius_px = 0.0\n\
         max_iterations = 100000\n",
    )
    .expect("write config");
    let transcript = dir.path().join("transcript.txt");
    let telemetry = dir.path().join("telemetry.jsonl");
    let frames = FRAMES.to_string();
    let out = Command::new(SERVO)
        .args([
            "--config",
            config.to_str().expect("utf-8 path"),
            "--cube",
            "500,0,-126",
            "--fast",
            "--max-frames",
            &frames,
            "--transcript",
            transcript.to_str().expect("utf-8 path"),
            "--telemetry",
            telemetry.to_str().expect("utf-8 path"),
        ])
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .output()
        .expect("spawn servo");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "stderr:\n{stderr}\nstdout tail:\n{}",
        tail(&stdout)
    );
    // It ran to --max-frames: it neither converged nor faulted on the way.
    let result = result_line(&stdout);
    assert!(
        result.starts_with("result: stopped reason=max_frames "),
        "{result}"
    );

    let (n, allocations, dropped) = loop_line(&stderr);
    assert!(n >= 1000, "loop ran {n} frames, need at least 1000");
    assert_eq!(n, FRAMES, "loop ran to --max-frames");
    assert_eq!(
        allocations, 0,
        "heap allocations on the loop thread over {n} frames"
    );
    assert_eq!(dropped, 0, "telemetry records dropped");

    // The measured path included serial writes: MJ commands, each followed by ER.
    let sent = fs::read_to_string(&transcript).expect("transcript written");
    let lines: Vec<&str> = sent.lines().collect();
    let mj = lines.iter().filter(|l| l.starts_with("MJ ")).count();
    assert!(mj >= 100, "only {mj} MJ commands in {n} frames");
    for (i, l) in lines.iter().enumerate() {
        if l.starts_with("MJ ") {
            assert_eq!(
                lines.get(i + 1).copied(),
                Some("ER"),
                "MJ at line {i} not followed by ER"
            );
        }
    }

    // ...and ER replies read on the loop, and moves until the end of the run.
    let text = fs::read_to_string(&telemetry).expect("telemetry written");
    let mut records = 0u64;
    let mut replies = 0usize;
    let mut frames_with_bytes_in_last_quarter = 0u64;
    for line in text.lines() {
        let r: serde_json::Value = serde_json::from_str(line).expect("telemetry JSON");
        records += 1;
        if r["reply_code"].as_i64() == Some(0) {
            replies += 1;
        }
        let seq = r["seq"].as_u64().expect("seq");
        if seq > FRAMES * 3 / 4 && r["batch_len"].as_u64().unwrap_or(0) > 0 {
            frames_with_bytes_in_last_quarter += 1;
        }
    }
    assert_eq!(records, n, "one telemetry record per frame");
    // Every MJ but possibly the last (outstanding when --max-frames stopped the loop) was
    // answered on the loop's non-blocking read.
    assert!(
        replies + 1 >= mj,
        "{replies} ER replies read for {mj} MJ commands"
    );
    assert!(
        frames_with_bytes_in_last_quarter >= 10,
        "the run stopped moving: {frames_with_bytes_in_last_quarter} frames with writes in the last quarter"
    );
}

/// The same loop with `--record` and every frame recorded (issue 15): the taps, the step
/// records and the frame copies into the recorder's preallocated buffers allocate nothing.
#[test]
fn recording_every_frame_makes_no_heap_allocation_on_the_loop() {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = dir.path().join("never-converge-recorded.toml");
    fs::write(
        &config,
        "[control]\n\
         tolerance_px = 0.01\n\
         fine_radius_px = 0.0\n\
         max_iterations = 100000\n\
         [record]\n\
         frames = true\n\
         frame_buffers = 16\n",
    )
    .expect("write config");
    let rec = dir.path().join("rec");
    let frames = FRAMES.to_string();
    let out = Command::new(SERVO)
        .args(["--config", config.to_str().expect("utf-8 path")])
        .args(["--cube", "500,0,-126", "--fast", "--max-frames", &frames])
        .arg("--record")
        .arg(&rec)
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .output()
        .expect("spawn servo");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "stderr:\n{stderr}");
    let (n, allocations, _) = loop_line(&stderr);
    assert_eq!(n, FRAMES, "loop ran to --max-frames");
    assert_eq!(
        allocations, 0,
        "heap allocations on the loop thread with --record"
    );
    let line = stderr
        .lines()
        .find(|l| l.starts_with("record: "))
        .unwrap_or_else(|| panic!("no record: line in\n{stderr}"));
    let field = |name: &str| -> u64 {
        line.split_whitespace()
            .find_map(|w| w.strip_prefix(name)?.strip_prefix('='))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no {name}= in {line:?}"))
    };
    // One step per frame and the last one that ended the run.
    assert_eq!(field("steps") + field("missed_steps"), FRAMES + 1, "{line}");
    // Unpaced (--fast), the writer cannot compress every frame in time: some are missed and
    // counted, but it took some.
    assert!(field("frames") >= 10, "{line}");
    assert!(rec.join("run.srec").exists());
}

/// The firmware's `result:` line.
fn result_line(stdout: &str) -> &str {
    stdout
        .lines()
        .find(|l| l.starts_with("result: "))
        .unwrap_or_else(|| panic!("no result line in\n{stdout}"))
}

fn tail(s: &str) -> String {
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(5)..].join("\n")
}

/// Track mode (issue 14): Watch frames, two replans after the cube moved (a jump and a
/// slide), and frames waiting for the object while it is hidden — still no allocation.
#[test]
fn track_mode_loop_makes_no_heap_allocation() {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = dir.path().join("track.toml");
    fs::write(
        &config,
        "[control]\nmode = \"track\"\n\
         [[sim.rig.scene_events]]\nframe = 300\ncube = [470.0, -60.0, -126.0]\n\
         [[sim.rig.scene_events]]\nfrom_frame = 700\nto_frame = 820\nto = [380.0, 70.0, -126.0]\n\
         [[sim.rig.faults.camera.occlude]]\nmarker = \"object\"\nfrom_frame = 1000\nto_frame = 1060\n",
    )
    .expect("write config");
    let out = Command::new(SERVO)
        .args([
            "--config",
            config.to_str().expect("utf-8 path"),
            "--fast",
            "--max-frames",
            "1200",
        ])
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .output()
        .expect("spawn servo");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "stderr:\n{stderr}");
    let result = result_line(&stdout);
    assert!(
        result.starts_with("result: stopped reason=max_frames ")
            && result.ends_with(" convergences=3"),
        "{result}"
    );
    assert!(
        stdout
            .lines()
            .any(|l| l.starts_with("waiting: watch missing=object for_s=1 ")),
        "the hidden object was waited for:\n{stdout}"
    );
    let (n, allocations, dropped) = loop_line(&stderr);
    assert_eq!(n, 1200, "loop ran to --max-frames");
    assert_eq!(
        allocations, 0,
        "heap allocations on the loop thread in track mode"
    );
    assert_eq!(dropped, 0, "telemetry records dropped");
}

/// `[console]` (issue 13): with nobody connected (one atomic load per frame), and with a
/// console connected and reading (a frame copied into a preallocated buffer at 5 Hz of
/// frame time, after the write) — no allocation on the loop either way. The cube is out of
/// reach (254 mm below the table top, as in `console_feed`): the arm keeps moving for the
/// whole run, so every frame has a move's work on it (the thesis cube converges to 0.1 px
/// within 11 moves and then asks for less than the MJ resolution).
#[test]
fn publishing_to_the_console_makes_no_heap_allocation_on_the_loop() {
    use servo::feed::Reader;
    for connect in [false, true] {
        let dir = tempfile::tempdir().expect("temp dir");
        let sock = dir.path().join("console.sock");
        let config = feed_client::never_converge(
            dir.path(),
            &format!("[console]\nsocket = {:?}\n", sock.display().to_string()),
        );
        let frames = CONSOLE_FRAMES.to_string();
        let args = [
            "--config",
            config.to_str().expect("utf-8 path"),
            "--cube",
            "390,0,-400",
            "--fast",
            "--max-frames",
            &frames,
        ];
        let (out, read) = feed_client::run_with_client(&args, move |path, _| {
            if !connect {
                return 0;
            }
            let stream = std::os::unix::net::UnixStream::connect(path).expect("connect");
            let mut r = Reader::new(stream).expect("HELLO");
            let mut framed = 0;
            while let Some((s, frame)) = r.next_message().expect("a whole message") {
                framed += usize::from(s.frame.is_some() && !frame.is_empty());
            }
            framed
        });
        assert_eq!(out.status.code(), Some(0), "stderr:\n{}", out.stderr);
        let (n, allocations, dropped) = loop_line(&out.stderr);
        assert_eq!(n, CONSOLE_FRAMES, "loop ran to --max-frames");
        let moves: u32 = out
            .result_line()
            .split_whitespace()
            .find_map(|w| w.strip_prefix("iterations=")?.parse().ok())
            .expect("iterations= in the result line");
        assert!(moves >= 30, "the arm kept moving: {moves} iterations");
        assert_eq!(
            allocations, 0,
            "heap allocations on the loop thread with [console] (client connected: {connect})"
        );
        assert_eq!(dropped, 0, "telemetry records dropped");
        let framed = read.expect("the feed line");
        if connect {
            // 1200 frames = 40 s of frame time: up to 200 published at 5 Hz.
            assert!(framed >= 5, "the console read {framed} frames");
            assert!(out.field("console: clients=", "frames_sent") >= 5);
        } else {
            assert_eq!(out.field("console: clients=", "clients"), 0);
        }
    }
}

/// Issue 24: the camera's peer closes the socket between two frames, mid-run. The link's
/// error names the socket path, and making it must not allocate on the loop (it cloned a
/// `PathBuf`: `allocations=1`). The rig runs in-process; a proxy between it and the firmware
/// forwards each frame request and its frame, and after [`CLOSE_AFTER`] frames closes both
/// ends instead of forwarding the next request.
#[test]
fn the_camera_peer_closing_makes_no_heap_allocation_on_the_loop() {
    use servo_hal::camera_link::{FrameHeader, HEADER_LEN, REQUEST_LEN};
    use servo_hal::sim::config::{ClockMode, RigConfig};
    use servo_hal::sim::rig::Rig;
    use std::io::{Read, Write};
    use std::os::unix::net::{UnixListener, UnixStream};

    /// Frames forwarded before the close: past the start-up moves' frames, before the
    /// thesis scenario converges (~115 frames).
    const CLOSE_AFTER: usize = 60;
    let rig = Rig::start(RigConfig {
        clock: ClockMode::Lockstep,
        ..RigConfig::default()
    })
    .expect("rig starts");
    let dir = tempfile::tempdir().expect("temp dir");
    let sock = dir.path().join("camera-proxy.sock");
    let listener = UnixListener::bind(&sock).expect("bind the proxy");
    let upstream = rig.camera_path().to_path_buf();
    let proxy = std::thread::spawn(move || -> usize {
        let Ok((mut down, _)) = listener.accept() else {
            return 0;
        };
        let mut up = UnixStream::connect(&upstream).expect("the rig's camera");
        let mut served = 0;
        let mut request = [0u8; REQUEST_LEN];
        let mut head = [0u8; HEADER_LEN];
        // The request is read before the close: the firmware is waiting for its answer.
        while down.read_exact(&mut request).is_ok() && served < CLOSE_AFTER {
            up.write_all(&request).expect("request to the rig");
            up.read_exact(&mut head)
                .expect("a frame header from the rig");
            let h = FrameHeader::decode(&head, usize::MAX).expect("the rig's header");
            let mut payload = vec![0u8; h.payload_len as usize];
            up.read_exact(&mut payload).expect("the rig's frame");
            if down.write_all(&head).is_err() || down.write_all(&payload).is_err() {
                break;
            }
            served += 1;
        }
        served
    });
    let config = dir.path().join("proxied.toml");
    fs::write(
        &config,
        format!(
            "[camera]\nbackend = \"sim\"\nsocket = {:?}\n[serial]\npath = {:?}\n[sim]\npace = \"fast\"\n",
            sock.display().to_string(),
            rig.serial_path().display().to_string()
        ),
    )
    .expect("write config");
    let out = Command::new(SERVO)
        .args(["--config", config.to_str().expect("utf-8 path")])
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .output()
        .expect("spawn servo");
    // If the firmware never connected, the proxy still waits in accept: a connection that
    // closes at once ends it.
    let _ = UnixStream::connect(&sock);
    let served = proxy.join().expect("proxy thread");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(served, CLOSE_AFTER, "frames the proxy forwarded\n{stderr}");
    assert_eq!(
        out.status.code(),
        Some(1),
        "a runtime fault\nstderr:\n{stderr}\nstdout tail:\n{}",
        tail(&stdout)
    );
    let result = result_line(&stdout);
    assert!(
        result.starts_with("result: failed reason=camera"),
        "{result}"
    );
    assert!(
        stderr.contains(&format!(
            "camera socket {} closed by the rig",
            sock.display()
        )),
        "the error names the socket:\n{stderr}"
    );
    let (n, allocations, _) = loop_line(&stderr);
    assert!(n >= 10, "the loop ran {n} frames before the close");
    assert_eq!(
        allocations, 0,
        "heap allocations on the loop thread when the camera's peer closed"
    );
}
