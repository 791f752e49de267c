//! Shared by the console feed's tests (`console_feed`, `loop_allocations`): the real `servo`
//! binary publishing to a console socket, and a client that connects at its sync point.
//!
//! Owns: spawning `servo` (stdin closed, no systemd environment, stdout and stderr read to
//! the end on their own threads), starting the caller's client on its own thread when stderr
//! says `console: feed on PATH`, and killing the child and failing when it has not exited
//! within [`CHILD_BOUND`] (a bound on a hang, not a sync).
//! Never: sleeps to synchronise (the feed line and the child's exit are read through
//! channels), or judges what the client read.
#![allow(dead_code)] // Each test binary uses a part of the helpers.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::Duration;

pub const SERVO: &str = env!("CARGO_BIN_EXE_servo");

/// Longest a run may take before it is killed and the test fails (a hang, not a sync).
pub const CHILD_BOUND: Duration = Duration::from_secs(180);

/// How the child ended, and what it printed.
pub struct Exited {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

impl Exited {
    /// The `result:` line on stdout.
    pub fn result_line(&self) -> &str {
        self.stdout
            .lines()
            .find(|l| l.starts_with("result: "))
            .unwrap_or_else(|| panic!("no result line in\n{}", self.stdout))
    }

    /// A `name=value` field of the first stderr line starting with `prefix`.
    pub fn field(&self, prefix: &str, name: &str) -> u64 {
        let line = self
            .stderr
            .lines()
            .find(|l| l.starts_with(prefix))
            .unwrap_or_else(|| panic!("no {prefix:?} line in\n{}", self.stderr));
        line.split_whitespace()
            .find_map(|w| w.strip_prefix(name)?.strip_prefix('='))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no {name}= in {line:?}"))
    }
}

/// Runs `servo args`; when it prints `console: feed on PATH`, runs `client(PATH, servo's
/// pid)` on its own thread. Returns how servo ended and what the client returned (joined after servo exited;
/// `None` if servo never printed the line).
pub fn run_with_client<T: Send + 'static>(
    args: &[&str],
    client: impl FnOnce(PathBuf, u32) -> T + Send + 'static,
) -> (Exited, Option<T>) {
    let mut child = Command::new(SERVO)
        .args(args)
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .env_remove("WATCHDOG_PID")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn servo");
    let pid = child.id();
    let mut out = child.stdout.take().expect("stdout");
    let stdout = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let (feed_tx, feed_rx) = mpsc::channel();
    let err = child.stderr.take().expect("stderr");
    let stderr = std::thread::spawn(move || {
        let mut s = String::new();
        let mut r = BufReader::new(err);
        let mut line = String::new();
        while r.read_line(&mut line).is_ok_and(|n| n > 0) {
            if let Some(p) = line.trim_end().strip_prefix("console: feed on ") {
                let _ = feed_tx.send(PathBuf::from(p));
            }
            s.push_str(&line);
            line.clear();
        }
        s
    });
    let (exited_tx, exited) = mpsc::channel();
    let waiter = std::thread::spawn(move || {
        let status = child.wait();
        let _ = exited_tx.send(());
        status
    });
    // Closed without the line: servo ended before publishing (its stderr says why).
    let client = feed_rx
        .recv()
        .ok()
        .map(|path| std::thread::spawn(move || client(path, pid)));
    let hung = exited.recv_timeout(CHILD_BOUND).is_err();
    if hung {
        let _ = nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(pid as i32),
            nix::sys::signal::Signal::SIGKILL,
        );
    }
    let status = waiter.join().expect("waiter").expect("wait for servo");
    let stdout = stdout.join().unwrap_or_default();
    let stderr = stderr.join().unwrap_or_default();
    assert!(
        !hung,
        "servo did not finish within {CHILD_BOUND:?}: killed\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );
    let client = client.map(|c| c.join().expect("the client thread panicked"));
    (
        Exited {
            status,
            stdout,
            stderr,
        },
        client,
    )
}

/// The never-converging config of tests/loop_allocations.rs (0.01 px is never reached: the
/// loop runs to `--max-frames`; it keeps moving only where the cube keeps the controller
/// moving, see `console_feed`), with `extra` appended.
pub fn never_converge(dir: &Path, extra: &str) -> PathBuf {
    let path = dir.join("never-converge.toml");
    std::fs::write(
        &path,
        // The out-of-reach cube these runs use keeps the arm pushing at full stretch, where a
        // move hardly moves the image: the motion-evidence rule (issue 24) would end the run
        // as `marker_implausible` after a few such moves, and the floor guard (issue 23) would
        // stop it at the table. These runs are about the loop's allocations and the feed, not
        // evidence nor the floor: its bounds are set to their widest, the floor out of reach.
        format!(
            "[control]\ntolerance_px = 0.01\nmax_iterations = 100000\n\
             evidence_still_share = 0.001\nevidence_jump_share = 10\nfloor_mm = -2000.0\n{extra}"
        ),
    )
    .expect("write config");
    path
}
