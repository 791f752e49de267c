//! The Movemaster command language as types: encoding to wire bytes and parsing back.
//!
//! Owns: the [`Command`] enum, its exact wire format ([`Command::encode`]) and the strict
//! parser of that format ([`Command::parse`]), used both by the firmware (to re-parse and check
//! every line before it is written) and by the simulated controller (to understand what it
//! receives).
//! Never: allocates, panics on any input, or writes a non-finite or out-of-range number.
//!
//! # Wire format (our choice, documented here)
//! - A command is a two-letter upper-case mnemonic, then for commands with arguments one space
//!   and the arguments separated by commas; the encoder ends the line with CR (`\r`).
//!   [`Command::parse`] takes one line WITHOUT its terminator.
//! - Numbers: decimal, rounded to 0.01 (half away from zero, on the exact value of the f32), at most two fraction digits,
//!   trailing fraction zeros stripped (and the point with them), no plus sign, no leading
//!   zeros, never `-0`: `MJ 1.5,-0.25,0,0,0\r`. The magnitude after rounding must be
//!   ≤ 999.99 and the value finite, else [`EncodeError`].
//! - MJ's angles may be written coarser: [`Command::encode_with`] rounds them (half away from
//!   zero) to `mj_decimals` fraction digits (0, 1 or 2: 1°, 0.1°, 0.01°) and never writes
//!   more digits than that (trailing zeros are still stripped; 0 decimals: no `.` at all).
//!   The controller's own resolution is a setting on both sides (RV-M1: 0.1°; the E3J's is
//!   unconfirmed); [`fraction_digits`] tells how fine a received line is written.
//! - `parse` accepts exactly what `encode` writes, plus optional spaces after commas and
//!   numbers with fewer or more-than-stripped digits (`1.50`, `01` are accepted, three
//!   fraction digits are not). Mnemonics are upper case only.
//! - Argument ranges: MJ has 5 or 6 fields (the 5-axis E3J's field count is a setting);
//!   DJ joint 1..=6; MO/HE position 1..=999; SP speed 0..=30.

use core::fmt;

/// Most fields an `MJ` line can carry.
pub const MJ_MAX_FIELDS: usize = 6;
/// Largest magnitude a number on the wire may have, in hundredths (999.99).
pub const MAX_HUNDREDTHS: i32 = 99_999;
/// Highest joint number `DJ` accepts.
pub const DJ_MAX_JOINT: u8 = 6;
/// Position numbers `MO`/`HE` accept.
pub const POSITION_RANGE: core::ops::RangeInclusive<u16> = 1..=999;
/// Highest speed `SP` accepts.
pub const SP_MAX: u8 = 30;
/// Most fraction digits a number on the wire may have (and the finest MJ resolution, 0.01°).
pub const MAX_DECIMALS: u8 = 2;

/// One Movemaster command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// `MJ a,b,c,d,e[,f]`: move every joint by a relative angle (degrees). `fields` is 5 or 6;
    /// with 5 fields `deltas[5]` is not sent (and parsed as 0).
    MoveJoints {
        deltas: [f32; MJ_MAX_FIELDS],
        fields: u8,
    },
    /// `DJ n,a`: turn joint `n` (1-based) by `a` degrees.
    TurnJoint { joint: u8, degrees: f32 },
    /// `MO n`: move to stored position n.
    MovePosition(u16),
    /// `HE n`: store the current pose as position n.
    Here(u16),
    /// `ER`: read the error state.
    ErrorRead,
    /// `WH`: read the Cartesian pose.
    WhereRead,
    /// `RS`: reset the error state.
    Reset,
    /// `SP n`: set the speed.
    Speed(u8),
    /// `NT`: nest (home) the arm.
    Nest,
    /// `OG`: go to the origin.
    Origin,
    /// `GO`: open the gripper.
    GripOpen,
    /// `GC`: close the gripper.
    GripClose,
}

/// One encoded command line, CR terminator included.
pub type CommandLine = heapless::Vec<u8, 64>;

