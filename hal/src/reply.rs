//! Replies of the Movemaster controller: line assembly from a byte stream, and parsing of the
//! `ER` (error state) and `WH` (Cartesian pose) replies.
//!
//! Owns: [`LineAssembler`] (bytes → lines, CR or CR LF terminated, fixed capacity),
//! [`ErReply`] / [`parse_er`], [`WhReply`] / [`parse_wh`].
//! Never: allocates, panics on any input, or guesses a value from a malformed reply.
//!
//! # Formats accepted
//! - Lines end in CR; an LF right after a CR is swallowed (CR LF); a bare LF also ends a line
//!   (lenient for hand-typed input). A line longer than the assembler's capacity is reported
//!   once as [`LineTooLong`] and the rest of it, up to the next terminator, is dropped (resync).
//! - `ER`: an optional sign and 1..=9 decimal digits, optionally surrounded by spaces. `0` means
//!   no error.
//! - `WH`: comma-separated fields, spaces around a field ignored: 5..=8 decimal numbers (optional
//!   sign, optional fraction of up to 6 digits), then 0..=4 flags, each one upper-case letter
//!   (R/L right/left, A/B above/below, O/C open/closed on the RV-series; any letter is kept).
//!   Example: `+657.01,+0.00,+340.20,-90.00,+0.00,R,A,C`.

use core::fmt;

/// The reply to `ER`: 0 = no error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ErReply {
    /// Error code as answered by the controller.
    pub code: i32,
}

impl ErReply {
    /// True when the controller reports no error.
    pub fn is_ok(&self) -> bool {
        self.code == 0
    }

    /// What the code means on the RV-M1 family's controllers (the RV-E3J's own list is not
    /// public): 0 no error, 1 error mode I (a hardware alarm: servo, limit switch, emergency
    /// stop), 2 error mode II (a command or position error: a line it did not understand, a
    /// move it refused).
    pub fn meaning(&self) -> &'static str {
        match self.code {
            0 => "no error",
            1 => "error mode I: a hardware alarm (servo, limit, emergency stop)",
            2 => {
                "error mode II: a command or position error (a line not understood, a move refused)"
            }
            _ => "an error code the RV-M1 family does not document",
        }
    }
}

/// The reply to `WH`: the numbers (X, Y, Z, A, B, …) and the posture flags.
#[derive(Clone, Debug, PartialEq)]
pub struct WhReply {
    /// 5..=8 numeric fields in order.
    pub values: heapless::Vec<f32, 8>,
    /// 0..=4 single-letter flags in order (ASCII).
    pub flags: heapless::Vec<u8, 4>,
}

/// Why a reply line is malformed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplyError {
    /// The line is empty (or only spaces).
    Empty,
    /// Field `field` (0-based) is not a number where a number was expected.
    BadNumber { field: u8 },
    /// The `ER` code does not fit an i32.
    CodeOverflow,
    /// Field `field` (0-based) is neither a number nor a single upper-case letter flag.
    BadFlag { field: u8 },
    /// A number came after a flag (field index given).
    NumberAfterFlag { field: u8 },
    /// Fewer than 5 or more than 8 numbers (count given).
    WrongNumberCount { found: u8 },
    /// More than 4 flags.
    TooManyFlags,
}

impl fmt::Display for ReplyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReplyError::Empty => write!(f, "empty reply"),
            ReplyError::BadNumber { field } => write!(f, "field {} is not a number", field + 1),
            ReplyError::CodeOverflow => write!(f, "error code does not fit 32 bits"),
            ReplyError::BadFlag { field } => {
                write!(
                    f,
                    "field {} is neither a number nor a flag letter",
                    field + 1
                )
            }
            ReplyError::NumberAfterFlag { field } => {
                write!(f, "field {} is a number after the flags", field + 1)
            }
            ReplyError::WrongNumberCount { found } => {
                write!(f, "WH needs 5 to 8 numbers, found {found}")
            }
            ReplyError::TooManyFlags => write!(f, "WH has more than 4 flags"),
        }
    }
}

fn trim_spaces(mut s: &[u8]) -> &[u8] {
    while let [b' ', tail @ ..] = s {
        s = tail;
    }
    while let [head @ .., b' '] = s {
        s = head;
    }
    s
}

/// What an `ER` reply should be, for operators' messages.
pub const ER_EXPECTED: &str = "an error code (decimal digits, 0 = no error)";
/// What a `WH` reply should be, for operators' messages.
pub const WH_EXPECTED: &str = "5 to 8 comma-separated numbers then the posture flags (e.g. \
                               \"+657.01,+0.00,+340.20,-30.00,+0.00,R,A,O\")";

