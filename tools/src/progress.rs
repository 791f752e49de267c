//! The progress of a long run, for a person at a terminal and for a log.
//!
//! Owns: [`Progress`], a count of done items out of a known total. On a terminal it is
//! indicatif's bar on stderr; without one (a pipe, a file, a CI log, journald) indicatif
//! draws nothing, so one plain line goes to stderr when the run starts, then at most one
//! every [`LINE_EVERY`] while it runs, and one when it ends:
//! `eval: 120/450 runs (27 %), 12 s, about 33 s left`. Also the stage lines of a run without
//! a count ([`Progress::stage`]).
//! Never: writes to stdout (that is the command's output), or lets its timing into a result.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Least time between two plain progress lines.
pub const LINE_EVERY: Duration = Duration::from_secs(5);

/// Progress of `len` items of one kind.
pub struct Progress {
    bar: ProgressBar,
    plain: Option<Plain>,
}

struct Plain {
    label: String,
    unit: &'static str,
    len: u64,
    done: AtomicU64,
    started: Instant,
    /// When the last line was written.
    last: Mutex<Instant>,
    /// What [`Progress::note`] said last (appended to the lines).
    note: Mutex<String>,
}

impl Plain {
    fn line(&self, done: u64, elapsed: f64) -> String {
        let pct = if self.len == 0 {
            100.0
        } else {
            100.0 * done as f64 / self.len as f64
        };
        let left = if done == 0 || done >= self.len {
            String::new()
        } else {
            let rest = elapsed / done as f64 * (self.len - done) as f64;
            format!(", about {rest:.0} s left")
        };
        let note = self.note.lock().map(|n| n.clone()).unwrap_or_default();
        let note = if note.is_empty() {
            note
        } else {
            format!(", {note}")
        };
        format!(
            "{}: {done}/{} {}{note} ({pct:.0} %), {elapsed:.0} s{left}",
            self.label, self.len, self.unit
        )
    }
}

/// Whether plain lines are written (stderr is not a terminal).
fn plain_wanted() -> bool {
    !std::io::stderr().is_terminal()
}

impl Progress {
    /// A run of `len` `unit` (plural word: "runs", "samples") named `label`.
    pub fn new(label: &str, len: u64, unit: &'static str) -> Progress {
        let bar = ProgressBar::new(len);
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{label} [{{bar:30}}] {{pos}}/{{len}} {unit} {{msg}} ({{elapsed}}, eta {{eta}})"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        let plain = plain_wanted().then(|| Plain {
            label: label.to_string(),
            unit,
            len,
            done: AtomicU64::new(0),
            started: Instant::now(),
            last: Mutex::new(Instant::now()),
            note: Mutex::new(String::new()),
        });
        if let Some(p) = &plain {
            eprintln!("{}", p.line(0, 0.0));
        }
        Progress { bar, plain }
    }

    /// `done` items were done before this run (a resumed one).
    pub fn resume_at(&self, done: u64) {
        self.bar.set_position(done);
        if let Some(p) = &self.plain {
            p.done.store(done, Ordering::Relaxed);
        }
    }

    /// A word on what the items made (`612 samples, skipped: 3 floor`), shown with the count.
    pub fn note(&self, note: String) {
        if let Some(p) = &self.plain {
            if let Ok(mut n) = p.note.lock() {
                n.clone_from(&note);
            }
        }
        self.bar.set_message(note);
    }

    /// One more item done (from any thread).
    pub fn inc(&self) {
        self.bar.inc(1);
        let Some(p) = &self.plain else { return };
        let done = p.done.fetch_add(1, Ordering::Relaxed) + 1;
        if done >= p.len {
            return; // `finish` writes the last line.
        }
        // One thread writes; the others do not wait for it.
        if let Ok(mut last) = p.last.try_lock() {
            if last.elapsed() >= LINE_EVERY {
                *last = Instant::now();
                eprintln!("{}", p.line(done, p.started.elapsed().as_secs_f64()));
            }
        }
    }

    /// The run ended (done or not): the bar cleared, the last plain line written.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
        if let Some(p) = &self.plain {
            let done = p.done.load(Ordering::Relaxed);
            eprintln!(
                "{}: {done}/{} {}, ended after {:.1} s",
                p.label,
                p.len,
                p.unit,
                p.started.elapsed().as_secs_f64()
            );
        }
    }

    /// A stage of a run without a count: a spinner's message on a terminal, a line without.
    pub fn stage(bar: &ProgressBar, message: String) {
        if plain_wanted() {
            eprintln!("{message}");
        }
        bar.set_message(message);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plain_line_says_done_total_share_and_time_left() {
        let p = Plain {
            label: "eval".into(),
            unit: "runs",
            len: 400,
            done: AtomicU64::new(0),
            started: Instant::now(),
            last: Mutex::new(Instant::now()),
            note: Mutex::new(String::new()),
        };
        assert_eq!(
            p.line(100, 10.0),
            "eval: 100/400 runs (25 %), 10 s, about 30 s left"
        );
        assert_eq!(p.line(0, 0.0), "eval: 0/400 runs (0 %), 0 s");
        assert!(!p.line(400, 40.0).contains("left"));
    }
}
