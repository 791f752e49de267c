//! `servo` and the files a user names (issue 24, "Files and input"): config arrays longer than
//! their fixed length, special and oversized files where a config or the fault latch should
//! be, `--clear-fault` on a file that is not a latch, the keys the checks name, and a
//! transcript that cannot be written.
//!
//! Every refusal is exit 2 with one stderr line naming the key or the path; nothing waits on
//! a FIFO (a hang here is the failure). The binary is run to completion, never slept for.
mod cli;

use cli::*;
use std::fs;
use std::os::unix::fs::FileTypeExt;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Output};

fn mkfifo(path: &Path) {
    nix::unistd::mkfifo(path, nix::sys::stat::Mode::S_IRWXU).expect("mkfifo");
}

// ---------------------------------------------------------------------------------------------
// Item 5: fixed-length arrays.

#[test]
fn config_arrays_longer_than_their_length_are_refused_naming_the_key_and_the_length() {
    let dir = tempdir();
    let rows6 =
        "joint_limits_deg = [[-150, 150], [-60, 100], [0, 130], [-110, 110], [-180, 180], [0, 1]]";
    let million_less = format!("step_bound_deg = [{}1]", "1,".repeat(399_999));
    for (section, line, found, expected) in [
        ("control", "step_bound_deg = [1, 1, 1, 1, 1, 99]", 6, 5),
        ("control", rows6, 6, 5),
        ("control", million_less.as_str(), 400_000, 5),
        ("control", "start_pose_deg = [0, 30, 90, 0, 0, 0]", 6, 5),
        ("control", "zone_thresholds_deg = [10, 20, 30]", 3, 2),
        ("serial", "expected_wh = [1, 2, 3, 4]", 4, 3),
        // The rig's own sections, read by the same loader.
        ("sim.rig.scene.object", "centre = [390, 0, -126, 7]", 4, 3),
    ] {
        let cfg = ConfigText::default()
            .set(section, line)
            .write(dir.path(), "long.toml");
        let key = line.split(' ').next().expect("key");
        let want = format!("invalid length {found}, expected an array of length {expected}");
        for args in [
            vec!["--config", path_str(&cfg)],
            vec!["--config", path_str(&cfg), "--print-config"],
        ] {
            let out = servo(&args);
            assert_bad_input(
                &out,
                &[path_str(&cfg), "line 3", &format!("key `{key}`"), &want],
            );
        }
    }
    // A row with a third entry names the same key.
    let cfg = ConfigText::default()
        .set(
            "control",
            "joint_limits_deg = [[-150, 150], [-60, 100, 5], [0, 130], [-110, 110], [-180, 180]]",
        )
        .write(dir.path(), "row.toml");
    assert_bad_input(
        &servo(&["--config", path_str(&cfg)]),
        &[
            "joint_limits_deg",
            "invalid length 3, expected an array of length 2",
        ],
    );
    // A million entries is more than a config file may hold.
    let big = ConfigText::default()
        .set(
            "control",
            &format!("step_bound_deg = [{}1]", "1,".repeat(999_999)),
        )
        .write(dir.path(), "million.toml");
    assert_bad_input(
        &servo(&["--config", path_str(&big)]),
        &[path_str(&big), "more than the 1 MiB a config file may hold"],
    );
}

// ---------------------------------------------------------------------------------------------
// Item 6: regular files only, size-capped.

#[test]
fn a_config_that_is_a_device_a_fifo_or_too_large_is_refused_unread() {
    let dir = tempdir();
    let fifo = dir.path().join("config.fifo");
    mkfifo(&fifo);
    for (path, what) in [
        (Path::new("/dev/zero"), "a character device"),
        (fifo.as_path(), "a FIFO"),
        (dir.path(), "a directory"),
    ] {
        for flag in [&[][..], &["--print-config"][..], &["--clear-fault"][..]] {
            let mut args = vec!["--config", path_str(path)];
            args.extend_from_slice(flag);
            let out = servo(&args);
            assert_bad_input(
                &out,
                &[
                    &format!("config {}", path.display()),
                    &format!("it is {what}, not a regular file"),
                ],
            );
        }
    }
    // 1 MiB of comments and one byte more.
    let big = dir.path().join("big.toml");
    fs::write(&big, format!("{}\n", "#".repeat(1 << 20))).expect("write");
    assert_bad_input(
        &servo(&["--config", path_str(&big)]),
        &["1048577 bytes, more than the 1 MiB a config file may hold"],
    );
}

/// A built-in rig config whose fault latch is `latch`, plus `extra` lines.
fn latch_config(dir: &Path, latch: &Path, extra: &str) -> std::path::PathBuf {
    let p = dir.join("latched.toml");
    fs::write(
        &p,
        format!("[safety]\nfault_latch = {:?}\n{extra}", path_str(latch)),
    )
    .expect("write config");
    p
}

#[test]
fn a_fault_latch_that_is_a_fifo_a_directory_or_a_device_stops_the_start_and_is_not_touched() {
    let dir = tempdir();
    let fifo = dir.path().join("latch.fifo");
    mkfifo(&fifo);
    for (latch, what) in [
        (fifo.as_path(), "a FIFO"),
        (dir.path(), "a directory"),
        (Path::new("/dev/null"), "a character device"),
    ] {
        let cfg = latch_config(dir.path(), latch, "");
        for args in [
            vec!["--config", path_str(&cfg), "--fast"],
            vec!["--config", path_str(&cfg), "--clear-fault"],
        ] {
            let out = servo(&args);
            assert_bad_input(
                &out,
                &[
                    &format!("safety.fault_latch {}", latch.display()),
                    &format!("it is {what}, not a regular file"),
                ],
            );
            assert!(latch.exists(), "{} is still there", latch.display());
        }
    }
    assert!(
        fs::metadata(&fifo).expect("fifo").file_type().is_fifo(),
        "still a FIFO"
    );
}