/// Parse the reply to `ER` (one line without its terminator).
pub fn parse_er(line: &[u8]) -> Result<ErReply, ReplyError> {
    let s = trim_spaces(line);
    if s.is_empty() {
        return Err(ReplyError::Empty);
    }
    let (negative, digits) = match s {
        [b'-', tail @ ..] => (true, tail),
        [b'+', tail @ ..] => (false, tail),
        _ => (false, s),
    };
    if digits.is_empty() || !digits.iter().all(u8::is_ascii_digit) {
        return Err(ReplyError::BadNumber { field: 0 });
    }
    if digits.len() > 9 {
        return Err(ReplyError::CodeOverflow);
    }
    let v = digits
        .iter()
        .fold(0i32, |acc, &d| acc * 10 + i32::from(d - b'0'));
    Ok(ErReply {
        code: if negative { -v } else { v },
    })
}

/// A decimal number: optional sign, 1..=7 integer digits, optional '.' and 1..=6 digits.
fn parse_decimal(s: &[u8]) -> Option<f32> {
    let (negative, body) = match s {
        [b'-', tail @ ..] => (true, tail),
        [b'+', tail @ ..] => (false, tail),
        _ => (false, s),
    };
    let (int_part, frac_part) = match body.iter().position(|&b| b == b'.') {
        Some(p) => (&body[..p], Some(&body[p + 1..])),
        None => (body, None),
    };
    if int_part.is_empty() || int_part.len() > 7 || !int_part.iter().all(u8::is_ascii_digit) {
        return None;
    }
    let mut v = int_part
        .iter()
        .fold(0f64, |acc, &d| acc * 10.0 + f64::from(d - b'0'));
    if let Some(frac) = frac_part {
        if frac.is_empty() || frac.len() > 6 || !frac.iter().all(u8::is_ascii_digit) {
            return None;
        }
        let mut scale = 0.1;
        for &d in frac {
            v += f64::from(d - b'0') * scale;
            scale /= 10.0;
        }
    }
    Some(if negative { -v as f32 } else { v as f32 })
}

/// Parse the reply to `WH` (one line without its terminator).
pub fn parse_wh(line: &[u8]) -> Result<WhReply, ReplyError> {
    if trim_spaces(line).is_empty() {
        return Err(ReplyError::Empty);
    }
    let mut reply = WhReply {
        values: heapless::Vec::new(),
        flags: heapless::Vec::new(),
    };
    let mut numbers = 0u8;
    for (i, raw) in line.split(|&b| b == b',').enumerate() {
        let field = u8::try_from(i).unwrap_or(u8::MAX);
        let s = trim_spaces(raw);
        match s {
            [c] if c.is_ascii_uppercase() => {
                reply.flags.push(*c).map_err(|_| ReplyError::TooManyFlags)?;
            }
            _ => {
                let v =
                    parse_decimal(s).ok_or(if s.first().is_some_and(u8::is_ascii_alphabetic) {
                        ReplyError::BadFlag { field }
                    } else {
                        ReplyError::BadNumber { field }
                    })?;
                if !reply.flags.is_empty() {
                    return Err(ReplyError::NumberAfterFlag { field });
                }
                numbers = numbers.saturating_add(1);
                if reply.values.push(v).is_err() {
                    return Err(ReplyError::WrongNumberCount { found: numbers });
                }
            }
        }
    }
    if reply.values.len() < 5 {
        return Err(ReplyError::WrongNumberCount { found: numbers });
    }
    Ok(reply)
}

/// A line exceeded the assembler's capacity; it was dropped up to its terminator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LineTooLong {
    /// The capacity that was exceeded.
    pub capacity: usize,
}

impl fmt::Display for LineTooLong {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line longer than {} bytes", self.capacity)
    }
}

/// Assembles lines from a byte stream into a fixed buffer of `N` bytes.
///
/// Feed bytes one at a time with [`push`](Self::push); a completed line is returned as a
/// slice that stays valid until the next call. Terminators are not part of the line.
#[derive(Clone, Debug)]
pub struct LineAssembler<const N: usize> {
    buf: [u8; N],
    len: usize,
    /// The previous byte was a CR (a following LF is swallowed).
    after_cr: bool,
    /// A line just completed: clear the buffer on the next byte.
    completed: bool,
    /// Dropping the rest of an over-long line until a terminator.
    discarding: bool,
}

impl<const N: usize> Default for LineAssembler<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> LineAssembler<N> {
    /// An empty assembler.
    pub const fn new() -> Self {
        LineAssembler {
            buf: [0; N],
            len: 0,
            after_cr: false,
            completed: false,
            discarding: false,
        }
    }

