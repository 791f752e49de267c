//! The console feed: what a running `servo` publishes for `servo-tools console`'s run view.
//!
//! Owns: the wire format of the feed (version [`VERSION`]), the snapshot it carries
//! ([`Snapshot`]), its encoder ([`encode_message`], [`HELLO`]) and its reader ([`Reader`]),
//! which validates every length before it allocates. It lives in the `servo` library (std
//! feature, like [`crate::record`]) because the firmware writes it and `servo-tools` reads
//! it.
//! Never: used by the core or on the firmware's frame loop (the loop only copies a frame into
//! a preallocated buffer; the logger thread builds and sends the messages); trusts a length
//! or a field read from the socket; panics on any input.
//!
//! # Format (version 1)
//! The firmware listens on a Unix stream socket (`[console] socket`). To each client that
//! connects it writes [`HELLO`] once, then messages, at most a few per second:
//! ```text
//! hello   = "SRVFEED" (7 bytes)  version: u8 (= 1)
//! message = header_len: u32 LE (1..=MAX_HEADER)  header: JSON Snapshot (UTF-8)
//!           frame_len: u32 LE                    frame: frame_len bytes
//! ```
//! `frame_len` is 0 (no frame in this message: a slow client, or the last message) or exactly
//! `width × height × 2` of the header's `frame` (YUYV, the only format the firmware reads).
//! The last message of a run carries `result` (the firmware's `result:` line); then the
//! firmware closes the connection. A client that reads too slowly loses messages, never
//! slows the firmware: a message is written whole or not at all.

use std::format;
use std::io::{self, Read, Write};
use std::prelude::rust_2021::*;

use serde::{Deserialize, Serialize};

/// The feed's format version (the last byte of [`HELLO`]).
pub const VERSION: u8 = 1;
/// What the firmware writes first on every connection.
pub const HELLO: [u8; 8] = *b"SRVFEED\x01";
/// Largest header: the history of [`MAX_HISTORY`] iterations fits with room to spare.
pub const MAX_HEADER: u32 = 256 * 1024;
/// Largest frame side the feed carries (a frame of 4096 × 4096 YUYV is 32 MiB).
pub const MAX_SIDE: u16 = 4096;
/// Most iterations a snapshot's `history` holds (the oldest are dropped first).
pub const MAX_HISTORY: usize = 4000;
/// The only pixel format the feed carries (the firmware's camera format).
pub const FORMAT_YUYV: &str = "YUYV";

/// One published moment of a run: the latest frame's telemetry and what the run view draws.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Snapshot {
    /// The frame this snapshot shows, when the message carries one.
    pub frame: Option<FrameInfo>,
    /// The controller state after this frame (`Telemetry::state`'s name: `acquire`,
    /// `plane`, `approach`, `watch`, `done`, `fault`, …).
    pub state: String,
    /// Look-and-move iterations so far.
    pub iteration: u32,
    /// e = c_obj − c_g (px) on this frame, when both markers are seen.
    pub error_px: Option<[f32; 2]>,
    /// Per marker, in `Marker` order (effector, object, fixed): the blob the firmware chose.
    pub markers: [Option<MarkerPoint>; 3],
    /// Dead-reckoned joint vector (W, S, E, P, R) in degrees.
    pub theta_deg: [f32; 5],
    /// The last command batch written to the serial port, CR-separated commands joined by
    /// `"; "` (`None` before the first).
    pub last_command: Option<String>,
    /// |e| at each iteration's decision so far, oldest first (at most [`MAX_HISTORY`]).
    pub history: Vec<IterationError>,
    /// The fault's reason word, once the run has faulted.
    pub fault: Option<String>,
    /// The firmware's `result:` line, in the last message of the run only.
    pub result: Option<String>,
}

/// The frame a message carries.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameInfo {
    pub seq: u32,
    pub t_us: u64,
    pub width: u16,
    pub height: u16,
    /// Always [`FORMAT_YUYV`] in version 1.
    pub format: String,
}

impl FrameInfo {
    /// The frame's byte count (`width × height × 2`).
    pub fn len(&self) -> usize {
        usize::from(self.width) * usize::from(self.height) * 2
    }
    /// True for a frame with no pixels (never valid on the wire).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A marker's chosen blob: centroid (px) and area (pixels).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerPoint {
    pub cx: f32,
    pub cy: f32,
    pub area: u32,
}

/// One point of the error plot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IterationError {
    pub iteration: u32,
    pub error_px: f32,
}

/// Why a feed could not be read (or a message not written).
#[derive(Debug)]
pub enum FeedError {
    /// The socket failed, or ended inside a message.
    Io(io::Error),
    /// The peer is not a servo feed, or speaks another version.
    Hello { got: Vec<u8> },
    /// A length out of its bounds.
    Length {
        what: &'static str,
        len: u64,
        max: u64,
    },
    /// The header is not a valid snapshot.
    Header(String),
}

impl std::fmt::Display for FeedError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FeedError::Io(e) => write!(f, "console feed: {e}"),
            FeedError::Hello { got } => write!(
                f,
                "console feed: not a servo feed of version {VERSION} (first bytes {got:02x?}, \
                 expected {HELLO:02x?})"
            ),
            FeedError::Length { what, len, max } => {
                write!(f, "console feed: {what} of {len} bytes (allowed: {max})")
            }
            FeedError::Header(why) => write!(f, "console feed: bad snapshot header: {why}"),
        }
    }
}

