//! How long a run lasts: one approach (`once`) or a service that keeps servoing (`track`), and
//! how long the controller waits for markers it has never seen (issue 14, items 5 and 6).
//!
//! Owns: [`RunSettings`] (`control.mode`, `control.track_move_px`, `control.track_move_frames`,
//! `control.track_still_px`, `control.acquire_timeout_ms`), their defaults and their validation (errors name the key).
//! Never: decides anything itself (the controller's Watch and Acquire states do), or reads a
//! clock (every time here is frame time).

use super::{err, positive, Problem, SettingsError};

/// What the controller does after Done.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RunMode {
    /// One approach: Done ends the run (`result: converged …`). The built-in episode's.
    #[default]
    Once,
    /// Keep servoing: after each convergence the controller watches (State Watch, no motion)
    /// and plans again when the object moves; the run ends only on a stop request
    /// (SIGTERM/SIGINT), a fault or a frame limit.
    Track,
}

impl RunMode {
    /// As the config spells it.
    pub fn as_str(&self) -> &'static str {
        match self {
            RunMode::Once => "once",
            RunMode::Track => "track",
        }
    }
}

/// The run's length and the Acquire timeout (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSettings {
    pub mode: RunMode,
    /// Track mode: the object counts as moved when its image centroid is more than this (px)
    /// from where it was on the frame the controller converged ...
    pub track_move_px: f32,
    /// ... on this many consecutive frames (≥ 1), over which it has come to rest (each frame's
    /// centroid within `track_still_px` of the previous frame's): then the controller plans
    /// again. A cube still sliding is not planned for: the plane net would judge it with the
    /// effector still covering part of it, and the plane it picks would be stale by the end.
    pub track_move_frames: u16,
    /// See `track_move_frames` (px per frame; above the centroid's noise, which is ~0.05 px
    /// on the rig).
    pub track_still_px: f32,
    /// How long Acquire waits for a marker it has never seen (ms of frame time, from the
    /// first frame after the start handshake on which one was missing) before Fault
    /// (`acquire_timeout`), in once mode; 0 = wait forever. Track mode always waits (a
    /// service may start before the cube is placed) and keeps saying what it waits for.
    pub acquire_timeout_ms: u64,
}

/// Longest `acquire_timeout_ms` accepted: one hour (a larger value is most likely a
/// microsecond count written into a millisecond key; 0 waits forever).
pub const ACQUIRE_TIMEOUT_MAX_MS: u64 = 3_600_000;

impl RunSettings {
    /// `once`; in track mode a move of more than 5 px (the default done tolerance) on 3
    /// frames in a row (the default `done_frames`, 0.1 s at 30 Hz: longer than centroid
    /// noise, which is sub-pixel, can fake) is a move; a 10 s acquire timeout: long enough
    /// for the start handshake and a webcam's auto-exposure to settle (a few seconds), short
    /// enough that a cube outside the image (a mistyped `--cube`) ends the run promptly.
    pub const PROGRAM: RunSettings = RunSettings {
        mode: RunMode::Once,
        track_move_px: 5.0,
        track_move_frames: 3,
        track_still_px: 0.25,
        acquire_timeout_ms: 10_000,
    };

    /// The acquire timeout in µs of frame time, `None` when the controller waits forever
    /// (0, or track mode).
    pub fn acquire_timeout_us(&self) -> Option<u64> {
        match (self.mode, self.acquire_timeout_ms) {
            (RunMode::Track, _) | (_, 0) => None,
            (RunMode::Once, ms) => Some(ms.saturating_mul(1000)),
        }
    }

    /// Checks every field, naming it as the config spells it.
    pub fn validate(&self) -> Result<(), SettingsError> {
        positive("track_move_px", self.track_move_px)?;
        if self.track_move_px > 1000.0 {
            return Err(err("track_move_px", Problem::OutOfRange));
        }
        if self.track_move_frames == 0 {
            return Err(err("track_move_frames", Problem::NotPositive));
        }
        positive("track_still_px", self.track_still_px)?;
        if self.track_still_px > self.track_move_px {
            return Err(err("track_still_px", Problem::OutOfRange));
        }
        if self.acquire_timeout_ms > ACQUIRE_TIMEOUT_MAX_MS {
            return Err(err("acquire_timeout_ms", Problem::OutOfRange));
        }
        Ok(())
    }
}

impl Default for RunSettings {
    fn default() -> Self {
        Self::PROGRAM
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_once() {
        let d = RunSettings::default();
        assert_eq!(d.validate(), Ok(()));
        assert_eq!(d.mode, RunMode::Once);
        assert_eq!(d.acquire_timeout_us(), Some(10_000_000));
    }

    #[test]
    fn track_mode_and_zero_wait_forever() {
        let t = RunSettings {
            mode: RunMode::Track,
            ..RunSettings::PROGRAM
        };
        assert_eq!(t.acquire_timeout_us(), None);
        let z = RunSettings {
            acquire_timeout_ms: 0,
            ..RunSettings::PROGRAM
        };
        assert_eq!(z.acquire_timeout_us(), None);
    }

    #[test]
    fn bad_values_name_their_key() {
        let p = RunSettings::PROGRAM;
        for (s, field) in [
            (
                RunSettings {
                    track_move_px: 0.0,
                    ..p
                },
                "track_move_px",
            ),
            (
                RunSettings {
                    track_move_px: f32::NAN,
                    ..p
                },
                "track_move_px",
            ),
            (
                RunSettings {
                    track_move_px: 5000.0,
                    ..p
                },
                "track_move_px",
            ),
            (
                RunSettings {
                    track_move_frames: 0,
                    ..p
                },
                "track_move_frames",
            ),
            (
                RunSettings {
                    track_still_px: 0.0,
                    ..p
                },
                "track_still_px",
            ),
            (
                RunSettings {
                    track_still_px: 6.0,
                    ..p
                },
                "track_still_px",
            ),
            (
                RunSettings {
                    acquire_timeout_ms: ACQUIRE_TIMEOUT_MAX_MS + 1,
                    ..p
                },
                "acquire_timeout_ms",
            ),
        ] {
            assert_eq!(s.validate().map_err(|e| e.field), Err(field), "{s:?}");
        }
    }
}
