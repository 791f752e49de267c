//! The reply intake: bytes read from the serial link → at most one `ER` reply per read.
//!
//! Owns: the one [`LineAssembler`] of a run (it lives from the start-up handshake to the last
//! frame, so a reply split across reads, or across the handshake and the first frame, is
//! assembled once) and the rules for what a reply stream may hold: each non-empty line is an
//! `ER` code; empty lines (a stray CR or LF) are ignored; two replies in one read, a line that
//! is not an ER code or an over-long line are [`ReplyTrouble`] — the link is out of step with
//! the controller.
//! Never: allocates, guesses a code from a malformed line, or drops a reply silently.

use core::fmt;

use servo_hal::reply::{parse_er, parse_wh, ErReply, LineAssembler, WhReply};

/// Longest reply line the intake assembles (an ER reply is a few bytes).
pub const MAX_REPLY_LINE: usize = 64;
/// Bytes of an offending line kept for the message.
const SHOWN: usize = 32;

/// What made a reply stream unusable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplyTrouble {
    /// A line that is not an ER code (its first bytes, and its full length).
    NotAnErCode {
        shown: [u8; SHOWN],
        shown_len: u8,
        len: usize,
    },
    /// A line that is not a `WH` reply, where one was asked for (first bytes, full length).
    NotAWhReply {
        shown: [u8; SHOWN],
        shown_len: u8,
        len: usize,
    },
    /// A line longer than [`MAX_REPLY_LINE`] bytes.
    LineTooLong,
    /// A second reply arrived in the same read as the first: only one request is ever
    /// outstanding, so the link is out of step.
    SecondReply { first: i32, second: i32 },
    /// A reply (its code) read while no `ER` was outstanding: a stray or duplicated reply
    /// (counted by the seams, one reply per `ER` written).
    Unasked { code: i32 },
}

fn shown(line: &[u8]) -> ([u8; SHOWN], u8) {
    let mut shown = [0u8; SHOWN];
    let n = line.len().min(SHOWN);
    shown[..n].copy_from_slice(&line[..n]);
    (shown, n as u8)
}

fn write_shown(f: &mut fmt::Formatter<'_>, shown: &[u8], len: usize) -> fmt::Result {
    f.write_str("\"")?;
    for &b in shown {
        write!(f, "{}", core::ascii::escape_default(b))?;
    }
    if len > shown.len() {
        write!(f, "…\" ({len} bytes)")
    } else {
        f.write_str("\"")
    }
}

impl ReplyTrouble {
    fn not_an_er_code(line: &[u8]) -> ReplyTrouble {
        let (shown, shown_len) = shown(line);
        ReplyTrouble::NotAnErCode {
            shown,
            shown_len,
            len: line.len(),
        }
    }

    fn not_a_wh_reply(line: &[u8]) -> ReplyTrouble {
        let (shown, shown_len) = shown(line);
        ReplyTrouble::NotAWhReply {
            shown,
            shown_len,
            len: line.len(),
        }
    }
}

impl fmt::Display for ReplyTrouble {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReplyTrouble::NotAnErCode {
                shown,
                shown_len,
                len,
            } => {
                f.write_str("reply not understood: ")?;
                write_shown(f, &shown[..usize::from(*shown_len)], *len)?;
                f.write_str(" (expected one ER code per request, e.g. \"0\\r\")")
            }
            ReplyTrouble::NotAWhReply {
                shown,
                shown_len,
                len,
            } => {
                f.write_str("reply to WH not understood: ")?;
                write_shown(f, &shown[..usize::from(*shown_len)], *len)?;
                f.write_str(" (expected X,Y,Z,… numbers then posture flags, e.g. \"+452.51,+0.00,+528.44,+0.00,+176.32,+947.41,+0.00,R,A,C\")")
            }
            ReplyTrouble::LineTooLong => write!(
                f,
                "reply not understood: a line longer than {MAX_REPLY_LINE} bytes (expected one ER code per request)"
            ),
            ReplyTrouble::SecondReply { first, second } => write!(
                f,
                "unexpected reply: two replies ({first}, then {second}) to one request"
            ),
            ReplyTrouble::Unasked { code } => write!(
                f,
                "unexpected reply: {code} with no ER outstanding (one reply per ER: a stray or duplicated reply)"
            ),
        }
    }
}

/// Bytes → ER replies, for the whole run (see the module doc).
#[derive(Clone, Debug, Default)]
pub struct ReplyIntake {
    lines: LineAssembler<MAX_REPLY_LINE>,
}

impl ReplyIntake {
    /// An intake with nothing pending.
    pub const fn new() -> Self {
        ReplyIntake {
            lines: LineAssembler::new(),
        }
    }

    /// Feeds the bytes of one read. Returns the reply they completed (if any); every byte is
    /// consumed even when the result is an error.
    pub fn take(&mut self, bytes: &[u8]) -> Result<Option<ErReply>, ReplyTrouble> {
        let mut reply: Option<ErReply> = None;
        self.each_line(bytes, |line| match (parse_er(line), reply) {
            (Ok(r), None) => {
                reply = Some(r);
                Ok(())
            }
            (Ok(r), Some(first)) => Err(ReplyTrouble::SecondReply {
                first: first.code,
                second: r.code,
            }),
            (Err(_), _) => Err(ReplyTrouble::not_an_er_code(line)),
        })?;
        Ok(reply)
    }

