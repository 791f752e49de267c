//! Scripted mocks of the two hardware seams (feature `std`), in the spirit of embedded-hal-mock:
//! a test states the exact transactions it expects, runs the code under test against the mock,
//! then calls `done()`.
//!
//! Owns: [`ScriptedLink`] (a [`ByteLink`] driven by a list of [`LinkStep`]s),
//! [`ScriptedCamera`] (a [`FrameSource`] serving a list of [`CameraStep`]s), their error
//! [`MockError`], and helpers that build YUYV frames ([`yuyv_from_fn`], [`CameraStep::solid`],
//! [`CameraStep::from_fn`]).
//! Never: panics inside a trait method (a call that does not fit the script is recorded and
//! answered with an error, so the code under test sees a failing driver, not a crash), reads a
//! clock or blocks (`read_timeout` and `next_frame` ignore their timeout), or allocates in a call
//! that fits the script (the script and the record of written bytes are allocated when the mock
//! is built; only the first mismatch's message is formatted when it happens).
//!
//! # Matching rules of [`ScriptedLink`]
//! - Writes are compared as a byte stream: consecutive [`LinkStep::Write`] steps may be written
//!   in any split over `write_all` calls (one call may finish one step and start the next, or
//!   several calls may make up one step). An empty `write_all` matches anything and changes
//!   nothing.
//! - A [`LinkStep::Read`] step is what one or more read calls return (`read_available` and
//!   `read_timeout` alike): each call copies as much of the step's remaining bytes as fits the
//!   caller's buffer. A read never joins two steps; to have bytes arrive together, script them
//!   as one step. A read into an empty buffer returns `Ok(0)` and changes nothing.
//! - [`LinkStep::ReadNothing`] is one read call answered `Ok(0)`; [`LinkStep::ReadError`] and
//!   [`LinkStep::WriteError`] are one call of that kind answered with [`MockError::Scripted`].
//! - Anything else (a read where a write is expected, different bytes, a call after the
//!   script is used up) is a mismatch: the first one is recorded with the expected and the
//!   received bytes (escaped), that call and every later call return [`MockError::Mismatch`],
//!   and [`ScriptedLink::done`] panics with the message.

use crate::link::{ByteLink, Frame, FrameSource, PixelFormat};
use core::fmt;
use std::format;
use std::string::String;
use std::vec::Vec;

/// What a mock call returns when it fails.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MockError {
    /// The script said this call fails ([`LinkStep::ReadError`], [`LinkStep::WriteError`],
    /// [`CameraStep::Error`]); `step` is its index in the script.
    Scripted {
        /// Index of the step in the script.
        step: usize,
    },
    /// [`CameraStep::BadFrame`]: the driver flagged this one buffer as bad
    /// ([`FrameSource::is_bad_frame`] is true).
    BadFrame {
        /// Index of the step in the script.
        step: usize,
    },
    /// [`CameraStep::Timeout`]: no frame within the caller's timeout.
    Timeout {
        /// The timeout the caller passed, µs.
        timeout_us: u32,
    },
    /// The call did not fit the script at step `step` (or came after it was used up, then
    /// `step` is the script's length); the mock's `done()` reports how.
    Mismatch {
        /// Index of the step the call was compared with.
        step: usize,
    },
}

impl MockError {
    /// True for a scripted camera timeout, false for every other failure.
    pub fn is_timeout(&self) -> bool {
        matches!(self, MockError::Timeout { .. })
    }

    /// True for a scripted bad frame, false for every other failure.
    pub fn is_bad_frame(&self) -> bool {
        matches!(self, MockError::BadFrame { .. })
    }
}

