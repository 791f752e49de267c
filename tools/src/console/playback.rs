//! The timeline of a recording shown by the console (`--recording DIR`): play, pause, seek.
//!
//! Owns: [`Playback`], shared by the grabbing thread (which asks it which recorded frame to
//! show next) and the HTTP workers (`POST /api/playback`: `playing` true/false, `position`
//! 0..frames−1), and its JSON. Playing steps one recorded frame per grab (the console's
//! free-running pace) and wraps at the end; paused, the frame shown stays (the page then
//! re-analyses it only when the tuning changes); a seek shows its frame at once, playing or
//! not.
//! Never: reads the recording (the grabber does), or changes a frame.

use super::tuning::{self, InputError};
use serde_json::{json, Map, Value};
use std::sync::{Mutex, MutexGuard};

#[derive(Debug)]
struct State {
    playing: bool,
    position: usize,
    /// The position last handed to the grabber (None: none yet, or a seek since).
    shown: Option<usize>,
}

/// Where a recording's playback is.
#[derive(Debug)]
pub struct Playback {
    frames: usize,
    state: Mutex<State>,
}

impl Playback {
    /// A playback of `frames` (≥ 1) recorded frames, playing from the first.
    pub fn new(frames: usize) -> Playback {
        Playback {
            frames: frames.max(1),
            state: Mutex::new(State {
                playing: true,
                position: 0,
                shown: None,
            }),
        }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The position to show next, or None when the one shown stays (paused, no seek).
    pub fn next(&self) -> Option<usize> {
        let mut s = self.lock();
        if s.playing {
            if let Some(shown) = s.shown {
                s.position = (shown + 1) % self.frames;
            }
        }
        if s.shown == Some(s.position) {
            return None;
        }
        s.shown = Some(s.position);
        Some(s.position)
    }

    /// `POST /api/playback`: `playing` and/or `position`, each optional.
    pub fn control(&self, body: &Map<String, Value>) -> Result<Value, InputError> {
        tuning::only(body, &["playing", "position"])?;
        let playing = match body.get("playing") {
            None | Some(Value::Null) => None,
            Some(Value::Bool(b)) => Some(*b),
            Some(v) => {
                return Err(InputError::new(
                    "playing",
                    format!("{v} is not true or false"),
                ))
            }
        };
        let last = self.frames - 1;
        let position = match body.get("position") {
            None | Some(Value::Null) => None,
            Some(v) => match v.as_u64() {
                Some(p) if p <= last as u64 => Some(p as usize),
                _ => {
                    return Err(InputError::new(
                        "position",
                        format!("{v} is not a frame of the recording (0..={last})"),
                    ))
                }
            },
        };
        let mut s = self.lock();
        if let Some(p) = playing {
            s.playing = p;
        }
        if let Some(p) = position {
            s.position = p;
            s.shown = None;
        }
        drop(s);
        Ok(self.to_json())
    }

    /// `{frames, playing, position}` (`position`: the frame shown or about to be).
    pub fn to_json(&self) -> Value {
        let s = self.lock();
        json!({ "frames": self.frames, "playing": s.playing, "position": s.position })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(v: Value) -> Map<String, Value> {
        v.as_object().cloned().unwrap()
    }

    #[test]
    fn play_steps_and_wraps_pause_holds_seek_shows_at_once() {
        let p = Playback::new(3);
        assert_eq!(
            [p.next(), p.next(), p.next(), p.next()],
            [Some(0), Some(1), Some(2), Some(0)]
        );
        p.control(&body(json!({"playing": false}))).unwrap();
        assert_eq!([p.next(), p.next()], [None, None]);
        let j = p.control(&body(json!({"position": 2}))).unwrap();
        assert_eq!(j, json!({"frames": 3, "playing": false, "position": 2}));
        assert_eq!([p.next(), p.next()], [Some(2), None]);
        p.control(&body(json!({"playing": true, "position": 1})))
            .unwrap();
        assert_eq!([p.next(), p.next()], [Some(1), Some(2)]);
    }

    #[test]
    fn bad_controls_name_their_field() {
        let p = Playback::new(3);
        for (v, field) in [
            (json!({"position": 3}), "position"),
            (json!({"position": -1}), "position"),
            (json!({"playing": "yes"}), "playing"),
            (json!({"speed": 2}), "speed"),
        ] {
            assert_eq!(p.control(&body(v)).unwrap_err().field, field);
        }
    }
}
