//! The sim camera link: the wire protocol between a frame consumer and the simulated rig, and
//! the client that makes it a [`FrameSource`].
//!
//! Owns: the request and response header layouts (encode/decode shared by the rig's server
//! and this client, with validation), and [`CameraLinkClient`] (a Unix stream socket, one
//! frame buffer allocated at connect).
//! Never: allocates per frame, trusts a header (magic, fourcc, size and maximum are checked
//! before a byte of payload is read), or loses its place in the stream silently (a timeout
//! resumes the same frame on the next call; a malformed stream is reported and stays broken).
//!
//! Protocol (all little endian), one request then one response, repeated:
//! - request, client → rig, 12 bytes: `b"FRQ1"`, u64 `tx_total` (bytes the client has written
//!   to the serial link so far: the rig first waits until its controller has received them);
//! - response, rig → client, 32 bytes then the payload: `b"FRM2"`, u32 seq, u64 t_us
//!   (simulated time), u16 width, u16 height, 4-byte fourcc (`b"YUYV"`), u32 payload_len
//!   (= width·height·2 for YUYV), u32 flags, payload. Flags: bit 0 [`FLAG_ERROR`] = the
//!   buffer is flagged bad (as V4L2's `V4L2_BUF_FLAG_ERROR`): the payload is still sent in
//!   full, so the stream stays in step, and the client answers the call with
//!   [`CameraLinkError::FlaggedBuffer`] (a bad frame: [`FrameSource::is_bad_frame`]). Other
//!   bits are reserved and refused.

use crate::link::{Frame, FrameSource, PixelFormat};
use crate::serial::TxCounter;
use std::io::{self, Read, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};
use std::{
    format,
    string::{String, ToString},
    vec,
    vec::Vec,
};

/// Magic of a frame request.
pub const REQUEST_MAGIC: [u8; 4] = *b"FRQ1";
/// Magic of a frame response (version 2: with flags).
pub const RESPONSE_MAGIC: [u8; 4] = *b"FRM2";
/// Bytes of a frame request.
pub const REQUEST_LEN: usize = 12;
/// Bytes of a frame response header.
pub const HEADER_LEN: usize = 32;
/// Header flag: the buffer is flagged bad (its payload follows all the same).
pub const FLAG_ERROR: u32 = 1;
/// Every flag the protocol defines.
pub const KNOWN_FLAGS: u32 = FLAG_ERROR;
/// Largest payload the protocol accepts at all (3840×2160 YUYV).
pub const PROTOCOL_MAX_PAYLOAD: usize = 3840 * 2160 * 2;

/// A request or header that does not follow the protocol.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProtocolError {
    /// A request did not start with `FRQ1`.
    BadRequestMagic([u8; 4]),
    /// A response did not start with `FRM2`.
    BadResponseMagic([u8; 4]),
    /// The fourcc is not a format we know.
    UnknownFourcc([u8; 4]),
    /// Width or height is zero, or the width is odd (YUYV pairs pixels).
    BadSize {
        /// Width from the header.
        width: u16,
        /// Height from the header.
        height: u16,
    },
    /// payload_len disagrees with width·height·bytes per pixel.
    PayloadMismatch {
        /// payload_len from the header.
        payload_len: u32,
        /// What width·height·2 gives.
        expected: usize,
    },
    /// Flag bits the protocol does not define.
    UnknownFlags(u32),
    /// payload_len exceeds the receiver's maximum.
    PayloadTooLarge {
        /// payload_len from the header.
        payload_len: u32,
        /// The receiver's maximum.
        max: usize,
    },
}

fn printable(b: &[u8; 4]) -> String {
    b.iter()
        .map(|&c| {
            if c.is_ascii_graphic() {
                char::from(c).to_string()
            } else {
                format!("\\x{c:02x}")
            }
        })
        .collect()
}

