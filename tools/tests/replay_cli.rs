//! `servo-tools replay DIR` on the kept recordings: exit 0 when identical, 1 at a divergence
//! (first step named, expected vs produced), 2 for a bad file (named with its chunk) or a
//! recording made with another model (its hash named; `--model` replays it); the what-if
//! prints the side-by-side and says the frames are the recorded ones. A damaged file is 2
//! also when each chunk's CRC is good (chunks cut out, a reserved field set, a frame that does
//! not inflate), and so is a `run.srec` that is not a regular file (a link to `/dev/zero`, a
//! FIFO), at once.
#![forbid(unsafe_code)]

#[path = "../../tests/fuzz/checks/recording_pieces.rs"]
mod pieces;

use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use servo::record::chunk::{chunks, file_header, write_chunk, ChunkKind};
use servo::record::{Header, StepRecord, FILE_NAME};

const TOOLS: &str = env!("CARGO_BIN_EXE_servo-tools");

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures/recordings")
        .join(name)
}

fn replay(dir: &Path, extra: &[&str]) -> (Option<i32>, String, String) {
    let out: Output = Command::new(TOOLS)
        .arg("replay")
        .arg(dir)
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A copy of `name` with its chunks rewritten by `edit` (kind, payload) → payload.
fn rewritten(name: &str, edit: impl Fn(ChunkKind, &[u8]) -> Vec<u8>) -> tempfile::TempDir {
    let src = fixture(name).join(FILE_NAME);
    let bytes = std::fs::read(&src).unwrap();
    let mut out = file_header().to_vec();
    for c in chunks(&src, &bytes).unwrap() {
        write_chunk(&mut out, c.kind, c.index as u32, &edit(c.kind, c.payload)).unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(FILE_NAME), out).unwrap();
    dir
}

#[test]
fn kept_recordings_replay_identically_with_exit_0() {
    for name in ["converge", "hold", "fault_link", "frames_small"] {
        let (code, out, err) = replay(&fixture(name), &[]);
        assert_eq!(code, Some(0), "{name}: {out}{err}");
        assert!(out.contains("replay: identical bytes"), "{name}: {out}");
    }
    let (_, out, _) = replay(&fixture("frames_small"), &[]);
    assert!(out.contains("replay: from frames"), "{out}");
}

#[test]
fn a_changed_byte_exits_1_naming_the_first_step_with_expected_and_produced() {
    let seen = std::cell::Cell::new(false);
    let dir = rewritten("converge", |kind, p| {
        let mut s = match kind {
            ChunkKind::Step => StepRecord::decode(p).unwrap(),
            _ => return p.to_vec(),
        };
        if !seen.get() && s.tx.starts_with(b"MJ ") {
            seen.set(true);
            let i = s.tx.iter().position(|b| b.is_ascii_digit()).unwrap();
            s.tx[i] = if s.tx[i] == b'9' { b'0' } else { s.tx[i] + 1 };
        }
        let mut v = Vec::new();
        s.encode(&mut v);
        v
    });
    let (code, out, err) = replay(dir.path(), &[]);
    assert_eq!(code, Some(1), "{out}{err}");
    let line = out
        .lines()
        .find(|l| l.starts_with("replay: DIVERGED at step "))
        .unwrap_or_else(|| panic!("{out}"));
    assert!(
        line.contains("(frame seq=") && line.contains("the bytes written differ"),
        "{line}"
    );
    assert!(
        out.contains("  expected: \"MJ ") && out.contains("  produced: \"MJ "),
        "{out}"
    );
}

#[test]
fn bad_files_exit_2_naming_file_and_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(FILE_NAME);
    let good = std::fs::read(fixture("hold").join(FILE_NAME)).unwrap();
    let mut flipped = good.clone();
    flipped[good.len() / 2] ^= 0x20;
    for (bytes, want) in [
        (flipped, "checksum mismatch"),
        (good[..good.len() - 3].to_vec(), "truncated"),
        (b"GIF89a".to_vec(), "not a servo recording"),
    ] {
        std::fs::write(&file, &bytes).unwrap();
        let (code, out, err) = replay(dir.path(), &[]);
        assert_eq!(code, Some(2), "{want}: {out}{err}");
        assert!(
            err.contains(&file.display().to_string()) && err.contains(want),
            "{err}"
        );
    }
    let (code, _, err) = replay(&dir.path().join("missing"), &[]);
    assert_eq!(code, Some(2));
    assert!(err.contains("cannot read"), "{err}");
}

