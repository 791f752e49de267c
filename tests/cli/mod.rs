//! Shared by the `servo` command-line tests (`cli_config`, `print_config`): running the
//! binary, a PTY pair that stands in for the arm's serial port, and config texts.
//!
//! Owns: the helpers only; the checks are in the test files.
//! Never: sleeps to wait for the binary (it is run to completion; the master is then polled
//! with a bound for bytes that can only already be there).
#![allow(dead_code)] // Each test binary uses a part of the helpers.

use std::fs;
use std::os::fd::{AsRawFd, BorrowedFd};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use nix::fcntl::{fcntl, FcntlArg, FdFlag};
use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
use serialport::{SerialPort, TTYPort};

pub const SERVO: &str = env!("CARGO_BIN_EXE_servo");

/// How long the master stays silent before "nothing arrived" is concluded. The binary has
/// exited by then, so anything it wrote is already queued in the PTY (poll flushes the
/// PTY's pending work); the bound only covers the kernel's hand-over.
pub const QUIET_MS: u16 = 300;

/// Runs the binary to completion, without any systemd environment.
pub fn servo(args: &[&str]) -> Output {
    Command::new(SERVO)
        .args(args)
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .env_remove("WATCHDOG_PID")
        .env_remove("INVOCATION_ID")
        .output()
        .expect("spawn servo")
}

/// [`servo`] as a systemd unit's process runs it (`INVOCATION_ID` set, no notify socket).
pub fn servo_in_a_unit(args: &[&str]) -> Output {
    Command::new(SERVO)
        .args(args)
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .env_remove("WATCHDOG_PID")
        .env("INVOCATION_ID", "0123456789abcdef0123456789abcdef")
        .output()
        .expect("spawn servo")
}

pub fn stderr_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Exit code 2, nothing on stdout, exactly one stderr line, containing every one of `names`
/// (besides the start-up banner's `start:` lines, printed before the devices are opened).
/// Returns that line.
pub fn assert_bad_input(out: &Output, names: &[&str]) -> String {
    let err = stderr_of(out);
    assert_eq!(
        out.status.code(),
        Some(2),
        "exit code (stderr: {err:?}, stdout: {:?})",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(
        out.stdout.is_empty(),
        "stdout must be empty on bad input: {:?}",
        String::from_utf8_lossy(&out.stdout)
    );
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("start: ")).collect();
    assert_eq!(lines.len(), 1, "expected one stderr line, got {lines:#?}");
    let line = lines[0];
    // Shown with `--nocapture`: the messages an operator reads.
    eprintln!("exit 2: {line}");
    assert!(line.starts_with("servo: "), "line {line:?}");
    for n in names {
        assert!(line.contains(n), "stderr line {line:?} does not name {n:?}");
    }
    line.to_string()
}

/// A PTY pair: the binary opens the slave by path; the test reads the master.
pub struct Pty {
    pub master: TTYPort,
    pub slave: TTYPort,
    pub path: String,
}

impl Pty {
    pub fn new() -> Pty {
        let (master, slave) = TTYPort::pair().expect("open a PTY pair");
        // `pair` opens both ends without close-on-exec: keep them out of every child
        // (including other tests' children, which run in parallel).
        for fd in [master.as_raw_fd(), slave.as_raw_fd()] {
            fcntl(fd, FcntlArg::F_SETFD(FdFlag::FD_CLOEXEC)).expect("FD_CLOEXEC");
        }
        let path = slave.name().expect("PTY slave has a path");
        Pty {
            master,
            slave,
            path,
        }
    }

    /// Every byte that reached the master, reading until it has been quiet for `QUIET_MS`.
    pub fn received(&self) -> Vec<u8> {
        let mut got = Vec::new();
        let mut buf = [0u8; 256];
        loop {
            // SAFETY: the fd belongs to `self.master`, which outlives this call.
            let fd = unsafe { BorrowedFd::borrow_raw(self.master.as_raw_fd()) };
            let mut fds = [PollFd::new(fd, PollFlags::POLLIN)];
            let ready = poll(&mut fds, PollTimeout::from(QUIET_MS)).expect("poll PTY master");
            if ready == 0 {
                return got;
            }
            let revents = fds[0].revents().unwrap_or(PollFlags::empty());
            if !revents.contains(PollFlags::POLLIN) {
                return got;
            }
            match nix::unistd::read(self.master.as_raw_fd(), &mut buf) {
                Ok(0) => return got,
                Ok(n) => got.extend_from_slice(&buf[..n]),
                Err(nix::errno::Errno::EINTR) | Err(nix::errno::Errno::EAGAIN) => {}
                Err(e) => panic!("read PTY master: {e}"),
            }
        }
    }

    pub fn assert_nothing_sent(&self, case: &str) {
        let got = self.received();
        assert!(
            got.is_empty(),
            "{case}: {} byte(s) reached the arm before the checks passed: {:?}",
            got.len(),
            String::from_utf8_lossy(&got)
        );
    }
}

/// A TOML config assembled from top-level lines and sections (each section written once).
#[derive(Clone, Default)]
pub struct ConfigText {
    top: Vec<String>,
    sections: Vec<(String, Vec<String>)>,
}

impl ConfigText {
    /// A standalone-rig config (camera backend `sim`): serial on `serial`, frames from `socket`.
    pub fn sim(serial: &str, socket: &Path) -> ConfigText {
        ConfigText::default()
            .set("camera", "backend = \"sim\"")
            .set(
                "camera",
                &format!("socket = {:?}", socket.display().to_string()),
            )
            .set("serial", &format!("path = {serial:?}"))
    }

    pub fn set(mut self, section: &str, line: &str) -> ConfigText {
        match self.sections.iter_mut().find(|(s, _)| s == section) {
            Some((_, lines)) => lines.push(line.to_string()),
            None => self
                .sections
                .push((section.to_string(), vec![line.to_string()])),
        }
        self
    }

    pub fn top(mut self, line: &str) -> ConfigText {
        self.top.push(line.to_string());
        self
    }

    pub fn render(&self) -> String {
        let mut s = String::new();
        for l in &self.top {
            s += l;
            s += "\n";
        }
        for (name, lines) in &self.sections {
            s += &format!("\n[{name}]\n");
            for l in lines {
                s += l;
                s += "\n";
            }
        }
        s
    }

    /// Writes the config into `dir` and returns its path.
    pub fn write(&self, dir: &Path, name: &str) -> PathBuf {
        let p = dir.join(name);
        fs::write(&p, self.render()).expect("write config");
        p
    }
}

/// The 1-based line of `text` that contains `needle`.
pub fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .map(|i| i + 1)
        .expect("needle in text")
}

pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

pub fn path_str(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

pub const LAB_LIMITS: &str = "joint_limits_deg = [[-150.0, 150.0], [-60.0, 100.0], [0.0, 130.0], [-110.0, 110.0], [-180.0, 180.0]]";

/// With [`LAB_LIMITS`], the other values a real arm's config must write (`[control]`, then
/// `[serial]`): the start pose, the taught floor and what `WH` answers at the start pose.
pub const LAB_START_POSE: &str = "start_pose_deg = [0.0, 30.0, 90.0, 0.0, 0.0]";
pub const LAB_FLOOR: &str = "floor_mm = -146.0";
pub const LAB_EXPECTED_WH: &str = "expected_wh = [657.01, 0.0, 340.2]";
