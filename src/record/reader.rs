//! Reading a recording back: every chunk checked, every field bounded.
//!
//! Owns: [`Recording`] (header, steps in order, the frames by step, the end record) and
//! [`read_dir`] / [`read_file`] / [`read_bytes`]. Every frame is inflated once to check it,
//! into one buffer; frames stay compressed until asked for
//! ([`RecordedFrame::decompress_into`]): a long recording is not held inflated.
//! Never: allocates a length from the file before bounding it; accepts a recording without
//! its `HEAD` first and its `END ` last, or one whose chunks do not add up (see
//! [`super::consistency`]).

use std::format;
use std::prelude::rust_2021::*;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use std::io::Read;

use super::chunk::{chunks, file_version, Chunk, ChunkKind, RecordError, FILE_HEADER_LEN};
use super::consistency;
use super::file::{open_regular, read_rest};
use super::step::{Bytes, StepRecord};
use super::{End, Header, CODEC_LZ4, FILE_NAME};
use crate::perception::{MAX_HEIGHT, MAX_WIDTH};

/// One recorded frame (YUYV), still compressed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordedFrame {
    pub seq: u32,
    pub t_us: u64,
    pub width: u16,
    pub height: u16,
    raw_len: usize,
    compressed: Vec<u8>,
    /// Where it came from, for errors found when it is inflated.
    chunk: (usize, u64),
}

impl RecordedFrame {
    /// Inflates the frame into `buf` (resized to its length).
    pub fn decompress_into(&self, file: &Path, buf: &mut Vec<u8>) -> Result<(), RecordError> {
        buf.resize(self.raw_len, 0);
        match lz4_flex::block::decompress_into(&self.compressed, buf) {
            Ok(n) if n == self.raw_len => Ok(()),
            Ok(n) => Err(self.error(
                file,
                format!("the frame inflates to {n} bytes, not {}", self.raw_len),
            )),
            Err(e) => Err(self.error(file, format!("the frame does not inflate: {e}"))),
        }
    }

    fn error(&self, file: &Path, what: String) -> RecordError {
        RecordError {
            file: file.to_path_buf(),
            chunk: Some((self.chunk.0, Some(ChunkKind::Frame))),
            offset: self.chunk.1,
            what,
        }
    }
}

/// A recording, read and checked.
#[derive(Clone, Debug)]
pub struct Recording {
    pub file: PathBuf,
    pub header: Header,
    pub steps: Vec<StepRecord>,
    /// Frames by step index.
    pub frames: HashMap<u64, RecordedFrame>,
    pub end: End,
    /// The size of the file (bytes).
    pub bytes: u64,
}

/// The largest recording read: the largest the firmware writes (`record.max_mb` ≤ 1,000,000,
/// MB = 10^6 bytes). A regular file whose first bytes are a recording's header is read whole:
/// the memory it takes is its size, as a valid recording of that size needs.
pub const MAX_FILE_BYTES: u64 = 1_000_000 * 1_000_000;

/// Reads `DIR/run.srec`.
pub fn read_dir(dir: &Path) -> Result<Recording, RecordError> {
    read_file(&dir.join(FILE_NAME))
}

/// Reads one recording file: a regular file (a FIFO, a device or a link to one is refused
/// without waiting or reading), its header checked before the rest is read.
pub fn read_file(file: &Path) -> Result<Recording, RecordError> {
    let err = |what: String| RecordError {
        file: file.to_path_buf(),
        chunk: None,
        offset: 0,
        what,
    };
    let (mut f, len) = open_regular(file).map_err(&err)?;
    if len > MAX_FILE_BYTES {
        return Err(err(format!(
            "{len} bytes, more than a recording can have ({MAX_FILE_BYTES})"
        )));
    }
    // The header first: a large file that is not a recording is refused after 12 bytes.
    let mut bytes = Vec::with_capacity(FILE_HEADER_LEN);
    f.by_ref()
        .take(FILE_HEADER_LEN as u64)
        .read_to_end(&mut bytes)
        .map_err(|e| err(format!("cannot read: {e}")))?;
    file_version(file, &bytes)?;
    read_rest(&mut f, len, &mut bytes).map_err(&err)?;
    read_bytes(file, &bytes)
}

