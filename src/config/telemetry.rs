//! `[telemetry]` of the servo config: the run's output files and how they are kept.
//!
//! Owns: [`TelemetryConfig`] (the iteration lines on stdout, the JSON-lines telemetry file,
//! the serial transcript, and their rotation policy) and its checks, each naming its key.
//! Never: opens a file (the binary's logger does, at start-up, naming it in the error).
use std::path::PathBuf;
use std::prelude::rust_2021::*;

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TelemetryConfig {
    /// One human-readable line per look-and-move iteration on stdout.
    pub iterations: bool,
    /// JSON lines, one record per frame.
    pub json: Option<PathBuf>,
    /// Every byte written to the serial link, one command per line.
    pub transcript: Option<PathBuf>,
    /// Size (MB = 10^6 bytes) at which the telemetry file or the transcript is rotated, as
    /// logrotate numbers files: `FILE` → `FILE.1` → … → `FILE.<keep_files>`. A start rotates
    /// too, so every run begins a new `FILE` and the earlier runs' files are kept.
    pub max_file_mb: u64,
    /// Rotated files kept of each (`FILE.1` newest .. `FILE.<keep_files>` oldest); the one
    /// that would become `FILE.<keep_files + 1>` is deleted, and that is said on stderr.
    pub keep_files: u16,
}

impl Default for TelemetryConfig {
    fn default() -> Self {
        TelemetryConfig {
            iterations: true,
            json: None,
            transcript: None,
            max_file_mb: 256,
            keep_files: 8,
        }
    }
}

impl TelemetryConfig {
    pub fn check(&self) -> Result<(), String> {
        if !(1..=1_000_000).contains(&self.max_file_mb) {
            return Err(format!(
                "telemetry.max_file_mb: {} is out of range (1..=1000000)",
                self.max_file_mb
            ));
        }
        if !(1..=999).contains(&self.keep_files) {
            return Err(format!(
                "telemetry.keep_files: {} is out of range (1..=999)",
                self.keep_files
            ));
        }
        Ok(())
    }

    /// [`TelemetryConfig::max_file_mb`] in bytes.
    pub fn max_file_bytes(&self) -> u64 {
        self.max_file_mb.saturating_mul(1_000_000)
    }
}
