//! `[console]` / `servo --console SOCKET`: the run published on a local Unix socket for the
//! operator's console (`servo-tools console`), in `servo::feed`'s wire format.
//!
//! Owns: the plan from the config ([`Plan`]; a socket whose directory is missing outside
//! the service turns the feed off with a warning, see [`Plan::for_this_run`]), and its three
//! parts, one concept each:
//! - `socket`: the socket file (bound at start-up, every refusal exit 2 naming
//!   `console.socket`; removed at exit);
//! - `handoff`: the loop's end (after the step's serial write, a due frame copied into one of
//!   a few preallocated buffers when a client is connected) and the publisher's end;
//! - `publisher`: on the logger thread, the run's state from every telemetry record, the
//!   clients (at most [`publisher::MAX_CLIENTS`]), a snapshot per frame handed over, and the
//!   last message with the result line.
//!
//! Why the logger thread (not a thread of its own): it already receives every record, in
//! order, and the publisher's work there is bounded and small — per pass an accept, a read
//! and a non-blocking send per client; per published frame (≤ 5 a second) one JSON header
//! and one copy of the frame per client (~0.6 MB each at 640×480) — next to the 33 ms between
//! frames, so the logger's lines are not held back; a client that does not keep up costs a
//! skipped message, never a wait. Only the end of the run waits, at most
//! [`publisher::FINISH_BOUND`], for the clients to take the result.
//!
//! Never: blocks or allocates on the loop, changes what is written to the port (the console
//! only reads), or lets a slow or dead client hold the logger thread.
pub mod handoff;
pub mod publisher;
pub mod socket;

use std::path::PathBuf;

pub use handoff::{Handoff, LoopSide};
pub use publisher::Publisher;

/// What the publisher is asked to do (from `[console]` and `--console`).
#[derive(Clone, Debug)]
pub struct Plan {
    pub socket: PathBuf,
    /// Frame time (µs) between published frames (`1 / console.rate_hz`).
    pub period_us: u64,
    /// Bytes of the largest frame (camera width × height × 2).
    pub frame_len: usize,
}

impl Plan {
    /// The plan of a checked config (`console.socket` set by the file or `--console`).
    pub fn from_config(cfg: &servo::config::Config) -> Option<Plan> {
        let c = &cfg.console;
        Some(Plan {
            socket: c.socket.clone()?,
            period_us: c.period_us(),
            frame_len: usize::from(cfg.camera.width) * usize::from(cfg.camera.height) * 2,
        })
    }

    /// The plan of this run. The lab's socket directory, /run/servo, is the unit's
    /// RuntimeDirectory: it exists only while the service runs. A run outside the service
    /// (the workbench's `--dry-run`, `--step`, a first run by hand) whose socket directory is
    /// missing runs without the feed, saying so (`warn`); under systemd (`INVOCATION_ID`
    /// set, as for every unit's process) a missing directory is the unit's mistake and
    /// `socket::bind` refuses it (exit 2).
    pub fn for_this_run(
        cfg: &servo::config::Config,
        under_systemd: bool,
        warn: impl FnOnce(String),
    ) -> Option<Plan> {
        let plan = Plan::from_config(cfg)?;
        match socket::missing_directory(&plan.socket) {
            Some(dir) if !under_systemd => {
                warn(format!(
                    "console.socket: {}: the directory {} does not exist (the unit's \
                     RuntimeDirectory=servo makes /run/servo while the service runs): the \
                     console feed is off for this run; to watch it outside the service: \
                     sudo install -d -o servo -g servo {}",
                    plan.socket.display(),
                    dir.display(),
                    dir.display()
                ));
                None
            }
            _ => Some(plan),
        }
    }
}

/// Whether this process is one of a systemd unit's (systemd sets `INVOCATION_ID` for them).
pub fn under_systemd() -> bool {
    std::env::var_os("INVOCATION_ID").is_some()
}