impl fmt::Display for MockError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MockError::Scripted { step } => write!(f, "mock: scripted failure (step {step})"),
            MockError::BadFrame { step } => {
                write!(f, "mock: scripted bad frame (flagged buffer, step {step})")
            }
            MockError::Timeout { timeout_us } => {
                write!(
                    f,
                    "mock: scripted timeout (no frame within {timeout_us} µs)"
                )
            }
            MockError::Mismatch { step } => write!(
                f,
                "mock: call does not fit the script at step {step} (done() says how)"
            ),
        }
    }
}

impl std::error::Error for MockError {}

/// One transaction of a [`ScriptedLink`] script (matching rules in the module doc).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkStep {
    /// The next bytes written must be exactly these.
    Write(Vec<u8>),
    /// These bytes become readable; the next read calls return them.
    Read(Vec<u8>),
    /// One read call that returns `Ok(0)` (nothing received yet).
    ReadNothing,
    /// One read call that fails with [`MockError::Scripted`].
    ReadError,
    /// One `write_all` call that fails with [`MockError::Scripted`] (nothing is written).
    WriteError,
}

impl LinkStep {
    /// [`LinkStep::Write`] of `bytes`.
    pub fn write(bytes: impl AsRef<[u8]>) -> LinkStep {
        LinkStep::Write(bytes.as_ref().to_vec())
    }

    /// [`LinkStep::Read`] of `bytes`.
    pub fn read(bytes: impl AsRef<[u8]>) -> LinkStep {
        LinkStep::Read(bytes.as_ref().to_vec())
    }

    fn describe(&self) -> String {
        match self {
            LinkStep::Write(b) => format!("write {}", Escaped(b)),
            LinkStep::Read(b) => format!("read {}", Escaped(b)),
            LinkStep::ReadNothing => "read nothing (Ok(0))".into(),
            LinkStep::ReadError => "read failing".into(),
            LinkStep::WriteError => "write_all failing".into(),
        }
    }
}

/// Bytes shown as a Rust byte string, non-printable bytes escaped: `b"ER\r"`.
struct Escaped<'a>(&'a [u8]);

impl fmt::Display for Escaped<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "b\"{}\"", self.0.escape_ascii())
    }
}

/// A number of script steps, in words: `1 step`, `2 steps`.
struct Steps(usize);

impl fmt::Display for Steps {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            1 => f.write_str("1 step"),
            n => write!(f, "{n} steps"),
        }
    }
}

/// A [`ByteLink`] that plays a script of [`LinkStep`]s (rules in the module doc).
#[derive(Clone, Debug)]
pub struct ScriptedLink {
    steps: Vec<LinkStep>,
    /// Index of the current step.
    pos: usize,
    /// Bytes of the current `Write`/`Read` step already written/read.
    offset: usize,
    written: Vec<u8>,
    mismatch: Option<String>,
}

impl ScriptedLink {
    /// A link that expects exactly `steps`, in order.
    pub fn new(steps: impl IntoIterator<Item = LinkStep>) -> ScriptedLink {
        let steps: Vec<LinkStep> = steps.into_iter().collect();
        let write_bytes = steps
            .iter()
            .map(|s| match s {
                LinkStep::Write(b) => b.len(),
                _ => 0,
            })
            .sum();
        ScriptedLink {
            steps,
            pos: 0,
            offset: 0,
            written: Vec::with_capacity(write_bytes),
            mismatch: None,
        }
    }

    /// Every byte of every `write_all` call that succeeded, in order.
    pub fn written(&self) -> &[u8] {
        &self.written
    }

    /// The first mismatch, if one happened.
    pub fn mismatch(&self) -> Option<&str> {
        self.mismatch.as_deref()
    }

    /// Steps not (completely) used yet.
    pub fn remaining(&self) -> usize {
        self.steps.len() - self.pos
    }

