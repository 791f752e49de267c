//! Recordings damaged the ways a CRC per chunk cannot see (issue 24): chunks cut out,
//! repeated or moved (each keeps its own good CRC), a reserved field set, content changed
//! behind a good CRC (a frame of LZ4 garbage, counts in `END ` that are not the file's, a
//! frame that is not its step's). Each is refused naming the file, the chunk and what is
//! wrong, in the current format (version 2: numbered chunks) and in version 1 (the kept
//! originals under tests/fixtures/recordings/version1, read with every check but the numbers).
//! Also: the version-1 originals read and replay as their version-2 re-recordings do.
#![forbid(unsafe_code)]

#[path = "fuzz/checks/recording_reader.rs"]
mod recording_reader;

use std::path::{Path, PathBuf};
use std::rc::Rc;

use recording_reader::pieces::{Op, Pieces};
use recording_reader::step_bytes;
use servo::record::replay::replay_identity;
use servo::record::{read_bytes, read_dir, RecordError, Recording, StepRecord};

const STEP: &[u8; 4] = b"STEP";
const FRAM: &[u8; 4] = b"FRAM";
const END: &[u8; 4] = b"END ";

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/recordings")
        .join(name)
        .join(servo::record::FILE_NAME)
}

fn pieces(name: &str) -> (PathBuf, Pieces) {
    let file = fixture(name);
    let bytes = std::fs::read(&file).unwrap();
    (file, Pieces::parse(&bytes))
}

fn read(file: &Path, p: &Pieces) -> Result<Recording, RecordError> {
    read_bytes(file, &p.bytes())
}

/// The error's text; panics (with `what`) when the file is accepted.
fn refused(file: &Path, p: &Pieces, what: &str) -> String {
    match read(file, p) {
        Ok(r) => panic!(
            "{what}: accepted ({} steps, {} frames)",
            r.steps.len(),
            r.frames.len()
        ),
        Err(e) => {
            let text = e.to_string();
            assert!(
                text.starts_with(&format!("recording {}: ", file.display())),
                "{what}: {text}"
            );
            text
        }
    }
}

/// Every chunk of `tag` cut out.
fn without(p: &Pieces, tag: &[u8; 4]) -> Pieces {
    let mut q = p.clone();
    q.chunks.retain(|c| &c.tag != tag);
    q
}

fn edited(p: &Pieces, ops: &[Op]) -> Pieces {
    let mut q = p.clone();
    for &op in ops {
        q.apply(op);
    }
    q
}

#[test]
fn chunks_cut_out_repeated_or_moved_are_refused_though_each_has_a_good_crc() {
    for (name, numbered) in [
        ("version1/converge", false),
        ("version1/frames_small", false),
        ("converge", true),
        ("frames_small", true),
    ] {
        let (file, p) = pieces(name);
        assert!(read(&file, &p).is_ok(), "{name} as kept");
        let first = p.find(STEP, 0).unwrap();
        let second = p.find(STEP, first + 1).unwrap();
        let end = p.find(END, 0).unwrap();
        // The file: every STEP cut out (the replay said "identical bytes (0 steps)").
        let e = refused(&file, &without(&p, STEP), name);
        let why = if numbered {
            "sequence number"
        } else {
            "END says 115 step(s) were written, the file holds 0 STEP chunk(s)"
        };
        if name.ends_with("converge") {
            assert!(e.contains(why), "{name}: {e}");
        }
        for (what, ops) in [
            ("one STEP cut out", vec![Op::Remove(second)]),
            ("a STEP repeated", vec![Op::Duplicate(first, first + 1)]),
            ("two STEPs swapped", vec![Op::Swap(first, second)]),
            ("a STEP moved to the end", vec![Op::Move(first, end)]),
            ("END moved before a STEP", vec![Op::Move(end, second)]),
            ("the last STEP cut out", vec![Op::Remove(end - 1)]),
        ] {
            let e = refused(&file, &edited(&p, &ops), &format!("{name}: {what}"));
            if numbered {
                assert!(e.contains("sequence number"), "{name}: {what}: {e}");
            }
        }
        if p.find(FRAM, 0).is_some() {
            let e = refused(&file, &without(&p, FRAM), &format!("{name}: no FRAM"));
            assert!(
                e.contains(if numbered {
                    "sequence number"
                } else {
                    "END says 12 frame(s) were written, the file holds 0 FRAM chunk(s)"
                }),
                "{name}: {e}"
            );
            let f = p.find(FRAM, 0).unwrap();
            let g = p.find(FRAM, f + 1).unwrap();
            let swapped = edited(&p, &[Op::Swap(f, g)]);
            if numbered {
                // In version 2 the file is exactly what was written or it is refused.
                let e = refused(&file, &swapped, &format!("{name}: two FRAMs swapped"));
                assert!(e.contains("sequence number"), "{e}");
            } else {
                // Version 1 has no numbers: two frames swapped are the same recording.
                let a = read(&file, &p).unwrap();
                let b = read(&file, &swapped).unwrap();
                assert_eq!(a.frames.len(), b.frames.len());
            }
            refused(
                &file,
                &edited(&p, &[Op::Duplicate(f, f + 1)]),
                &format!("{name}: a FRAM repeated"),
            );
        }
    }
}

