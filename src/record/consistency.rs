//! The chunks of a recording against each other and against the counts of its `END `.
//!
//! Owns: [`check`], what must add up once every chunk is read on its own: the `STEP` and
//! `FRAM` chunks the file holds are the ones `END ` says were written, no step beyond the
//! steps the loop ran, each frame where its step says it is and matching the step's pull.
//! With version 1's unnumbered chunks these counts are what catches a chunk cut out or
//! repeated; with version 2 they are a second line behind the sequence numbers.
//! Never: reads bytes (the chunks are decoded already), or accepts what the writer cannot
//! have written: each rule below is one the recorder keeps (`src/app/recorder`).

use std::format;
use std::prelude::rust_2021::*;

use super::step::{FrameMark, Pull};
use super::Recording;

/// What does not add up, or `Ok`.
pub fn check(rec: &Recording) -> Result<(), String> {
    let end = &rec.end;
    let steps = rec.steps.len() as u64;
    if steps != end.steps_written {
        return Err(format!(
            "END says {} step(s) were written, the file holds {steps} STEP chunk(s): chunks \
             were cut out or repeated",
            end.steps_written
        ));
    }
    let frames = rec.frames.len() as u64;
    if frames != end.frames_written {
        return Err(format!(
            "END says {} frame(s) were written, the file holds {frames} FRAM chunk(s): \
             chunks were cut out or repeated",
            end.frames_written
        ));
    }
    // Every step the loop ran was written, missed (its queue was full), or cut by the cap.
    let accounted = end.steps_written.checked_add(end.steps_missed);
    let adds_up = match accounted {
        Some(n) if end.truncated => n <= end.steps,
        Some(n) => n == end.steps,
        None => false,
    };
    if !adds_up {
        return Err(format!(
            "END's counts do not add up: {} written + {} missed{} {} steps run",
            end.steps_written,
            end.steps_missed,
            if end.truncated {
                " exceed the"
            } else {
                " are not the"
            },
            end.steps
        ));
    }
    if let Some(last) = rec.steps.last().filter(|s| s.index >= end.steps) {
        return Err(format!(
            "step {} is in the file, END says the loop ran {} step(s)",
            last.index, end.steps
        ));
    }
    if !rec.header.frames {
        if let Some(s) = rec.steps.iter().find(|s| s.frame != FrameMark::NotRecorded) {
            return Err(format!(
                "step {} marks its frame as {}, and HEAD says frames are not recorded",
                s.index,
                if s.frame == FrameMark::Recorded {
                    "recorded"
                } else {
                    "missed"
                }
            ));
        }
    }
    let mut missed_marks = 0u64;
    for s in &rec.steps {
        missed_marks += u64::from(s.frame == FrameMark::Missed);
        let frame = rec.frames.get(&s.index);
        // Under the size cap a step can be written and its frame not: replayed from features.
        let cut = end.truncated && frame.is_none();
        if frame.is_some() != (s.frame == FrameMark::Recorded) && !cut {
            return Err(format!(
                "step {} says its frame is {}, the file {} one",
                s.index,
                if frame.is_some() {
                    "not recorded"
                } else {
                    "recorded"
                },
                if frame.is_some() { "has" } else { "has no" }
            ));
        }
        if let Some(f) = frame {
            let same = s.pull
                == Pull::Frame {
                    seq: f.seq,
                    t_us: f.t_us,
                    width: f.width,
                    height: f.height,
                };
            if !same {
                return Err(format!(
                    "the frame of step {} (seq={} t_us={} {}×{}) is not the frame the step \
                     pulled ({:?})",
                    s.index, f.seq, f.t_us, f.width, f.height, s.pull
                ));
            }
        }
    }
    // A frame whose step is not in the file: only when that step was missed or cut.
    let complete = end.steps_missed == 0 && !end.truncated;
    let orphan = rec
        .frames
        .keys()
        .copied()
        .filter(|k| rec.steps.binary_search_by_key(k, |s| s.index).is_err())
        .filter(|&k| complete || k >= end.steps)
        .min();
    if let Some(k) = orphan {
        return Err(format!(
            "a frame for step {k}, which is not in the file{}",
            if k >= end.steps {
                format!(" (END says the loop ran {} step(s))", end.steps)
            } else {
                String::new()
            }
        ));
    }
    let missed_ok = if complete {
        missed_marks == end.frames_missed
    } else {
        missed_marks <= end.frames_missed
    };
    if !missed_ok {
        return Err(format!(
            "{missed_marks} step(s) mark their frame as missed, END says {} frame(s) were missed",
            end.frames_missed
        ));
    }
    Ok(())
}
