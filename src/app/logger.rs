//! The logger thread: drains the loop's telemetry queue and writes it out.
//!
//! Owns: the record that crosses from the loop to the logger ([`Record`], `Copy`, fixed
//! size), and everything that formats: one human line per look-and-move iteration on stdout,
//! with, on the same stdout, what the run waits for once a second of frame time and track
//! mode's convergences and replans ([`TrackLines`]),
//! JSON lines (one per frame), and the transcript of every byte written to the serial link
//! (one command per line), both through [`LineFile`] (kept across runs, rotated by size: see
//! `rotation`; a rotation's line goes to stderr). An [`Observer`] (the console's publisher) sees every record on
//! this thread too.
//! Never: runs on the loop thread, or blocks the loop (the queue is wait-free; a full queue
//! is counted by the loop, not waited for).
use std::io::{self, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use heapless::spsc::Consumer;
use servo::control::{Telemetry, BATCH_CAPACITY};

use super::rotation::{LineFile, Policy};

/// Records in flight between the loop and the logger (~1 s at 30 Hz, times 8).
pub const QUEUE_LEN: usize = 256;

/// One frame's record with the bytes written on that frame.
#[derive(Clone, Copy, Debug)]
pub struct Record {
    pub telemetry: Telemetry,
    pub batch_len: u8,
    pub batch: [u8; BATCH_CAPACITY],
}

impl Record {
    pub fn new(telemetry: Telemetry, batch: &[u8]) -> Record {
        let mut bytes = [0u8; BATCH_CAPACITY];
        let n = batch.len().min(BATCH_CAPACITY);
        bytes[..n].copy_from_slice(&batch[..n]);
        Record {
            telemetry,
            batch_len: n as u8,
            batch: bytes,
        }
    }
    pub fn batch(&self) -> &[u8] {
        &self.batch[..usize::from(self.batch_len)]
    }
}

pub struct LoggerOptions {
    pub iterations_to_stdout: bool,
    pub json: Option<PathBuf>,
    pub transcript: Option<PathBuf>,
    /// How both files are kept across runs and bounded (`telemetry.max_file_mb`,
    /// `telemetry.keep_files`).
    pub rotation: Policy,
}

pub struct Sinks {
    iterations: bool,
    /// `--step`: the prompt printed each move's iteration line before it was confirmed; the
    /// logger does not say it again.
    said_by_prompt: bool,
    json: Option<LineFile>,
    transcript: Option<LineFile>,
    json_line: String,
    track_lines: TrackLines,
}

fn failed(f: &LineFile, e: io::Error) -> OutputError {
    OutputError {
        what: f.what(),
        text: format!("{} {}: cannot write: {e}", f.what(), f.path().display()),
    }
}

/// A rotation's line (what was kept, what was deleted) on stderr: nothing is lost unsaid.
fn say(note: Option<String>) {
    if let Some(n) = note {
        eprintln!("servo: {n}");
    }
}

/// An output the operator asked for could not be written (a full disk, a file size limit):
/// what it is (`transcript`, `telemetry`, `stdout`: also the latch's reason word) and a line
/// naming the file.
#[derive(Debug)]
pub struct OutputError {
    pub what: &'static str,
    pub text: String,
}

impl std::fmt::Display for OutputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

fn stdout_failed(e: io::Error) -> OutputError {
    OutputError {
        what: "stdout",
        text: format!("stdout (the iteration lines): cannot write: {e}"),
    }
}

impl Sinks {
    /// Opens the files before the loop starts (a path that cannot be written is a start-up
    /// error, exit 2); an earlier run's file is rotated, not truncated (said on stderr).
    pub fn open(o: &LoggerOptions) -> Result<Sinks, String> {
        let open = |path: &Option<PathBuf>, what| {
            path.as_deref()
                .map(|p| {
                    LineFile::open(p, what, o.rotation).map(|(f, note)| {
                        say(note);
                        f
                    })
                })
                .transpose()
        };
        Ok(Sinks {
            iterations: o.iterations_to_stdout,
            said_by_prompt: false,
            json: open(&o.json, "telemetry")?,
            transcript: open(&o.transcript, "transcript")?,
            json_line: String::with_capacity(1024),
            track_lines: TrackLines::default(),
        })
    }

    /// `--step`: each move's iteration line is printed by the prompt (before the operator
    /// confirms it), so the logger leaves it out: every decision is said once.
    pub fn iterations_said_by_prompt(&mut self) {
        self.said_by_prompt = true;
    }

    /// Bytes written at start-up (the handshake), before the loop.
    pub fn transcript_bytes(&mut self, bytes: &[u8]) -> Result<(), OutputError> {
        if let Some(t) = &mut self.transcript {
            write_transcript(t, bytes).map_err(|e| failed(t, e))?;
        }
        Ok(())
    }

    fn write(&mut self, r: &Record) -> Result<(), OutputError> {
        let t = &r.telemetry;
        if let Some(j) = &mut self.json {
            self.json_line.clear();
            t.write_json(&mut self.json_line)
                .map_err(|_| failed(j, io::Error::other("a record could not be formatted")))?;
            say(j
                .write_line(self.json_line.as_bytes())
                .map_err(|e| failed(j, e))?);
        }
        if let Some(tr) = &mut self.transcript {
            write_transcript(tr, r.batch()).map_err(|e| failed(tr, e))?;
        }
        // A move that was not written (held back by --dry-run or --step's `q`, or a failed
        // write) was not made: no iteration line for it.
        // Track mode's events first: a replan's first move is said after its reason.
        if self.iterations {
            let mut out = io::stdout().lock();
            self.track_lines.write(t, &mut out).map_err(stdout_failed)?;
            if t.sent_deg.is_some() && !r.batch().is_empty() && !self.said_by_prompt {
                writeln!(out, "{}", IterationLine(t)).map_err(stdout_failed)?;
            }
        }
        Ok(())
    }

    /// Everything buffered goes to its file now: an output that cannot be written shows here
    /// (start-up calls it after the handshake, before the controller's first move).
    pub fn flush(&mut self) -> Result<(), OutputError> {
        for s in [&mut self.json, &mut self.transcript].into_iter().flatten() {
            s.flush().map_err(|e| failed(s, e))?;
        }
        io::stdout().flush().map_err(stdout_failed)
    }
}

/// CR-terminated commands → one per line.
fn write_transcript(f: &mut LineFile, bytes: &[u8]) -> io::Result<()> {
    for line in bytes.split(|&b| b == b'\r').filter(|l| !l.is_empty()) {
        say(f.write_line(line)?);
    }
    Ok(())
}

/// `iteration 3: approach zone=1 error=(+12.3, -4.5) px |e|=12.8 px move=[+0.00, +1.25, …]`,
/// written without allocating (the step prompt prints it on the loop thread).
pub struct IterationLine<'a>(pub &'a Telemetry);

