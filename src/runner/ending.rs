//! How a run ends, and the one `result:` line every host prints for it.
//!
//! Owns: [`Ending`] (converged, a fault with its reason, stopped with its [`StopReason`], a
//! frame limit), [`Failure`] (the driver error, refused frame, bad reply or arm error behind
//! a fault, for the operator), and [`RunResult`], whose `Display` is the result line of
//! DESIGN.md §6, in one of three forms:
//! - `result: converged iterations=N error_px=E frames=F`;
//! - `result: failed reason=WORD iterations=N error_px=E error_uv=U,V frames=F` (a fault, or
//!   a stop that lost an output: `reason=output_lost`);
//! - `result: stopped reason=WORD iterations=N error_px=E error_uv=U,V frames=F` (a clean
//!   stop, exit 0: `signal`, `dry_run`, `operator`, `max_frames`; issue 25 added this form,
//!   the other two are as they were).
//!
//! `none` where no error was measured; an acquire timeout names the markers it waited for
//! right after its reason (`reason=acquire_timeout missing=object …`). Track mode (issue 14)
//! appends ` convergences=C` to the failed and the stopped forms. Hosts may append fields of
//! their own after it (`servo-tools sim` appends the 3D miss it alone can know).
//! Never: allocates or formats on the per-frame path (the line is formatted once, at the end).

use core::fmt;

use crate::control::FaultReason;
use crate::perception::FrameError;

use super::intake::ReplyTrouble;

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    /// The controller reached Done.
    Converged,
    /// The controller is in Fault: nothing is sent again.
    Fault(FaultReason),
    /// A stop was requested (SIGINT/SIGTERM, a dry run's first motion, the operator) or a
    /// batch was held back by the host: no new motion was sent and the outstanding reply (if
    /// any) had arrived.
    Stopped(StopReason),
    /// The host's frame limit was reached (a clean stop: `result: stopped reason=max_frames`).
    MaxFrames,
}

impl Ending {
    /// The word of the result line: `converged`, a fault reason, a [`StopReason`] word, or
    /// `max_frames`.
    pub fn word(&self) -> &'static str {
        match self {
            Ending::Converged => "converged",
            Ending::Fault(r) => r.as_str(),
            Ending::Stopped(r) => r.as_str(),
            Ending::MaxFrames => "max_frames",
        }
    }

    /// Converged, or stopped as asked: the run did what it was told (exit 0). A fault or a
    /// stop that lost an output is not.
    pub fn is_clean(&self) -> bool {
        match self {
            Ending::Converged | Ending::MaxFrames => true,
            Ending::Stopped(r) => r.is_clean(),
            Ending::Fault(_) => false,
        }
    }
}

/// Why a run was stopped: the `reason=` word of its result line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// SIGINT or SIGTERM (Ctrl-C, `systemctl stop`), or a host's stop request.
    Signal,
    /// `--dry-run`: the controller's first motion was printed, not sent.
    DryRun,
    /// `--step`: the operator's `q` (or the end of stdin) at a confirmation.
    Operator,
    /// An output the operator asked for (transcript, telemetry, stdout) could not be
    /// written: stopped like SIGTERM, but not a clean end (`result: failed`, exit 1).
    OutputLost,
    /// The run has not ended yet (a host asked for the result of a run still going).
    NotEnded,
}

impl StopReason {
    pub const ALL: [StopReason; 5] = [
        StopReason::Signal,
        StopReason::DryRun,
        StopReason::Operator,
        StopReason::OutputLost,
        StopReason::NotEnded,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            StopReason::Signal => "signal",
            StopReason::DryRun => "dry_run",
            StopReason::Operator => "operator",
            StopReason::OutputLost => "output_lost",
            StopReason::NotEnded => "not_ended",
        }
    }

    /// The reason whose word is `word`.
    pub fn from_word(word: &str) -> Option<StopReason> {
        StopReason::ALL.into_iter().find(|r| r.as_str() == word)
    }

    /// Stopped as asked (the `stopped` form, exit 0).
    pub fn is_clean(&self) -> bool {
        !matches!(self, StopReason::OutputLost | StopReason::NotEnded)
    }
}

/// What went wrong outside the controller, as the seams saw it (for the operator's message).
#[derive(Debug)]
pub enum Failure<CameraError, LinkError> {
    /// The camera call failed (its timeout is the camera watchdog).
    Camera(CameraError),
    /// More than `max` of the last `window` frames pulled were bad (flagged or short
    /// buffers); `last` is the driver's error for the last of them.
    BadFrames {
        bad: u16,
        window: u16,
        max: u16,
        last: CameraError,
    },
    /// Perception refused frame `seq` (wrong size, truncated, not YUYV).
    Frame { seq: u32, error: FrameError },
    /// The serial link failed (read or write).
    Link(LinkError),
    /// The reply stream was not what the protocol allows.
    Reply(ReplyTrouble),
    /// `ER` answered `code` (non-zero) to a request sent outside the controller.
    Arm { code: i32 },
    /// No reply to a request sent outside the controller within its deadline (frame time).
    NoReply { waited_us: u64 },
}

impl<C: fmt::Display, L: fmt::Display> fmt::Display for Failure<C, L> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Camera(e) => write!(f, "camera: {e}"),
            Failure::BadFrames {
                bad,
                window,
                max,
                last,
            } => write!(
                f,
                "camera: {bad} bad frames in the last {window} pulled (at most {max} allowed); the last: {last}"
            ),
            Failure::Frame { seq, error } => write!(f, "frame {seq}: {error}"),
            Failure::Link(e) => write!(f, "serial: {e}"),
            Failure::Reply(t) => write!(f, "serial: {t}"),
            Failure::Arm { code } => write!(
                f,
                "the arm controller answers ER with {code} ({})",
                servo_hal::reply::ErReply { code: *code }.meaning()
            ),
            Failure::NoReply { waited_us } => write!(
                f,
                "no reply to ER from the arm controller within {} ms of frame time",
                waited_us / 1000
            ),
        }
    }
}