#[test]
fn a_cut_out_chunk_is_named_with_its_place() {
    let (file, p) = pieces("converge");
    let second = p.find(STEP, p.find(STEP, 0).unwrap() + 1).unwrap();
    let e = refused(&file, &edited(&p, &[Op::Remove(second)]), "cut");
    assert!(
        e.contains(&format!(
            "chunk {second} (STEP) at byte {}: sequence number {} where {second} was expected",
            12 + p.chunks[..second]
                .iter()
                .map(|c| c.bytes.len())
                .sum::<usize>(),
            second + 1
        )),
        "{e}"
    );
    let e = refused(
        &file,
        &edited(&p, &[Op::Duplicate(second, second + 1)]),
        "dup",
    );
    assert!(
        e.contains(&format!(
            "sequence number {second} where {} was expected: chunk {second} was already read",
            second + 1
        )),
        "{e}"
    );
}

#[test]
fn a_reserved_field_not_zero_is_refused() {
    for name in ["version1/converge", "converge"] {
        let (file, p) = pieces(name);
        for byte in [10, 11] {
            let e = refused(
                &file,
                &edited(
                    &p,
                    &[Op::Flip {
                        piece: 0,
                        at: byte,
                        mask: 0x40,
                    }],
                ),
                name,
            );
            assert!(
                e.contains("at byte 10: the header's reserved field is 0x"),
                "{e}"
            );
        }
    }
}

/// The compressed bytes of a `FRAM` chunk start after its fields (step, seq, t_us, width,
/// height, codec, raw length).
const FRAME_FIELDS: usize = 8 + 4 + 8 + 2 + 2 + 1 + 4;

#[test]
fn a_frame_of_lz4_garbage_with_a_good_crc_is_a_bad_recording() {
    for name in ["version1/frames_small", "frames_small"] {
        let (file, p) = pieces(name);
        let f = p.find(FRAM, 0).unwrap();
        let mut garbage = p.payload(f)[..FRAME_FIELDS].to_vec();
        garbage.extend((0..4000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8));
        let mut bad = p.clone();
        bad.set_payload(f, &garbage);
        let e = refused(&file, &bad, name);
        assert!(
            e.contains(&format!("chunk {f} (FRAM)")) && e.contains("the frame does not inflate"),
            "{name}: {e}"
        );
        // Valid LZ4 of the wrong length: it inflates, to too few bytes.
        let mut short = p.payload(f)[..FRAME_FIELDS].to_vec();
        short.extend(lz4_block(&[7u8; 100]));
        bad.set_payload(f, &short);
        let e = refused(&file, &bad, name);
        assert!(e.contains(&format!("chunk {f} (FRAM)")), "{name}: {e}");
    }
}

/// An LZ4 block of `bytes` as literals only (a valid block for any input under 15 bytes of
/// literal-length extension: one sequence, no match).
fn lz4_block(bytes: &[u8]) -> Vec<u8> {
    let mut out = vec![0xF0];
    let mut n = bytes.len() - 15;
    while n >= 255 {
        out.push(255);
        n -= 255;
    }
    out.push(n as u8);
    out.extend_from_slice(bytes);
    out
}

#[test]
fn counts_in_end_that_are_not_the_file_are_refused() {
    for name in ["version1/frames_small", "frames_small"] {
        let (file, p) = pieces(name);
        let end = p.find(END, 0).unwrap();
        let good: serde_json::Value = serde_json::from_slice(p.payload(end)).unwrap();
        for (key, delta, want) in [
            ("steps_written", 1, "END says 14 step(s) were written"),
            ("frames_written", -1, "END says 11 frame(s) were written"),
            ("steps", 1, "END's counts do not add up"),
            ("frames_missed", 1, "END says 1 frame(s) were missed"),
        ] {
            let mut v = good.clone();
            v[key] = (v[key].as_i64().unwrap() + delta).into();
            let mut bad = p.clone();
            bad.set_payload(end, &serde_json::to_vec(&v).unwrap());
            let e = refused(&file, &bad, &format!("{name}: {key}"));
            assert!(
                e.contains(want) && e.contains("(END)"),
                "{name}: {key}: {e}"
            );
        }
    }
}

#[test]
fn a_frame_that_is_not_the_frame_its_step_pulled_is_refused() {
    let (file, p) = pieces("frames_small");
    let f = p.find(FRAM, 0).unwrap();
    let mut payload = p.payload(f).to_vec();
    // seq (bytes 8..12) one more: the frame of another pull.
    payload[8] = payload[8].wrapping_add(1);
    let mut bad = p.clone();
    bad.set_payload(f, &payload);
    let e = refused(&file, &bad, "seq");
    assert!(e.contains("is not the frame the step pulled"), "{e}");
    // A step that says its frame is recorded, in a recording made without frames.
    let (file, p) = pieces("converge");
    let s = p.find(STEP, 0).unwrap();
    let mut step = StepRecord::decode(p.payload(s)).unwrap();
    step.frame = servo::record::FrameMark::Missed;
    let mut bytes = Vec::new();
    step.encode(&mut bytes);
    let mut bad = p.clone();
    bad.set_payload(s, &bytes);
    let e = refused(&file, &bad, "mark");
    assert!(e.contains("HEAD says frames are not recorded"), "{e}");
}

#[test]
fn version_1_recordings_read_and_replay_as_their_version_2_re_recordings() {
    for name in ["converge", "frames_small"] {
        let old = read_dir(fixture(&format!("version1/{name}")).parent().unwrap()).unwrap();
        let new = read_dir(fixture(name).parent().unwrap()).unwrap();
        assert_eq!(step_bytes(&old), step_bytes(&new), "{name}: the steps");
        assert_eq!(old.end, new.end, "{name}: END");
        assert_eq!(old.frames.len(), new.frames.len(), "{name}: frames");
        let old = Rc::new(old);
        for use_frames in [false, true] {
            let r = replay_identity(&old, use_frames).unwrap();
            assert_eq!(r.divergence, None, "{name}");
            assert_eq!(r.steps, old.steps.len(), "{name}");
        }
    }
}
