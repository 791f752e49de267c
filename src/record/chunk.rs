//! Chunk framing of a recording: kind, length, CRC-32, payload (see the module doc above).
//!
//! Owns: the chunk kinds and their payload bounds, writing one chunk, splitting a file's
//! bytes into checked chunks, and [`RecordError`] (file, chunk, what is wrong).
//! Never: trusts a length before comparing it with the kind's bound and the bytes left.

use std::format;
use std::prelude::rust_2021::*;

use std::fmt;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use super::{MAGIC, VERSION};

/// Bytes before the first chunk: magic, version, reserved.
pub const FILE_HEADER_LEN: usize = 12;
/// Bytes of a chunk's framing: kind, length, CRC.
pub const CHUNK_HEADER_LEN: usize = 12;

/// What a chunk holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChunkKind {
    Head,
    Step,
    Frame,
    End,
}

impl ChunkKind {
    pub const fn tag(self) -> [u8; 4] {
        match self {
            ChunkKind::Head => *b"HEAD",
            ChunkKind::Step => *b"STEP",
            ChunkKind::Frame => *b"FRAM",
            ChunkKind::End => *b"END ",
        }
    }

    pub fn from_tag(tag: [u8; 4]) -> Option<ChunkKind> {
        [
            ChunkKind::Head,
            ChunkKind::Step,
            ChunkKind::Frame,
            ChunkKind::End,
        ]
        .into_iter()
        .find(|k| k.tag() == tag)
    }

    /// Largest payload of this kind: the header's config text, a step record, a compressed
    /// 1920×1080 YUYV frame (LZ4's worst case) with its fields, the end record.
    pub const fn max_len(self) -> usize {
        match self {
            ChunkKind::Head => 1 << 20,
            ChunkKind::Step => 4096,
            ChunkKind::Frame => 1920 * 1080 * 2 + (1920 * 1080 * 2) / 255 + 64,
            ChunkKind::End => 1 << 16,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ChunkKind::Head => "HEAD",
            ChunkKind::Step => "STEP",
            ChunkKind::Frame => "FRAM",
            ChunkKind::End => "END",
        }
    }
}

/// Where in a recording something is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordError {
    pub file: PathBuf,
    /// Chunk index (0 = the first after the file header) and kind, if the fault is in one.
    pub chunk: Option<(usize, Option<ChunkKind>)>,
    /// Byte offset in the file.
    pub offset: u64,
    pub what: String,
}

impl fmt::Display for RecordError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "recording {}: ", self.file.display())?;
        match self.chunk {
            Some((i, Some(k))) => write!(f, "chunk {i} ({}) at byte {}: ", k.name(), self.offset)?,
            Some((i, None)) => write!(f, "chunk {i} at byte {}: ", self.offset)?,
            None => write!(f, "at byte {}: ", self.offset)?,
        }
        f.write_str(&self.what)
    }
}

impl std::error::Error for RecordError {}

/// The file header: magic, version, reserved.
pub fn file_header() -> [u8; FILE_HEADER_LEN] {
    let mut h = [0u8; FILE_HEADER_LEN];
    h[..8].copy_from_slice(&MAGIC);
    h[8..10].copy_from_slice(&VERSION.to_le_bytes());
    h
}

/// Writes one chunk; returns the bytes written.
pub fn write_chunk(out: &mut impl Write, kind: ChunkKind, payload: &[u8]) -> io::Result<u64> {
    if payload.len() > kind.max_len() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!(
                "{} chunk of {} bytes exceeds its bound",
                kind.name(),
                payload.len()
            ),
        ));
    }
    let tag = kind.tag();
    let len = (payload.len() as u32).to_le_bytes();
    let mut crc = crc32fast::Hasher::new();
    crc.update(&tag);
    crc.update(&len);
    crc.update(payload);
    out.write_all(&tag)?;
    out.write_all(&len)?;
    out.write_all(&crc.finalize().to_le_bytes())?;
    out.write_all(payload)?;
    Ok((CHUNK_HEADER_LEN + payload.len()) as u64)
}

/// One checked chunk of a file's bytes.
pub struct Chunk<'a> {
    pub index: usize,
    pub kind: ChunkKind,
    pub offset: u64,
    pub payload: &'a [u8],
}

/// Splits `bytes` (a whole file) into checked chunks, or names the first fault.
pub fn chunks<'a>(path: &Path, bytes: &'a [u8]) -> Result<Vec<Chunk<'a>>, RecordError> {
    let err = |chunk, offset: usize, what: String| RecordError {
        file: path.to_path_buf(),
        chunk,
        offset: offset as u64,
        what,
    };
    if bytes.len() < FILE_HEADER_LEN || bytes[..8] != MAGIC {
        return Err(err(
            None,
            0,
            "not a servo recording (it does not start with \"SERVOREC\")".into(),
        ));
    }
    let version = u16::from_le_bytes([bytes[8], bytes[9]]);
    if version != VERSION {
        return Err(err(
            None,
            8,
            format!("format version {version}: this build reads version {VERSION} only"),
        ));
    }
    let mut out = Vec::new();
    let mut at = FILE_HEADER_LEN;
    while at < bytes.len() {
        let index = out.len();
        let left = bytes.len() - at;
        if left < CHUNK_HEADER_LEN {
            return Err(err(
                Some((index, None)),
                at,
                format!("truncated: {left} byte(s) where a chunk header needs {CHUNK_HEADER_LEN}"),
            ));
        }
        let tag = [bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]];
        let len = u32::from_le_bytes([bytes[at + 4], bytes[at + 5], bytes[at + 6], bytes[at + 7]]);
        let crc =
            u32::from_le_bytes([bytes[at + 8], bytes[at + 9], bytes[at + 10], bytes[at + 11]]);
        let kind = ChunkKind::from_tag(tag);
        let len = len as usize;
        let body = at + CHUNK_HEADER_LEN;
        let fits = kind.is_some_and(|k| len <= k.max_len());
        if fits && bytes.len() - body < len {
            return Err(err(
                Some((index, kind)),
                at,
                format!(
                    "truncated: the chunk says {len} payload bytes, the file has {} left",
                    bytes.len() - body
                ),
            ));
        }
        // The CRC covers kind and length too: a flipped byte there is a checksum error, not
        // a confusing kind or length.
        let end = if fits {
            body + len
        } else {
            bytes.len().min(body + len)
        };
        let mut h = crc32fast::Hasher::new();
        h.update(&bytes[at..at + 8]);
        h.update(&bytes[body..end]);
        if h.finalize() != crc {
            return Err(err(
                Some((index, kind)),
                at,
                "checksum mismatch (CRC-32 of the chunk differs from the one stored): the file is corrupted".into(),
            ));
        }
        let Some(kind) = kind else {
            return Err(err(
                Some((index, None)),
                at,
                format!("unknown chunk kind \"{}\"", tag.escape_ascii()),
            ));
        };
        if !fits {
            return Err(err(
                Some((index, Some(kind))),
                at,
                format!(
                    "{len} payload bytes exceed the {} bound of {}",
                    kind.name(),
                    kind.max_len()
                ),
            ));
        }
        out.push(Chunk {
            index,
            kind,
            offset: at as u64,
            payload: &bytes[body..end],
        });
        at = end;
    }
    Ok(out)
}