    /// Bytes of the line being assembled so far (not yet terminated).
    pub fn pending(&self) -> &[u8] {
        if self.completed {
            &[]
        } else {
            &self.buf[..self.len]
        }
    }

    /// Forget any partial line.
    pub fn clear(&mut self) {
        self.len = 0;
        self.after_cr = false;
        self.completed = false;
        self.discarding = false;
    }

    /// Feed one byte. Returns `Some(Ok(line))` when `byte` completes a line, `Some(Err(_))`
    /// once when a line overflows the capacity, `None` otherwise.
    pub fn push(&mut self, byte: u8) -> Option<Result<&[u8], LineTooLong>> {
        if self.completed {
            self.completed = false;
            self.len = 0;
        }
        let after_cr = core::mem::replace(&mut self.after_cr, byte == b'\r');
        match byte {
            b'\n' if after_cr => None,
            b'\r' | b'\n' => {
                if core::mem::replace(&mut self.discarding, false) {
                    self.len = 0;
                    return None;
                }
                self.completed = true;
                Some(Ok(&self.buf[..self.len]))
            }
            _ if self.discarding => None,
            _ => match self.buf.get_mut(self.len) {
                Some(slot) => {
                    *slot = byte;
                    self.len += 1;
                    None
                }
                None => {
                    self.discarding = true;
                    self.len = 0;
                    Some(Err(LineTooLong { capacity: N }))
                }
            },
        }
    }

