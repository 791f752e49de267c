//! Control: from marker features to guarded command bytes, one step per camera frame.
//!
//! Owns: the network inference ([`mlp`]), the settings ([`settings`]), the decision seams and
//! their learned implementations ([`policy`]), the safety guards and dead reckoning
//! ([`guards`]), the motion handshake's rules ([`exchange`]), the motion-evidence rule and the
//! effector's gate ([`evidence`]), the depth stage ([`depth`]), the
//! finish stage's measured Jacobian ([`finish`]), the state machine with its handshake and
//! watchdogs ([`controller`]), the
//! per-frame record ([`telemetry`]), track mode's move detection ([`track`]), what a state
//! waits for ([`waiting`]) and the transcript checker of the safety invariants
//! ([`invariants`], shared with the HIL suite).
//! Never: allocates, panics on outside input, reads a clock or touches I/O: the runner
//! ([`crate::runner`]) feeds it features and replies and writes the bytes it releases.

pub mod controller;
pub mod depth;
pub mod evidence;
pub mod exchange;
pub mod finish;
pub mod floor;
pub mod guards;
pub mod invariants;
pub mod mlp;
pub mod policy;
pub mod settings;
pub mod telemetry;
pub mod track;
pub mod visibility;
pub mod waiting;

pub use controller::{Batch, Controller, StepOutput, BATCH_CAPACITY};
pub use exchange::{Exchange, Phase, StopRule};
pub use guards::{Guards, Refusal, Released};
pub use invariants::{
    check_transcript, InvariantChecker, TranscriptEvent, Violation, ViolationKind,
};
pub use mlp::{Mlp, MlpBuildError, MlpError};
pub use policy::{
    ApproachContext, ApproachPolicy, LearnedApproach, LearnedPlane, PlaneContext, PlanePolicy,
};
pub use settings::{
    ControlSettings, EvidenceSettings, FloorSettings, PlaneNetVariant, Problem, ReachSettings,
    ReplyTimeout, SettingsError, FLOOR_MAX_ABS_MM,
};
pub use settings::{RunMode, RunSettings};
pub use telemetry::TrackTelemetry;
pub use telemetry::{BlobSummary, FaultReason, GuardReport, State, Telemetry};
pub use track::MoveWatch;
pub use waiting::{AcquireAdvice, MarkerSet, Waiting};

#[cfg(test)]
mod reach_tests;
#[cfg(test)]
mod scripted_tests;
