//! `servo --console SOCKET` (issue 13, the firmware's half): a console client reads a live
//! built-in episode to its result; a client that never reads changes nothing written to the
//! port; a bad socket path is refused (exit 2, naming `console.socket`; a missing directory
//! only in a systemd unit, outside one it turns the feed off); the socket file is gone after
//! every exit.
mod cli;
mod feed_client;

use std::os::unix::net::{UnixListener, UnixStream};

use feed_client::{never_converge, run_with_client};
use servo::feed::{Reader, Snapshot};

/// Every message of the feed at `path`, read until the firmware closes it.
fn read_feed(path: std::path::PathBuf, _pid: u32) -> Vec<(Snapshot, usize)> {
    let stream = UnixStream::connect(&path).expect("connect to the console socket");
    let mut r = Reader::new(stream).expect("HELLO");
    let mut got = Vec::new();
    while let Some((s, frame)) = r.next_message().expect("a whole message") {
        got.push((s, frame.len()));
    }
    got
}

#[test]
fn a_console_reads_a_paced_episode_to_its_result_line() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("console.sock");
    let (out, got) = run_with_client(&["--console", sock.to_str().unwrap()], read_feed);
    assert_eq!(out.status.code(), Some(0), "stderr:\n{}", out.stderr);
    let got = got.expect("servo printed `console: feed on`");
    let result = out.result_line();
    assert!(result.starts_with("result: converged "), "{result}");
    let framed: Vec<&Snapshot> = got
        .iter()
        .filter(|(s, n)| *n > 0 && s.frame.is_some())
        .map(|(s, _)| s)
        .collect();
    assert!(framed.len() >= 5, "{} messages with a frame", framed.len());
    let seqs: Vec<u32> = framed
        .iter()
        .map(|s| s.frame.as_ref().unwrap().seq)
        .collect();
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "frame seq: {seqs:?}");
    let (last, last_frame) = got.last().unwrap();
    let before_end = &got[..got.len() - 1];
    let iterations: Vec<u32> = got.iter().map(|(s, _)| s.iteration).collect();
    assert!(
        iterations.windows(2).all(|w| w[0] <= w[1]),
        "iteration: {iterations:?}"
    );
    assert!(
        before_end.iter().any(|(s, _)| s.iteration > 0),
        "the iteration advanced before the end: {iterations:?}"
    );
    for (s, _) in &got {
        let h: Vec<u32> = s.history.iter().map(|e| e.iteration).collect();
        assert!(h.windows(2).all(|w| w[0] < w[1]), "history: {h:?}");
        assert!(s.history.iter().all(|e| e.iteration <= s.iteration));
        assert!(s.result.is_none() || std::ptr::eq(s, last));
    }
    assert_eq!(last.result.as_deref(), Some(result), "the last message");
    assert_eq!(*last_frame, 0);
    assert_eq!(last.state, "done");
    assert!(!last.history.is_empty());
    assert!(
        last.last_command
            .as_deref()
            .is_some_and(|c| c.starts_with("MJ ")),
        "{:?}",
        last.last_command
    );
    assert!(!sock.exists(), "the socket file is removed at exit");
}