    /// Feed many bytes, calling `on_line` for every completed line or overflow.
    pub fn feed(&mut self, bytes: &[u8], mut on_line: impl FnMut(Result<&[u8], LineTooLong>)) {
        for &b in bytes {
            if let Some(r) = self.push(b) {
                on_line(r);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::{vec, vec::Vec};

    fn lines<const N: usize>(
        a: &mut LineAssembler<N>,
        bytes: &[u8],
    ) -> Vec<Result<Vec<u8>, LineTooLong>> {
        let mut out = Vec::new();
        a.feed(bytes, |r| out.push(r.map(|l| l.to_vec())));
        out
    }

    #[test]
    fn er_replies() {
        assert_eq!(parse_er(b"0"), Ok(ErReply { code: 0 }));
        assert!(parse_er(b"0").map(|r| r.is_ok()).unwrap_or(false));
        assert_eq!(parse_er(b" 12 "), Ok(ErReply { code: 12 }));
        assert_eq!(parse_er(b"-3"), Ok(ErReply { code: -3 }));
        assert_eq!(parse_er(b"+7"), Ok(ErReply { code: 7 }));
        assert_eq!(parse_er(b""), Err(ReplyError::Empty));
        assert_eq!(parse_er(b"  "), Err(ReplyError::Empty));
        assert_eq!(parse_er(b"OK"), Err(ReplyError::BadNumber { field: 0 }));
        assert_eq!(parse_er(b"1 2"), Err(ReplyError::BadNumber { field: 0 }));
        assert_eq!(parse_er(b"-"), Err(ReplyError::BadNumber { field: 0 }));
        assert_eq!(parse_er(b"1234567890"), Err(ReplyError::CodeOverflow));
    }

    #[test]
    fn wh_reply_with_flags() {
        let r = parse_wh(b"+657.01,+0.00,+340.20,-90.00,+0.00,R,A,C");
        let r = match r {
            Ok(r) => r,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(&r.values[..], &[657.01, 0.0, 340.2, -90.0, 0.0]);
        assert_eq!(&r.flags[..], b"RAC");
    }

    /// Replies logged from real RV-E3J controllers (laniszew/E3J and Zuravvski/Movemaster-Studio
    /// on GitHub): 7 numbers then R/L, A/B, O/C, and a 6-number variant with 4 flags.
    #[test]
    fn wh_replies_of_real_e3j_controllers() {
        let r = parse_wh(b"+452.51,+0.00,+528.44,+0.00,+176.32,+947.41,+0.00,R,A,C").unwrap();
        assert_eq!(r.values.len(), 7);
        assert_eq!(&r.values[..3], &[452.51, 0.0, 528.44]);
        assert_eq!(&r.flags[..], b"RAC");
        let r = parse_wh(b"+452.51,+0.00,+528.44,+0.00,+176.32,+947.41,R,A,N,C").unwrap();
        assert_eq!((r.values.len(), &r.flags[..]), (6, &b"RANC"[..]));
    }

    #[test]
    fn wh_reply_variants() {
        let r = parse_wh(b" 1, 2 ,3,4,5,6,7,8 ").map(|r| (r.values.len(), r.flags.len()));
        assert_eq!(r, Ok((8, 0)));
        assert_eq!(
            parse_wh(b"1,2,3,4"),
            Err(ReplyError::WrongNumberCount { found: 4 })
        );
        assert_eq!(
            parse_wh(b"1,2,3,4,5,6,7,8,9"),
            Err(ReplyError::WrongNumberCount { found: 9 })
        );
        assert_eq!(
            parse_wh(b"1,2,3,4,5,R,6"),
            Err(ReplyError::NumberAfterFlag { field: 6 })
        );
        assert_eq!(
            parse_wh(b"1,2,3,4,5,R,A,C,O,L"),
            Err(ReplyError::TooManyFlags)
        );
        assert_eq!(
            parse_wh(b"1,2,x,4,5"),
            Err(ReplyError::BadFlag { field: 2 })
        );
        assert_eq!(
            parse_wh(b"1,2,Rx,4,5"),
            Err(ReplyError::BadFlag { field: 2 })
        );
        assert_eq!(
            parse_wh(b"1,2,,4,5"),
            Err(ReplyError::BadNumber { field: 2 })
        );
        assert_eq!(
            parse_wh(b"1,2,3.,4,5"),
            Err(ReplyError::BadNumber { field: 2 })
        );
        assert_eq!(parse_wh(b""), Err(ReplyError::Empty));
        assert_eq!(
            parse_wh(b"R,A,C"),
            Err(ReplyError::WrongNumberCount { found: 0 })
        );
    }

    #[test]
    fn assembler_cr_and_crlf() {
        let mut a = LineAssembler::<16>::new();
        let got = lines(&mut a, b"0\r12\r\n\r\n3\n\rWH");
        let want: Vec<Result<Vec<u8>, LineTooLong>> = vec![
            Ok(b"0".to_vec()),
            Ok(b"12".to_vec()),
            Ok(vec![]),
            Ok(b"3".to_vec()),
            Ok(vec![]),
        ];
        assert_eq!(got, want);
        assert_eq!(a.pending(), b"WH");
        // A line split across feeds, with its LF arriving in the next chunk.
        let mut a = LineAssembler::<16>::new();
        assert!(lines(&mut a, b"+1,").is_empty());
        assert_eq!(lines(&mut a, b"2\r"), vec![Ok(b"+1,2".to_vec())]);
        assert!(lines(&mut a, b"\n").is_empty());
        assert_eq!(a.pending(), b"");
    }

    #[test]
    fn assembler_overflow_resyncs() {
        let mut a = LineAssembler::<4>::new();
        let got = lines(&mut a, b"1234\rabcdefgh\rok\r");
        let want: Vec<Result<Vec<u8>, LineTooLong>> = vec![
            Ok(b"1234".to_vec()),
            Err(LineTooLong { capacity: 4 }),
            Ok(b"ok".to_vec()),
        ];
        assert_eq!(got, want);
    }

    mod props {
        extern crate std;
        use super::super::*;
        use proptest::prelude::*;
        use std::{format, string::String, vec::Vec};

        proptest! {
            #[test]
            fn parsers_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..100)) {
                let _ = parse_er(&bytes);
                let _ = parse_wh(&bytes);
                let mut a = LineAssembler::<8>::new();
                let mut total = 0usize;
                a.feed(&bytes, |r| if let Ok(l) = r { total += l.len(); });
                prop_assert!(total <= bytes.len());
            }

            #[test]
            fn assembler_returns_lines_without_terminators(
                parts in proptest::collection::vec("[A-Z0-9,.+-]{0,10}", 0..8),
                crlf in any::<bool>(),
            ) {
                let term = if crlf { "\r\n" } else { "\r" };
                let stream: String = parts.iter().map(|p| format!("{p}{term}")).collect();
                let mut a = LineAssembler::<16>::new();
                let mut got: Vec<String> = Vec::new();
                a.feed(stream.as_bytes(), |r| {
                    if let Ok(l) = r { got.push(String::from_utf8_lossy(l).into_owned()); }
                });
                prop_assert_eq!(got, parts);
            }

            #[test]
            fn wh_values_round_trip(vals in proptest::array::uniform5(-9999.0f32..9999.0)) {
                let line = format!("{:+.2},{:+.2},{:+.2},{:+.2},{:+.2},R,A,C", vals[0], vals[1], vals[2], vals[3], vals[4]);
                let r = parse_wh(line.as_bytes()).map_err(|e| TestCaseError::fail(format!("{e}")))?;
                for (a, b) in vals.iter().zip(r.values.iter()) {
                    prop_assert!((a - b).abs() <= 0.006, "{} vs {}", a, b);
                }
            }
        }
    }
}
