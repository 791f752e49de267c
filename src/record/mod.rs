//! The recording format of `servo --record DIR`, read by `servo-tools replay DIR`.
//!
//! Owns: what a recording holds and its byte layout (version [`VERSION`]), the chunk framing
//! with a sequence number and a CRC-32 per chunk ([`chunk`]), the per-step record of
//! everything that entered the core ([`StepRecord`], [`step`]), the header and end records
//! ([`Header`], [`End`]), the model identity hash ([`model_sha256`]), and the reader that
//! validates every byte ([`read_dir`]; the chunks against each other in `consistency`, the
//! file opened as a regular file only in `file`). It lives in the `servo` library (std feature, like [`crate::config`])
//! because both the firmware (which writes) and `servo-tools` (which reads) need it, and it
//! is made of the core's own types (features, batches, reply bytes); `servo-hal` cannot see
//! those.
//! Never: used by the core; allocates a length read from a file before bounding it; panics
//! on any input.
//!
//! # Format (version 2)
//! A recording is a directory holding one file, [`FILE_NAME`] (`run.srec`):
//! ```text
//! file   = "SERVOREC" (8 bytes)  version: u16 LE (= 2)  reserved: u16 (= 0)  chunk*
//! chunk  = kind: 4 ASCII bytes  len: u32 LE (payload bytes)  seq: u32 LE  crc: u32 LE  payload
//!          seq = the chunk's place in the file (HEAD = 0, then 1, 2, …)
//!          crc = CRC-32 (IEEE) of kind ‖ len ‖ seq ‖ payload; len ≤ the kind's bound
//! ```
//! Chunks, in order: one `HEAD` (JSON [`Header`]: firmware version, the model's SHA-256, the
//! effective config as `servo --print-config` prints it, whether frames are recorded, the
//! host's inputs before the loop), then per loop step one `STEP` ([`StepRecord`], binary,
//! see [`step`]) and, when frames are recorded and the loop could take the frame, one `FRAM`
//! (the step's index, seq, t_us, width, height, codec = 1 (LZ4 block), raw length, the
//! compressed YUYV bytes), and last one `END ` (JSON [`End`]: counts, whether the recording
//! is complete, the result line). The reader refuses, naming the file, the chunk (index,
//! kind, byte offset) and what is wrong: a missing `END ` (the firmware killed), a cut chunk,
//! a bad CRC, an unknown kind or version, a reserved field not zero, a chunk whose sequence
//! number is not its place (a chunk cut out, repeated or moved: each has its own good CRC),
//! a `STEP` out of order, counts in `END ` that are not what the file holds, a frame that
//! does not inflate to its size or does not match its step's pull, a file that is not a
//! regular file.
//! Incomplete recordings (the loop could not hand a step to the writer, or the size cap was
//! reached) say so in `END `; the steps up to the first one missing replay exactly. A frame
//! the loop could not take is replayed from its features.
//!
//! Version 1 (before issue 24) had no `seq` (chunk = kind len crc payload, crc of kind ‖ len
//! ‖ payload); it is still read, with every check but the sequence numbers: the counts of
//! `END ` and the steps' order still catch a `STEP` cut out, repeated or moved, and a `FRAM`
//! cut out or repeated (two `FRAM` chunks swapped are the same recording there).

use std::format;
use std::prelude::rust_2021::*;

pub mod chunk;
mod consistency;
mod file;
pub mod replay;
pub mod step;
pub mod tape;

mod reader;

pub use chunk::{ChunkKind, RecordError};
pub use file::read_regular;
pub use reader::{read_bytes, read_dir, read_file, Recording, MAX_FILE_BYTES};
pub use step::{
    FrameMark, PerceptionOutcome, Pull, ReadOutcome, ReleaseMark, StepRecord, WriteOutcome,
};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The file inside a recording directory.
pub const FILE_NAME: &str = "run.srec";
/// The first bytes of a recording.
pub const MAGIC: [u8; 8] = *b"SERVOREC";
/// The format version this build writes and reads.
pub const VERSION: u16 = 2;
/// Codec number of an LZ4 block (lz4_flex's block format) in a `FRAM` chunk.
pub const CODEC_LZ4: u8 = 1;