impl core::fmt::Display for ProtocolError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ProtocolError::BadRequestMagic(m) => {
                write!(
                    f,
                    "request magic is \"{}\", expected \"FRQ1\"",
                    printable(m)
                )
            }
            ProtocolError::BadResponseMagic(m) => {
                write!(
                    f,
                    "response magic is \"{}\", expected \"FRM2\"",
                    printable(m)
                )
            }
            ProtocolError::UnknownFourcc(m) => {
                write!(
                    f,
                    "pixel format \"{}\" is not supported (only YUYV)",
                    printable(m)
                )
            }
            ProtocolError::BadSize { width, height } => write!(
                f,
                "frame size {width}x{height} is invalid (both > 0, width even for YUYV)"
            ),
            ProtocolError::PayloadMismatch {
                payload_len,
                expected,
            } => write!(
                f,
                "payload_len {payload_len} does not match width x height x 2 = {expected}"
            ),
            ProtocolError::UnknownFlags(bits) => {
                write!(f, "flags {bits:#x} hold bits the protocol does not define (known: {KNOWN_FLAGS:#x})")
            }
            ProtocolError::PayloadTooLarge { payload_len, max } => {
                write!(
                    f,
                    "payload_len {payload_len} exceeds the maximum {max} bytes"
                )
            }
        }
    }
}

impl std::error::Error for ProtocolError {}

/// The 12 bytes of a frame request.
pub fn encode_request(tx_total: u64) -> [u8; REQUEST_LEN] {
    let mut b = [0u8; REQUEST_LEN];
    b[..4].copy_from_slice(&REQUEST_MAGIC);
    b[4..].copy_from_slice(&tx_total.to_le_bytes());
    b
}

/// The `tx_total` of a frame request.
pub fn decode_request(b: &[u8; REQUEST_LEN]) -> Result<u64, ProtocolError> {
    let magic = [b[0], b[1], b[2], b[3]];
    if magic != REQUEST_MAGIC {
        return Err(ProtocolError::BadRequestMagic(magic));
    }
    let mut n = [0u8; 8];
    n.copy_from_slice(&b[4..12]);
    Ok(u64::from_le_bytes(n))
}

/// The response header in front of every frame's payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameHeader {
    /// Frame sequence number.
    pub seq: u32,
    /// Simulated time of the frame, µs.
    pub t_us: u64,
    /// Width, pixels.
    pub width: u16,
    /// Height, pixels.
    pub height: u16,
    /// Pixel layout.
    pub format: PixelFormat,
    /// Payload bytes following the header.
    pub payload_len: u32,
    /// [`FLAG_ERROR`] or 0.
    pub flags: u32,
}

impl FrameHeader {
    /// A header for a frame of this size and format, with the matching payload length.
    pub fn new(seq: u32, t_us: u64, width: u16, height: u16, format: PixelFormat) -> FrameHeader {
        let len = usize::from(width) * usize::from(height) * format.bytes_per_pixel();
        FrameHeader {
            seq,
            t_us,
            width,
            height,
            format,
            // ≤ 65535² · 2 < 2³³: saturate rather than wrap (decode then rejects it).
            payload_len: u32::try_from(len).unwrap_or(u32::MAX),
            flags: 0,
        }
    }

    /// The same header with `flags`.
    pub fn with_flags(self, flags: u32) -> FrameHeader {
        FrameHeader { flags, ..self }
    }

    /// The 32 header bytes.
    pub fn encode(&self) -> [u8; HEADER_LEN] {
        let mut b = [0u8; HEADER_LEN];
        b[0..4].copy_from_slice(&RESPONSE_MAGIC);
        b[4..8].copy_from_slice(&self.seq.to_le_bytes());
        b[8..16].copy_from_slice(&self.t_us.to_le_bytes());
        b[16..18].copy_from_slice(&self.width.to_le_bytes());
        b[18..20].copy_from_slice(&self.height.to_le_bytes());
        b[20..24].copy_from_slice(&self.format.fourcc());
        b[24..28].copy_from_slice(&self.payload_len.to_le_bytes());
        b[28..32].copy_from_slice(&self.flags.to_le_bytes());
        b
    }