// ---------------------------------------------------------------------------------------------
// Item 7: `--clear-fault` removes a latch, and nothing else.

#[test]
fn clear_fault_leaves_a_file_that_is_not_a_latch_as_it_is() {
    let dir = tempdir();
    let notes = dir.path().join("notes.txt");
    let text = "the lab's notes: do not delete\n";
    fs::write(&notes, text).expect("write");
    let cfg = latch_config(dir.path(), &notes, "");
    let out = servo(&["--config", path_str(&cfg), "--clear-fault"]);
    assert_bad_input(
        &out,
        &[
            &format!("safety.fault_latch {}", notes.display()),
            "is not a fault latch",
        ],
    );
    assert_eq!(fs::read_to_string(&notes).expect("still there"), text);
    // A start with it is refused the same way (it is not a clear latch either).
    let out = servo(&["--config", path_str(&cfg), "--fast"]);
    assert_bad_input(&out, &["is not a fault latch", "refusing to start"]);

    // A real latch (a fault's, as servo writes it) is cleared.
    let latch = dir.path().join("latch");
    fs::write(
        &latch,
        "fault: reason reply_timeout at unix time 1766400000 (pid 4242)\n",
    )
    .expect("write a latch");
    let cfg = latch_config(dir.path(), &latch, "");
    let out = servo(&["--config", path_str(&cfg), "--clear-fault"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr_of(&out));
    assert!(stderr_of(&out).contains("fault: reason reply_timeout"));
    assert!(!latch.exists(), "cleared");
}

// ---------------------------------------------------------------------------------------------
// Item 12: the key the user wrote; one validation for --print-config and the run.

#[test]
fn a_zero_camera_size_is_named_by_its_own_key() {
    let dir = tempdir();
    for (line, key) in [
        ("width = 0", "camera.width"),
        ("height = 0", "camera.height"),
    ] {
        let cfg = ConfigText::default()
            .set("camera", line)
            .write(dir.path(), "size.toml");
        let line = assert_bad_input(&servo(&["--config", path_str(&cfg)]), &[key]);
        assert!(!line.contains("image_size_px"), "{line}");
    }
}

#[test]
fn print_config_refuses_the_serial_settings_the_run_refuses_with_the_same_line() {
    let dir = tempdir();
    for (line, key) in [
        ("baud = 0", "serial.baud must be > 0"),
        ("data_bits = 0", "serial.data_bits must be 5..=8, not 0"),
        ("stop_bits = 0", "serial.stop_bits must be 1 or 2, not 0"),
        (
            "write_timeout_ms = 0",
            "serial.write_timeout_ms must be > 0",
        ),
    ] {
        let cfg = ConfigText::default()
            .set("serial", line)
            .write(dir.path(), "serial.toml");
        let printed = assert_bad_input(
            &servo(&["--config", path_str(&cfg), "--print-config"]),
            &[key],
        );
        let run = assert_bad_input(&servo(&["--config", path_str(&cfg), "--fast"]), &[key]);
        assert_eq!(printed, run, "one validation for both");
    }
}

// ---------------------------------------------------------------------------------------------
// Item 12: a transcript that cannot be written.

#[test]
fn a_transcript_that_cannot_be_written_at_start_is_refused_before_the_first_move() {
    let out = servo(&["--fast", "--transcript", "/dev/full"]);
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(
        err.contains("transcript /dev/full: cannot write:")
            && err.contains("nothing was moved by the controller"),
        "stderr: {err}"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!stdout.contains("iteration"), "no move was made: {stdout}");
}

/// The transcript file may not grow past this many bytes (RLIMIT_FSIZE): the start-up lines
/// fit, the run's moves do not.
const FILE_SIZE_LIMIT: u64 = 120;

#[test]
fn a_transcript_that_fails_mid_run_stops_the_run_with_exit_1_and_the_latch_set() {
    let dir = tempdir();
    let latch = dir.path().join("latch");
    let transcript = dir.path().join("transcript.txt");
    let cfg = latch_config(dir.path(), &latch, "");
    let mut cmd = Command::new(SERVO);
    cmd.args(["--config", path_str(&cfg), "--fast", "--transcript"])
        .arg(&transcript)
        .env_remove("NOTIFY_SOCKET");
    // SAFETY: between fork and exec only async-signal-safe calls are made (setrlimit and
    // signal), on no state of this process.
    unsafe {
        cmd.pre_exec(|| {
            let limit = nix::libc::rlimit {
                rlim_cur: FILE_SIZE_LIMIT,
                rlim_max: FILE_SIZE_LIMIT,
            };
            // A write past the limit then fails with EFBIG instead of killing the process.
            nix::libc::signal(nix::libc::SIGXFSZ, nix::libc::SIG_IGN);
            if nix::libc::setrlimit(nix::libc::RLIMIT_FSIZE, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let out: Output = cmd.output().expect("run servo");
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert!(
        err.contains(&format!(
            "transcript {}: cannot write: File too large",
            transcript.display()
        )) && err.contains("the output is incomplete"),
        "stderr: {err}"
    );
    let written = fs::metadata(&transcript).expect("transcript").len();
    assert!(written <= FILE_SIZE_LIMIT, "{written} bytes");
    let held = fs::read_to_string(&latch).expect("the latch is kept");
    assert!(held.starts_with("fault: reason transcript"), "{held}");
}