/// Why a command cannot be encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// Argument `field` (0-based) is NaN or infinite.
    NonFinite { field: u8 },
    /// Argument `field` (0-based) rounds to more than 999.99 in magnitude.
    OutOfRange { field: u8 },
    /// `MJ` with a field count other than 5 or 6.
    BadFieldCount(u8),
    /// `DJ` joint number outside 1..=6.
    BadJoint(u8),
    /// `MO`/`HE` position outside 1..=999.
    BadPosition(u16),
    /// `SP` speed above 30.
    BadSpeed(u8),
    /// MJ decimals other than 0, 1 or 2.
    BadDecimals(u8),
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::NonFinite { field } => write!(f, "argument {} is not finite", field + 1),
            EncodeError::OutOfRange { field } => {
                write!(f, "argument {} exceeds 999.99 in magnitude", field + 1)
            }
            EncodeError::BadFieldCount(n) => write!(f, "MJ needs 5 or 6 fields, not {n}"),
            EncodeError::BadJoint(j) => write!(f, "DJ joint {j} is outside 1..={DJ_MAX_JOINT}"),
            EncodeError::BadPosition(p) => write!(f, "position {p} is outside 1..=999"),
            EncodeError::BadSpeed(s) => write!(f, "speed {s} is above {SP_MAX}"),
            EncodeError::BadDecimals(d) => {
                write!(f, "MJ decimals {d} is not 0, 1 or {MAX_DECIMALS}")
            }
        }
    }
}

/// Why a line is not a valid command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParseError {
    /// The line is empty.
    Empty,
    /// The line contains a CR or LF (pass one line without its terminator).
    ContainsTerminator,
    /// The first two bytes are not a known upper-case mnemonic.
    UnknownMnemonic([u8; 2]),
    /// The command takes no arguments but bytes follow the mnemonic.
    UnexpectedArguments,
    /// The command needs arguments and there are none (or no space after the mnemonic).
    MissingArguments,
    /// Argument `field` (0-based) is not a number in the wire format.
    BadNumber { field: u8 },
    /// Argument `field` (0-based) is a number outside the command's range.
    OutOfRange { field: u8 },
    /// Wrong number of arguments (`found` counted).
    WrongFieldCount { found: u8 },
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParseError::Empty => write!(f, "empty line"),
            ParseError::ContainsTerminator => write!(f, "line contains CR or LF"),
            ParseError::UnknownMnemonic(m) => {
                write!(
                    f,
                    "unknown mnemonic {:?}",
                    core::str::from_utf8(m).unwrap_or("<non-text>")
                )
            }
            ParseError::UnexpectedArguments => write!(f, "command takes no arguments"),
            ParseError::MissingArguments => write!(f, "missing arguments"),
            ParseError::BadNumber { field } => write!(f, "argument {} is not a number", field + 1),
            ParseError::OutOfRange { field } => {
                write!(f, "argument {} is out of range", field + 1)
            }
            ParseError::WrongFieldCount { found } => {
                write!(f, "wrong number of arguments ({found})")
            }
        }
    }
}

