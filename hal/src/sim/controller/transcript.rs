//! The transcript of the fake controller: one record per received command.
//!
//! Owns: [`TranscriptEntry`] (when and what was received, when it executed) and [`Outcome`]
//! (what happened to it), with their one-line text form for test failure messages.
//! Never: decides an outcome (that is the state machine's job); these are plain records.

use std::fmt;
use std::string::String;

/// What happened to one received command.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outcome {
    /// Received while a motion was in progress; not executed yet.
    Queued,
    /// A motion was started; it ends at `end_us`.
    Moved { end_us: u64 },
    /// Accepted; changed state without motion (HE, RS, SP).
    Applied,
    /// Answered with this reply line (without CR).
    Replied { reply: String },
    /// Refused; the error state is now `code`.
    Refused { code: i32, reason: String },
    /// Fault injection: an `ER` that is never answered.
    NotAnswered,
    /// Fault injection: garbage bytes answered instead of the reply.
    GarbageReplied,
}

/// One received command.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TranscriptEntry {
    /// Command index (0-based).
    pub index: u32,
    /// Simulated time at reception, µs.
    pub t_us: u64,
    /// Frame counter at reception.
    pub frame: u32,
    /// The line as received, without its terminator (non-UTF-8 bytes replaced).
    pub line: String,
    /// Simulated time of execution, µs (`None` while queued).
    pub executed_us: Option<u64>,
    /// Simulated time at which the last byte of its reply goes out, µs (`None`: no reply; the
    /// execution time unless `reply_delivery` delays or splits replies).
    pub reply_out_us: Option<u64>,
    /// What happened.
    pub outcome: Outcome,
}

impl fmt::Display for TranscriptEntry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} t_us={} frame={} {:?} ",
            self.index, self.t_us, self.frame, self.line
        )?;
        match &self.outcome {
            Outcome::Queued => write!(f, "queued"),
            Outcome::Moved { end_us } => write!(f, "moved end_us={end_us}"),
            Outcome::Applied => write!(f, "applied"),
            Outcome::Replied { reply } => write!(f, "replied {reply:?}"),
            Outcome::Refused { code, reason } => write!(f, "refused code={code} ({reason})"),
            Outcome::NotAnswered => write!(f, "not answered (fault)"),
            Outcome::GarbageReplied => write!(f, "garbage replied (fault)"),
        }
    }
}