    /// Check that every call fitted the script and the whole script was used.
    ///
    /// # Panics
    /// With the first mismatch, or with the steps left over (this is for tests).
    pub fn done(&self) {
        if let Some(m) = &self.mismatch {
            panic!("ScriptedLink: {m}");
        }
        if self.pos < self.steps.len() {
            let mut rest = String::new();
            for (i, s) in self.steps.iter().enumerate().skip(self.pos) {
                rest.push_str(&format!("\n  step {i}: {}", s.describe()));
                if i == self.pos && self.offset > 0 {
                    rest.push_str(&format!(" ({} bytes of it used)", self.offset));
                }
            }
            panic!(
                "ScriptedLink: {} of {} steps not used:{rest}",
                self.steps.len() - self.pos,
                self.steps.len()
            );
        }
    }

    fn advance(&mut self) {
        self.pos += 1;
        self.offset = 0;
    }

    /// Record the first mismatch (`what` describes the call) and return the error.
    fn mismatch_at(&mut self, what: &str) -> MockError {
        if self.mismatch.is_none() {
            let expected = match self.steps.get(self.pos) {
                Some(s) => format!("step {} expects {}", self.pos, s.describe()),
                None => format!("the script ({}) is used up", Steps(self.steps.len())),
            };
            let progress = if self.offset > 0 {
                format!(" ({} bytes of it already used)", self.offset)
            } else {
                String::new()
            };
            self.mismatch = Some(format!("{expected}{progress}, but got {what}"));
        }
        MockError::Mismatch { step: self.pos }
    }

    fn poisoned(&self) -> Option<MockError> {
        self.mismatch
            .as_ref()
            .map(|_| MockError::Mismatch { step: self.pos })
    }

    fn read(&mut self, buf: &mut [u8], call: &str) -> Result<usize, MockError> {
        if let Some(e) = self.poisoned() {
            return Err(e);
        }
        if buf.is_empty() {
            return Ok(0);
        }
        match self.steps.get(self.pos) {
            Some(LinkStep::Read(bytes)) => {
                let rest = &bytes[self.offset..];
                let n = rest.len().min(buf.len());
                buf[..n].copy_from_slice(&rest[..n]);
                self.offset += n;
                if self.offset == bytes.len() {
                    self.advance();
                }
                Ok(n)
            }
            Some(LinkStep::ReadNothing) => {
                self.advance();
                Ok(0)
            }
            Some(LinkStep::ReadError) => {
                let step = self.pos;
                self.advance();
                Err(MockError::Scripted { step })
            }
            Some(LinkStep::Write(_) | LinkStep::WriteError) | None => {
                Err(self.mismatch_at(&format!("a {call} call")))
            }
        }
    }
}

impl ByteLink for ScriptedLink {
    type Error = MockError;

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), MockError> {
        if let Some(e) = self.poisoned() {
            return Err(e);
        }
        if bytes.is_empty() {
            return Ok(());
        }
        if let Some(LinkStep::WriteError) = self.steps.get(self.pos) {
            let step = self.pos;
            self.advance();
            return Err(MockError::Scripted { step });
        }
        // Check the whole call before consuming anything, so a mismatch leaves the script at
        // the step it was compared with.
        let (mut pos, mut offset, mut at) = (self.pos, self.offset, 0);
        while at < bytes.len() {
            let Some(LinkStep::Write(expected)) = self.steps.get(pos) else {
                // A write that runs past the scripted writes: report it at the step it reached.
                (self.pos, self.offset) = (pos, offset);
                let what = format!(
                    "write_all({}) with {} more bytes ({}) than the scripted writes",
                    Escaped(bytes),
                    bytes.len() - at,
                    Escaped(&bytes[at..])
                );
                return Err(self.mismatch_at(&what));
            };
            let want = &expected[offset..];
            let n = want.len().min(bytes.len() - at);
            if let Some(i) = (0..n).find(|&i| want[i] != bytes[at + i]) {
                (self.pos, self.offset) = (pos, offset);
                let what = format!(
                    "write_all({}), whose byte {} is {} where the step has {}",
                    Escaped(bytes),
                    at + i,
                    Escaped(&bytes[at + i..=at + i]),
                    Escaped(&want[i..=i])
                );
                return Err(self.mismatch_at(&what));
            }
            at += n;
            offset += n;
            if offset == expected.len() {
                pos += 1;
                offset = 0;
            }
        }
        (self.pos, self.offset) = (pos, offset);
        self.written.extend_from_slice(bytes);
        Ok(())
    }

    fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, MockError> {
        self.read(buf, "read_available")
    }

    fn read_timeout(&mut self, buf: &mut [u8], _timeout_us: u32) -> Result<usize, MockError> {
        self.read(buf, "read_timeout")
    }
}