/// Reads a recording from its bytes (`file` names it in errors): every chunk checked, then
/// the chunks against each other and against the counts of `END `.
pub fn read_bytes(file: &Path, bytes: &[u8]) -> Result<Recording, RecordError> {
    let list = chunks(file, bytes)?;
    let version = file_version(file, bytes)?;
    let err = |c: &Chunk<'_>, what: String| RecordError {
        file: file.to_path_buf(),
        chunk: Some((c.index, Some(c.kind))),
        offset: c.offset,
        what,
    };
    let Some(first) = list.first() else {
        return Err(RecordError {
            file: file.to_path_buf(),
            chunk: Some((0, None)),
            offset: bytes.len() as u64,
            what: "truncated: no chunk after the file header (expected HEAD)".into(),
        });
    };
    if first.kind != ChunkKind::Head {
        return Err(err(first, "the first chunk must be HEAD".into()));
    }
    let header: Header = serde_json::from_slice(first.payload)
        .map_err(|e| err(first, format!("header not understood: {e}")))?;
    let mut steps: Vec<StepRecord> = Vec::new();
    let mut frames = HashMap::new();
    let mut end: Option<End> = None;
    // One buffer to inflate every frame into (a frame that does not inflate is a bad file).
    let mut inflated = Vec::new();
    for c in &list[1..] {
        if end.is_some() {
            return Err(err(c, "a chunk after END".into()));
        }
        match c.kind {
            ChunkKind::Head => return Err(err(c, "a second HEAD".into())),
            ChunkKind::Step => {
                let s = StepRecord::decode_version(c.payload, version)
                    .map_err(|e| err(c, format!("step record: {e}")))?;
                let want = steps.last().map_or(0, |p| p.index + 1);
                // A step the loop could not hand over leaves a gap: allowed (END counts it),
                // but never a step back.
                if s.index < want {
                    return Err(err(
                        c,
                        format!("step {} after step {}", s.index, want.saturating_sub(1)),
                    ));
                }
                steps.push(s);
            }
            ChunkKind::Frame => {
                if !header.frames {
                    return Err(err(
                        c,
                        "a frame, and HEAD says frames are not recorded".into(),
                    ));
                }
                let (step, frame) = decode_frame(c).map_err(|e| err(c, e))?;
                frame.decompress_into(file, &mut inflated)?;
                if frames.insert(step, frame).is_some() {
                    return Err(err(c, format!("a second frame for step {step}")));
                }
            }
            ChunkKind::End => {
                end = Some(
                    serde_json::from_slice(c.payload)
                        .map_err(|e| err(c, format!("end record not understood: {e}")))?,
                );
            }
        }
    }
    let Some(end) = end else {
        return Err(RecordError {
            file: file.to_path_buf(),
            chunk: Some((list.len(), None)),
            offset: bytes.len() as u64,
            what: "truncated: no END chunk (the recording was cut short: was the firmware killed?)"
                .into(),
        });
    };
    let rec = Recording {
        file: file.to_path_buf(),
        header,
        steps,
        frames,
        end,
        bytes: bytes.len() as u64,
    };
    // The END chunk is the last: its place names it in what does not add up.
    let last = &list[list.len() - 1];
    consistency::check(&rec).map_err(|what| err(last, what))?;
    Ok(rec)
}

fn decode_frame(c: &Chunk<'_>) -> Result<(u64, RecordedFrame), String> {
    let mut r = Bytes {
        b: c.payload,
        at: 0,
    };
    let step = r.u64("step")?;
    let seq = r.u32("seq")?;
    let t_us = r.u64("t_us")?;
    let width = r.u16("width")?;
    let height = r.u16("height")?;
    let codec = r.u8("codec")?;
    let raw_len = r.u32("raw length")? as usize;
    if codec != CODEC_LZ4 {
        return Err(format!(
            "codec {codec} (this build reads {CODEC_LZ4}, LZ4 block)"
        ));
    }
    if width > MAX_WIDTH || height > MAX_HEIGHT || width == 0 || height == 0 {
        return Err(format!(
            "frame size {width}×{height} (at most {MAX_WIDTH}×{MAX_HEIGHT})"
        ));
    }
    let want = usize::from(width) * usize::from(height) * 2;
    if raw_len != want {
        return Err(format!(
            "raw length {raw_len}, a {width}×{height} YUYV frame has {want}"
        ));
    }
    let compressed = c.payload[r.at..].to_vec();
    Ok((
        step,
        RecordedFrame {
            seq,
            t_us,
            width,
            height,
            raw_len,
            compressed,
            chunk: (c.index, c.offset),
        },
    ))
}
