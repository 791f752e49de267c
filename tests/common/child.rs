//! The `servo` child process, spawned with a bound on its run time.
//!
//! Owns: spawning a prepared `servo` command (stdin closed, stdout and stderr read to the end
//! on their own threads), running the caller's `during` on the test thread while the child
//! runs — with the child's stdout lines as they come ([`StdoutLines`]: wait for a line the
//! firmware prints, e.g. track mode's `track: converged n=3`, before acting) — and killing it
//! and failing when it has not exited within [`CHILD_BOUND`] (a bound on a hang, not a sync).
//! Never: sleeps to synchronise (the child's exit is read through a channel), or judges what
//! the child printed.
use std::io::{BufRead, BufReader, Read};
use std::process::{Command as Process, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;

/// Longest a `servo` run may take before it is killed and the test fails. A run of a few
/// hundred frames takes about a second; this bounds a hang, it synchronises nothing.
pub const CHILD_BOUND: Duration = Duration::from_secs(120);

/// How the child ended, and everything it printed.
pub struct Exited {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

/// Spawns `cmd`, calls `during(child_pid)` on this thread while it runs, and waits for its
/// exit (bounded by [`CHILD_BOUND`]: on a hang it is killed and the test fails, with `name`
/// and its output).
pub fn spawn_bounded(name: &str, cmd: Process, during: impl FnOnce(Pid)) -> Exited {
    spawn_watching(name, cmd, |pid, _| during(pid))
}

/// The child's stdout lines as its reader thread reads them.
pub struct StdoutLines(mpsc::Receiver<String>);

impl StdoutLines {
    /// Waits (bounded by `bound`) for the next line for which `pred` holds, returning it;
    /// `None` when the bound passed or the child closed its stdout first. Lines before it are
    /// consumed (they stay in [`Exited::stdout`]).
    pub fn wait_for(&self, bound: Duration, pred: impl Fn(&str) -> bool) -> Option<String> {
        let deadline = Instant::now() + bound;
        loop {
            let left = deadline.checked_duration_since(Instant::now())?;
            match self.0.recv_timeout(left) {
                Ok(line) if pred(&line) => return Some(line),
                Ok(_) => {}
                Err(_) => return None,
            }
        }
    }
}

/// As [`spawn_bounded`], with the child's stdout lines handed to `during` as they come.
pub fn spawn_watching(
    name: &str,
    mut cmd: Process,
    during: impl FnOnce(Pid, &StdoutLines),
) -> Exited {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("[{name}] cannot spawn servo: {e}"));
    let pid = Pid::from_raw(child.id() as i32);
    let (lines_tx, lines) = mpsc::channel();
    let stdout = line_reader(child.stdout.take(), lines_tx);
    let stderr = reader(child.stderr.take());
    let (exited_tx, exited) = mpsc::channel();
    let waiter = std::thread::spawn(move || {
        let status = child.wait();
        let _ = exited_tx.send(());
        status
    });

    during(pid, &StdoutLines(lines));

    let hung = exited.recv_timeout(CHILD_BOUND).is_err();
    if hung {
        let _ = kill(pid, Signal::SIGKILL);
    }
    let status = waiter
        .join()
        .unwrap_or_else(|_| panic!("[{name}] waiter thread panicked"))
        .unwrap_or_else(|e| panic!("[{name}] wait for servo: {e}"));
    let stdout = stdout.join().unwrap_or_default();
    let stderr = stderr.join().unwrap_or_default();
    if hung {
        panic!(
            "[{name}] servo did not finish within {CHILD_BOUND:?}: killed\nstdout:\n{stdout}\nstderr:\n{stderr}"
        );
    }
    Exited {
        status,
        stdout,
        stderr,
    }
}

/// Reads to the end like [`reader`], sending each line on `lines` as it completes (a closed
/// receiver is fine: the text is still collected).
fn line_reader<R: Read + Send + 'static>(
    r: Option<R>,
    lines: mpsc::Sender<String>,
) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(r) = r {
            let mut r = BufReader::new(r);
            let mut b = Vec::new();
            while r.read_until(b'\n', &mut b).is_ok_and(|n| n > 0) {
                let line = String::from_utf8_lossy(&b).into_owned();
                let _ = lines.send(line.trim_end_matches('\n').to_string());
                s.push_str(&line);
                b.clear();
            }
        }
        s
    })
}

fn reader<R: Read + Send + 'static>(r: Option<R>) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(mut r) = r {
            let mut b = Vec::new();
            let _ = r.read_to_end(&mut b);
            s = String::from_utf8_lossy(&b).into_owned();
        }
        s
    })
}