/// One answer of a [`ScriptedCamera`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CameraStep {
    /// A YUYV frame, served as given (`data` is not checked against the size, so a malformed
    /// frame can be scripted on purpose).
    Frame {
        /// Sequence number.
        seq: u32,
        /// Capture timestamp, µs.
        t_us: u64,
        /// Width in pixels.
        width: u16,
        /// Height in pixels.
        height: u16,
        /// YUYV bytes, row-major.
        data: Vec<u8>,
    },
    /// The call fails with [`MockError::Timeout`] (carrying the caller's timeout).
    Timeout,
    /// The call fails with [`MockError::Scripted`].
    Error,
    /// The call fails with [`MockError::BadFrame`] (a flagged buffer: skip it and go on).
    BadFrame,
}

impl CameraStep {
    /// A frame of one colour `yuv` = `[Y, U, V]`.
    pub fn solid(seq: u32, t_us: u64, width: u16, height: u16, yuv: [u8; 3]) -> CameraStep {
        CameraStep::from_fn(seq, t_us, width, height, |_, _| yuv)
    }

    /// A frame whose pixel (x, y) has colour `pixel(x, y)` = `[Y, U, V]` (see
    /// [`yuyv_from_fn`]).
    pub fn from_fn(
        seq: u32,
        t_us: u64,
        width: u16,
        height: u16,
        pixel: impl FnMut(u16, u16) -> [u8; 3],
    ) -> CameraStep {
        CameraStep::Frame {
            seq,
            t_us,
            width,
            height,
            data: yuyv_from_fn(width, height, pixel),
        }
    }
}

/// YUYV bytes (`width × height × 2`, row-major) of the picture whose pixel (x, y) has colour
/// `pixel(x, y)` = `[Y, U, V]`. Each pixel keeps its own Y; the U and V of a pixel pair are the
/// pair's rounded means. An odd last pixel of a row is written as its Y and U.
pub fn yuyv_from_fn(
    width: u16,
    height: u16,
    mut pixel: impl FnMut(u16, u16) -> [u8; 3],
) -> Vec<u8> {
    let mean = |a: u8, b: u8| (u16::from(a) + u16::from(b)).div_ceil(2) as u8;
    let mut data = Vec::with_capacity(usize::from(width) * usize::from(height) * 2);
    for y in 0..height {
        let mut x = 0;
        while x < width {
            let a = pixel(x, y);
            if x + 1 < width {
                let b = pixel(x + 1, y);
                data.extend_from_slice(&[a[0], mean(a[1], b[1]), b[0], mean(a[2], b[2])]);
            } else {
                data.extend_from_slice(&[a[0], a[1]]);
            }
            x += 2;
        }
    }
    data
}

/// A [`FrameSource`] that serves a script of [`CameraStep`]s in order.
#[derive(Clone, Debug)]
pub struct ScriptedCamera {
    steps: Vec<CameraStep>,
    pos: usize,
    last_timeout_us: Option<u32>,
    mismatch: Option<String>,
}

impl ScriptedCamera {
    /// A camera that answers exactly `steps`, in order.
    pub fn new(steps: impl IntoIterator<Item = CameraStep>) -> ScriptedCamera {
        ScriptedCamera {
            steps: steps.into_iter().collect(),
            pos: 0,
            last_timeout_us: None,
            mismatch: None,
        }
    }