/// The `HEAD` chunk: what the run was made with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// `servo` version that recorded (`CARGO_PKG_VERSION`).
    pub firmware: String,
    /// [`model_sha256`] of the model the controller ran (hex).
    pub model_sha256: String,
    /// The effective config as `servo --print-config` prints it.
    pub config_toml: String,
    /// Frames recorded (`FRAM` chunks) or features only.
    pub frames: bool,
    /// `--dry-run`: the controller's start batch had no `SP` (see `app::startup`).
    pub dry_run: bool,
    /// `--max-frames`, if given.
    pub max_frames: Option<u64>,
    /// Frames the start-up moves pulled before the loop (the seams' count at the loop's start).
    pub frames_before: u64,
    /// Reply bytes received but not yet terminated when the loop started.
    pub pending_reply: Vec<u8>,
}

/// The `END ` chunk: how the recording ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct End {
    /// Steps the loop ran.
    pub steps: u64,
    /// Steps in the file.
    pub steps_written: u64,
    /// Steps the loop could not hand to the writer (its queue was full).
    pub steps_missed: u64,
    /// Frames in the file.
    pub frames_written: u64,
    /// Frames the loop could not take (no free buffer): replayed from their features.
    pub frames_missed: u64,
    /// The size cap (`record.max_mb`) was reached: nothing after `steps_written` was written.
    pub truncated: bool,
    /// The run's ending word (`converged`, a fault reason, a stop reason such as `signal`,
    /// `max_frames`; `stopped` for any stop before issue 25).
    pub ending: String,
    /// The result line the firmware printed.
    pub result: String,
}

impl End {
    /// Every step is in the file.
    pub fn complete(&self) -> bool {
        self.steps_missed == 0 && !self.truncated && self.steps_written == self.steps
    }
}

/// SHA-256 of every weight and range of `model` (f32 little-endian, in field order), hex: the
/// identity of a model, the same for the compiled-in one and one read from a file.
pub fn model_sha256(model: &servo_models::ServoModel) -> String {
    fn net<const I: usize, const H: usize, const O: usize>(
        h: &mut Sha256,
        n: &servo_models::MlpWeights<I, H, O>,
    ) {
        let mut f = |v: f32| h.update(v.to_le_bytes());
        n.w_hidden.iter().flatten().for_each(|&v| f(v));
        n.b_hidden.iter().for_each(|&v| f(v));
        n.w_out.iter().flatten().for_each(|&v| f(v));
        n.b_out.iter().for_each(|&v| f(v));
        for &(a, b) in n.input_range.iter().chain(n.output_range.iter()) {
            f(a);
            f(b);
        }
    }
    let mut h = Sha256::new();
    h.update([I_SIZES.0 as u8, I_SIZES.1 as u8]);
    net(&mut h, &model.plane);
    net(&mut h, &model.plane_image);
    for zone in &model.approach {
        for n in zone {
            net(&mut h, n);
        }
    }
    // The depth goal (issue 14): a model without one hashes as before it existed.
    if let Some(g) = &model.goal {
        h.update(b"goal");
        for &(a, b) in &g.input_range {
            h.update(a.to_le_bytes());
            h.update(b.to_le_bytes());
        }
        g.coef
            .iter()
            .flatten()
            .for_each(|v| h.update(v.to_le_bytes()));
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Hidden sizes of the compiled-in model types (part of the hash: same numbers, other shape).
const I_SIZES: (usize, usize) = (servo_models::PLANE_HIDDEN, servo_models::APPROACH_HIDDEN);

#[cfg(test)]
mod tests;
