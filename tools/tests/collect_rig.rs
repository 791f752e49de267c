//! `servo-tools collect` through the real-hardware code path: against the standalone rig
//! (`servo-tools rig`, a separate process) over its PTY and camera socket; and `--sim`
//! (the rig in-process) twice, byte-identical; and bad configurations refused with exit code 2.

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};

const HEADER: &str = "kind,zone,theta1_deg,theta2_deg,theta3_deg,theta4_deg,u_g_px,v_g_px,du_px,\
dv_px,dtheta2_deg,dtheta3_deg,dtheta4_deg,area_g_px2,u_obj_px,v_obj_px,area_obj_px2,\
area_mark_px2,area_ratio";

const SMALL_PROTOCOL: &str = "
[protocol]
zones = [2, 3]
s_deg = [65.0, 80.0]
e_deg = [95.0]
p_deg = [0.0]
perturbations = 3

[protocol.plane]
poses = [[82.0, 95.5, 0.0]]
w_min_deg = -2.0
w_max_deg = 2.0
";

/// The standalone rig as a child process; stopped with SIGTERM on drop.
struct RigProcess {
    child: Child,
    serial: String,
    camera: String,
}

impl RigProcess {
    fn start(config: &Path) -> RigProcess {
        let mut child = Command::new(env!("CARGO_BIN_EXE_servo-tools"))
            .arg("rig")
            .arg("--config")
            .arg(config)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        let mut next = |prefix: &str| -> String {
            let line = lines.next().expect("rig printed its paths").unwrap();
            line.strip_prefix(prefix)
                .unwrap_or_else(|| panic!("expected `{prefix}…`, got `{line}`"))
                .to_string()
        };
        let serial = next("serial: ");
        let camera = next("camera: ");
        RigProcess {
            child,
            serial,
            camera,
        }
    }
}

impl Drop for RigProcess {
    fn drop(&mut self) {
        let _ = kill(Pid::from_raw(self.child.id() as i32), Signal::SIGTERM);
        let _ = self.child.wait();
    }
}

fn collect(config: &Path, out: &Path, sim: bool) -> std::process::Output {
    collect_with(config, out, sim, &[])
}

fn collect_with(config: &Path, out: &Path, sim: bool, more: &[&str]) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_servo-tools"));
    c.arg("collect");
    if sim {
        c.arg("--sim");
    }
    c.arg("--config").arg(config).arg("--out").arg(out);
    c.args(more);
    c.output().unwrap()
}

/// Checks the data file: header, row kinds and counts, every number finite.
fn check_data(text: &str, approach: usize, plane: usize) -> Vec<Vec<String>> {
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    assert_eq!(lines.next(), Some(HEADER));
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    for r in &rows {
        assert_eq!(r.len(), 19, "{r:?}");
        for f in r[1..].iter().filter(|f| !f.is_empty()) {
            let v: f64 = f
                .parse()
                .unwrap_or_else(|_| panic!("not a number `{f}` in {r:?}"));
            assert!(v.is_finite());
        }
    }
    // Perturbations are sent at the default MJ resolution (0.1°): the dataset's two decimals
    // carry them exactly, as multiples of 0.1.
    for r in rows.iter().filter(|r| r[0] == "approach") {
        for f in &r[10..13] {
            let cd = (f.parse::<f64>().unwrap_or(f64::NAN) * 100.0).round() as i64;
            assert_eq!(cd % 10, 0, "dtheta {f} is not on the 0.1° grid: {r:?}");
        }
    }
    let count = |k: &str| rows.iter().filter(|r| r[0] == k).count();
    assert_eq!(count("approach"), approach);
    assert_eq!(count("plane"), plane);
    rows
}

#[test]
fn collect_against_the_standalone_rig_over_pty_and_socket() {
    let dir = tempfile::tempdir().unwrap();
    let rig_cfg = dir.path().join("rig.toml");
    std::fs::write(&rig_cfg, "clock = \"lockstep\"\n").unwrap();
    let rig = RigProcess::start(&rig_cfg);
    assert!(Path::new(&rig.serial).exists(), "{}", rig.serial);

    let cfg = dir.path().join("collect.toml");
    std::fs::write(
        &cfg,
        format!(
            "{SMALL_PROTOCOL}
[motion]
floor_mm = -146.0
[link.serial]
path = \"{}\"
[link.camera]
kind = \"sim-link\"
path = \"{}\"
",
            rig.serial, rig.camera
        ),
    )
    .unwrap();
    let out = dir.path().join("data.csv");
    let o = collect(&cfg, &out, false);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "collect failed: {stderr}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.contains(&format!("# source: serial {}", rig.serial)),
        "{text}"
    );
    let rows = check_data(&text, 2 * 2 * 3, 5);
    // The perturbations moved the effector in the image.
    let moved = rows
        .iter()
        .filter(|r| r[0] == "approach")
        .filter(|r| {
            let du: f64 = r[8].parse().unwrap();
            let dv: f64 = r[9].parse().unwrap();
            du.hypot(dv) > 1.0
        })
        .count();
    assert!(
        moved >= 10,
        "only {moved} of 12 perturbations moved the effector"
    );
    // Nothing but the data file was left in the directory.
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains("partial")), "{names:?}");
}

