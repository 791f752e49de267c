//! Nothing the lab needs is overwritten (issue 25 item 5): `--transcript` and `--telemetry`
//! keep every run's file (logrotate's numbering: `FILE` is this run, `FILE.1` the one
//! before, …), are bounded by `telemetry.max_file_mb` × (1 + `telemetry.keep_files`), and a
//! rotation that deletes the oldest file says so; `--record DIR` refuses to replace an
//! earlier recording unless `--replace-recording` is given.
#![forbid(unsafe_code)]
mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{LoopLine, ResultLine};

fn servo(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servo"))
        .args(args)
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .output()
        .expect("spawn servo")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn numbered(p: &Path, k: u32) -> PathBuf {
    PathBuf::from(format!("{}.{k}", p.display()))
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The `seq` of every telemetry line of `p`.
fn seqs(p: &Path) -> Vec<u64> {
    read(p)
        .lines()
        .map(|l| {
            let v: serde_json::Value =
                serde_json::from_str(l).unwrap_or_else(|e| panic!("{}: {e}: {l}", p.display()));
            v["seq"].as_u64().unwrap_or_else(|| panic!("no seq: {l}"))
        })
        .collect()
}

/// A run on the built-in rig, unpaced, with `extra` arguments; its exit 0 checked.
fn run(cfg: Option<&Path>, transcript: &Path, telemetry: &Path, frames: u32) -> Output {
    let frames = frames.to_string();
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "--fast".as_ref(),
        "--max-frames".as_ref(),
        frames.as_ref(),
        "--transcript".as_ref(),
        transcript.as_os_str(),
        "--telemetry".as_ref(),
        telemetry.as_os_str(),
    ];
    if let Some(c) = cfg {
        args.extend(["--config".as_ref(), c.as_os_str()]);
    }
    let out = servo(&args);
    assert_eq!(out.status.code(), Some(0), "stderr:\n{}", text(&out.stderr));
    out
}

fn frames_of(out: &Output) -> u64 {
    let stdout = text(&out.stdout);
    let line = stdout
        .lines()
        .rfind(|l| l.starts_with("result: "))
        .expect("result line");
    u64::from(ResultLine::parse(line).expect("parse result").frames())
}

#[test]
fn two_runs_leave_both_runs_transcript_and_telemetry() {
    let dir = tempfile::tempdir().expect("temp dir");
    let transcript = dir.path().join("transcript.txt");
    let telemetry = dir.path().join("telemetry.jsonl");
    let first = run(None, &transcript, &telemetry, 40);
    let first_transcript = read(&transcript);
    let first_telemetry = read(&telemetry);
    assert!(first_transcript.starts_with("ER\n"), "{first_transcript}");
    assert_eq!(seqs(&telemetry).len() as u64, frames_of(&first));
    let second = run(None, &transcript, &telemetry, 25);
    // The first run's files as they were, under FILE.1; the second run's under FILE.
    assert_eq!(read(&numbered(&transcript, 1)), first_transcript);
    assert_eq!(read(&numbered(&telemetry, 1)), first_telemetry);
    assert!(read(&transcript).starts_with("ER\n"));
    assert_eq!(seqs(&telemetry).len() as u64, frames_of(&second));
    let err = text(&second.stderr);
    for (f, len) in [
        (&transcript, first_transcript.len()),
        (&telemetry, first_telemetry.len()),
    ] {
        assert!(
            err.contains(&format!(
                "{}: kept the earlier {len} bytes as {}",
                f.display(),
                numbered(f, 1).display()
            )),
            "the rotation is said: {err}"
        );
    }
}

#[test]
fn at_the_size_cap_the_newest_data_is_kept_and_what_is_deleted_is_said() {
    let dir = tempfile::tempdir().expect("temp dir");
    let transcript = dir.path().join("transcript.txt");
    let telemetry = dir.path().join("telemetry.jsonl");
    // Track mode keeps the loop going after it converges: ~630 B of telemetry per frame
    // passes the 1 MB cap well before 2400 frames. One rotated file kept.
    let cfg = dir.path().join("track.toml");
    std::fs::write(
        &cfg,
        "[control]\nmode = \"track\"\n\n[telemetry]\nmax_file_mb = 1\nkeep_files = 1\n",
    )
    .expect("write config");
    run(Some(&cfg), &transcript, &telemetry, 5);
    let earlier = std::fs::metadata(&telemetry).expect("telemetry").len();
    let out = run(Some(&cfg), &transcript, &telemetry, 2400);
    let err = text(&out.stderr);
    // At the start the earlier run's file became FILE.1; at the cap it was deleted (said,
    // with its size) and this run's first part took its place.
    let oldest = numbered(&telemetry, 1);
    assert!(
        err.contains(&format!(
            "deleted the oldest, {} ({earlier} bytes; 1 file(s), {earlier} bytes deleted by this run)",
            oldest.display()
        )),
        "{err}"
    );
    for f in [&telemetry, &oldest] {
        let len = std::fs::metadata(f).expect("telemetry file").len();
        assert!(
            len <= 1_000_000,
            "{} is {len} bytes, over the cap",
            f.display()
        );
    }
    // Nothing of this run is lost at the rotation: its frames, in order, without a gap, in
    // FILE.1 then FILE (a record the logger's queue could not take would be counted).
    let lp = LoopLine::find(&err).expect("loop line");
    assert_eq!(lp.dropped_records, 0, "{err}");
    let mut all = seqs(&oldest);
    let first_part = all.len();
    all.extend(seqs(&telemetry));
    assert!(
        first_part > 0 && all.len() > first_part,
        "both parts hold frames"
    );
    assert!(all.windows(2).all(|w| w[1] == w[0] + 1), "consecutive seq");
    assert_eq!(all.len() as u64, frames_of(&out));
}

#[test]
fn an_existing_recording_is_not_replaced_unless_asked() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rec = dir.path().join("rec");
    let file = rec.join("run.srec");
    let record = |frames: &str, replace: bool| {
        let mut args: Vec<&std::ffi::OsStr> = vec![
            "--fast".as_ref(),
            "--max-frames".as_ref(),
            frames.as_ref(),
            "--record".as_ref(),
            rec.as_os_str(),
        ];
        if replace {
            args.push("--replace-recording".as_ref());
        }
        servo(&args)
    };
    let first = record("10", false);
    assert_eq!(first.status.code(), Some(0), "{}", text(&first.stderr));
    let kept = std::fs::read(&file).expect("the first recording");
    let again = record("20", false);
    let err = text(&again.stderr);
    assert_eq!(again.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "record.dir: {} holds an earlier recording (left as it is)",
            file.display()
        )) && err.contains("--replace-recording"),
        "{err}"
    );
    assert!(
        again.stdout.is_empty(),
        "refused before the run: {}",
        text(&again.stdout)
    );
    assert_eq!(std::fs::read(&file).expect("recording"), kept, "untouched");
    let replaced = record("20", true);
    assert_eq!(
        replaced.status.code(),
        Some(0),
        "{}",
        text(&replaced.stderr)
    );
    assert_ne!(
        std::fs::read(&file).expect("recording"),
        kept,
        "replaced as asked"
    );
}
