//! The run view: what a running `servo` publishes on its console feed, kept for the page.
//!
//! Owns: the feed thread — it connects to the feed socket (`--feed PATH`, else the config's
//! `[console] socket`), reads it with `servo::feed::Reader` (every length checked there),
//! keeps the newest snapshot, the newest frame (a message without one keeps the last), the
//! |e| history and the result line, and when the feed ends or nothing listens it says so
//! and tries again every [`RETRY`] (a `servo` restarted is picked up: a new connection is a
//! new run, its history starts empty) — and the `/api/run` JSON, with the frame as a PNG.
//! Never: writes to the socket (the console only reads the feed), or blocks a request on the
//! socket.

use super::picture;
use crate::camera::image::{Rgb, OVERLAY};
use serde_json::{json, Value};
use servo::feed::{FeedError, Reader, Snapshot};
use servo::perception::{marker_name, YuvRange, MARKERS};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Pause between two attempts to reach the feed (a retry interval, not a sync point).
pub const RETRY: Duration = Duration::from_millis(300);
/// Longest a `/api/run?after=N` request waits for something newer than N.
pub const LONG_POLL: Duration = Duration::from_secs(10);

/// The feed socket the config names (`[console] socket`).
pub fn configured_socket(cfg: &servo::config::Config) -> Option<PathBuf> {
    cfg.console.socket.clone()
}

/// How a connection to the feed ended.
enum Ended {
    /// Closed before the hello.
    Silent,
    /// Something else listens there.
    NotAFeed(String),
    /// After the hello: why.
    After(String),
}

#[derive(Default)]
struct RunState {
    connected: bool,
    status: String,
    snapshot: Option<Snapshot>,
    /// The newest frame's seq, size and PNG (converted when it arrives: one per message).
    frame_png: Option<(u32, u16, u16, String)>,
    result: Option<String>,
    /// Grows with every change the page should draw.
    updates: u64,
}

/// The run view's state, written by the feed thread, read by the HTTP workers.
pub struct RunView {
    socket: Option<PathBuf>,
    range: YuvRange,
    state: Mutex<RunState>,
    changed: Condvar,
}

impl RunView {
    /// Starts the feed thread (none without a socket).
    pub fn start(socket: Option<PathBuf>, range: YuvRange) -> Arc<RunView> {
        let view = Arc::new(RunView {
            socket: socket.clone(),
            range,
            state: Mutex::new(RunState {
                status: match &socket {
                    Some(s) => format!("no servo running: nothing publishes on {} yet", s.display()),
                    None => "no feed socket: start the console with --feed PATH, or set [console] socket in its --config (servo publishes there with --console PATH)".into(),
                },
                updates: 1,
                ..RunState::default()
            }),
            changed: Condvar::new(),
        });
        if let Some(path) = socket {
            let v = view.clone();
            let spawned = std::thread::Builder::new()
                .name("console-feed".into())
                .spawn(move || v.follow(path));
            if let Err(e) = spawned {
                view.set(|s| s.status = format!("cannot start the feed thread: {e}"));
            }
        }
        view
    }