#[test]
fn a_recording_of_another_model_needs_that_model() {
    let tmp = tempfile::tempdir().unwrap();
    // Another model: the compiled-in one with one weight changed, as a train-written file.
    let source = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/src/default_model.rs"),
    )
    .unwrap();
    // The plane net's output bias (the first `b_out` of the file) rewritten.
    let at = source.find("b_out: [").unwrap() + "b_out: [".len();
    let end = at + source[at..].find(']').unwrap();
    let other = format!("{}-1.6{}", &source[..at], &source[end..]);
    let model = tmp.path().join("other_model.rs");
    std::fs::write(&model, &other).unwrap();
    let mut m = servo_models::DEFAULT;
    m.plane.b_out[0] = -1.6;
    let hash = servo::record::model_sha256(&m);
    let dir = rewritten("converge", |kind, p| match kind {
        ChunkKind::Head => {
            let mut h: Header = serde_json::from_slice(p).unwrap();
            h.model_sha256 = hash.clone();
            serde_json::to_vec(&h).unwrap()
        }
        _ => p.to_vec(),
    });
    let (code, out, err) = replay(dir.path(), &[]);
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(
        err.contains(&format!("recorded with the model sha256 {hash}")) && err.contains("--model"),
        "{err}"
    );
    let (code, out, err) = replay(dir.path(), &["--model", model.to_str().unwrap()]);
    // Replayed with the model it names: an identity check (the recorded bytes came from the
    // compiled-in model, so this one may differ: exit 0 or 1, never a refusal).
    assert!(matches!(code, Some(0 | 1)), "{out}{err}");
    assert!(out.contains("replay: from features"), "{out}");
}

#[test]
fn a_what_if_shows_both_runs_and_says_the_frames_are_the_recorded_ones() {
    let png = tempfile::tempdir().unwrap();
    let png = png.path().join("w.png");
    let (code, out, err) = replay(
        &fixture("converge"),
        &["--controller", "ibvs", "--png", png.to_str().unwrap()],
    );
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("what-if: ibvs on the inputs of"), "{out}");
    assert!(out.contains("the frames are the recorded ones"), "{out}");
    assert!(out.contains("No identity check"), "{out}");
    let rows = out.lines().filter(|l| l.contains(" | approach ")).count();
    assert!(rows >= 5, "{out}");
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
}

/// A copy of the kept recording `name` (a directory under tests/fixtures/recordings), its
/// pieces edited by `edit`.
fn damaged(name: &str, edit: impl FnOnce(&mut pieces::Pieces)) -> tempfile::TempDir {
    let bytes = std::fs::read(fixture(name).join(FILE_NAME)).unwrap();
    let mut p = pieces::Pieces::parse(&bytes);
    edit(&mut p);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(FILE_NAME), p.bytes()).unwrap();
    dir
}

/// Replays `dir`; asserts exit 2, nothing replayed, and stderr naming the file and `want`.
fn refused(dir: &Path, want: &[&str]) {
    let (code, out, err) = replay(dir, &[]);
    let file = dir.join(FILE_NAME).display().to_string();
    assert_eq!(code, Some(2), "{want:?}: stdout:\n{out}\nstderr:\n{err}");
    assert!(!out.contains("identical bytes"), "{out}");
    assert!(
        err.starts_with(&format!("servo-tools replay: recording {file}: ")),
        "{err}"
    );
    assert!(want.iter().any(|w| err.contains(w)), "{want:?}: {err}");
}

#[test]
fn a_recording_with_its_steps_cut_out_exits_2_not_0_with_0_steps() {
    // The file: every STEP cut out, each chunk left has its own good CRC; END says
    // 115 steps. Version 2 names the first chunk out of place; version 1 the counts.
    for name in ["version1/converge", "converge"] {
        let dir = damaged(name, |p| p.chunks.retain(|c| &c.tag != b"STEP"));
        refused(
            dir.path(),
            &[
                "chunk 1 (END) at byte",
                "END says 115 step(s) were written, the file holds 0 STEP chunk(s)",
            ],
        );
        let dir = damaged(name, |p| {
            p.chunks.remove(5);
        });
        refused(
            dir.path(),
            &[
                "sequence number 6 where 5 was expected",
                "END says 115 step(s) were written, the file holds 114",
            ],
        );
    }
}

#[test]
fn a_header_whose_reserved_field_is_not_zero_exits_2() {
    for name in ["version1/converge", "converge"] {
        let dir = damaged(name, |p| p.header[11] = 0x80);
        refused(
            dir.path(),
            &["at byte 10: the header's reserved field is 0x8000, it must be 0"],
        );
    }
}

