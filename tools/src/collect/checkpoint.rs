//! The checkpoints of `servo-tools collect` and `--resume`: a stop keeps what was gathered.
//!
//! Owns: the checkpoint's two files — the data file itself, written with every row so far and
//! an `# incomplete:` line that the trainer refuses, and beside it `OUT.resume.json` (how far
//! the plan got: [`Progress`], the row count, and the plan's fingerprint) — both staged and
//! renamed into place at every checkpoint (so each is whole: the old checkpoint or the new
//! one); reading them back for `--resume` (refused, naming what differs, when the
//! configuration changed or the files do not agree); removing the state file at the end.
//! Never: writes a data file without its marker before the run is complete, resumes a plan
//! other than the one that was stopped, or drops a row that was written.

use super::config::CollectConfig;
use super::data_file::data_file_text;
use super::execution::Progress;
use super::CollectError;
use crate::dataset::{self, Sample, INCOMPLETE_MARK};
use crate::output::Staged;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The state file's format version.
const VERSION: u32 = 1;

/// What `OUT.resume.json` holds.
#[derive(Debug, Serialize, Deserialize)]
struct State {
    version: u32,
    /// The plan and the motion settings the run was made with (resume only the same).
    fingerprint: String,
    /// Rows in the data file at this checkpoint.
    rows: usize,
    /// Planned steps in all (for the message).
    steps: u64,
    progress: Progress,
}

/// The two files of one collect run's checkpoints.
pub struct Checkpoint {
    data: PathBuf,
    state: PathBuf,
    fingerprint: String,
    steps: u64,
}

/// The plan and the settings that decide it: the data file's comment header (protocol, plane
/// sweeps) without its source line, and the motion settings (the floor decides what is
/// skipped).
fn fingerprint(cfg: &CollectConfig) -> String {
    let header: String = data_file_text("", cfg, &[])
        .lines()
        .filter(|l| !l.starts_with("# source:"))
        .collect::<Vec<_>>()
        .join("\n");
    format!("{header}\n{:?}\n{:?}", cfg.motion, cfg.perception)
}

impl Checkpoint {
    /// The checkpoint files of a run writing `out` with `cfg` (`steps`: planned steps).
    pub fn new(out: &Path, cfg: &CollectConfig, steps: u64) -> Checkpoint {
        let mut state = out.as_os_str().to_owned();
        state.push(".resume.json");
        Checkpoint {
            data: out.to_path_buf(),
            state: PathBuf::from(state),
            fingerprint: fingerprint(cfg),
            steps,
        }
    }

    /// The state file's path.
    pub fn state_path(&self) -> &Path {
        &self.state
    }

    /// Writes the checkpoint: every row so far with the marker line, and the progress.
    pub fn save(
        &self,
        source: &str,
        cfg: &CollectConfig,
        progress: &Progress,
        samples: &[Sample],
    ) -> Result<(), CollectError> {
        let text = data_file_text(source, cfg, samples);
        let (comments, rest) = split_header(&text);
        let marked = format!(
            "{comments}{INCOMPLETE_MARK} collect stopped after {} of {} planned steps; \
             continue with `servo-tools collect --resume` (same --config and --out)\n{rest}",
            progress.steps_done, self.steps
        );
        let state = State {
            version: VERSION,
            fingerprint: self.fingerprint.clone(),
            rows: samples.len(),
            steps: self.steps,
            progress: progress.clone(),
        };
        let json = serde_json::to_vec_pretty(&state)
            .map_err(|e| CollectError::run(format!("checkpoint state: {e}")))?;
        let mut staged = Staged::new();
        let fail = |p: &Path, e: std::io::Error| {
            CollectError::run(format!("{}: cannot write the checkpoint: {e}", p.display()))
        };
        staged
            .stage(&self.state, &json)
            .map_err(|e| fail(&self.state, e))?;
        staged
            .stage(&self.data, marked.as_bytes())
            .map_err(|e| fail(&self.data, e))?;
        staged
            .commit()
            .map_err(|e| CollectError::run(e.to_string()))
    }

    /// Reads a stopped run's checkpoint back: its progress and its rows, in order.
    pub fn load(&self) -> Result<(Progress, Vec<Sample>), CollectError> {
        let bad = |m: String| CollectError::Config(format!("--resume: {m}"));
        let json = servo::files::read_text(&self.state, servo::files::CONFIG).map_err(|e| {
            bad(format!(
                "{}: {e} (there is no stopped run to resume: run without --resume)",
                self.state.display()
            ))
        })?;
        let state: State = serde_json::from_str(&json)
            .map_err(|e| bad(format!("{}: not a checkpoint: {e}", self.state.display())))?;
        if state.version != VERSION {
            return Err(bad(format!(
                "{}: checkpoint version {} (this collect writes {VERSION})",
                self.state.display(),
                state.version
            )));
        }
        if state.fingerprint != self.fingerprint {
            return Err(bad(format!(
                "{}: the stopped run used another protocol or [motion]/[perception] settings; \
                 resume with the same --config, or start again without --resume",
                self.state.display()
            )));
        }
        let bytes = servo::files::read(&self.data, servo::files::DATASET)
            .map_err(|e| bad(format!("{}: {e}", self.data.display())))?;
        let text = String::from_utf8_lossy(&bytes);
        if !text.lines().any(|l| l.starts_with(INCOMPLETE_MARK)) {
            return Err(bad(format!(
                "{}: this data file is complete (no `{INCOMPLETE_MARK}` line)",
                self.data.display()
            )));
        }
        let unmarked: String = text
            .lines()
            .filter(|l| !l.starts_with(INCOMPLETE_MARK))
            .map(|l| format!("{l}\n"))
            .collect();
        let data =
            dataset::parse(&self.data, unmarked.as_bytes()).map_err(|e| bad(e.to_string()))?;
        let mut samples: Vec<Sample> = data
            .approach
            .into_iter()
            .map(|(_, a)| Sample::Approach(a))
            .collect();
        samples.extend(data.plane.into_iter().map(|(_, p)| Sample::Plane(p)));
        if samples.len() != state.rows {
            return Err(bad(format!(
                "{} has {} rows, its checkpoint {} says {}",
                self.data.display(),
                samples.len(),
                self.state.display(),
                state.rows
            )));
        }
        Ok((state.progress, samples))
    }

    /// The run is complete: its state file goes (the data file was replaced by the whole one).
    pub fn finish(&self) -> Result<(), CollectError> {
        match std::fs::remove_file(&self.state) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(CollectError::run(format!(
                "{}: cannot remove the finished checkpoint: {e}",
                self.state.display()
            ))),
        }
    }
}

/// The data text's comment lines (up to the column header) and the rest.
fn split_header(text: &str) -> (&str, &str) {
    let mut at = 0;
    for line in text.split_inclusive('\n') {
        if !line.starts_with('#') {
            break;
        }
        at += line.len();
    }
    text.split_at(at)
}
