//! `servo --record DIR` then the replay of what it recorded: the same bytes, frame for frame;
//! a fault scenario the same; a corrupted, cut, foreign or wrong-version file refused with the
//! file, the chunk and what is wrong; the kept lab fixtures replay identically.
#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::rc::Rc;

use servo::record::replay::replay_identity;
use servo::record::{read_dir, WriteOutcome, FILE_NAME};

fn record(dir: &Path, config: &str, extra: &[&str]) -> (Option<i32>, String) {
    let cfg = dir.join("servo.toml");
    std::fs::write(&cfg, config).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_servo"))
        .arg("--fast")
        .arg("--config")
        .arg(&cfg)
        .arg("--record")
        .arg(dir.join("rec"))
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn record_line(stderr: &str) -> &str {
    stderr
        .lines()
        .find(|l| l.starts_with("record: "))
        .unwrap_or_else(|| panic!("no record: line in\n{stderr}"))
}

/// Records, replays, and checks the replay wrote every recorded byte. Returns the temp dir
/// (kept alive) and the recording in it.
fn round_trip(
    config: &str,
    extra: &[&str],
    exit: i32,
    ending: &str,
) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_path_buf();
    let (code, stderr) = record(&dir, config, extra);
    assert_eq!(code, Some(exit), "{stderr}");
    let line = record_line(&stderr);
    assert!(line.contains("missed_steps=0"), "{line}");
    let rec = Rc::new(read_dir(&dir.join("rec")).unwrap());
    assert_eq!(rec.end.ending, ending);
    assert!(rec.end.complete(), "{:?}", rec.end);
    let writes = rec
        .steps
        .iter()
        .filter(|s| s.write != WriteOutcome::None)
        .count();
    assert!(writes >= 2, "only {writes} writes recorded");
    for use_frames in [false, true] {
        let r = replay_identity(&rec, use_frames).unwrap();
        assert_eq!(r.divergence, None, "frames={use_frames}");
        assert_eq!(r.steps, rec.steps.len());
        assert_eq!(r.perception_differs, 0);
        assert_eq!(r.result.to_string(), rec.end.result);
    }
    (tmp, dir.join("rec"))
}

#[test]
fn a_built_in_episode_replays_to_the_same_bytes_from_features_and_from_frames() {
    let (_tmp, dir) = round_trip(
        "[record]\nframes = true\nframe_buffers = 16\n",
        &[],
        0,
        "converged",
    );
    let rec = read_dir(&dir).unwrap();
    assert!(rec.header.frames && !rec.frames.is_empty());
}

#[test]
fn a_fault_scenario_replays_to_the_same_bytes() {
    // The HIL harness's unplugged cable (tests/hil_faults.rs) on the built-in rig.
    round_trip(
        "[sim.rig.faults.serial]\nunplug_at_command = 7\n",
        &[],
        1,
        "link",
    );
}

/// A run whose effector gate refused a flood of its colour (issue 24) replays to the same
/// bytes from its features alone: the features carry the candidates the gate refused, which
/// the controller's decisions (and its fault word) depend on.
#[test]
fn a_run_that_refused_a_flood_replays_from_features_and_from_frames() {
    let (_tmp, dir) = round_trip(
        "[record]\nframes = true\nframe_buffers = 16\n\
         [[sim.rig.faults.camera.decoy]]\ncolour_of = \"effector\"\nfrom_frame = 40\nflood = true\n",
        &[],
        1,
        "marker_implausible",
    );
    let rec = read_dir(&dir).unwrap();
    assert!(rec.steps.iter().any(|s| matches!(
        s.perception,
        servo::record::PerceptionOutcome::Features(f) if f.effector.refused > 0
    )));
}

#[test]
fn a_changed_recorded_byte_is_the_first_divergence_named_with_expected_and_produced() {
    let (_tmp, dir) = round_trip("", &["--max-frames", "40"], 0, "max_frames");
    let file = dir.join(FILE_NAME);
    let mut rec = read_dir(&dir).unwrap();
    let at = rec
        .steps
        .iter()
        .position(|s| s.tx.starts_with(b"MJ "))
        .expect("an MJ in 40 frames");
    let tx = &mut rec.steps[at].tx;
    let i = tx.iter().position(|b| b.is_ascii_digit()).unwrap();
    tx[i] = if tx[i] == b'9' { b'8' } else { tx[i] + 1 };
    let r = replay_identity(&Rc::new(rec), false).unwrap();
    let d = r.divergence.expect("a divergence");
    assert_eq!(d.step, at as u64);
    let text = d.to_string();
    assert!(text.contains("the bytes written differ"), "{text}");
    assert!(
        text.contains("expected: \"MJ ") && text.contains("produced: \"MJ "),
        "{text}"
    );
    assert!(file.exists());
}

#[test]
fn a_flipped_cut_foreign_or_newer_file_is_refused_naming_file_chunk_and_fault() {
    let (_tmp, dir) = round_trip("", &["--max-frames", "20"], 0, "max_frames");
    let file = dir.join(FILE_NAME);
    let good = std::fs::read(&file).unwrap();
    let name = file.display().to_string();
    let refuse = |bytes: &[u8]| {
        std::fs::write(&file, bytes).unwrap();
        read_dir(&dir).unwrap_err().to_string()
    };
    // One byte flipped in the middle of a STEP chunk: its checksum.
    let mut flipped = good.clone();
    let mid = good.len() / 2;
    flipped[mid] ^= 0x01;
    let e = refuse(&flipped);
    assert!(e.starts_with(&format!("recording {name}: chunk ")), "{e}");
    assert!(e.contains("checksum mismatch"), "{e}");
    // Cut in the middle, cut at a chunk boundary (no END).
    let e = refuse(&good[..good.len() - 5]);
    assert!(
        e.contains("(END) at byte") && e.contains("truncated"),
        "{e}"
    );
    let last = servo::record::chunk::chunks(&file, &good)
        .unwrap()
        .last()
        .unwrap()
        .offset;
    let e = refuse(&good[..last as usize]);
    assert!(e.contains("truncated: no END chunk"), "{e}");
    let mut newer = good.clone();
    newer[8] = 9;
    assert!(refuse(&newer).contains("format version 9: this build reads versions 1 and 2"));
    let e = refuse(b"{\"not\": \"a recording\"}");
    assert!(
        e.contains(&name) && e.contains("not a servo recording"),
        "{e}"
    );
}

#[test]
fn the_lab_fixtures_replay_to_their_recorded_bytes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/recordings");
    let mut seen = Vec::new();
    for entry in std::fs::read_dir(&root).unwrap() {
        let dir = entry.unwrap().path();
        if !dir.join(FILE_NAME).exists() {
            continue;
        }
        let rec = Rc::new(read_dir(&dir).unwrap());
        for use_frames in [false, true] {
            let r = replay_identity(&rec, use_frames).unwrap();
            assert_eq!(r.divergence, None, "{}", dir.display());
            // Recorded before issue 25, whose clean stops say `stopped`: the same numbers.
            let recorded = rec.end.result.replacen(
                "result: failed reason=max_frames ",
                "result: stopped reason=max_frames ",
                1,
            );
            assert_eq!(r.result.to_string(), recorded, "{}", dir.display());
        }
        seen.push(rec.end.ending.clone());
    }
    seen.sort();
    assert_eq!(
        seen,
        ["converged", "converged", "link", "max_frames"],
        "fixtures: {seen:?}"
    );
}
