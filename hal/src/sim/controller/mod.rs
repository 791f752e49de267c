//! The fake Movemaster controller: a pure byte-stream state machine (no I/O, time given).
//!
//! Owns: the simulated controller's state — joint vector and the motion in progress, error
//! state, speed, stored positions, gripper — its reaction to every received line, the replies
//! it writes, and the transcript of every received command.
//! Never: does I/O, reads a clock, sleeps, or panics on received bytes (garbage gets the
//! controller's error state, like the real one).
//!
//! # Behaviour (our model of the RV-E3J in Movemaster command mode)
//! - Bytes are assembled into lines (CR, CR LF or LF; see [`crate::reply::LineAssembler`]).
//!   Empty lines are ignored (not commands, not in the transcript). Every other line is a
//!   command: it gets a transcript entry with the simulated time and frame at which it was
//!   received; its index in the transcript is its *command index* (used by the faults).
//! - Commands execute strictly one after the other: a command received while a motion is in
//!   progress waits until the motion is finished (in simulated time), like the real controller
//!   that does not read its next command while moving. So `ER` sent after `MJ` is answered
//!   only when the move is done: this is the motion handshake of DESIGN.md §3.
//! - Motion time (joint interpolation, all joints arrive together):
//!   `motion_overhead_us + max_i |Δθ_i| / speed_deg_per_s(SP)`, with
//!   `speed_deg_per_s(SP) = deg_per_s_at_sp0 + (deg_per_s_at_sp_max − deg_per_s_at_sp0)·SP/30`
//!   (defaults 5 → 180 deg/s, SP 10 at power-on ≈ 63.3 deg/s, overhead 1 ms so that even a
//!   zero move's `ER` is answered at the next time step, never "immediately").
//!   `joints_at(t)` interpolates linearly between the start and the target. With
//!   `speed_model.accel_deg_per_s2` the travel follows a trapezoidal (or triangular) speed
//!   profile instead, and with `overshoot` + `settle_us` the arm passes the target and settles
//!   back before the move (and its `ER`) ends.
//!   `GO`/`GC` take `gripper_time_us` (default 300 ms); the gripper state is exposed.
//!   A busy controller (`motion_start_delay_us`) takes a motion on when it arrives but starts
//!   it that much later: the arm stands still meanwhile, and the move ends later by as much.
//! - Error state (answered by `ER`, latched until `RS`): [`ER_CODE_COMMAND`] (2) for a line that
//!   is not a valid command, a wrong MJ field count, a joint number the arm does not have, an
//!   undefined position; [`ER_CODE_RANGE`] (also 2) for a move whose target leaves the joint ranges
//!   (the move is refused, the arm stays). The first error is kept until `RS`. While an error
//!   is latched every motion command is refused (no motion); `ER`, `WH`, `HE`, `SP`, `RS` work.
//! - Contacts (`scene.contacts`, off by default; `sim::contact`): a joint motion that would
//!   bring the gripper or the forearm's end into the table or the cube stops where the
//!   contact begins (the move ends then, its `ER` is answered then) and latches
//!   [`ER_CODE_CONTACT`] (1) at that moment; the contact is recorded
//!   ([`FakeController::contacts`]). `RS` clears it like any error.
//! - `ER` answers the code as a decimal line: `0\r`.
//! - Replies go out as `reply_delivery` says: `latency_us` after they were made, and split in
//!   two parts `split_delay_us` apart (the line keeps their order); all 0 by default.
//! - `WH` answers `X,Y,Z,A,B,f1,f2,f3\r` from the kinematics: X, Y, Z the tool point (mm), A the
//!   tool pitch = elevation of the approach axis above the horizontal (90 − (S+E+P), degrees),
//!   B the roll R (degrees), each as `{:+.2}`; flags R/L (wrist in front of / behind the
//!   base axis), A/B (elbow above / below the shoulder–wrist line), O/C (gripper open/closed).
//!   Start pose: `+657.01,+0.00,+340.20,-30.00,+0.00,R,A,O`.
//! - `NT` moves to `nest_pose`, `OG` to `origin_pose`; `HE n` stores the current joints as
//!   position n, `MO n` moves there (undefined n is a command error).
//! - MJ must carry `mj_fields` fields (5 or 6); a 6th field (no 6th axis on the E3J) is ignored.
//!   An MJ number written with more fraction digits than `mj_decimals` (default 1: 0.1°) is
//!   refused with [`ER_CODE_RESOLUTION`] (2, error mode II, like a position error): the arm
//!   stays, nothing is rounded silently.
//!   `DJ n` accepts joints 1..=5.
//!
//! # Layout
//! One concept per file; every public item is re-exported here, so `sim::controller::X` is
//! the only path other modules use:
//! - `config`: [`ControllerConfig`], [`ControllerFaults`], their validation and
//!   [`ControllerConfigError`];
//! - `speed_model`: [`JointSpeedModel`], the motion-time formula above;
//! - `machine`: [`FakeController`], the state machine itself;
//! - `transcript`: [`TranscriptEntry`] and [`Outcome`], the record of every received command;
//! - `wh_reply`: [`wh_line`], the text of the `WH` answer;
//! - `split_replies`: [`split_replies`], the controller's output read back as lines.
//!
//! This file itself holds only that behaviour description and the protocol constants the
//! files share (`ER` codes, the garbage reply, the longest line).

mod config;
mod machine;
mod speed_model;
mod split_replies;
mod transcript;
mod wh_reply;

pub use config::{
    ControllerConfig, ControllerConfigError, ControllerFaults, ReplyDelivery, ReplyTerminator,
    TaughtPosition,
};
pub use machine::FakeController;
pub use speed_model::JointSpeedModel;
pub use split_replies::split_replies;
pub use transcript::{Outcome, TranscriptEntry};
pub use wh_reply::wh_line;

/// `ER` code: the last line was not a valid command (or named something that does not exist).
pub const ER_CODE_COMMAND: i32 = 2;
/// `ER` code: a move would have left the joint ranges; it was refused. The RV-M1 family
/// reports position errors like command errors, as error mode II (max-hans/movemaster-lib:
/// 1 = hardware error, 2 = position or format error).
pub const ER_CODE_RANGE: i32 = 2;
/// `ER` code: the arm ran into something (`scene.contacts`: the gripper or the forearm's end
/// against the table or the cube) and stopped there; latched until `RS`, like a real arm's
/// servo alarm (max-hans/movemaster-lib: 1 = hardware error).
pub const ER_CODE_CONTACT: i32 = 1;
/// `ER` code: an MJ number finer than the controller's resolution (`mj_decimals`); refused.
/// Error mode II, like a position or format error (no public source gives the real code).
pub const ER_CODE_RESOLUTION: i32 = 2;
/// Bytes answered instead of a reply when `garbage_reply_at_command` fires.
pub const GARBAGE_REPLY: &[u8] = b"#?\xfe*E\r";
/// Longest line the controller assembles; longer lines are a command error.
pub const MAX_LINE: usize = 128;
