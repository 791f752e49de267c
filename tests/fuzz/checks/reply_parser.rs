//! Fuzz check of the controller-reply side of `servo_hal::reply`: `parse_er`, `parse_wh` and
//! `LineAssembler` on arbitrary bytes.
//!
//! Owns: the invariants one input must satisfy (no panic; a parsed ER/WH re-formatted in the
//! documented format parses back to the same reply; the assembler never yields a line longer
//! than its capacity or containing a terminator, reports overflow with its own capacity,
//! behaves exactly like the documented reference model, and does not depend on how the
//! stream is split). Shared by the cargo-fuzz target `reply_parser` (tests/fuzz) and the
//! regression replay in `cargo test` (hal/tests/fuzz_regressions.rs).
//! Never: reads files or keeps state between inputs; a violated invariant is a panic (that is
//! how libFuzzer and the replay test see it).

use servo_hal::reply::{parse_er, parse_wh, LineAssembler, LineTooLong};
use std::fmt::Write as _;

/// Check one input; panics with a message naming the broken invariant.
pub fn check(data: &[u8]) {
    check_er(data);
    check_wh(data);
    check_assembler::<1>(data);
    check_assembler::<4>(data);
    check_assembler::<16>(data);
    check_assembler::<128>(data);
    // Every line of the stream also goes through both parsers, as the firmware does.
    for line in data.split(|&b| b == b'\r' || b == b'\n') {
        check_er(line);
        check_wh(line);
    }
}

fn check_er(line: &[u8]) {
    match parse_er(line) {
        Ok(r) => {
            let text = format!("{}", r.code);
            let back = parse_er(text.as_bytes());
            assert_eq!(
                back,
                Ok(r),
                "ER {line:?} → {r:?} → {text:?} does not parse back"
            );
            let padded = format!("  +{}  ", r.code.unsigned_abs());
            if r.code >= 0 {
                assert_eq!(parse_er(padded.as_bytes()), Ok(r), "ER {padded:?}");
            }
            assert_eq!(r.is_ok(), r.code == 0);
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

fn check_wh(line: &[u8]) {
    let r = match parse_wh(line) {
        Ok(r) => r,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return;
        }
    };
    assert!(
        (5..=8).contains(&r.values.len()),
        "WH {line:?}: {} values",
        r.values.len()
    );
    assert!(r.flags.len() <= 4, "WH {line:?}: {} flags", r.flags.len());
    assert!(
        r.flags.iter().all(u8::is_ascii_uppercase),
        "WH {line:?}: flags {:?}",
        r.flags
    );
    for v in &r.values {
        assert!(v.is_finite(), "WH {line:?}: value {v}");
    }
    // Re-format in the documented format (`{:+.6}`, spaces around fields) where the value
    // fits it: at most 7 integer digits. A decimal of 7 digits can round up to 1e7 as f32,
    // whose 8 digits the format does not allow; such a value is not re-formatted.
    if r.values.iter().any(|v| v.abs() >= 9_999_999.0) {
        return;
    }
    let mut text = String::new();
    for v in &r.values {
        let _ = write!(text, " {v:+.6} ,");
    }
    for f in &r.flags {
        text.push(char::from(*f));
        text.push(',');
    }
    text.pop();
    let back = match parse_wh(text.as_bytes()) {
        Ok(b) => b,
        Err(e) => panic!("WH {line:?} → {r:?} → {text:?} does not parse back: {e}"),
    };
    assert_eq!(back.flags, r.flags, "WH flags through {text:?}");
    assert_eq!(
        back.values.len(),
        r.values.len(),
        "WH values through {text:?}"
    );
    for (a, b) in r.values.iter().zip(back.values.iter()) {
        let tol = 1e-6 + f64::from(a.abs()) * 1e-6;
        assert!(
            (f64::from(*a) - f64::from(*b)).abs() <= tol,
            "WH value {a} → {text:?} → {b}"
        );
    }
}

/// What the assembler yields, as owned values.
type Yield = Result<Vec<u8>, LineTooLong>;

/// The documented behaviour of `LineAssembler<N>`, written independently: lines end in CR,
/// CR LF or a bare LF (the LF of CR LF is swallowed); a line longer than `N` is reported once
/// and dropped up to its terminator. Returns the yields and the pending bytes.
fn reference_model(n: usize, data: &[u8]) -> (Vec<Yield>, Vec<u8>) {
    let mut out = Vec::new();
    let mut buf = Vec::new();
    let mut after_cr = false;
    let mut discarding = false;
    for &b in data {
        let prev_cr = after_cr;
        after_cr = b == b'\r';
        if b == b'\n' && prev_cr {
            continue;
        }
        if b == b'\r' || b == b'\n' {
            if discarding {
                discarding = false;
            } else {
                out.push(Ok(buf.clone()));
            }
            buf.clear();
            continue;
        }
        if discarding {
            continue;
        }
        if buf.len() < n {
            buf.push(b);
        } else {
            discarding = true;
            buf.clear();
            out.push(Err(LineTooLong { capacity: n }));
        }
    }
    (out, buf)
}

fn run_assembler<const N: usize>(a: &mut LineAssembler<N>, data: &[u8], out: &mut Vec<Yield>) {
    a.feed(data, |r| {
        match &r {
            Ok(line) => {
                assert!(
                    line.len() <= N,
                    "LineAssembler<{N}> yielded a line of {} bytes",
                    line.len()
                );
                assert!(
                    !line.iter().any(|&b| b == b'\r' || b == b'\n'),
                    "LineAssembler<{N}> yielded a line with a terminator: {line:?}"
                );
            }
            Err(e) => assert_eq!(e.capacity, N, "LineTooLong names the wrong capacity"),
        }
        out.push(r.map(<[u8]>::to_vec));
    });
    assert!(
        a.pending().len() <= N,
        "LineAssembler<{N}> pending too long"
    );
}

fn check_assembler<const N: usize>(data: &[u8]) {
    let mut whole = LineAssembler::<N>::new();
    let mut got = Vec::new();
    run_assembler(&mut whole, data, &mut got);
    let (want, pending) = reference_model(N, data);
    assert_eq!(
        got, want,
        "LineAssembler<{N}> differs from the documented behaviour"
    );
    assert_eq!(whole.pending(), &pending[..], "LineAssembler<{N}> pending");
    let total: usize = got.iter().map(|r| r.as_ref().map_or(0, Vec::len)).sum();
    assert!(total <= data.len());

    // The same stream split in two (at a place the data chooses) gives the same lines.
    let split = data
        .first()
        .map_or(0, |&b| usize::from(b) % (data.len() + 1));
    let mut parts = LineAssembler::<N>::new();
    let mut got_split = Vec::new();
    run_assembler(&mut parts, &data[..split], &mut got_split);
    run_assembler(&mut parts, &data[split..], &mut got_split);
    assert_eq!(
        got_split, got,
        "LineAssembler<{N}> depends on the split at {split}"
    );
    assert_eq!(parts.pending(), whole.pending());

    // clear() forgets everything: the stream then gives the same lines as a fresh assembler.
    parts.clear();
    assert!(parts.pending().is_empty());
    let mut again = Vec::new();
    run_assembler(&mut parts, data, &mut again);
    assert_eq!(again, got, "LineAssembler<{N}> after clear()");
}