    /// Feeds the bytes of one read while a `WH` (where) request is outstanding: the first
    /// non-empty line is its reply (X, Y, Z, … and the posture flags). A line that is not a
    /// WH reply is [`ReplyTrouble::NotAWhReply`]; a line after the reply in the same read is
    /// trouble too (nothing else was asked).
    pub fn take_wh(&mut self, bytes: &[u8]) -> Result<Option<WhReply>, ReplyTrouble> {
        let mut reply: Option<WhReply> = None;
        self.each_line(bytes, |line| {
            if reply.is_some() {
                return Err(ReplyTrouble::not_an_er_code(line));
            }
            reply = Some(parse_wh(line).map_err(|_| ReplyTrouble::not_a_wh_reply(line))?);
            Ok(())
        })?;
        Ok(reply)
    }

    /// Calls `on_line` for every non-empty line the bytes complete, until the first trouble
    /// (an over-long line, or what `on_line` says); the rest of the bytes are still consumed.
    fn each_line(
        &mut self,
        bytes: &[u8],
        mut on_line: impl FnMut(&[u8]) -> Result<(), ReplyTrouble>,
    ) -> Result<(), ReplyTrouble> {
        let mut trouble: Option<ReplyTrouble> = None;
        self.lines.feed(bytes, |line| {
            if trouble.is_some() {
                return;
            }
            match line {
                Err(_) => trouble = Some(ReplyTrouble::LineTooLong),
                Ok(l) if l.iter().all(|&b| b == b' ') => {}
                Ok(l) => trouble = on_line(l).err(),
            }
        });
        match trouble {
            Some(t) => Err(t),
            None => Ok(()),
        }
    }

    /// The bytes of a reply line received so far but not yet terminated.
    pub fn pending(&self) -> &[u8] {
        self.lines.pending()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use std::string::ToString;

    fn ok(code: i32) -> Result<Option<ErReply>, ReplyTrouble> {
        Ok(Some(ErReply { code }))
    }

    #[test]
    fn one_reply_split_at_every_byte_boundary() {
        for stream in [&b"0\r"[..], b"12\r\n", b"\r\n0\r", b" 3 \r"] {
            for cut in 0..=stream.len() {
                let mut intake = ReplyIntake::new();
                let a = intake.take(&stream[..cut]);
                let b = intake.take(&stream[cut..]);
                let got = match (a, b) {
                    (Ok(Some(r)), Ok(None)) | (Ok(None), Ok(Some(r))) => r.code,
                    other => panic!("{stream:?} cut at {cut}: {other:?}"),
                };
                let want = if stream.starts_with(b"12") {
                    12
                } else if stream.starts_with(b" 3") {
                    3
                } else {
                    0
                };
                assert_eq!(got, want, "{stream:?} cut at {cut}");
            }
        }
    }

    #[test]
    fn a_wh_reply_split_anywhere_is_read_and_garbage_named() {
        let line = b"+452.51,+0.00,+528.44,+0.00,+176.32,+947.41,+0.00,R,A,C\r\n";
        for cut in 0..=line.len() {
            let mut intake = ReplyIntake::new();
            let a = intake.take_wh(&line[..cut]).unwrap();
            let b = intake.take_wh(&line[cut..]).unwrap();
            let r = a.or(b).unwrap_or_else(|| panic!("cut at {cut}: no reply"));
            assert_eq!(&r.values[..3], &[452.51, 0.0, 528.44], "cut at {cut}");
        }
        let mut intake = ReplyIntake::new();
        let e = intake.take_wh(b"0\r").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("reply to WH not understood: \"0\""),
            "{e}"
        );
    }

    #[test]
    fn empty_lines_are_ignored() {
        let mut intake = ReplyIntake::new();
        assert_eq!(intake.take(b"\r\n\r"), Ok(None));
        assert_eq!(intake.take(b"\n0\r\n"), ok(0));
    }

    #[test]
    fn garbage_two_replies_and_long_lines_are_trouble() {
        let mut intake = ReplyIntake::new();
        let e = intake.take(b"#?\xfe*E\r").unwrap_err();
        assert_eq!(
            e.to_string(),
            "reply not understood: \"#?\\xfe*E\" (expected one ER code per request, e.g. \"0\\r\")"
        );
        assert_eq!(
            intake.take(b"0\r7\r"),
            Err(ReplyTrouble::SecondReply {
                first: 0,
                second: 7
            })
        );
        assert_eq!(
            intake.take(&[b'1'; MAX_REPLY_LINE + 1]),
            Err(ReplyTrouble::LineTooLong)
        );
        // The rest of the long line is dropped up to its terminator; the intake goes on.
        assert_eq!(intake.take(b"111\r0\r"), ok(0));
    }
}