    /// Parses and validates a header: magic, known fourcc, non-zero even width, payload_len
    /// equal to width·height·2 and at most `max_payload` bytes.
    pub fn decode(b: &[u8; HEADER_LEN], max_payload: usize) -> Result<FrameHeader, ProtocolError> {
        let field4 = |at: usize| [b[at], b[at + 1], b[at + 2], b[at + 3]];
        let magic = field4(0);
        if magic != RESPONSE_MAGIC {
            return Err(ProtocolError::BadResponseMagic(magic));
        }
        let seq = u32::from_le_bytes(field4(4));
        let mut t = [0u8; 8];
        t.copy_from_slice(&b[8..16]);
        let t_us = u64::from_le_bytes(t);
        let width = u16::from_le_bytes([b[16], b[17]]);
        let height = u16::from_le_bytes([b[18], b[19]]);
        let fourcc = field4(20);
        let format =
            PixelFormat::from_fourcc(fourcc).ok_or(ProtocolError::UnknownFourcc(fourcc))?;
        let payload_len = u32::from_le_bytes(field4(24));
        let flags = u32::from_le_bytes(field4(28));
        if flags & !KNOWN_FLAGS != 0 {
            return Err(ProtocolError::UnknownFlags(flags));
        }
        if width == 0 || height == 0 || width % 2 != 0 {
            return Err(ProtocolError::BadSize { width, height });
        }
        let expected = usize::from(width) * usize::from(height) * format.bytes_per_pixel();
        if usize::try_from(payload_len).ok() != Some(expected) {
            return Err(ProtocolError::PayloadMismatch {
                payload_len,
                expected,
            });
        }
        if expected > max_payload.min(PROTOCOL_MAX_PAYLOAD) {
            return Err(ProtocolError::PayloadTooLarge {
                payload_len,
                max: max_payload.min(PROTOCOL_MAX_PAYLOAD),
            });
        }
        Ok(FrameHeader {
            seq,
            t_us,
            width,
            height,
            format,
            payload_len,
            flags,
        })
    }
}

/// What went wrong on the camera link (the socket path is named where it helps).
#[derive(Debug)]
pub enum CameraLinkError {
    /// Could not connect to the rig's socket.
    Connect {
        /// The socket path.
        path: Arc<Path>,
        /// Why.
        source: io::Error,
    },
    /// The rig closed the connection between frames.
    Closed {
        /// The socket path (shared with the client: this error is made on the per-frame path,
        /// when the rig goes away mid-run, and naming the path must not allocate there).
        path: Arc<Path>,
    },
    /// No complete frame within the timeout (the next call resumes the same frame).
    Timeout {
        /// The timeout that expired, µs.
        timeout_us: u32,
    },
    /// The response header broke the protocol (the link is unusable afterwards).
    BadHeader(ProtocolError),
    /// The rig closed the connection in the middle of a frame.
    Truncated {
        /// Bytes of header + payload the frame should have had.
        expected: usize,
        /// Bytes received before the connection closed.
        got: usize,
    },
    /// The rig flagged frame `seq`'s buffer as bad ([`FLAG_ERROR`]); the stream is in step,
    /// the next call gets the next frame.
    FlaggedBuffer {
        /// The flagged frame's sequence number.
        seq: u32,
    },
    /// An earlier error left the stream out of step; reconnect.
    Broken,
    /// Any other socket error.
    Io(io::Error),
}

