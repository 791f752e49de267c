//! Replaying a recording through the core: the same `Runner` on the recorded inputs.
//!
//! Owns: [`replay`] (a recording, its config and a controller → every step run again, the
//! bytes compared when asked, the first [`Divergence`]), the recorded config
//! ([`recorded_config`]) and the firmware's controller for it ([`build_controller`]). Used by
//! `servo-tools replay` and by the tests that keep lab runs as fixtures.
//! Never: takes an input from anywhere but the recording (see [`super::tape`]).

use std::format;
use std::prelude::rust_2021::*;
use std::rc::Rc;

use crate::config::Config;
use crate::control::{ApproachPolicy, Controller, LearnedPlane, Telemetry};
use crate::runner::{CameraLimits, Ending, RunOptions, RunResult, Runner, Seams, Step, StopReason};
use servo_models::ServoModel;

use super::tape::{Divergence, SharedTape, Tape, TapeCamera, TapeEdges, TapeLink, TapePerception};
use super::Recording;

/// What one replay produced.
pub struct Replayed {
    pub result: RunResult,
    /// Telemetry of every step that went through the controller, with its step index.
    pub telemetry: Vec<(u64, Telemetry)>,
    pub divergence: Option<Divergence>,
    pub perception_differs: u64,
    /// Steps replayed (all, unless a divergence or a gap ended the replay first).
    pub steps: usize,
    /// The replay stopped at a step missing from an incomplete recording.
    pub gap_at: Option<u64>,
}

/// The config, and the model the recording needs.
pub fn recorded_config(rec: &Recording) -> Result<Config, String> {
    crate::config::parse(
        &rec.header.config_toml,
        &format!("{} (HEAD chunk)", rec.file.display()),
    )
    .map_err(|e| e.to_string())
}

/// Replays `rec` with `controller` (built from the recorded config's settings).
pub fn replay<A: ApproachPolicy>(
    rec: &Rc<Recording>,
    cfg: &Config,
    controller: Controller<A, LearnedPlane>,
    check: bool,
    use_frames: bool,
) -> Result<Replayed, String> {
    let tape: SharedTape = Tape::new(rec.clone(), check, use_frames);
    let perception = if use_frames && rec.header.frames {
        let settings = cfg.perception_settings();
        Some(
            servo_hal::boxed::new_in_place(|slot| {
                crate::perception::Perception::init_in_place(slot, &settings)
            })
            .map_err(|e| format!("markers: {e}"))?,
        )
    } else {
        None
    };
    let mut perceive = TapePerception {
        tape: tape.clone(),
        perception,
    };
    let seams = Seams::new(
        TapeCamera::new(tape.clone()),
        TapeLink::new(tape.clone(), rec.header.pending_reply.clone()),
    );
    let mut seams = seams;
    if !rec.header.pending_reply.is_empty() {
        // The bytes pending at the loop's start go into the intake first, as they did.
        seams
            .poll_reply()
            .map_err(|r| format!("pending reply bytes: {}", r.as_str()))?;
    }
    let max_frames = rec
        .header
        .max_frames
        .map(|m| m.saturating_sub(rec.header.frames_before));
    // The recording's seams start after the frames the start-up pulled: the loop has the
    // start-up grace the recorded run had left.
    let limits = cfg.camera.limits();
    let before = u16::try_from(rec.header.frames_before).unwrap_or(u16::MAX);
    let mut runner = Runner::with_perceive(
        seams,
        &mut perceive,
        controller,
        RunOptions {
            camera_timeout_us: cfg.camera.timeout_ms.saturating_mul(1000),
            max_frames,
            camera: CameraLimits {
                first_frame_timeout_us: 0,
                startup_grace_frames: limits.startup_grace_frames.saturating_sub(before),
                ..limits
            },
        },
    );
    let mut edges = TapeEdges {
        tape: tape.clone(),
        held_back: if rec.header.dry_run {
            StopReason::DryRun
        } else {
            StopReason::Operator
        },
    };
    // A stop the host asked for: the recorded ending's word says why (a signal unless the
    // recording ended with another stop's word).
    let asked = StopReason::from_word(&rec.end.ending)
        .filter(|r| matches!(r, StopReason::Signal | StopReason::OutputLost))
        .unwrap_or(StopReason::Signal);
    let mut telemetry = Vec::new();
    let mut steps = 0;
    let mut gap_at = None;
    for (at, s) in rec.steps.iter().enumerate() {
        if s.index != at as u64 {
            gap_at = Some(at as u64);
            break;
        }
        tape.borrow_mut().begin(at);
        if s.stop_requested && !runner.controller().stop_requested() {
            runner.request_stop(asked);
        }
        let ended = match runner.step_with(&mut edges) {
            Step::Frame(r) => {
                telemetry.push((s.index, r.telemetry));
                r.ending.is_some()
            }
            Step::Ended(_) => true,
        };
        tape.borrow_mut().end();
        steps = at + 1;
        if let Some(bad) = tape.borrow_mut().bad_recording.take() {
            return Err(bad);
        }
        if tape.borrow().divergence.is_some() {
            break;
        }
        if ended && at + 1 < rec.steps.len() {
            tape.borrow_mut().diverge(
                format!(
                    "the replay ended here ({}), the recording has {} more step(s)",
                    runner.result().ending.word(),
                    rec.steps.len() - at - 1
                ),
                None,
            );
            break;
        }
    }
    let mut result = runner.result();
    result.frames += rec.header.frames_before;
    let complete = rec.end.complete() && gap_at.is_none();
    if check && complete && tape.borrow().divergence.is_none() && steps == rec.steps.len() {
        let word = result.ending.word();
        // Before issue 25 every stop was recorded as `stopped`.
        let old_stop = rec.end.ending == "stopped" && matches!(result.ending, Ending::Stopped(_));
        if word != rec.end.ending && !old_stop && runner.ending().is_some() {
            tape.borrow_mut().diverge(
                format!("the replay ended {word}, the recording {}", rec.end.ending),
                None,
            );
        }
    }
    let t = tape.borrow();
    Ok(Replayed {
        result,
        telemetry,
        divergence: t.divergence.clone(),
        perception_differs: t.perception_differs,
        steps,
        gap_at,
    })
}

/// The controller the firmware built from the recorded config and `model`.
pub fn build_controller(
    cfg: &Config,
    rec: &Recording,
    model: &ServoModel,
) -> Result<Controller, String> {
    let mut settings = cfg.control_settings();
    if rec.header.dry_run {
        settings.speed = None;
    }
    Controller::new(&settings, model).map_err(|e| format!("control.{e}"))
}

/// The identity replay the firmware's own recording needs: its config, the compiled-in model
/// (refused, naming both hashes, when the recording was made with another), its controller.
pub fn replay_identity(rec: &Rc<Recording>, use_frames: bool) -> Result<Replayed, String> {
    let cfg = recorded_config(rec)?;
    let compiled = super::model_sha256(&servo_models::DEFAULT);
    if compiled != rec.header.model_sha256 {
        return Err(format!(
            "{} was recorded with the model sha256 {}, this build has {compiled}",
            rec.file.display(),
            rec.header.model_sha256
        ));
    }
    let controller = build_controller(&cfg, rec, &servo_models::DEFAULT)?;
    replay(rec, &cfg, controller, true, use_frames)
}