#[test]
fn a_console_that_never_reads_changes_nothing_written_to_the_port() {
    let dir = tempfile::tempdir().unwrap();
    let config = never_converge(dir.path(), "");
    // A cube 254 mm below the table top (out of reach, as in hil_faults): the approach keeps
    // moving into the joint limits for the whole run. The thesis cube at 500 mm no longer
    // does: since the depth parts near the goal go out only for |d| beyond Done's depth
    // tolerance (issue 14, commit eaba33f), the run stops moving after 11 iterations with
    // every request below the MJ resolution (0.1 px from the goal, 0.01 px asked for).
    let run = |transcript: &str, console: Option<&std::path::Path>| {
        let t = dir.path().join(transcript);
        let mut args = vec![
            "--config".to_string(),
            config.display().to_string(),
            "--cube".into(),
            "390,0,-400".into(),
            "--fast".into(),
            "--max-frames".into(),
            "300".into(),
            "--transcript".into(),
            t.display().to_string(),
        ];
        if let Some(c) = console {
            args.extend(["--console".into(), c.display().to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        // The client connects and holds the connection, reading nothing, until servo exited.
        let (out, client) = run_with_client(&args, |path, _| UnixStream::connect(path).unwrap());
        assert_eq!(out.status.code(), Some(0), "stderr:\n{}", out.stderr);
        assert_eq!(client.is_some(), console.is_some());
        (out, std::fs::read(&t).expect("transcript"))
    };
    let (plain, plain_bytes) = run("plain.txt", None);
    let sock = dir.path().join("console.sock");
    let (fed, fed_bytes) = run("fed.txt", Some(&sock));
    assert!(
        plain_bytes.windows(3).filter(|w| w == b"MJ ").count() >= 20,
        "the run kept moving"
    );
    assert!(plain_bytes == fed_bytes, "the transcripts differ");
    assert_eq!(plain.result_line(), fed.result_line());
    // It was connected while the loop ran: a frame was copied and published to it, and
    // the later ones were skipped (it never took the first whole).
    assert_eq!(fed.field("console: clients=", "clients"), 1);
    assert!(
        fed.field("console: clients=", "frames_sent") >= 1,
        "{}",
        fed.stderr
    );
    assert!(
        fed.field("console: clients=", "frames_skipped") >= 1,
        "{}",
        fed.stderr
    );
    assert!(!sock.exists());
}

#[test]
fn a_bad_console_socket_is_refused_naming_the_key_and_a_stale_one_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let bad = |path: &std::path::Path, what: &str| {
        let out = cli::servo(&["--console", path.to_str().unwrap(), "--max-frames", "3"]);
        cli::assert_bad_input(&out, &["console.socket", what]);
    };
    // A missing directory: outside the service (the workbench's runs, /run/servo not made
    // yet) the feed is off with a warning and the run goes on; in the unit it is refused.
    let missing = dir.path().join("missing/console.sock");
    let args = ["--console", missing.to_str().unwrap(), "--max-frames", "3"];
    let out = cli::servo(&args);
    let err = cli::stderr_of(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("servo: warning: console.socket: ")
            && err.contains("the console feed is off for this run")
            && !err.contains("console: feed on"),
        "{err}"
    );
    cli::assert_bad_input(
        &cli::servo_in_a_unit(&args),
        &["console.socket", "does not exist"],
    );
    let file = dir.path().join("file");
    std::fs::write(&file, "not a socket").unwrap();
    bad(&file, "not a socket");
    assert_eq!(std::fs::read(&file).unwrap(), b"not a socket");
    let live = dir.path().join("live.sock");
    let listener = UnixListener::bind(&live).unwrap();
    bad(&live, "in use");
    // The listener goes, its file stays: a stale socket, replaced and removed at exit.
    drop(listener);
    assert!(live.exists());
    let out = cli::servo(&["--console", live.to_str().unwrap(), "--max-frames", "3"]);
    assert_eq!(out.status.code(), Some(0), "{}", cli::stderr_of(&out));
    assert!(cli::stderr_of(&out).contains(&format!("console: feed on {}", live.display())));
    assert!(!live.exists(), "removed at exit");
    // And the rate.
    let cfg = dir.path().join("rate.toml");
    std::fs::write(&cfg, "[console]\nrate_hz = 6\n").unwrap();
    let out = cli::servo(&["--config", cfg.to_str().unwrap()]);
    cli::assert_bad_input(&out, &["console.rate_hz", "6"]);
}

#[test]
fn the_socket_file_is_removed_after_a_fault_and_after_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    // The HIL harness's unplugged cable (tests/hil_faults.rs) on the built-in rig: exit 1.
    let config = dir.path().join("unplug.toml");
    std::fs::write(&config, "[sim.rig.faults.serial]\nunplug_at_command = 7\n").unwrap();
    let sock = dir.path().join("fault.sock");
    let args = [
        "--config",
        config.to_str().unwrap(),
        "--fast",
        "--console",
        sock.to_str().unwrap(),
    ];
    let (out, got) = run_with_client(&args, read_feed);
    assert_eq!(out.status.code(), Some(1), "stderr:\n{}", out.stderr);
    let got = got.expect("the feed line");
    let last = &got.last().expect("messages").0;
    assert_eq!(last.result.as_deref(), Some(out.result_line()));
    assert_eq!(last.fault.as_deref(), Some("link"));
    assert!(!sock.exists(), "removed after the fault");

    // SIGTERM once the first message with a frame arrived: a clean stop, exit 0.
    let config = never_converge(dir.path(), "");
    let sock = dir.path().join("term.sock");
    let args = [
        "--config",
        config.to_str().unwrap(),
        "--console",
        sock.to_str().unwrap(),
    ];
    let (out, got) = run_with_client(&args, |path, pid| {
        let mut r = Reader::new(UnixStream::connect(path).unwrap()).unwrap();
        let mut got = Vec::new();
        let mut signalled = false;
        while let Some((s, frame)) = r.next_message().unwrap() {
            if !frame.is_empty() && !signalled {
                nix::sys::signal::kill(
                    nix::unistd::Pid::from_raw(pid as i32),
                    nix::sys::signal::Signal::SIGTERM,
                )
                .unwrap();
                signalled = true;
            }
            got.push(s);
        }
        got
    });
    assert_eq!(out.status.code(), Some(0), "stderr:\n{}", out.stderr);
    let result = out.result_line();
    assert!(
        result.starts_with("result: stopped reason=signal "),
        "{result}"
    );
    let got = got.expect("the feed line");
    assert_eq!(got.last().unwrap().result.as_deref(), Some(result));
    assert!(!sock.exists(), "removed after SIGTERM");
}

#[test]
fn the_console_and_the_recorder_both_take_the_frames_of_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = never_converge(dir.path(), "[record]\nframes = true\n");
    let sock = dir.path().join("console.sock");
    let rec = dir.path().join("rec");
    let args = [
        "--config",
        config.to_str().unwrap(),
        "--cube",
        "500,0,-126",
        // Paced at the camera's 30 Hz, as on the arm: unpaced (`--fast`) the recorder's
        // writer, niced, fell 37 steps behind on a loaded 2-core machine — the recorder
        // counts that honestly, but it is not what this test is about.
        "--max-frames",
        "150",
        "--record",
        rec.to_str().unwrap(),
        "--console",
        sock.to_str().unwrap(),
    ];
    let (out, got) = run_with_client(&args, read_feed);
    assert_eq!(out.status.code(), Some(0), "stderr:\n{}", out.stderr);
    let got = got.expect("the feed line");
    let framed = got.iter().filter(|(_, n)| *n > 0).count();
    assert!(framed >= 5, "{framed} frames published");
    assert_eq!(out.field("record: ", "missed_steps"), 0, "{}", out.stderr);
    assert!(out.field("record: ", "frames") >= 5, "{}", out.stderr);
    let recording = servo::record::read_dir(&rec).expect("the recording reads back");
    assert!(recording.end.complete());
}