impl std::fmt::Display for IterationLine<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = self.0;
        write!(f, "iteration {}: {}", t.iteration, t.state.as_str())?;
        if let Some(z) = t.zone {
            write!(f, " zone={}", u32::from(z) + 1)?;
        }
        if let Some(target) = t.theta1_target_deg {
            write!(f, " theta1_target={target:.2}")?;
        }
        if let Some([eu, ev]) = t.error_px {
            write!(
                f,
                " error=({eu:+.1}, {ev:+.1}) px |e|={:.1} px",
                (eu * eu + ev * ev).sqrt()
            )?;
        }
        if let Some(d) = t.depth_error {
            write!(f, " depth={d:+.3}")?;
        }
        if let Some(d) = t.sent_deg {
            write!(
                f,
                " move=[{:+.2}, {:+.2}, {:+.2}, {:+.2}, {:+.2}]",
                d[0], d[1], d[2], d[3], d[4]
            )?;
        }
        if !t.guards.is_empty() {
            write!(f, " guard={}", t.guards)?;
        }
        // Track mode, after a replan: which episode, and its own iteration count.
        if t.track.replans > 0 {
            write!(
                f,
                " episode={} episode_iteration={}",
                t.track.replans + 1,
                t.track.episode_iteration
            )?;
        }
        Ok(())
    }
}

/// What the run waits for, once a second of frame time, and track mode's events, each said
/// once (the counters in the record are monotonic, so a dropped record loses no event):
/// - `waiting: acquire missing=object for_s=3 since_t_s=0.07` (state `acquire` or `watch`);
/// - `track: converged n=2 iterations=7 total_iterations=19 error_px=0.8 frame=1234`;
/// - `track: moved n=1 moved_px=23.4 frame=1300: planning again`.
#[derive(Default)]
pub struct TrackLines {
    convergences: u32,
    replans: u32,
    /// The wait being reported (its `since_us`) and the next whole second to say it at.
    waiting: Option<(u64, u64)>,
}

