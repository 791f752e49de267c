//! `[record]` of the servo config: what `servo --record DIR` writes (see `servo::record`).
//!
//! Owns: [`RecordConfig`] (directory, frames on or off, the size cap, the frame buffers) and
//! its checks, each naming its key.
//! Never: opens the directory (the binary does, at start-up, naming it in the error).
use std::path::PathBuf;
use std::prelude::rust_2021::*;

use serde::{Deserialize, Serialize};

/// Most frame buffers the loop may hold for the writer (the binary's queue bound).
pub const MAX_FRAME_BUFFERS: u16 = 16;

/// `[record]`: recording every input of the core (`--record DIR` sets `dir`).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordConfig {
    /// Where to record (`DIR/run.srec`); unset = no recording unless `--record DIR`.
    pub dir: Option<PathBuf>,
    /// Also every frame (YUYV, LZ4-compressed on the writer thread), not only the features.
    pub frames: bool,
    /// Size cap of the file (MB = 10^6 bytes): when reached, nothing more is written and the
    /// recording says it is incomplete (its steps up to there still replay). A cap, not a
    /// ring: a replay needs the run from its first step (the controller's state).
    pub max_mb: u64,
    /// Overwrite an existing `DIR/run.srec` (`--replace-recording`); unset, a start that
    /// would replace one is refused (exit 2) and the recording is left as it is.
    pub replace: bool,
    /// Preallocated frame buffers between the loop and the writer (2..=16): a frame that finds
    /// none free is not recorded (counted; replayed from its features).
    pub frame_buffers: u16,
}

impl Default for RecordConfig {
    fn default() -> Self {
        RecordConfig {
            dir: None,
            frames: false,
            max_mb: 4000,
            replace: false,
            frame_buffers: 8,
        }
    }
}

impl RecordConfig {
    pub fn check(&self) -> Result<(), String> {
        if !(1..=1_000_000).contains(&self.max_mb) {
            return Err(format!(
                "record.max_mb: {} is out of range (1..=1000000)",
                self.max_mb
            ));
        }
        if !(2..=MAX_FRAME_BUFFERS).contains(&self.frame_buffers) {
            return Err(format!(
                "record.frame_buffers: {} is out of range (2..={MAX_FRAME_BUFFERS})",
                self.frame_buffers
            ));
        }
        if self.dir.as_ref().is_some_and(|d| d.as_os_str().is_empty()) {
            return Err("record.dir: must not be empty (leave it out for no recording)".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_bad_key_is_named() {
        let ok = RecordConfig::default();
        assert_eq!(ok.check(), Ok(()));
        let e = |c: RecordConfig| c.check().unwrap_err();
        assert!(e(RecordConfig {
            max_mb: 0,
            ..ok.clone()
        })
        .starts_with("record.max_mb: 0"));
        assert!(e(RecordConfig {
            frame_buffers: 17,
            ..ok.clone()
        })
        .starts_with("record.frame_buffers: 17"));
        assert!(e(RecordConfig {
            dir: Some(PathBuf::new()),
            ..ok.clone()
        })
        .starts_with("record.dir:"));
        let parsed = crate::config::parse("[record]\ndir = \"x\"\nframes = true\n", "t").unwrap();
        assert_eq!(parsed.record.dir, Some(PathBuf::from("x")));
        assert!(parsed.record.frames);
        let bad = crate::config::parse("[record]\nring_seconds = 3\n", "t").unwrap_err();
        assert!(bad.to_string().contains("ring_seconds"), "{bad}");
    }
}