impl std::error::Error for FeedError {}

impl From<io::Error> for FeedError {
    fn from(e: io::Error) -> FeedError {
        FeedError::Io(e)
    }
}

impl Snapshot {
    /// Checks what the JSON schema cannot: the frame's format and size, the history's bound.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(fr) = &self.frame {
            if fr.format != FORMAT_YUYV {
                return Err(format!(
                    "frame.format is \"{}\" (version {VERSION} carries only \"{FORMAT_YUYV}\")",
                    fr.format
                ));
            }
            for (name, side) in [("frame.width", fr.width), ("frame.height", fr.height)] {
                if side == 0 || side > MAX_SIDE {
                    return Err(format!("{name} is {side} (allowed: 1..={MAX_SIDE})"));
                }
            }
        }
        if self.history.len() > MAX_HISTORY {
            return Err(format!(
                "history has {} entries (allowed: {MAX_HISTORY})",
                self.history.len()
            ));
        }
        Ok(())
    }
}

/// Appends one whole message (header, then `frame`, which is empty or the header's frame)
/// to `out`, so that the writer can send it without blocking and drop it whole.
pub fn encode_message(s: &Snapshot, frame: &[u8], out: &mut Vec<u8>) -> Result<(), FeedError> {
    s.validate().map_err(FeedError::Header)?;
    let want = s.frame.as_ref().map_or(0, FrameInfo::len);
    if !frame.is_empty() && frame.len() != want {
        return Err(FeedError::Length {
            what: "frame",
            len: frame.len() as u64,
            max: want as u64,
        });
    }
    let start = out.len();
    out.extend_from_slice(&[0; 4]);
    serde_json::to_writer(&mut *out, s).map_err(|e| FeedError::Header(e.to_string()))?;
    let header_len = out.len() - start - 4;
    if header_len > MAX_HEADER as usize {
        out.truncate(start);
        return Err(FeedError::Length {
            what: "header",
            len: header_len as u64,
            max: u64::from(MAX_HEADER),
        });
    }
    out[start..start + 4].copy_from_slice(&(header_len as u32).to_le_bytes());
    out.extend_from_slice(&(frame.len() as u32).to_le_bytes());
    out.extend_from_slice(frame);
    Ok(())
}

/// Writes one message to a blocking writer (tests, simple servers); [`HELLO`] goes first,
/// written by the caller.
pub fn write_message(w: &mut impl Write, s: &Snapshot, frame: &[u8]) -> Result<(), FeedError> {
    let mut buf = Vec::new();
    encode_message(s, frame, &mut buf)?;
    w.write_all(&buf)?;
    Ok(())
}

/// Reads a feed: checks [`HELLO`], then yields messages until the peer closes.
pub struct Reader<R> {
    inner: R,
}

impl<R: Read> Reader<R> {
    /// Reads and checks the hello.
    pub fn new(mut inner: R) -> Result<Reader<R>, FeedError> {
        let mut hello = [0u8; HELLO.len()];
        let got = read_full(&mut inner, &mut hello)?;
        if got != HELLO.len() || hello != HELLO {
            return Err(FeedError::Hello {
                got: hello[..got].to_vec(),
            });
        }
        Ok(Reader { inner })
    }

    /// The next message: `Ok(None)` when the peer closed between messages; the frame is empty
    /// when the message carries none.
    pub fn next_message(&mut self) -> Result<Option<(Snapshot, Vec<u8>)>, FeedError> {
        let mut len = [0u8; 4];
        match read_full(&mut self.inner, &mut len)? {
            0 => return Ok(None),
            4 => {}
            _ => return Err(cut("header length")),
        }
        let header_len = u32::from_le_bytes(len);
        if header_len == 0 || header_len > MAX_HEADER {
            return Err(FeedError::Length {
                what: "header",
                len: u64::from(header_len),
                max: u64::from(MAX_HEADER),
            });
        }
        let mut header = vec![0u8; header_len as usize];
        if read_full(&mut self.inner, &mut header)? != header.len() {
            return Err(cut("header"));
        }
        let snapshot: Snapshot =
            serde_json::from_slice(&header).map_err(|e| FeedError::Header(e.to_string()))?;
        snapshot.validate().map_err(FeedError::Header)?;
        if read_full(&mut self.inner, &mut len)? != 4 {
            return Err(cut("frame length"));
        }
        let frame_len = u64::from(u32::from_le_bytes(len));
        let want = snapshot.frame.as_ref().map_or(0, FrameInfo::len) as u64;
        if frame_len != 0 && frame_len != want {
            return Err(FeedError::Length {
                what: "frame (must be 0 or width × height × 2 of the header's frame)",
                len: frame_len,
                max: want,
            });
        }
        let mut frame = vec![0u8; frame_len as usize];
        if read_full(&mut self.inner, &mut frame)? != frame.len() {
            return Err(cut("frame"));
        }
        Ok(Some((snapshot, frame)))
    }
}

fn cut(what: &str) -> FeedError {
    FeedError::Io(io::Error::new(
        io::ErrorKind::UnexpectedEof,
        format!("the feed ended inside a message's {what}"),
    ))
}

/// Reads until `buf` is full or the stream ends; returns the bytes read. Not `read_exact`:
/// the reader must tell a peer that closed between messages (0 bytes, a clean end) from one
/// that closed inside a message, and `read_exact` reports both as `UnexpectedEof`.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests;