impl Command {
    /// The two-letter mnemonic.
    pub fn mnemonic(&self) -> &'static str {
        match self {
            Command::MoveJoints { .. } => "MJ",
            Command::TurnJoint { .. } => "DJ",
            Command::MovePosition(_) => "MO",
            Command::Here(_) => "HE",
            Command::ErrorRead => "ER",
            Command::WhereRead => "WH",
            Command::Reset => "RS",
            Command::Speed(_) => "SP",
            Command::Nest => "NT",
            Command::Origin => "OG",
            Command::GripOpen => "GO",
            Command::GripClose => "GC",
        }
    }

    /// True for the commands that start a motion and are followed by `ER` and waited for:
    /// MJ DJ MO NT OG GO GC.
    pub fn is_motion(&self) -> bool {
        matches!(
            self,
            Command::MoveJoints { .. }
                | Command::TurnJoint { .. }
                | Command::MovePosition(_)
                | Command::Nest
                | Command::Origin
                | Command::GripOpen
                | Command::GripClose
        )
    }

    /// The wire bytes of this command, CR terminator included (format in the module doc),
    /// every number at the finest resolution (0.01).
    pub fn encode(&self) -> Result<CommandLine, EncodeError> {
        self.encode_with(MAX_DECIMALS)
    }

    /// [`Command::encode`], with MJ's angles rounded to `mj_decimals` fraction digits (0, 1
    /// or 2; other numbers keep two). Anything else than 0..=2 is [`EncodeError::BadDecimals`].
    pub fn encode_with(&self, mj_decimals: u8) -> Result<CommandLine, EncodeError> {
        if mj_decimals > MAX_DECIMALS {
            return Err(EncodeError::BadDecimals(mj_decimals));
        }
        let mut line = CommandLine::new();
        // Capacity: the longest line (MJ with 6 × "-999.99") is 51 bytes < 64, so pushes into
        // `line` cannot fail; `push_bytes` still maps failure to an error instead of panicking.
        push_bytes(&mut line, self.mnemonic().as_bytes())?;
        match *self {
            Command::MoveJoints { deltas, fields } => {
                if fields != 5 && fields != 6 {
                    return Err(EncodeError::BadFieldCount(fields));
                }
                push_bytes(&mut line, b" ")?;
                for (i, &d) in deltas.iter().take(usize::from(fields)).enumerate() {
                    if i > 0 {
                        push_bytes(&mut line, b",")?;
                    }
                    push_number_at(&mut line, d, i as u8, mj_decimals)?;
                }
            }
            Command::TurnJoint { joint, degrees } => {
                if joint == 0 || joint > DJ_MAX_JOINT {
                    return Err(EncodeError::BadJoint(joint));
                }
                push_bytes(&mut line, b" ")?;
                push_uint(&mut line, u32::from(joint))?;
                push_bytes(&mut line, b",")?;
                push_number(&mut line, degrees, 1)?;
            }
            Command::MovePosition(n) | Command::Here(n) => {
                if !POSITION_RANGE.contains(&n) {
                    return Err(EncodeError::BadPosition(n));
                }
                push_bytes(&mut line, b" ")?;
                push_uint(&mut line, u32::from(n))?;
            }
            Command::Speed(s) => {
                if s > SP_MAX {
                    return Err(EncodeError::BadSpeed(s));
                }
                push_bytes(&mut line, b" ")?;
                push_uint(&mut line, u32::from(s))?;
            }
            Command::ErrorRead
            | Command::WhereRead
            | Command::Reset
            | Command::Nest
            | Command::Origin
            | Command::GripOpen
            | Command::GripClose => {}
        }
        push_bytes(&mut line, b"\r")?;
        Ok(line)
    }

    /// Parse one line (WITHOUT its CR terminator) in the wire format of the module doc.
    pub fn parse(line: &[u8]) -> Result<Command, ParseError> {
        if line.is_empty() {
            return Err(ParseError::Empty);
        }
        if line.iter().any(|&b| b == b'\r' || b == b'\n') {
            return Err(ParseError::ContainsTerminator);
        }
        let mnemonic = match line {
            [a, b, ..] => [*a, *b],
            [a] => [*a, b' '],
            [] => return Err(ParseError::Empty),
        };
        let rest = line.get(2..).unwrap_or(&[]);
        let no_args = |c: Command| {
            if rest.is_empty() {
                Ok(c)
            } else {
                Err(ParseError::UnexpectedArguments)
            }
        };
        match &mnemonic {
            b"ER" => no_args(Command::ErrorRead),
            b"WH" => no_args(Command::WhereRead),
            b"RS" => no_args(Command::Reset),
            b"NT" => no_args(Command::Nest),
            b"OG" => no_args(Command::Origin),
            b"GO" => no_args(Command::GripOpen),
            b"GC" => no_args(Command::GripClose),
            b"MJ" => {
                let mut deltas = [0.0f32; MJ_MAX_FIELDS];
                let mut count = 0u8;
                for_each_field(args(rest)?, |i, field| {
                    let slot =
                        deltas
                            .get_mut(usize::from(i))
                            .ok_or(ParseError::WrongFieldCount {
                                found: i.saturating_add(1),
                            })?;
                    *slot = parse_number(field, i)?;
                    count = i + 1;
                    Ok(())
                })?;
                if count != 5 && count != 6 {
                    return Err(ParseError::WrongFieldCount { found: count });
                }
                Ok(Command::MoveJoints {
                    deltas,
                    fields: count,
                })
            }
            b"DJ" => {
                let mut joint = 0u8;
                let mut degrees = 0.0f32;
                let mut count = 0u8;
                for_each_field(args(rest)?, |i, field| {
                    match i {
                        0 => {
                            let j = parse_uint(field, 0)?;
                            if j == 0 || j > u32::from(DJ_MAX_JOINT) {
                                return Err(ParseError::OutOfRange { field: 0 });
                            }
                            joint = j as u8;
                        }
                        1 => degrees = parse_number(field, 1)?,
                        _ => return Err(ParseError::WrongFieldCount { found: i + 1 }),
                    }
                    count = i + 1;
                    Ok(())
                })?;
                if count != 2 {
                    return Err(ParseError::WrongFieldCount { found: count });
                }
                Ok(Command::TurnJoint { joint, degrees })
            }
            b"MO" | b"HE" => {
                let n = single_uint(args(rest)?)?;
                let n = u16::try_from(n)
                    .ok()
                    .filter(|n| POSITION_RANGE.contains(n))
                    .ok_or(ParseError::OutOfRange { field: 0 })?;
                Ok(if &mnemonic == b"MO" {
                    Command::MovePosition(n)
                } else {
                    Command::Here(n)
                })
            }
            b"SP" => {
                let s = single_uint(args(rest)?)?;
                let s = u8::try_from(s)
                    .ok()
                    .filter(|&s| s <= SP_MAX)
                    .ok_or(ParseError::OutOfRange { field: 0 })?;
                Ok(Command::Speed(s))
            }
            _ => Err(ParseError::UnknownMnemonic(mnemonic)),
        }
    }
}