#[test]
fn a_frame_of_lz4_garbage_with_a_good_crc_exits_2_not_1() {
    for name in ["version1/frames_small", "frames_small"] {
        let dir = damaged(name, |p| {
            let f = p.find(b"FRAM", 0).unwrap();
            // The frame's fields kept (step … raw length: 29 bytes), its LZ4 bytes garbage.
            let mut payload = p.payload(f)[..29].to_vec();
            payload.extend((0..3000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8));
            p.set_payload(f, &payload);
        });
        refused(dir.path(), &["(FRAM) at byte"]);
        let (_, _, err) = replay(dir.path(), &[]);
        assert!(err.contains("the frame does not inflate"), "{err}");
    }
}

#[test]
fn a_run_srec_linked_to_dev_zero_exits_2_naming_it_without_reading_it() {
    let dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink("/dev/zero", dir.path().join(FILE_NAME)).unwrap();
    // Under a 1 GB address-space limit: reading /dev/zero to its end (what the reader did)
    // dies of it instead of running until the machine's memory is gone.
    let out = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1000000 && exec \"$0\" replay \"$1\"")
        .arg(TOOLS)
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let file = dir.path().join(FILE_NAME).display().to_string();
    assert!(
        err.contains(&format!("recording {file}: "))
            && err.contains("a character device, not a regular file"),
        "{err}"
    );
    // `--model` is read the same way.
    let out = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1000000 && exec \"$0\" replay \"$1\" --model /dev/zero")
        .arg(TOOLS)
        .arg(fixture("converge"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--model /dev/zero: a character device, not a regular file"),
        "{err}"
    );
}

#[test]
fn a_run_srec_that_is_a_fifo_exits_2_without_waiting_for_a_writer() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join(FILE_NAME);
    nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).unwrap();
    let child = Command::new(TOOLS)
        .arg("replay")
        .arg(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // A writer that closes at once: a reader that waited for one (what the replay did)
    // goes on and reads an empty file. Its open waits for a reader; the one the replay
    // made may have come and gone, so a reader of our own lets it go after the replay ended.
    let writer = {
        let fifo = fifo.clone();
        std::thread::spawn(move || drop(std::fs::OpenOptions::new().write(true).open(&fifo)))
    };
    let out = child.wait_with_output().unwrap();
    let release = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(nix::libc::O_NONBLOCK)
        .open(&fifo)
        .unwrap();
    writer.join().unwrap();
    drop(release);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("recording {}: ", fifo.display()))
            && err.contains("a FIFO, not a regular file"),
        "{err}"
    );
}

#[test]
fn the_run_srec_file_itself_replays_as_its_directory_does() {
    let (code, out, err) = replay(&fixture("converge").join(FILE_NAME), &[]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("replay: identical bytes"), "{out}");
}

/// Pixels of a PNG within 6 of `rgb` in every channel.
fn pixels_like(png_file: &Path, rgb: [u8; 3]) -> usize {
    let decoder = png::Decoder::new(std::fs::File::open(png_file).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf[..info.buffer_size()]
        .chunks_exact(3)
        .filter(|p| p.iter().zip(rgb).all(|(a, b)| a.abs_diff(b) <= 6))
        .count()
}

#[test]
fn a_features_only_replay_draws_no_empty_camera_box() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("r.png");
    let (code, out, err) = replay(&fixture("converge"), &["--png", png.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{out}{err}");
    // The stand-in frame was YUYV (96, 128): RGB (93, 93, 93), a 700×540 box of it.
    let grey = pixels_like(&png, [93, 93, 93]);
    assert!(grey < 2000, "{grey} pixels of the grey stand-in box");
}

#[test]
fn a_what_if_says_what_it_can_and_cannot_tell_and_where_it_first_differs() {
    let (code, out, err) = replay(&fixture("converge"), &["--controller", "ibvs"]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(
        out.contains("what-if: it tells what this controller decides on each recorded frame")
            && out.contains("it cannot tell where the arm would have gone"),
        "{out}"
    );
    assert!(
        out.contains("the first move that differs from the recorded run's is at step ")
            || out.contains("every move is the recorded run's"),
        "{out}"
    );
    // Its ending is not printed as a result line of its own.
    assert!(
        !out.lines().any(|l| l.starts_with("what-if:  result:")),
        "{out}"
    );
    assert!(
        out.contains("what-if: on the recorded frames its run ended: ")
            && out.contains("(not a prediction of its result"),
        "{out}"
    );
    // The built-in rig's recording: ibvs's Jacobian is that rig's camera's.
    assert!(
        out.contains("ibvs's Jacobian is the true one through the built-in rig's camera"),
        "{out}"
    );
    // A lab recording's (camera.backend = "v4l"): `whatif`'s unit tests.
}
