//! The files servo-tools reads (issue 24, items 5 and 6): a device, a FIFO or a directory
//! where a config, a frame, a data set or a camera file should be is exit 2 naming the path
//! (never read: `/dev/zero` would fill memory; never waited on: a FIFO without a writer
//! would block forever, so a hang here is the failure), and a config array longer than its
//! fixed length is refused naming the key, in the rig's config and collect's.

use std::path::Path;
use std::process::{Command, Output, Stdio};

const TOOLS: &str = env!("CARGO_BIN_EXE_servo-tools");

fn tools(args: &[&str]) -> Output {
    Command::new(TOOLS)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("servo-tools runs")
}

/// Exit 2, and stderr names every one of `names`.
fn refused(args: &[&str], names: &[&str]) {
    let out = tools(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for n in names {
        assert!(err.contains(n), "{args:?}: {n:?} not in {err}");
    }
}

#[test]
fn special_files_are_refused_by_every_subcommand_that_reads_a_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let fifo = dir.path().join("input.fifo");
    nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).expect("mkfifo");
    let out_csv = dir.path().join("out.csv");
    let out = out_csv.to_str().expect("utf-8");
    for (path, what) in [
        (Path::new("/dev/zero"), "a character device"),
        (fifo.as_path(), "a FIFO"),
        (dir.path(), "a directory"),
    ] {
        let p = path.to_str().expect("utf-8");
        let why = format!("{p}: cannot read: it is {what}, not a regular file");
        refused(&["console", "--frame", p], &["--frame", &why]);
        refused(&["rig", "--config", p], &[&why]);
        refused(&["collect", "--sim", "--config", p, "--out", out], &[&why]);
        refused(&["train", "--data", p], &[&why]);
        refused(&["eval", "--camera", p, "--episodes", "1"], &[&why]);
    }
    assert!(!out_csv.exists(), "nothing collected");
}

#[test]
fn long_arrays_in_the_rig_and_collect_configs_are_refused_naming_the_key() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = dir.path().join("rig.toml");
    std::fs::write(&rig, "[scene.object]\ncentre = [390, 0, -126, 9]\n").expect("write");
    // A rig that took the config serves until stopped: its first stdout line says so.
    let mut child = Command::new(TOOLS)
        .args(["rig", "--config"])
        .arg(&rig)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("servo-tools runs");
    let mut first = String::new();
    let stdout = child.stdout.take().expect("piped stdout");
    std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut first)
        .expect("read stdout");
    if !first.is_empty() {
        let _ = child.kill();
        let _ = child.wait();
        panic!("the rig took the config and serves: {first}");
    }
    let out = child.wait_with_output().expect("servo-tools ends");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    for n in [
        "rig.toml",
        "line 2",
        "centre",
        "invalid length 4, expected an array of length 3",
    ] {
        assert!(err.contains(n), "{n:?} not in {err}");
    }
    let collect = dir.path().join("collect.toml");
    let out = dir.path().join("out.csv");
    for (text, key, found, len) in [
        ("[motion]\nstart_pose_deg = [0, 30, 90, 0, 0, 0]\n", "start_pose_deg", 6, 5),
        (
            "[motion.joint_limits]\nmin = [-150, -60, 0, -110, -180, 0]\nmax = [150, 100, 130, 110, 180]\n",
            "min",
            6,
            5,
        ),
        ("[rig.scene.object]\ncentre = [390, 0, -126, 9]\n", "centre", 4, 3),
    ] {
        std::fs::write(&collect, text).expect("write");
        refused(
            &[
                "collect",
                "--sim",
                "--config",
                collect.to_str().expect("utf-8"),
                "--out",
                out.to_str().expect("utf-8"),
            ],
            &[
                "collect.toml",
                key,
                &format!("invalid length {found}, expected an array of length {len}"),
            ],
        );
    }
    assert!(!out.exists(), "nothing collected");
}