fn push_bytes(line: &mut CommandLine, bytes: &[u8]) -> Result<(), EncodeError> {
    // The longest line fits (see `encode`); overflow cannot happen, but is reported as the
    // nearest honest error rather than a panic.
    line.extend_from_slice(bytes)
        .map_err(|_| EncodeError::OutOfRange { field: 0 })
}

fn push_uint(line: &mut CommandLine, mut v: u32) -> Result<(), EncodeError> {
    let mut digits = [0u8; 10];
    let mut n = 0;
    loop {
        digits[n] = b'0' + (v % 10) as u8;
        n += 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    digits[..n].reverse();
    push_bytes(line, &digits[..n])
}

/// Round `v` to hundredths, half away from zero; errors when not finite or beyond ±999.99.
pub fn to_hundredths(v: f32) -> Result<i32, EncodeError> {
    to_hundredths_field(v, 0)
}

fn to_hundredths_field(v: f32, field: u8) -> Result<i32, EncodeError> {
    if !v.is_finite() {
        return Err(EncodeError::NonFinite { field });
    }
    let x = f64::from(v) * 100.0;
    if x.abs() > f64::from(MAX_HUNDREDTHS) + 0.5 {
        return Err(EncodeError::OutOfRange { field });
    }
    // Truncating cast after adding ±0.5 = round half away from zero (|x| is small here).
    let h = if x >= 0.0 {
        (x + 0.5) as i32
    } else {
        (x - 0.5) as i32
    };
    if h.abs() > MAX_HUNDREDTHS {
        return Err(EncodeError::OutOfRange { field });
    }
    Ok(h)
}

fn push_number(line: &mut CommandLine, v: f32, field: u8) -> Result<(), EncodeError> {
    push_number_at(line, v, field, MAX_DECIMALS)
}

/// `v` rounded half away from zero to `decimals` (0..=2) fraction digits, written with at
/// most that many (trailing zeros stripped).
fn push_number_at(
    line: &mut CommandLine,
    v: f32,
    field: u8,
    decimals: u8,
) -> Result<(), EncodeError> {
    let h = to_hundredths_field(v, field)?;
    // Hundredths per step of the resolution: 100 (1°), 10 (0.1°) or 1 (0.01°).
    let step: u32 = match decimals {
        0 => 100,
        1 => 10,
        _ => 1,
    };
    let a = h.unsigned_abs();
    // Round the exact value again at the coarser step (not the already rounded hundredths,
    // which could round twice: 0.149 → 0.15 → 0.2).
    let a = if step == 1 {
        a
    } else {
        let x = f64::from(v) * 100.0 / f64::from(step);
        let x = if x < 0.0 { -x } else { x };
        // 0 ≤ x ≤ 99_999.5 / step (checked above): the truncating cast of x + 0.5 is the
        // rounding half away from zero, and cannot saturate.
        ((x + 0.5) as u32) * step
    };
    if a > MAX_HUNDREDTHS.unsigned_abs() {
        return Err(EncodeError::OutOfRange { field });
    }
    if h < 0 && a != 0 {
        push_bytes(line, b"-")?;
    }
    push_uint(line, a / 100)?;
    let frac = a % 100;
    if frac != 0 {
        push_bytes(line, b".")?;
        let tens = (frac / 10) as u8;
        let ones = (frac % 10) as u8;
        if ones == 0 {
            push_bytes(line, &[b'0' + tens])?;
        } else {
            push_bytes(line, &[b'0' + tens, b'0' + ones])?;
        }
    }
    Ok(())
}

/// The most fraction digits any number of `line` is written with (0 when none has a `.`):
/// how fine a received line's numbers are, as written (`1.50` counts 2).
pub fn fraction_digits(line: &[u8]) -> u8 {
    let mut most = 0u8;
    let mut digits: Option<u8> = None;
    for &b in line {
        match (b, digits) {
            (b'.', _) => digits = Some(0),
            (b'0'..=b'9', Some(n)) => {
                let n = n.saturating_add(1);
                most = most.max(n);
                digits = Some(n);
            }
            (b'0'..=b'9', None) => {}
            _ => digits = None,
        }
    }
    most
}

/// The argument part after the mnemonic: exactly one space, then at least one byte.
fn args(rest: &[u8]) -> Result<&[u8], ParseError> {
    match rest {
        [b' ', tail @ ..] if !tail.is_empty() => Ok(tail),
        _ => Err(ParseError::MissingArguments),
    }
}

/// Call `f(index, field)` for each comma-separated field; spaces after a comma are skipped.
fn for_each_field(
    args: &[u8],
    mut f: impl FnMut(u8, &[u8]) -> Result<(), ParseError>,
) -> Result<(), ParseError> {
    for (i, field) in args.split(|&b| b == b',').enumerate() {
        let index = u8::try_from(i).unwrap_or(u8::MAX);
        let field = if i > 0 {
            trim_leading_spaces(field)
        } else {
            field
        };
        f(index, field)?;
    }
    Ok(())
}

fn trim_leading_spaces(mut s: &[u8]) -> &[u8] {
    while let [b' ', tail @ ..] = s {
        s = tail;
    }
    s
}

fn single_uint(args: &[u8]) -> Result<u32, ParseError> {
    if args.contains(&b',') {
        let found = args
            .iter()
            .filter(|&&b| b == b',')
            .count()
            .saturating_add(1);
        return Err(ParseError::WrongFieldCount {
            found: u8::try_from(found).unwrap_or(u8::MAX),
        });
    }
    parse_uint(args, 0)
}

/// Unsigned integer, 1..=4 digits.
fn parse_uint(field: &[u8], index: u8) -> Result<u32, ParseError> {
    if field.is_empty() || field.len() > 4 || !field.iter().all(u8::is_ascii_digit) {
        return Err(ParseError::BadNumber { field: index });
    }
    Ok(field
        .iter()
        .fold(0u32, |acc, &d| acc * 10 + u32::from(d - b'0')))
}

/// `-?D{1,3}(.D{1,2})?` → value, exact to the hundredth.
fn parse_number(field: &[u8], index: u8) -> Result<f32, ParseError> {
    let bad = ParseError::BadNumber { field: index };
    let (negative, body) = match field {
        [b'-', tail @ ..] => (true, tail),
        _ => (false, field),
    };
    let (int_part, frac_part) = match body.iter().position(|&b| b == b'.') {
        Some(p) => (&body[..p], Some(&body[p + 1..])),
        None => (body, None),
    };
    if int_part.is_empty() || int_part.len() > 3 || !int_part.iter().all(u8::is_ascii_digit) {
        return Err(bad);
    }
    let mut hundredths = int_part
        .iter()
        .fold(0i32, |acc, &d| acc * 10 + i32::from(d - b'0'))
        * 100;
    if let Some(frac) = frac_part {
        if frac.is_empty() || frac.len() > 2 || !frac.iter().all(u8::is_ascii_digit) {
            return Err(bad);
        }
        let mut scale = 10;
        for &d in frac {
            hundredths += i32::from(d - b'0') * scale;
            scale /= 10;
        }
    }
    if negative {
        hundredths = -hundredths;
    }
    Ok(hundredths as f32 / 100.0)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::panic;

    fn enc(c: Command) -> CommandLine {
        match c.encode() {
            Ok(l) => l,
            Err(e) => panic!("encode {c:?}: {e}"),
        }
    }

    fn mj(d: [f32; 5]) -> Command {
        Command::MoveJoints {
            deltas: [d[0], d[1], d[2], d[3], d[4], 0.0],
            fields: 5,
        }
    }

    #[test]
    fn encodes_the_documented_example() {
        assert_eq!(
            &enc(mj([1.5, -0.25, 0.0, 0.0, 0.0]))[..],
            b"MJ 1.5,-0.25,0,0,0\r"
        );
    }

    #[test]
    fn number_format() {
        let cases: [(f32, &[u8]); 10] = [
            (0.0, b"0"),
            (-0.0, b"0"),
            (-0.004, b"0"),
            (0.0051, b"0.01"),
            (-0.0051, b"-0.01"),
            (12.345, b"12.35"),
            (999.99, b"999.99"),
            (-999.99, b"-999.99"),
            (100.0, b"100"),
            (0.1, b"0.1"),
        ];
        for (v, want) in cases {
            let line = enc(Command::TurnJoint {
                joint: 1,
                degrees: v,
            });
            assert_eq!(&line[5..line.len() - 1], want, "value {v}");
        }
    }

    #[test]
    fn mj_decimals_round_and_never_write_more_digits() {
        let c = mj([1.25, -0.149, 0.04, -0.05, 12.0]);
        let at = |d: u8| match c.encode_with(d) {
            Ok(l) => l,
            Err(e) => panic!("decimals {d}: {e}"),
        };
        assert_eq!(&at(2)[..], b"MJ 1.25,-0.15,0.04,-0.05,12\r");
        // One decimal: the exact value is rounded (−0.149 → −0.1, not −0.15 → −0.2), half away
        // from zero (−0.05 → −0.1), and a value that rounds to zero is never `-0`.
        assert_eq!(&at(1)[..], b"MJ 1.3,-0.1,0,-0.1,12\r");
        assert_eq!(&at(0)[..], b"MJ 1,0,0,0,12\r");
        assert_eq!(&c.encode().unwrap()[..], &at(2)[..]);
        for d in 0..=2u8 {
            let line = at(d);
            assert!(fraction_digits(&line) <= d, "decimals {d}");
            assert!(Command::parse(&line[..line.len() - 1]).is_ok());
        }
        assert_eq!(c.encode_with(3), Err(EncodeError::BadDecimals(3)));
        // DJ keeps two decimals whatever MJ's setting is.
        let dj = Command::TurnJoint {
            joint: 1,
            degrees: 1.25,
        };
        assert_eq!(&dj.encode_with(0).unwrap()[..], b"DJ 1,1.25\r");
        // Range: 999.96 is 999.96 at two decimals, 1000 (out of range) at one.
        let big = mj([999.96, 0.0, 0.0, 0.0, 0.0]);
        assert!(big.encode_with(2).is_ok());
        assert_eq!(
            big.encode_with(1),
            Err(EncodeError::OutOfRange { field: 0 })
        );
    }

    #[test]
    fn fraction_digits_count_what_is_written() {
        assert_eq!(fraction_digits(b"MJ 1,2,3,4,5"), 0);
        assert_eq!(fraction_digits(b"MJ 1.5,2,3,4,5"), 1);
        assert_eq!(fraction_digits(b"MJ 1.5,2,-3.25,4,5"), 2);
        assert_eq!(fraction_digits(b"MJ 1.50,2,3,4,5"), 2);
        assert_eq!(fraction_digits(b"MJ 1.5, 2.125"), 3);
        assert_eq!(fraction_digits(b""), 0);
    }

    #[test]
    fn encode_errors() {
        let cmd = |v: f32| Command::TurnJoint {
            joint: 2,
            degrees: v,
        };
        assert_eq!(
            cmd(f32::NAN).encode(),
            Err(EncodeError::NonFinite { field: 1 })
        );
        assert_eq!(
            cmd(f32::INFINITY).encode(),
            Err(EncodeError::NonFinite { field: 1 })
        );
        assert_eq!(
            cmd(1000.0).encode(),
            Err(EncodeError::OutOfRange { field: 1 })
        );
        assert_eq!(
            cmd(-999.996).encode(),
            Err(EncodeError::OutOfRange { field: 1 })
        );
        let mut d = [0.0; 6];
        d[3] = f32::NAN;
        assert_eq!(
            Command::MoveJoints {
                deltas: d,
                fields: 5
            }
            .encode(),
            Err(EncodeError::NonFinite { field: 3 })
        );
        assert_eq!(
            Command::MoveJoints {
                deltas: [0.0; 6],
                fields: 4
            }
            .encode(),
            Err(EncodeError::BadFieldCount(4))
        );
        assert_eq!(
            Command::TurnJoint {
                joint: 0,
                degrees: 1.0
            }
            .encode(),
            Err(EncodeError::BadJoint(0))
        );
        assert_eq!(
            Command::MovePosition(0).encode(),
            Err(EncodeError::BadPosition(0))
        );
        assert_eq!(
            Command::Here(1000).encode(),
            Err(EncodeError::BadPosition(1000))
        );
        assert_eq!(Command::Speed(31).encode(), Err(EncodeError::BadSpeed(31)));
    }

    #[test]
    fn encodes_every_command() {
        let cases: [(Command, &[u8]); 12] = [
            (
                Command::MoveJoints {
                    deltas: [1.0, 2.0, 3.0, 4.0, 5.0, -6.5],
                    fields: 6,
                },
                b"MJ 1,2,3,4,5,-6.5\r",
            ),
            (
                Command::TurnJoint {
                    joint: 3,
                    degrees: -12.5,
                },
                b"DJ 3,-12.5\r",
            ),
            (Command::MovePosition(7), b"MO 7\r"),
            (Command::Here(999), b"HE 999\r"),
            (Command::ErrorRead, b"ER\r"),
            (Command::WhereRead, b"WH\r"),
            (Command::Reset, b"RS\r"),
            (Command::Speed(10), b"SP 10\r"),
            (Command::Nest, b"NT\r"),
            (Command::Origin, b"OG\r"),
            (Command::GripOpen, b"GO\r"),
            (Command::GripClose, b"GC\r"),
        ];
        for (c, want) in cases {
            let line = enc(c);
            assert_eq!(&line[..], want);
            assert_eq!(Command::parse(&line[..line.len() - 1]), Ok(c));
        }
    }

    #[test]
    fn motion_commands() {
        assert!(mj([0.0; 5]).is_motion());
        assert!(Command::GripClose.is_motion());
        assert!(Command::MovePosition(1).is_motion());
        assert!(!Command::ErrorRead.is_motion());
        assert!(!Command::Here(1).is_motion());
        assert!(!Command::Speed(3).is_motion());
        assert!(!Command::WhereRead.is_motion());
    }

    #[test]
    fn parse_accepts_spaces_after_commas() {
        assert_eq!(
            Command::parse(b"MJ 1, 2,  -3.5,0,0"),
            Ok(mj([1.0, 2.0, -3.5, 0.0, 0.0]))
        );
        assert_eq!(
            Command::parse(b"DJ 1, 2"),
            Ok(Command::TurnJoint {
                joint: 1,
                degrees: 2.0
            })
        );
    }

    #[test]
    fn parse_errors() {
        use ParseError::*;
        let cases: [(&[u8], ParseError); 20] = [
            (b"", Empty),
            (b"ER\r", ContainsTerminator),
            (b"er", UnknownMnemonic(*b"er")),
            (b"XX", UnknownMnemonic(*b"XX")),
            (b"E", UnknownMnemonic(*b"E ")),
            (b"ER 1", UnexpectedArguments),
            (b"MJ", MissingArguments),
            (b"MJ ", MissingArguments),
            (b"MJ1,2,3,4,5", MissingArguments),
            (b"MJ 1,2,3,4", WrongFieldCount { found: 4 }),
            (b"MJ 1,2,3,4,5,6,7", WrongFieldCount { found: 7 }),
            (b"MJ 1,2,x,4,5", BadNumber { field: 2 }),
            (b"MJ 1,2,1000,4,5", BadNumber { field: 2 }),
            (b"MJ 1,2,1.234,4,5", BadNumber { field: 2 }),
            (b"MJ +1,2,3,4,5", BadNumber { field: 0 }),
            (b"MJ 1.,2,3,4,5", BadNumber { field: 0 }),
            (b"DJ 7,1", OutOfRange { field: 0 }),
            (b"MO 0", OutOfRange { field: 0 }),
            (b"SP 31", OutOfRange { field: 0 }),
            (b"HE 1,2", WrongFieldCount { found: 2 }),
        ];
        for (line, want) in cases {
            assert_eq!(
                Command::parse(line),
                Err(want),
                "line {:?}",
                core::str::from_utf8(line)
            );
        }
    }

    mod props {
        extern crate std;
        use super::super::*;
        use proptest::prelude::*;
        use std::{format, vec};

        fn command() -> impl Strategy<Value = Command> {
            let v = -999.99f32..=999.99f32;
            prop_oneof![
                (proptest::array::uniform6(v.clone()), 5u8..=6).prop_map(|(mut deltas, fields)| {
                    if fields == 5 {
                        deltas[5] = 0.0;
                    }
                    Command::MoveJoints { deltas, fields }
                }),
                (1u8..=DJ_MAX_JOINT, v)
                    .prop_map(|(joint, degrees)| Command::TurnJoint { joint, degrees }),
                (1u16..=999).prop_map(Command::MovePosition),
                (1u16..=999).prop_map(Command::Here),
                (0u8..=SP_MAX).prop_map(Command::Speed),
                Just(Command::ErrorRead),
                Just(Command::WhereRead),
                Just(Command::Reset),
                Just(Command::Nest),
                Just(Command::Origin),
                Just(Command::GripOpen),
                Just(Command::GripClose),
            ]
        }

        fn numbers(c: &Command) -> [f32; 6] {
            match *c {
                Command::MoveJoints { deltas, .. } => deltas,
                Command::TurnJoint { degrees, .. } => [degrees, 0.0, 0.0, 0.0, 0.0, 0.0],
                _ => [0.0; 6],
            }
        }

        fn same_shape(a: &Command, b: &Command) -> bool {
            match (a, b) {
                (Command::MoveJoints { fields: f, .. }, Command::MoveJoints { fields: g, .. }) => {
                    f == g
                }
                (Command::TurnJoint { joint: i, .. }, Command::TurnJoint { joint: j, .. }) => {
                    i == j
                }
                _ => a == b,
            }
        }

        proptest! {
            #[test]
            fn encode_then_parse_round_trips(c in command()) {
                let line = c.encode().map_err(|e| TestCaseError::fail(format!("{e}")))?;
                prop_assert_eq!(line.last(), Some(&b'\r'));
                let back = Command::parse(&line[..line.len() - 1])
                    .map_err(|e| TestCaseError::fail(format!("{e}")))?;
                prop_assert!(same_shape(&c, &back), "{:?} vs {:?}", c, back);
                for (a, b) in numbers(&c).iter().zip(numbers(&back).iter()) {
                    prop_assert!((a - b).abs() <= 0.0051, "{} vs {}", a, b);
                }
                // Re-encoding the parsed command gives the same bytes.
                let again = back.encode().map_err(|e| TestCaseError::fail(format!("{e}")))?;
                prop_assert_eq!(&line[..], &again[..]);
            }

            #[test]
            fn mj_at_any_decimals_round_trips_at_that_resolution(
                d in proptest::array::uniform5(-999.4f32..=999.4f32),
                decimals in 0u8..=MAX_DECIMALS,
            ) {
                let c = Command::MoveJoints { deltas: [d[0], d[1], d[2], d[3], d[4], 0.0], fields: 5 };
                let line = c.encode_with(decimals).map_err(|e| TestCaseError::fail(format!("{e}")))?;
                prop_assert!(fraction_digits(&line) <= decimals);
                let back = Command::parse(&line[..line.len() - 1])
                    .map_err(|e| TestCaseError::fail(format!("{e}")))?;
                let half = 0.5 * [1.0f32, 0.1, 0.01][usize::from(decimals)] + 1e-3;
                for (a, b) in numbers(&c).iter().zip(numbers(&back).iter()) {
                    prop_assert!((a - b).abs() <= half, "{} vs {} at {}", a, b, decimals);
                }
                let again = back.encode_with(decimals).map_err(|e| TestCaseError::fail(format!("{e}")))?;
                prop_assert_eq!(&line[..], &again[..]);
            }

            #[test]
            fn parse_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..80)) {
                let _ = Command::parse(&bytes);
            }

            #[test]
            fn parse_never_panics_on_near_commands(
                m in prop::sample::select(vec!["MJ ", "DJ ", "MO ", "HE ", "SP ", "ER", "MJ"]),
                tail in "[-0-9., ]{0,40}",
            ) {
                let line = format!("{m}{tail}");
                if let Ok(c) = Command::parse(line.as_bytes()) {
                    // Whatever parses must encode (it is in range) and parse back to itself.
                    let enc = c.encode().map_err(|e| TestCaseError::fail(format!("{e}")))?;
                    prop_assert_eq!(Command::parse(&enc[..enc.len() - 1]), Ok(c));
                }
            }
        }
    }
}
