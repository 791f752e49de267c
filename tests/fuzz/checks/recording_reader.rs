//! Fuzz check of the recording reader (`servo::record::read_bytes`, what `servo-tools replay`
//! reads `run.srec` with): one input is a program of edits ([`pieces::Op`]) applied to one of
//! the kept recordings (tests/fixtures/recordings, compiled in), then the reader on the result.
//!
//! Input: byte 0 picks the recording ([`SEEDS`]); then up to [`MAX_OPS`] edits, each an op
//! byte (modulo 10: remove, duplicate, move, swap, flip, cut, insert, reseal-flip,
//! reseal-cut, renumber) and its arguments: places and offsets as little-endian u16s, masks
//! and fill bytes as one byte (missing bytes read as 0).
//!
//! Owns: the invariants for one input: the reader never panics (a hang or an unbounded
//! allocation is libFuzzer's to catch: `-timeout`, `-malloc_limit_mb` in run.sh); the file
//! back as it was is accepted, as the recording it was; an error is one line naming the
//! file; any other file is refused, unless an edit changed content behind good CRCs (a
//! reseal or a renumbering), and then what is accepted is exactly a valid recording: every
//! step record encodes back to its chunk's bytes, every frame inflates, the counts of `END `
//! are the chunks it holds. A version-1 seed has no sequence numbers: two frames swapped
//! there read as the same recording, so for it "accepted" must mean "the same recording".
//! Shared by the cargo-fuzz target `recording_reader` and the replay of its inputs in `cargo
//! test` (tests/record_fuzz_regressions.rs).
//! Never: reads files (the seeds are compiled in) or keeps state between inputs but the
//! seeds' parsed recordings; a violated invariant is a panic.

#![allow(dead_code)] // Each user takes a part of it.

#[path = "recording_pieces.rs"]
pub mod pieces;

use std::path::Path;
use std::sync::OnceLock;

use pieces::{Op, Pieces};
use servo::record::chunk::{chunks, ChunkKind};
use servo::record::{read_bytes, Recording, StepRecord};

/// The kept recordings the edits start from: (name, version, bytes).
pub const SEEDS: [(&str, u16, &[u8]); 6] = [
    (
        "converge",
        2,
        include_bytes!("../../fixtures/recordings/converge/run.srec"),
    ),
    (
        "hold",
        2,
        include_bytes!("../../fixtures/recordings/hold/run.srec"),
    ),
    (
        "fault_link",
        2,
        include_bytes!("../../fixtures/recordings/fault_link/run.srec"),
    ),
    (
        "frames_small",
        2,
        include_bytes!("../../fixtures/recordings/frames_small/run.srec"),
    ),
    (
        "version1/converge",
        1,
        include_bytes!("../../fixtures/recordings/version1/converge/run.srec"),
    ),
    (
        "version1/frames_small",
        1,
        include_bytes!("../../fixtures/recordings/version1/frames_small/run.srec"),
    ),
];

/// Most edits read from one input.
pub const MAX_OPS: usize = 16;

/// The name the recording goes by in errors.
pub const FILE: &str = "fuzz/run.srec";

/// The seeds, read once.
fn seed(k: usize) -> &'static Recording {
    static READ: OnceLock<Vec<Recording>> = OnceLock::new();
    let all = READ.get_or_init(|| {
        SEEDS
            .iter()
            .map(
                |(name, _, bytes)| match read_bytes(Path::new(FILE), bytes) {
                    Ok(r) => r,
                    Err(e) => panic!("the kept recording {name} is refused: {e}"),
                },
            )
            .collect()
    });
    &all[k]
}

/// Reads the input's program: (seed, edits).
pub fn program(data: &[u8]) -> (usize, Vec<Op>) {
    let Some((&first, rest)) = data.split_first() else {
        return (0, Vec::new());
    };
    let mut r = Args(rest);
    let mut ops = Vec::new();
    while ops.len() < MAX_OPS {
        let Some(code) = r.byte() else {
            break;
        };
        let op = match code % 10 {
            0 => Op::Remove(r.arg()),
            1 => Op::Duplicate(r.arg(), r.arg()),
            2 => Op::Move(r.arg(), r.arg()),
            3 => Op::Swap(r.arg(), r.arg()),
            4 => Op::Flip {
                piece: r.arg(),
                at: r.arg(),
                mask: r.byte().unwrap_or(0),
            },
            5 => Op::Cut {
                piece: r.arg(),
                len: r.arg(),
            },
            6 => Op::Insert {
                piece: r.arg(),
                at: r.arg(),
                n: r.arg(),
                byte: r.byte().unwrap_or(0),
            },
            7 => Op::ResealFlip {
                chunk: r.arg(),
                at: r.arg(),
                mask: r.byte().unwrap_or(0),
            },
            8 => Op::ResealCut {
                chunk: r.arg(),
                n: r.arg(),
            },
            _ => Op::Renumber,
        };
        ops.push(op);
    }
    (usize::from(first) % SEEDS.len(), ops)
}