impl core::fmt::Display for CameraLinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CameraLinkError::Connect { path, source } => {
                write!(
                    f,
                    "cannot connect to camera socket {}: {source}",
                    path.display()
                )
            }
            CameraLinkError::Closed { path } => {
                write!(f, "camera socket {} closed by the rig", path.display())
            }
            CameraLinkError::Timeout { timeout_us } => {
                write!(f, "no frame within {timeout_us} µs")
            }
            CameraLinkError::BadHeader(e) => write!(f, "bad frame header: {e}"),
            CameraLinkError::Truncated { expected, got } => write!(
                f,
                "frame truncated: connection closed after {got} of {expected} bytes"
            ),
            CameraLinkError::FlaggedBuffer { seq } => {
                write!(f, "frame {seq} came flagged as a bad buffer")
            }
            CameraLinkError::Broken => {
                f.write_str("camera link out of step after an earlier error; reconnect")
            }
            CameraLinkError::Io(e) => write!(f, "camera socket I/O error: {e}"),
        }
    }
}

impl std::error::Error for CameraLinkError {}

/// How the client connects.
#[derive(Clone, Debug)]
pub struct ClientOptions {
    /// Largest frame width accepted (sizes the buffer allocated at connect).
    pub max_width: u16,
    /// Largest frame height accepted.
    pub max_height: u16,
    /// Total bytes written to the serial link, sent with every request (sync point 1);
    /// `None` sends 0 (no serial sync).
    pub tx_counter: Option<TxCounter>,
}

impl Default for ClientOptions {
    fn default() -> Self {
        ClientOptions {
            max_width: 1920,
            max_height: 1080,
            tx_counter: None,
        }
    }
}

/// Where the client is inside the current request/response exchange.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Exchange {
    /// No request outstanding.
    Idle,
    /// Request sent; `got` header bytes received.
    Header { got: usize },
    /// Header received; `got` payload bytes received.
    Payload { header: FrameHeader, got: usize },
    /// The stream is out of step.
    Broken,
}

/// The sim camera link's client: pulls one frame per call.
#[derive(Debug)]
pub struct CameraLinkClient {
    stream: UnixStream,
    /// Shared, not owned: [`CameraLinkError::Closed`] names it by cloning this (no allocation
    /// on the loop when the peer closes; the serial link does the same with its `Arc<str>`).
    path: Arc<Path>,
    tx_counter: Option<TxCounter>,
    max_payload: usize,
    header_bytes: [u8; HEADER_LEN],
    buffer: Vec<u8>,
    exchange: Exchange,
    /// The header of the last good frame `next_frame` returned (its payload is still in
    /// `buffer` until the next call): [`CameraLinkClient::last_frame`].
    last: Option<FrameHeader>,
}

impl CameraLinkClient {
    /// Connects with the default options (frames up to 1920×1080, no serial sync).
    pub fn connect(path: impl AsRef<Path>) -> Result<CameraLinkClient, CameraLinkError> {
        CameraLinkClient::connect_with(path, ClientOptions::default())
    }

    /// Connects to the rig's camera socket at `path`.
    pub fn connect_with(
        path: impl AsRef<Path>,
        options: ClientOptions,
    ) -> Result<CameraLinkClient, CameraLinkError> {
        let path: Arc<Path> = Arc::from(path.as_ref());
        let stream = UnixStream::connect(&path).map_err(|source| CameraLinkError::Connect {
            path: path.clone(),
            source,
        })?;
        let max_payload = (usize::from(options.max_width) * usize::from(options.max_height) * 2)
            .min(PROTOCOL_MAX_PAYLOAD);
        Ok(CameraLinkClient {
            stream,
            path,
            tx_counter: options.tx_counter,
            max_payload,
            header_bytes: [0; HEADER_LEN],
            buffer: vec![0; max_payload],
            exchange: Exchange::Idle,
            last: None,
        })
    }