    /// Steps not used yet.
    pub fn remaining(&self) -> usize {
        self.steps.len() - self.pos
    }

    /// The timeout passed to the last `next_frame` call.
    pub fn last_timeout_us(&self) -> Option<u32> {
        self.last_timeout_us
    }

    /// The first call that did not fit the script, if one happened.
    pub fn mismatch(&self) -> Option<&str> {
        self.mismatch.as_deref()
    }

    /// Check that no call came after the script was used up and that it was used up.
    ///
    /// # Panics
    /// With the recorded mismatch or the number of unused steps (this is for tests).
    pub fn done(&self) {
        if let Some(m) = &self.mismatch {
            panic!("ScriptedCamera: {m}");
        }
        if self.pos < self.steps.len() {
            panic!(
                "ScriptedCamera: {} of {} steps not used (the next is step {}: {})",
                self.steps.len() - self.pos,
                self.steps.len(),
                self.pos,
                match &self.steps[self.pos] {
                    CameraStep::Frame { seq, .. } => format!("frame seq {seq}"),
                    CameraStep::Timeout => "timeout".into(),
                    CameraStep::Error => "error".into(),
                    CameraStep::BadFrame => "bad frame".into(),
                }
            );
        }
    }
}

impl FrameSource for ScriptedCamera {
    type Error = MockError;

    fn is_timeout(error: &MockError) -> bool {
        error.is_timeout()
    }

    fn is_bad_frame(error: &MockError) -> bool {
        error.is_bad_frame()
    }