/// The input after its first byte, read as the ops' arguments.
struct Args<'a>(&'a [u8]);

impl Args<'_> {
    fn byte(&mut self) -> Option<u8> {
        let (&b, tail) = self.0.split_first()?;
        self.0 = tail;
        Some(b)
    }
    /// A little-endian u16 (missing bytes read as 0).
    fn arg(&mut self) -> usize {
        let lo = self.byte().unwrap_or(0);
        let hi = self.byte().unwrap_or(0);
        usize::from(u16::from_le_bytes([lo, hi]))
    }
}

/// Check one input; panics naming the broken invariant.
pub fn check(data: &[u8]) {
    let (k, ops) = program(data);
    let (name, version, original) = SEEDS[k];
    let mut p = Pieces::parse(original);
    let mut resealed = false;
    for &op in &ops {
        resealed |= p.apply(op);
    }
    let bytes = p.bytes();
    let got = read_bytes(Path::new(FILE), &bytes);
    if bytes == original {
        match got {
            Ok(rec) => assert!(
                same(&rec, seed(k)),
                "{name}: its own bytes read as another recording"
            ),
            Err(e) => panic!("{name}: its own bytes are refused: {e}"),
        }
        return;
    }
    let rec = match got {
        Err(e) => {
            let text = e.to_string();
            assert!(
                text.starts_with(&format!("recording {FILE}: ")),
                "the error does not name the file: {text}"
            );
            assert!(!text.contains('\n'), "the error is not one line: {text:?}");
            return;
        }
        Ok(rec) => rec,
    };
    if !resealed {
        // Damage the CRCs (and sequence numbers) can see: refused, but for version 1 where
        // frames moved among the steps are the same recording.
        assert!(
            version == 1 && same(&rec, seed(k)),
            "{name}: a damaged file was accepted ({} bytes, {} chunks, edits {ops:?})",
            bytes.len(),
            p.chunks.len()
        );
        return;
    }
    valid(&rec, &bytes, &ops);
}

/// What an accepted file must be: what a writer writes.
fn valid(rec: &Recording, bytes: &[u8], ops: &[Op]) {
    let path = Path::new(FILE);
    let list = match chunks(path, bytes) {
        Ok(l) => l,
        Err(e) => panic!("accepted, yet its chunks are refused: {e} (edits {ops:?})"),
    };
    let mut out = Vec::new();
    let mut steps = 0;
    let version = servo::record::chunk::file_version(path, bytes).expect("accepted");
    for c in &list {
        if c.kind == ChunkKind::Step {
            let s = match StepRecord::decode_version(c.payload, version) {
                Ok(s) => s,
                Err(e) => panic!("accepted with a step record that does not decode: {e}"),
            };
            out.clear();
            s.encode(&mut out);
            // Version 1's records lack the effector's candidates: they encode to version 2's.
            assert!(
                version < 2 || out == c.payload,
                "step {} decodes and encodes to other bytes (edits {ops:?})",
                s.index
            );
            steps += 1;
        }
    }
    assert_eq!(steps, rec.steps.len(), "steps read vs STEP chunks");
    assert_eq!(rec.end.steps_written, steps as u64, "END's count of steps");
    assert_eq!(
        rec.end.frames_written,
        rec.frames.len() as u64,
        "END's count of frames"
    );
    let mut buf = Vec::new();
    for f in rec.frames.values() {
        if let Err(e) = f.decompress_into(path, &mut buf) {
            panic!("accepted with a frame that does not inflate: {e} (edits {ops:?})");
        }
    }
}

/// Every step record of `r` as the bytes of its `STEP` chunk.
pub fn step_bytes(r: &Recording) -> Vec<Vec<u8>> {
    r.steps
        .iter()
        .map(|s| {
            let mut v = Vec::new();
            s.encode(&mut v);
            v
        })
        .collect()
}

/// Two recordings hold the same: header, end, every step's bytes, every frame's pixels.
fn same(a: &Recording, b: &Recording) -> bool {
    let pixels = |r: &Recording, k: &u64| {
        let mut v = Vec::new();
        let f = &r.frames[k];
        f.decompress_into(Path::new(FILE), &mut v)
            .ok()
            .map(|()| (f.seq, f.t_us, f.width, f.height, v))
    };
    a.header == b.header
        && a.end == b.end
        && step_bytes(a) == step_bytes(b)
        && a.frames.len() == b.frames.len()
        && a.frames.keys().all(|k| {
            b.frames.contains_key(k) && pixels(a, k).is_some() && pixels(a, k) == pixels(b, k)
        })
}