    /// The last good frame `next_frame` returned, borrowed again (its bytes stay in the
    /// client's buffer until the next call): a recorder copies it after the loop's write.
    pub fn last_frame(&self) -> Option<Frame<'_>> {
        let h = self.last?;
        Some(Frame {
            seq: h.seq,
            t_us: h.t_us,
            width: h.width,
            height: h.height,
            format: h.format,
            data: self.buffer.get(..h.payload_len as usize)?,
        })
    }

    /// The socket path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Reads into `dst` until it is full or the deadline passes; returns bytes read.
    /// `Ok(n < len)` means the peer closed.
    fn read_until(
        stream: &mut UnixStream,
        dst: &mut [u8],
        deadline: Instant,
        timeout_us: u32,
        progress: &mut usize,
    ) -> Result<bool, CameraLinkError> {
        while *progress < dst.len() {
            let now = Instant::now();
            let remaining = deadline.saturating_duration_since(now);
            if remaining.is_zero() {
                return Err(CameraLinkError::Timeout { timeout_us });
            }
            stream
                .set_read_timeout(Some(remaining))
                .map_err(CameraLinkError::Io)?;
            match stream.read(&mut dst[*progress..]) {
                Ok(0) => return Ok(false),
                Ok(n) => *progress += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e)
                    if e.kind() == io::ErrorKind::WouldBlock
                        || e.kind() == io::ErrorKind::TimedOut =>
                {
                    return Err(CameraLinkError::Timeout { timeout_us })
                }
                Err(e) => return Err(CameraLinkError::Io(e)),
            }
        }
        Ok(true)
    }

    fn closed_error(&self, got: usize, expected: usize) -> CameraLinkError {
        if got == 0 {
            CameraLinkError::Closed {
                path: self.path.clone(),
            }
        } else {
            CameraLinkError::Truncated { expected, got }
        }
    }

    /// Runs the exchange until a complete frame is in the buffer.
    fn pull(&mut self, timeout_us: u32) -> Result<FrameHeader, CameraLinkError> {
        // A timeout of 0 still gets one non-waiting look.
        let deadline = Instant::now() + Duration::from_micros(u64::from(timeout_us.max(1)));
        loop {
            match self.exchange {
                Exchange::Broken => return Err(CameraLinkError::Broken),
                Exchange::Idle => {
                    let tx_total = self.tx_counter.as_ref().map_or(0, TxCounter::total);
                    let request = encode_request(tx_total);
                    match self.stream.write_all(&request) {
                        Ok(()) => self.exchange = Exchange::Header { got: 0 },
                        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
                            self.exchange = Exchange::Broken;
                            return Err(self.closed_error(0, HEADER_LEN));
                        }
                        Err(e) => {
                            self.exchange = Exchange::Broken;
                            return Err(CameraLinkError::Io(e));
                        }
                    }
                }
                Exchange::Header { mut got } => {
                    let r = Self::read_until(
                        &mut self.stream,
                        &mut self.header_bytes,
                        deadline,
                        timeout_us,
                        &mut got,
                    );
                    self.exchange = Exchange::Header { got };
                    if !self.settle(r, got, HEADER_LEN)? {
                        continue;
                    }
                    match FrameHeader::decode(&self.header_bytes, self.max_payload) {
                        Ok(header) => self.exchange = Exchange::Payload { header, got: 0 },
                        Err(e) => {
                            self.exchange = Exchange::Broken;
                            return Err(CameraLinkError::BadHeader(e));
                        }
                    }
                }
                Exchange::Payload { header, mut got } => {
                    // decode checked payload_len ≤ max_payload = buffer length.
                    let len = header.payload_len as usize;
                    let r = Self::read_until(
                        &mut self.stream,
                        &mut self.buffer[..len],
                        deadline,
                        timeout_us,
                        &mut got,
                    );
                    self.exchange = Exchange::Payload { header, got };
                    if !self.settle(r, HEADER_LEN + got, HEADER_LEN + len)? {
                        continue;
                    }
                    self.exchange = Exchange::Idle;
                    return Ok(header);
                }
            }
        }
    }

    /// Turns a read outcome into: done (true), or an error (a close marks the link broken).
    fn settle(
        &mut self,
        r: Result<bool, CameraLinkError>,
        got: usize,
        expected: usize,
    ) -> Result<bool, CameraLinkError> {
        match r {
            Ok(true) => Ok(true),
            Ok(false) => {
                self.exchange = Exchange::Broken;
                Err(self.closed_error(got, expected))
            }
            Err(e @ CameraLinkError::Timeout { .. }) => Err(e),
            Err(e) => {
                self.exchange = Exchange::Broken;
                Err(e)
            }
        }
    }
}