    fn lock(&self) -> MutexGuard<'_, RunState> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn set(&self, f: impl FnOnce(&mut RunState)) {
        let mut s = self.lock();
        f(&mut s);
        s.updates += 1;
        drop(s);
        self.changed.notify_all();
    }

    /// Connects, reads, says what happened, and tries again, for as long as the console runs.
    fn follow(&self, path: PathBuf) {
        let shown = path.display().to_string();
        loop {
            match UnixStream::connect(&path) {
                Err(e) => {
                    let nothing = format!("nothing publishes on {shown} ({e})");
                    let status = match &self.lock().result {
                        // The run's end stays on show until another run starts.
                        Some(r) => format!("servo ended ({r}); no servo running now: {nothing}"),
                        None => format!("no servo running: {nothing}"),
                    };
                    let shown_already = {
                        let s = self.lock();
                        s.status == status && !s.connected
                    };
                    if !shown_already {
                        self.set(|s| {
                            s.connected = false;
                            s.status = status;
                        });
                    }
                }
                Ok(stream) => match self.read(stream, &shown) {
                    // Closed before a word (a servo exiting as we connected): try again.
                    Ended::Silent => {}
                    Ended::NotAFeed(why) => self.set(|s| {
                        s.connected = false;
                        s.status = format!("{shown} is not a servo feed: {why}");
                    }),
                    Ended::After(why) => self.set(|s| {
                        s.connected = false;
                        s.status = match &s.result {
                            Some(r) => format!("servo ended ({r}); {why}"),
                            None => format!("servo stopped publishing: {why}"),
                        };
                    }),
                },
            }
            std::thread::sleep(RETRY);
        }
    }

    /// Reads one connection to its end; says how it ended.
    fn read(&self, stream: UnixStream, shown: &str) -> Ended {
        let mut reader = match Reader::new(stream) {
            Ok(r) => r,
            Err(FeedError::Hello { got }) if got.is_empty() => return Ended::Silent,
            Err(e) => return Ended::NotAFeed(e.to_string()),
        };
        self.set(|s| {
            *s = RunState {
                connected: true,
                status: format!("servo running: reading {shown}"),
                updates: s.updates,
                ..RunState::default()
            };
        });
        loop {
            match reader.next_message() {
                Ok(Some((snapshot, frame))) => {
                    let png = snapshot
                        .frame
                        .as_ref()
                        .filter(|_| !frame.is_empty())
                        .map(|f| {
                            let rgb = Rgb::from_yuyv(f.width, f.height, &frame, self.range);
                            let png = picture::png_rgb(f.width, f.height, &rgb.data);
                            (f.seq, f.width, f.height, picture::data_url(&png))
                        });
                    self.set(|s| {
                        if let Some(p) = png {
                            s.frame_png = Some(p);
                        }
                        if snapshot.result.is_some() {
                            s.result = snapshot.result.clone();
                        }
                        s.snapshot = Some(snapshot);
                    });
                }
                Ok(None) => return Ended::After("the feed closed".into()),
                Err(e) => return Ended::After(e.to_string()),
            }
        }
    }

    /// The number of the newest update (what `/api/run?after=N` compares N with).
    pub fn updates(&self) -> u64 {
        self.lock().updates
    }

    /// `/api/run`; with `after = Some(n)`, once there is something newer than update `n`
    /// (or [`LONG_POLL`] passed): the page's and the tests' sync point.
    pub fn to_json(&self, after: Option<u64>) -> Value {
        let mut s = self.lock();
        if let Some(n) = after {
            let deadline = Instant::now() + LONG_POLL;
            while s.updates <= n {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    break;
                }
                s = self
                    .changed
                    .wait_timeout(s, left)
                    .unwrap_or_else(|p| p.into_inner())
                    .0;
            }
        }
        let snapshot = s.snapshot.as_ref().map(|snap| {
            let markers: serde_json::Map<String, Value> = MARKERS
                .iter()
                .map(|&m| {
                    let c = OVERLAY[m as usize];
                    let point = snap.markers[m as usize]
                        .map(|p| json!({ "cx": p.cx, "cy": p.cy, "area": p.area }));
                    (
                        marker_name(m).to_string(),
                        json!({
                            "found": point.is_some(),
                            "point": point,
                            "colour": format!("rgb({}, {}, {})", c[0], c[1], c[2]),
                        }),
                    )
                })
                .collect();
            let (seq, width, height, image) = match &s.frame_png {
                Some((seq, w, h, url)) => (Some(*seq), *w, *h, Some(url.clone())),
                None => (None, 0, 0, None),
            };
            json!({
                "state": snap.state,
                "iteration": snap.iteration,
                "error_px": snap.error_px.map(|e| e[0].hypot(e[1])),
                "error_uv": snap.error_px,
                "command": snap.last_command,
                "theta_deg": snap.theta_deg,
                "fault": snap.fault,
                // The frame on show (a message without one keeps the last).
                "frame_seq": seq,
                "markers": markers,
                "width": width,
                "height": height,
                "image": image,
            })
        });
        let history: Vec<Value> = s
            .snapshot
            .as_ref()
            .map(|snap| {
                snap.history
                    .iter()
                    .map(|p| json!([p.iteration, p.error_px]))
                    .collect()
            })
            .unwrap_or_default();
        json!({
            "socket": self.socket.as_ref().map(|p| p.display().to_string()),
            "connected": s.connected,
            "status": s.status,
            "snapshot": snapshot,
            "history": history,
            "result": s.result,
            "outcome": outcome(s.connected, s.snapshot.is_some(), s.result.as_deref()),
            "updates": s.updates,
        })
    }
}

/// What the page colours the run's status by: `running` (connected), the result line's form
/// (`converged`, `stopped`: clean ends; `failed`: a fault), `lost` (the feed ended without a
/// result line: a servo that died), or `none` (no servo seen yet).
fn outcome(connected: bool, seen: bool, result: Option<&str>) -> &'static str {
    if connected {
        return "running";
    }
    let Some(line) = result else {
        return if seen { "lost" } else { "none" };
    };
    match line
        .strip_prefix("result: ")
        .and_then(|r| r.split(' ').next())
    {
        Some("converged") => "converged",
        Some("stopped") => "stopped",
        _ => "failed",
    }
}

#[cfg(test)]
mod tests {
    use super::outcome;

    /// Issue 25: a converged or cleanly stopped run is not shown as an error.
    #[test]
    fn the_outcome_follows_the_result_lines_form() {
        let converged = "result: converged iterations=3 error_px=0.8 frames=103";
        let stopped =
            "result: stopped reason=signal iterations=2 error_px=4.0 error_uv=4.0,0.0 frames=90";
        let failed =
            "result: failed reason=link iterations=2 error_px=4.0 error_uv=4.0,0.0 frames=90";
        assert_eq!(outcome(true, true, None), "running");
        assert_eq!(outcome(true, true, Some(failed)), "running");
        assert_eq!(outcome(false, false, None), "none");
        assert_eq!(outcome(false, true, None), "lost");
        assert_eq!(outcome(false, true, Some(converged)), "converged");
        assert_eq!(outcome(false, true, Some(stopped)), "stopped");
        assert_eq!(outcome(false, true, Some(failed)), "failed");
    }
}