/// The numbers of a finished run: what the result line says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunResult {
    pub ending: Ending,
    /// Look-and-move iterations (MJ batches released).
    pub iterations: u32,
    /// Frames pulled from the camera.
    pub frames: u64,
    /// e = c_obj − c_g (px) on the last decision frame that saw both markers.
    pub error_px: Option<[f32; 2]>,
    /// Track mode: the convergences of the run (`None` in once mode).
    pub convergences: Option<u32>,
}

impl RunResult {
    /// |e| (px) of [`RunResult::error_px`].
    pub fn error_norm_px(&self) -> Option<f32> {
        self.error_px.map(|[u, v]| libm::hypotf(u, v))
    }
}

/// `{:.1}` of a value, or `none`.
struct OrNone(Option<f32>);

impl fmt::Display for OrNone {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(v) => write!(f, "{v:.1}"),
            None => f.write_str("none"),
        }
    }
}

impl fmt::Display for RunResult {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let e = OrNone(self.error_norm_px());
        match self.ending {
            Ending::Converged => write!(
                f,
                "result: converged iterations={} error_px={e} frames={}",
                self.iterations, self.frames
            ),
            other => {
                let form = if other.is_clean() {
                    "stopped"
                } else {
                    "failed"
                };
                write!(f, "result: {form} reason={} ", other.word())?;
                if let Ending::Fault(FaultReason::AcquireTimeout { missing, .. }) = other {
                    write!(f, "missing={missing} ")?;
                }
                write!(f, "iterations={} error_px={e} error_uv=", self.iterations)?;
                match self.error_px {
                    Some([u, v]) => write!(f, "{u:.1},{v:.1}")?,
                    None => f.write_str("none")?,
                }
                write!(f, " frames={}", self.frames)?;
                match self.convergences {
                    Some(c) => write!(f, " convergences={c}"),
                    None => Ok(()),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use std::format;
    use std::string::ToString;

    #[test]
    fn result_lines() {
        let r = RunResult {
            ending: Ending::Converged,
            iterations: 10,
            frames: 120,
            error_px: Some([-2.3, -3.0]),
            convergences: None,
        };
        assert_eq!(
            r.to_string(),
            "result: converged iterations=10 error_px=3.8 frames=120"
        );
        let r = RunResult {
            ending: Ending::Fault(FaultReason::MarkerLost),
            ..r
        };
        assert_eq!(
            r.to_string(),
            "result: failed reason=marker_lost iterations=10 error_px=3.8 error_uv=-2.3,-3.0 frames=120"
        );
        let r = RunResult {
            ending: Ending::Stopped(StopReason::Signal),
            error_px: None,
            ..r
        };
        assert_eq!(
            r.to_string(),
            "result: stopped reason=signal iterations=10 error_px=none error_uv=none frames=120"
        );
    }

    /// Issue 25: every clean ending says `stopped` with its word; a stop that lost an output
    /// and a run not ended yet say `failed`.
    #[test]
    fn clean_stops_say_stopped_and_only_faults_say_failed() {
        let line = |ending| {
            RunResult {
                ending,
                iterations: 2,
                frames: 40,
                error_px: Some([3.0, -4.0]),
                convergences: None,
            }
            .to_string()
        };
        let tail = "iterations=2 error_px=5.0 error_uv=3.0,-4.0 frames=40";
        for (ending, head) in [
            (Ending::Stopped(StopReason::Signal), "stopped reason=signal"),
            (
                Ending::Stopped(StopReason::DryRun),
                "stopped reason=dry_run",
            ),
            (
                Ending::Stopped(StopReason::Operator),
                "stopped reason=operator",
            ),
            (Ending::MaxFrames, "stopped reason=max_frames"),
            (
                Ending::Stopped(StopReason::OutputLost),
                "failed reason=output_lost",
            ),
            (
                Ending::Stopped(StopReason::NotEnded),
                "failed reason=not_ended",
            ),
            (Ending::Fault(FaultReason::Link), "failed reason=link"),
        ] {
            assert_eq!(line(ending), format!("result: {head} {tail}"));
        }
        for r in StopReason::ALL {
            assert_eq!(StopReason::from_word(r.as_str()), Some(r));
        }
    }

    #[test]
    fn track_and_acquire_timeout_lines() {
        use crate::control::MarkerSet;
        use crate::perception::Marker;
        let r = RunResult {
            ending: Ending::Stopped(StopReason::Signal),
            iterations: 31,
            frames: 4000,
            error_px: Some([0.3, -0.4]),
            convergences: Some(3),
        };
        assert_eq!(
            r.to_string(),
            "result: stopped reason=signal iterations=31 error_px=0.5 error_uv=0.3,-0.4 frames=4000 convergences=3"
        );
        let r = RunResult {
            ending: Ending::Fault(FaultReason::ReplyTimeout),
            ..r
        };
        assert_eq!(
            r.to_string(),
            "result: failed reason=reply_timeout iterations=31 error_px=0.5 error_uv=0.3,-0.4 frames=4000 convergences=3"
        );
        let missing = MarkerSet::EMPTY.with(Marker::Object);
        let r = RunResult {
            ending: Ending::Fault(FaultReason::AcquireTimeout {
                missing,
                effector_candidates: 0,
            }),
            iterations: 0,
            frames: 302,
            error_px: None,
            convergences: None,
        };
        assert_eq!(
            r.to_string(),
            "result: failed reason=acquire_timeout missing=object iterations=0 error_px=none error_uv=none frames=302"
        );
    }
}