impl TrackLines {
    pub fn write(&mut self, t: &Telemetry, out: &mut impl Write) -> io::Result<()> {
        let k = &t.track;
        if k.replans > self.replans {
            self.replans = k.replans;
            writeln!(
                out,
                "track: moved n={} moved_px={} frame={}: planning again",
                k.replans,
                match k.moved_px {
                    Some(d) => format!("{d:.1}"),
                    None => "none".into(),
                },
                t.seq
            )?;
        }
        if k.convergences > self.convergences && t.state == servo::control::State::Watch {
            self.convergences = k.convergences;
            let e = t.error_px.map(|[u, v]| (u * u + v * v).sqrt());
            writeln!(
                out,
                "track: converged n={} iterations={} total_iterations={} error_px={} frame={}",
                k.convergences,
                k.episode_iteration,
                t.iteration,
                match e {
                    Some(e) => format!("{e:.1}"),
                    None => "none".into(),
                },
                t.seq
            )?;
        }
        let waits = matches!(
            t.state,
            servo::control::State::Acquire | servo::control::State::Watch
        );
        match k.waiting.filter(|_| waits) {
            None => self.waiting = None,
            Some(w) => {
                let (since, next_s) = match self.waiting {
                    Some((since, next)) if since == w.since_us => (since, next),
                    _ => (w.since_us, 1),
                };
                let waited_us = t.t_us.saturating_sub(since);
                let mut next = next_s;
                if waited_us >= next_s.saturating_mul(1_000_000) {
                    writeln!(
                        out,
                        "waiting: {} missing={} for_s={} since_t_s={:.2}",
                        t.state.as_str(),
                        w.missing,
                        waited_us / 1_000_000,
                        since as f64 / 1e6
                    )?;
                    next = waited_us / 1_000_000 + 1;
                }
                self.waiting = Some((since, next));
            }
        }
        Ok(())
    }
}

/// What else runs on the logger thread, with every record (the console's publisher): it must
/// not block (the logger's lines would wait).
pub trait Observer {
    fn record(&mut self, r: &Record);
    /// After the records of a pass.
    fn after_records(&mut self);
    /// The loop has ended and every record was drained.
    fn finish(&mut self);
}

/// The logger thread's body: drain until `done` is set and the queue is empty. An output
/// that cannot be written sets `failed` (the loop stops the run on it: see `episode`) and
/// ends the thread with the error.
pub fn drain(
    mut sinks: Sinks,
    mut queue: Consumer<'_, Record, QUEUE_LEN>,
    done: &AtomicBool,
    failed: &AtomicBool,
    mut observer: Option<&mut dyn Observer>,
) -> Result<(), OutputError> {
    let fail = |e: OutputError| {
        failed.store(true, Ordering::Release);
        e
    };
    loop {
        let mut wrote = false;
        while let Some(r) = queue.dequeue() {
            sinks.write(&r).map_err(fail)?;
            if let Some(o) = observer.as_deref_mut() {
                o.record(&r);
            }
            wrote = true;
        }
        if wrote {
            sinks.flush().map_err(fail)?;
        }
        if let Some(o) = observer.as_deref_mut() {
            o.after_records();
        }
        if done.load(Ordering::Acquire) && !queue.ready() {
            if let Some(o) = observer {
                o.finish();
            }
            return sinks.flush().map_err(fail);
        }
        // Woken by the loop's unpark after each push; the timeout only bounds a lost wake-up.
        std::thread::park_timeout(Duration::from_millis(100));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use servo::control::{MarkerSet, State, Waiting};
    use servo::perception::Marker;

    fn record(seq: u32, t_us: u64, state: State) -> Telemetry {
        Telemetry::new(seq, t_us, state, [0.0; 5])
    }

    #[test]
    fn waits_are_said_once_a_second_and_track_events_once() {
        let mut lines = TrackLines::default();
        let mut out = Vec::new();
        let missing = MarkerSet::EMPTY.with(Marker::Object);
        // 3.5 s of frames at 10 Hz waiting since t = 0.2 s: said at 1, 2 and 3 s.
        for k in 2..=37u32 {
            let mut t = record(k, u64::from(k) * 100_000, State::Acquire);
            t.track.waiting = Some(Waiting {
                missing,
                since_us: 200_000,
            });
            lines.write(&t, &mut out).unwrap();
        }
        // Converged (track mode's Watch), then the same record again: said once.
        let mut t = record(40, 4_000_000, State::Watch);
        t.track.convergences = 1;
        t.track.episode_iteration = 7;
        t.iteration = 7;
        t.error_px = Some([3.0, 4.0]);
        lines.write(&t, &mut out).unwrap();
        lines.write(&t, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(
            text,
            "waiting: acquire missing=object for_s=1 since_t_s=0.20\n\
             waiting: acquire missing=object for_s=2 since_t_s=0.20\n\
             waiting: acquire missing=object for_s=3 since_t_s=0.20\n\
             track: converged n=1 iterations=7 total_iterations=7 error_px=5.0 frame=40\n"
        );
    }
}
