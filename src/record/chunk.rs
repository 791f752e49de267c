//! Chunk framing of a recording: kind, length, CRC-32, payload (see the module doc above).
//!
//! Owns: the chunk kinds and their payload bounds, the file header's check, writing one
//! chunk, splitting a file's bytes into checked chunks (version 2 numbered, version 1 as it
//! was), and [`RecordError`] (file, chunk, what is wrong).
//! Never: trusts a length before comparing it with the kind's bound and the bytes left, or a
//! chunk's place in the file before its sequence number says it is there.

use std::format;
use std::prelude::rust_2021::*;

use std::fmt;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use super::{MAGIC, VERSION};

const _: () = assert!(VERSION == 2, "READS names the versions this build reads");

/// Bytes before the first chunk: magic, version, reserved.
pub const FILE_HEADER_LEN: usize = 12;
/// Bytes of a chunk's framing: kind, length, sequence number, CRC.
pub const CHUNK_HEADER_LEN: usize = 16;
/// Bytes of a version-1 chunk's framing: kind, length, CRC (no sequence number).
pub const CHUNK_HEADER_LEN_V1: usize = 12;
/// The versions this build reads (it writes [`VERSION`]).
pub const READS: [u16; 2] = [1, VERSION];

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

/// Writes one chunk, numbered `seq` (0 for the `HEAD`, one more for each chunk after it);
/// returns the bytes written.
pub fn write_chunk(
    out: &mut impl Write,
    kind: ChunkKind,
    seq: u32,
    payload: &[u8],
) -> io::Result<u64> {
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
    let mut head = [0u8; CHUNK_HEADER_LEN];
    head[..4].copy_from_slice(&kind.tag());
    head[4..8].copy_from_slice(&(payload.len() as u32).to_le_bytes());
    head[8..12].copy_from_slice(&seq.to_le_bytes());
    let mut crc = crc32fast::Hasher::new();
    crc.update(&head[..12]);
    crc.update(payload);
    head[12..].copy_from_slice(&crc.finalize().to_le_bytes());
    out.write_all(&head)?;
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

/// The format version of a file's bytes (its header checked: magic, a version this build
/// reads, the reserved field zero).
pub fn file_version(path: &Path, bytes: &[u8]) -> Result<u16, RecordError> {
    let err = |offset: u64, what: String| RecordError {
        file: path.to_path_buf(),
        chunk: None,
        offset,
        what,
    };
    if bytes.len() < FILE_HEADER_LEN || bytes[..8] != MAGIC {
        return Err(err(
            0,
            "not a servo recording (it does not start with \"SERVOREC\")".into(),
        ));
    }
    let version = u16::from_le_bytes([bytes[8], bytes[9]]);
    if !READS.contains(&version) {
        return Err(err(
            8,
            format!("format version {version}: this build reads versions 1 and {VERSION}"),
        ));
    }
    let reserved = u16::from_le_bytes([bytes[10], bytes[11]]);
    if reserved != 0 {
        return Err(err(
            10,
            format!("the header's reserved field is {reserved:#06x}, it must be 0"),
        ));
    }
    Ok(version)
}

/// Splits `bytes` (a whole file) into checked chunks, or names the first fault: the file
/// header ([`file_version`]), then per chunk its length against the kind's bound and the
/// bytes left, its CRC, its kind, and (version 2) its sequence number against its place in
/// the file, so that a chunk cut out, repeated or moved is named even though its own CRC
/// is good.
pub fn chunks<'a>(path: &Path, bytes: &'a [u8]) -> Result<Vec<Chunk<'a>>, RecordError> {
    let err = |chunk, offset: usize, what: String| RecordError {
        file: path.to_path_buf(),
        chunk,
        offset: offset as u64,
        what,
    };
    let numbered = file_version(path, bytes)? >= 2;
    let header_len = if numbered {
        CHUNK_HEADER_LEN
    } else {
        CHUNK_HEADER_LEN_V1
    };
    let mut out = Vec::new();
    let mut at = FILE_HEADER_LEN;
    while at < bytes.len() {
        let index = out.len();
        let left = bytes.len() - at;
        if left < header_len {
            return Err(err(
                Some((index, None)),
                at,
                format!("truncated: {left} byte(s) where a chunk header needs {header_len}"),
            ));
        }
        let word = |i: usize| {
            let b = &bytes[at + i..at + i + 4];
            u32::from_le_bytes([b[0], b[1], b[2], b[3]])
        };
        let tag = [bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]];
        let len = word(4) as usize;
        let seq = numbered.then(|| word(8));
        let crc = word(header_len - 4);
        let kind = ChunkKind::from_tag(tag);
        let body = at + header_len;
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
        // The CRC covers kind, length and sequence number too: a flipped byte there is a
        // checksum error, not a confusing kind, length or place.
        let end = if fits {
            body + len
        } else {
            bytes.len().min(body + len)
        };
        let mut h = crc32fast::Hasher::new();
        h.update(&bytes[at..body - 4]);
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
        if let Some(seq) = seq.filter(|&s| u64::from(s) != index as u64) {
            let what = if u64::from(seq) > index as u64 {
                format!(
                    "sequence number {seq} where {index} was expected: chunks are missing \
                     before it, or out of order"
                )
            } else {
                format!(
                    "sequence number {seq} where {index} was expected: chunk {seq} was \
                     already read (a repeated or reordered chunk)"
                )
            };
            return Err(err(Some((index, Some(kind))), at, what));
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