    fn next_frame(&mut self, timeout_us: u32) -> Result<Frame<'_>, MockError> {
        self.last_timeout_us = Some(timeout_us);
        let step = self.pos;
        let Some(s) = self.steps.get(step) else {
            if self.mismatch.is_none() {
                self.mismatch = Some(format!(
                    "next_frame called after the script ({}) was used up",
                    Steps(self.steps.len())
                ));
            }
            return Err(MockError::Mismatch { step });
        };
        self.pos += 1;
        match s {
            CameraStep::Frame {
                seq,
                t_us,
                width,
                height,
                data,
            } => Ok(Frame {
                seq: *seq,
                t_us: *t_us,
                width: *width,
                height: *height,
                format: PixelFormat::Yuyv,
                data,
            }),
            CameraStep::Timeout => Err(MockError::Timeout { timeout_us }),
            CameraStep::Error => Err(MockError::Scripted { step }),
            CameraStep::BadFrame => Err(MockError::BadFrame { step }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;

    fn mismatch(link: &ScriptedLink) -> &str {
        match link.mismatch() {
            Some(m) => m,
            None => panic!("no mismatch recorded"),
        }
    }

    #[test]
    fn a_script_played_exactly_is_done() {
        let mut link = ScriptedLink::new([
            LinkStep::write(b"ER\r"),
            LinkStep::ReadNothing,
            LinkStep::read(b"0\r"),
        ]);
        assert_eq!(link.write_all(b"ER\r"), Ok(()));
        let mut buf = [0u8; 16];
        assert_eq!(link.read_available(&mut buf), Ok(0));
        assert_eq!(link.read_timeout(&mut buf, 1_000), Ok(2));
        assert_eq!(&buf[..2], b"0\r");
        assert_eq!(link.written(), b"ER\r");
        assert_eq!(link.remaining(), 0);
        link.done();
    }

    #[test]
    fn a_wrong_write_is_an_error_and_recorded_with_both_byte_strings() {
        let mut link = ScriptedLink::new([LinkStep::write(b"MJ 1,0,0,0,0\r")]);
        assert_eq!(
            link.write_all(b"MJ 2,0,0,0,0\r"),
            Err(MockError::Mismatch { step: 0 })
        );
        let first = String::from(mismatch(&link));
        assert_eq!(
            first,
            r#"step 0 expects write b"MJ 1,0,0,0,0\r", but got write_all(b"MJ 2,0,0,0,0\r"), whose byte 3 is b"2" where the step has b"1""#
        );
        // The link stays failed, and nothing of the wrong write counts as written.
        assert_eq!(
            link.write_all(b"MJ 1,0,0,0,0\r"),
            Err(MockError::Mismatch { step: 0 })
        );
        assert_eq!(link.written(), b"");
        assert_eq!(link.mismatch(), Some(first.as_str()));
    }

    #[test]
    #[should_panic(expected = r#"step 0 expects write b"ER\r", but got a read_available call"#)]
    fn a_read_where_a_write_is_expected_panics_in_done() {
        let mut link = ScriptedLink::new([LinkStep::write(b"ER\r")]);
        let mut buf = [0u8; 4];
        assert_eq!(
            link.read_available(&mut buf),
            Err(MockError::Mismatch { step: 0 })
        );
        link.done();
    }

    #[test]
    fn writes_split_and_joined_across_steps_match_the_concatenation() {
        let mut link = ScriptedLink::new([
            LinkStep::write(b"SP 10\r"),
            LinkStep::write(b"ER\r"),
            LinkStep::read(b"0\r"),
        ]);
        for part in [&b"S"[..], b"P 1", b"", b"0\rE", b"R\r"] {
            assert_eq!(link.write_all(part), Ok(()), "{:?}", link.mismatch());
        }
        assert_eq!(link.written(), b"SP 10\rER\r");
        let mut buf = [0u8; 2];
        assert_eq!(link.read_available(&mut buf), Ok(2));
        link.done();
    }

    #[test]
    fn a_write_longer_than_the_scripted_writes_is_a_mismatch() {
        let mut link = ScriptedLink::new([LinkStep::write(b"ER\r"), LinkStep::read(b"0\r")]);
        assert_eq!(
            link.write_all(b"ER\rWH\r"),
            Err(MockError::Mismatch { step: 1 })
        );
        let m = mismatch(&link);
        assert!(m.contains(r#"3 more bytes (b"WH\r")"#), "{m}");
        assert!(m.starts_with(r#"step 1 expects read b"0\r""#), "{m}");
    }

    #[test]
    fn reads_are_split_by_a_small_buffer_and_never_join_steps() {
        let mut link = ScriptedLink::new([LinkStep::read(b"+657.01\r"), LinkStep::read(b"0\r")]);
        let mut buf = [0u8; 3];
        let mut got = Vec::new();
        for want in [3, 3, 2] {
            assert_eq!(link.read_timeout(&mut buf, 10), Ok(want));
            got.extend_from_slice(&buf[..want]);
        }
        assert_eq!(got, b"+657.01\r");
        // An empty buffer reads nothing and uses no step.
        assert_eq!(link.read_available(&mut []), Ok(0));
        assert_eq!(link.read_available(&mut buf), Ok(2));
        assert_eq!(&buf[..2], b"0\r");
        link.done();
    }

    #[test]
    fn scripted_errors_fail_one_call_each() {
        let mut link = ScriptedLink::new([
            LinkStep::WriteError,
            LinkStep::write(b"RS\r"),
            LinkStep::ReadError,
        ]);
        assert_eq!(
            link.write_all(b"RS\r"),
            Err(MockError::Scripted { step: 0 })
        );
        assert_eq!(link.write_all(b"RS\r"), Ok(()));
        let mut buf = [0u8; 4];
        let e = link.read_available(&mut buf);
        assert_eq!(e, Err(MockError::Scripted { step: 2 }));
        assert!(!MockError::Scripted { step: 2 }.is_timeout());
        assert_eq!(link.written(), b"RS\r");
        link.done();
    }

    #[test]
    fn a_call_after_the_script_is_a_mismatch() {
        let mut link = ScriptedLink::new([LinkStep::write(b"ER\r")]);
        assert_eq!(link.write_all(b"ER\r"), Ok(()));
        let mut buf = [0u8; 4];
        assert_eq!(
            link.read_timeout(&mut buf, 5),
            Err(MockError::Mismatch { step: 1 })
        );
        assert_eq!(
            mismatch(&link),
            "the script (1 step) is used up, but got a read_timeout call"
        );
    }

    #[test]
    #[should_panic(
        expected = "2 of 3 steps not used:\n  step 1: write b\"WH\\r\" (2 bytes of it used)\n  step 2: read nothing (Ok(0))"
    )]
    fn an_unused_script_panics_in_done() {
        let mut link = ScriptedLink::new([
            LinkStep::write(b"ER\r"),
            LinkStep::write(b"WH\r"),
            LinkStep::ReadNothing,
        ]);
        assert_eq!(link.write_all(b"ER\rWH"), Ok(()));
        link.done();
    }

    #[test]
    fn the_camera_serves_frames_timeouts_and_errors_in_order() {
        let mut cam = ScriptedCamera::new([
            CameraStep::solid(7, 1_000, 4, 2, [100, 110, 120]),
            CameraStep::Timeout,
            CameraStep::Error,
            CameraStep::Frame {
                seq: 8,
                t_us: 2_000,
                width: 4,
                height: 2,
                data: vec![0; 3],
            },
        ]);
        match cam.next_frame(33_000) {
            Ok(f) => {
                assert_eq!((f.seq, f.t_us, f.width, f.height), (7, 1_000, 4, 2));
                assert_eq!(f.format, PixelFormat::Yuyv);
                assert!(f.is_consistent());
                assert_eq!(&f.data[..4], &[100, 110, 100, 120]);
            }
            Err(e) => panic!("{e}"),
        }
        let e = cam.next_frame(20_000).map(|f| f.seq);
        assert_eq!(e, Err(MockError::Timeout { timeout_us: 20_000 }));
        assert!(MockError::Timeout { timeout_us: 1 }.is_timeout());
        let e = cam.next_frame(20_000).map(|f| f.seq);
        assert_eq!(e, Err(MockError::Scripted { step: 2 }));
        assert_eq!(cam.last_timeout_us(), Some(20_000));
        // A malformed frame is served as scripted.
        match cam.next_frame(1) {
            Ok(f) => assert!(!f.is_consistent()),
            Err(e) => panic!("{e}"),
        }
        cam.done();
    }

    #[test]
    #[should_panic(expected = "next_frame called after the script (1 step) was used up")]
    fn a_camera_call_after_the_script_is_recorded() {
        let mut cam = ScriptedCamera::new([CameraStep::Timeout]);
        assert!(cam.next_frame(1).is_err());
        let e = cam.next_frame(1).map(|f| f.seq);
        assert_eq!(e, Err(MockError::Mismatch { step: 1 }));
        assert!(!MockError::Mismatch { step: 1 }.is_timeout());
        cam.done();
    }

    #[test]
    #[should_panic(expected = "1 of 2 steps not used (the next is step 1: frame seq 3)")]
    fn an_unused_camera_script_panics_in_done() {
        let mut cam = ScriptedCamera::new([
            CameraStep::Error,
            CameraStep::solid(3, 0, 2, 2, [16, 128, 128]),
        ]);
        assert!(cam.next_frame(1).is_err());
        cam.done();
    }

    #[test]
    fn yuyv_from_fn_keeps_each_y_and_averages_the_pair_chroma() {
        let data = yuyv_from_fn(3, 2, |x, y| [10 * x as u8 + y as u8, 2 * x as u8, 101]);
        assert_eq!(data.len(), 3 * 2 * 2);
        // Row 0: pair (0, 1) then the odd pixel 2 as Y, U.
        assert_eq!(&data[..6], &[0, 1, 10, 101, 20, 4]);
        assert_eq!(&data[6..], &[1, 1, 11, 101, 21, 4]);
    }
}