impl FrameSource for CameraLinkClient {
    type Error = CameraLinkError;

    /// Sends a request (unless one is outstanding from a call that timed out) and waits up to
    /// `timeout_us` for the whole frame.
    fn next_frame(&mut self, timeout_us: u32) -> Result<Frame<'_>, CameraLinkError> {
        self.last = None;
        let h = self.pull(timeout_us)?;
        if h.flags & FLAG_ERROR != 0 {
            return Err(CameraLinkError::FlaggedBuffer { seq: h.seq });
        }
        self.last = Some(h);
        Ok(Frame {
            seq: h.seq,
            t_us: h.t_us,
            width: h.width,
            height: h.height,
            format: h.format,
            data: &self.buffer[..h.payload_len as usize],
        })
    }

    fn is_timeout(error: &CameraLinkError) -> bool {
        matches!(error, CameraLinkError::Timeout { .. })
    }

    fn is_bad_frame(error: &CameraLinkError) -> bool {
        matches!(error, CameraLinkError::FlaggedBuffer { .. })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::net::UnixListener;
    use std::path::PathBuf;
    use std::thread;

    #[test]
    fn request_round_trip_and_bad_magic() {
        let b = encode_request(0x0102_0304_0506_0708);
        assert_eq!(&b[..4], b"FRQ1");
        assert_eq!(decode_request(&b), Ok(0x0102_0304_0506_0708));
        let mut bad = b;
        bad[0] = b'X';
        assert_eq!(
            decode_request(&bad),
            Err(ProtocolError::BadRequestMagic(*b"XRQ1"))
        );
    }

    #[test]
    fn header_round_trip_and_layout() {
        let h = FrameHeader::new(7, 233_333, 640, 480, PixelFormat::Yuyv);
        let b = h.encode();
        assert_eq!(&b[..4], b"FRM2");
        assert_eq!(b.len(), 32);
        assert_eq!(&b[28..32], &[0; 4], "no flags by default");
        let flagged = h.with_flags(FLAG_ERROR);
        assert_eq!(FrameHeader::decode(&flagged.encode(), 614_400), Ok(flagged));
        let mut bad = flagged.encode();
        bad[28] = 0x3;
        let e = FrameHeader::decode(&bad, 614_400).unwrap_err();
        assert_eq!(e, ProtocolError::UnknownFlags(3));
        assert!(e.to_string().contains("0x3"), "{e}");
        assert_eq!(&b[20..24], b"YUYV");
        assert_eq!(u32::from_le_bytes([b[24], b[25], b[26], b[27]]), 614_400);
        assert_eq!(FrameHeader::decode(&b, 614_400), Ok(h));
    }

    #[test]
    fn header_validation_names_the_problem() {
        let good = FrameHeader::new(1, 0, 640, 480, PixelFormat::Yuyv);
        let mut b = good.encode();
        b[24..28].copy_from_slice(&614_401u32.to_le_bytes());
        let e = FrameHeader::decode(&b, usize::MAX).unwrap_err();
        assert_eq!(
            e,
            ProtocolError::PayloadMismatch {
                payload_len: 614_401,
                expected: 614_400
            }
        );
        assert!(e.to_string().contains("614401"));
        assert!(matches!(
            FrameHeader::decode(&good.encode(), 1000),
            Err(ProtocolError::PayloadTooLarge { max: 1000, .. })
        ));
        let mut b = good.encode();
        b[20..24].copy_from_slice(b"MJPG");
        assert_eq!(
            FrameHeader::decode(&b, usize::MAX),
            Err(ProtocolError::UnknownFourcc(*b"MJPG"))
        );
        let mut b = good.encode();
        b[0] = 0;
        assert!(FrameHeader::decode(&b, usize::MAX)
            .unwrap_err()
            .to_string()
            .contains("\\x00RM2"));
        let odd = FrameHeader::new(1, 0, 3, 2, PixelFormat::Yuyv);
        assert_eq!(
            FrameHeader::decode(&odd.encode(), usize::MAX),
            Err(ProtocolError::BadSize {
                width: 3,
                height: 2
            })
        );
    }

    fn socket_path(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "servo-camera-link-test-{}-{name}",
            std::process::id()
        ));
        let _ = std::fs::create_dir_all(&dir);
        let p = dir.join("camera.sock");
        let _ = std::fs::remove_file(&p);
        p
    }

    /// A scripted server: for each request, sends `respond(index, tx_total)` = (bytes, close
    /// afterwards); `None` closes at once. Returns the tx_totals it saw.
    fn serve(
        path: &Path,
        respond: impl Fn(u32, u64) -> Option<(Vec<u8>, bool)> + Send + 'static,
    ) -> thread::JoinHandle<Vec<u64>> {
        let listener = UnixListener::bind(path).unwrap();
        thread::spawn(move || {
            let (mut s, _) = listener.accept().unwrap();
            let mut seen = Vec::new();
            let mut req = [0u8; REQUEST_LEN];
            let mut k = 0;
            while s.read_exact(&mut req).is_ok() {
                let tx = decode_request(&req).unwrap();
                seen.push(tx);
                match respond(k, tx) {
                    Some((bytes, close)) => {
                        if s.write_all(&bytes).is_err() || close {
                            break;
                        }
                    }
                    None => break,
                }
                k += 1;
            }
            seen
        })
    }

    fn frame_bytes(seq: u32, w: u16, h: u16, fill: u8) -> Vec<u8> {
        let header = FrameHeader::new(seq, u64::from(seq) * 1000, w, h, PixelFormat::Yuyv);
        let mut v = header.encode().to_vec();
        v.extend(std::iter::repeat_n(fill, header.payload_len as usize));
        v
    }

    #[test]
    fn client_pulls_frames_and_sends_tx_total() {
        let path = socket_path("pull");
        let server = serve(&path, |k, _| {
            Some((frame_bytes(k, 8, 2, k as u8 + 1), false))
        });
        let counter = TxCounter::default();
        let options = ClientOptions {
            max_width: 8,
            max_height: 2,
            tx_counter: Some(counter.clone()),
        };
        let mut c = CameraLinkClient::connect_with(&path, options).unwrap();
        for k in 0..3u32 {
            counter.add(5);
            let f = c.next_frame(1_000_000).unwrap();
            assert_eq!(
                (f.seq, f.t_us, f.width, f.height),
                (k, u64::from(k) * 1000, 8, 2)
            );
            assert_eq!(f.data.len(), 32);
            assert!(f.data.iter().all(|&b| b == k as u8 + 1));
        }
        drop(c);
        assert_eq!(server.join().unwrap(), vec![5, 10, 15]);
    }

    #[test]
    fn a_flagged_buffer_is_a_bad_frame_and_the_stream_stays_in_step() {
        let path = socket_path("flagged");
        let server = serve(&path, |k, _| {
            let header = FrameHeader::new(k + 1, 1000, 8, 2, PixelFormat::Yuyv);
            let header = if k == 0 {
                header.with_flags(FLAG_ERROR)
            } else {
                header
            };
            let mut v = header.encode().to_vec();
            v.extend(std::iter::repeat_n(7, header.payload_len as usize));
            Some((v, false))
        });
        let mut c = CameraLinkClient::connect(&path).unwrap();
        let e = c.next_frame(1_000_000).unwrap_err();
        assert!(
            matches!(e, CameraLinkError::FlaggedBuffer { seq: 1 }),
            "{e}"
        );
        assert!(CameraLinkClient::is_bad_frame(&e));
        assert!(!CameraLinkClient::is_timeout(&e));
        assert_eq!(e.to_string(), "frame 1 came flagged as a bad buffer");
        // The flagged frame's payload was read: the next call is the next frame, whole.
        let f = c.next_frame(1_000_000).unwrap();
        assert_eq!((f.seq, f.data.len()), (2, 32));
        assert!(f.data.iter().all(|&b| b == 7));
        // No other error is a bad frame.
        assert!(!CameraLinkClient::is_bad_frame(&CameraLinkError::Broken));
        assert!(!CameraLinkClient::is_bad_frame(&CameraLinkError::Timeout {
            timeout_us: 1
        }));
        drop(c);
        server.join().unwrap();
    }

    #[test]
    fn closed_truncated_and_oversized_frames_are_errors() {
        let path = socket_path("closed");
        let server = serve(&path, |_, _| None);
        let mut c = CameraLinkClient::connect(&path).unwrap();
        assert!(matches!(
            c.next_frame(1_000_000),
            Err(CameraLinkError::Closed { .. })
        ));
        assert!(matches!(
            c.next_frame(1_000_000),
            Err(CameraLinkError::Broken)
        ));
        server.join().unwrap();

        let path = socket_path("truncated");
        let server = serve(&path, |_, _| {
            let mut v = frame_bytes(0, 8, 2, 1);
            v.truncate(HEADER_LEN + 10);
            Some((v, true))
        });
        let mut c = CameraLinkClient::connect(&path).unwrap();
        let e = c.next_frame(1_000_000).unwrap_err();
        assert!(
            matches!(
                e,
                CameraLinkError::Truncated {
                    expected: 64,
                    got: 42
                }
            ),
            "{e}"
        );
        drop(c);
        server.join().unwrap();

        let path = socket_path("oversized");
        let server = serve(&path, |_, _| Some((frame_bytes(0, 16, 2, 1), false)));
        let options = ClientOptions {
            max_width: 8,
            max_height: 2,
            tx_counter: None,
        };
        let mut c = CameraLinkClient::connect_with(&path, options).unwrap();
        let e = c.next_frame(1_000_000).unwrap_err();
        assert!(
            matches!(
                e,
                CameraLinkError::BadHeader(ProtocolError::PayloadTooLarge { .. })
            ),
            "{e}"
        );
        drop(c);
        server.join().unwrap();
    }

    #[test]
    fn a_timeout_resumes_the_same_frame() {
        let path = socket_path("timeout");
        let listener = UnixListener::bind(&path).unwrap();
        let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
        let server = thread::spawn(move || {
            let (mut s, _) = listener.accept().unwrap();
            let mut req = [0u8; REQUEST_LEN];
            s.read_exact(&mut req).unwrap();
            let bytes = frame_bytes(9, 8, 2, 3);
            s.write_all(&bytes[..HEADER_LEN + 4]).unwrap();
            go_rx.recv().unwrap();
            s.write_all(&bytes[HEADER_LEN + 4..]).unwrap();
            // A second request would arrive here if the client re-sent after the timeout.
            s.set_read_timeout(Some(Duration::from_millis(200)))
                .unwrap();
            let mut extra = [0u8; 1];
            matches!(s.read(&mut extra), Ok(0) | Err(_))
        });
        let mut c = CameraLinkClient::connect(&path).unwrap();
        assert!(matches!(
            c.next_frame(20_000),
            Err(CameraLinkError::Timeout { timeout_us: 20_000 })
        ));
        go_tx.send(()).unwrap();
        let f = c.next_frame(1_000_000).unwrap();
        assert_eq!(f.seq, 9);
        assert!(f.data.iter().all(|&b| b == 3));
        drop(c);
        assert!(server.join().unwrap(), "no second request was sent");
    }

    #[test]
    fn connect_error_names_the_path() {
        let e = CameraLinkClient::connect("/nonexistent/servo/camera.sock").unwrap_err();
        assert!(
            e.to_string().contains("/nonexistent/servo/camera.sock"),
            "{e}"
        );
    }
}