#[test]
fn collect_sim_is_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("collect.toml");
    std::fs::write(&cfg, SMALL_PROTOCOL).unwrap();
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    for out in [&a, &b] {
        let o = collect(&cfg, out, true);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let text = std::fs::read_to_string(&a).unwrap();
    assert_eq!(text, std::fs::read_to_string(&b).unwrap());
    let rows = check_data(&text, 12, 5);
    // Held object at the tool point: its area grows as joint 1 turns it towards the camera.
    let areas: Vec<f64> = rows
        .iter()
        .filter(|r| r[0] == "plane")
        .map(|r| r[16].parse().unwrap())
        .collect();
    assert!(areas[4] > areas[0], "{areas:?}");
    // The effector pass: the disc's blob at the same poses, beside the held cube's (its
    // centroid within a px or two of the cube's, its area growing the same way).
    for r in rows.iter().filter(|r| r[0] == "plane") {
        let n = |i: usize| r[i].parse::<f64>().unwrap();
        assert!(
            (n(6) - n(14)).abs() < 3.0 && (n(7) - n(15)).abs() < 3.0,
            "{r:?}"
        );
    }
    let effector: Vec<f64> = rows
        .iter()
        .filter(|r| r[0] == "plane")
        .map(|r| r[13].parse().unwrap())
        .collect();
    assert!(effector[4] > effector[0], "{effector:?}");
}

/// The README's claim: `collect --sim --config models/data/collect.toml` writes the committed
/// data file of the default model, byte for byte.
#[test]
fn the_committed_data_file_is_what_collect_writes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("thesis_sim.csv");
    let o = collect(&root.join("models/data/collect.toml"), &out, true);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let written = std::fs::read_to_string(&out).unwrap();
    let committed = std::fs::read_to_string(root.join("models/data/thesis_sim.csv")).unwrap();
    assert!(
        written == committed,
        "collect wrote another data file than models/data/thesis_sim.csv (first differing line {:?})",
        written
            .lines()
            .zip(committed.lines())
            .position(|(a, b)| a != b)
            .map(|i| i + 1)
    );
}

#[test]
fn bad_configurations_are_refused_with_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "[protocol]\nperturbation_deg = -1.0\n",
            "protocol.perturbation_deg",
        ),
        ("[protocol]\ns_deg = [179.5]\n", "protocol.s_deg"),
        (
            "[motion]\nstep_bound_deg = 1.0\n",
            "exceeds motion.step_bound_deg",
        ),
        ("[protocol]\nunknown = 3\n", "unknown"),
        ("[perception]\npreset = \"purple\"\n", "perception.preset"),
    ];
    for (i, (text, wanted)) in cases.iter().enumerate() {
        let cfg = dir.path().join(format!("c{i}.toml"));
        std::fs::write(&cfg, text).unwrap();
        let out = dir.path().join(format!("o{i}.csv"));
        let o = collect(&cfg, &out, true);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {stderr}");
        assert!(
            stderr.contains(wanted),
            "{text}: `{wanted}` not in {stderr}"
        );
        assert!(!out.exists());
    }
    // Neither --sim nor a [link] section.
    let cfg = dir.path().join("nolink.toml");
    std::fs::write(&cfg, "").unwrap();
    let o = collect(&cfg, &dir.path().join("x.csv"), false);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no [link] section"));
}

/// Issue 23 item 4: an arm error in the middle of a collect keeps what was gathered (the data
/// file marked incomplete, which `train` refuses, and its checkpoint), the message says at
/// which pose, and `--resume` (the fault cleared) completes the same rows, byte for byte, as a
/// run that was never stopped. The rig's camera noise is off: it follows the frame count,
/// which a resumed run (a new rig, the arm back at the start) does not share with one run.
#[test]
fn a_stopped_collect_keeps_its_rows_and_resume_completes_them_as_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole.csv");
    let cfg = dir.path().join("collect.toml");
    let base = format!("{SMALL_PROTOCOL}\n[rig.render]\nnoise = 0\n");
    std::fs::write(&cfg, &base).unwrap();
    let o = collect(&cfg, &whole, true);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // The same protocol with the controller's servo alarm (ER 1) latched at its 30th command:
    // in the second approach pose.
    let faulty = dir.path().join("faulty.toml");
    std::fs::write(
        &faulty,
        format!("{base}[rig.controller.faults]\ner_error_code_at_command = [30, 1]\n"),
    )
    .unwrap();
    let out = dir.path().join("data.csv");
    let o = collect(&faulty, &out, true);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("approach pose 2 of"),
        "which pose: {stderr}"
    );
    assert!(stderr.contains("--resume"), "{stderr}");
    let kept = std::fs::read_to_string(&out).expect("the rows so far are kept");
    assert!(kept.contains("# incomplete:"), "{kept}");
    let kept_rows = kept.lines().filter(|l| l.starts_with("approach")).count();
    assert_eq!(kept_rows, 3, "the first pose's three samples");
    let mut state = out.as_os_str().to_owned();
    state.push(".resume.json");
    assert!(Path::new(&state).exists());

    // The trainer refuses the incomplete file, naming the way out.
    let t = Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .args(["train", "--data"])
        .arg(&out)
        .arg("--out")
        .arg(dir.path().join("models"))
        .output()
        .unwrap();
    assert_eq!(t.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&t.stderr).contains("--resume"));

    // Without --resume a stopped run's checkpoint is not overwritten.
    let o = collect(&cfg, &out, true);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), kept);

    // The fault cleared (the config without it: [rig] is not part of the plan), resumed.
    let o = collect_with(&cfg, &out, true, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&whole).unwrap(),
        "the resumed file is the uninterrupted one"
    );
    assert!(!Path::new(&state).exists(), "the checkpoint is gone");
    // Nothing is left to resume.
    let o = collect_with(&cfg, &out, true, &["--resume"]);
    assert_eq!(o.status.code(), Some(2));
}
