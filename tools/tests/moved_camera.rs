//! The README's "A lab that moved its camera" steps, with the README's own camera table:
//! `collect --sim --config` with it as `[rig.camera]` (a smaller `[protocol]` than the
//! default model's, so the test stays short), `train --data … --out TMPDIR`, the firmware's
//! config loader (`servo::config`, what `servo --config` runs first) with it as
//! `[sim.rig.camera]`, and `eval --camera` on it (and on a bad file). Rebuilding the firmware
//! with the new model (`cargo build --release`) is not done here: a release build inside a
//! test is too heavy; `default_model.rs` and `core_reads_the_model.rs` (beside this file)
//! cover that generated sources are reproducible and are what the core reads.

use servo_hal::sim::camera::Camera;
use servo_hal::sim::config::RigConfig;
use servo_hal::sim::kinematics::tool_point;
use std::process::{Command, Output};

/// The tools' README's camera table (the ```toml block starting `# moved-camera.toml`).
fn readme_camera_table() -> String {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("tools/README.md");
    let start = readme
        .find("```toml\n# moved-camera.toml")
        .expect("README: the moved camera's ```toml block");
    let body = &readme[start + "```toml\n".len()..];
    body[..body.find("```").expect("end of the block")].to_string()
}

/// The camera the table describes, through the rig's own parser.
fn camera_of(table: &str) -> Camera {
    RigConfig::from_toml_str(table)
        .expect("README camera")
        .camera
}

/// The README's `sed 's/^\[camera\]/[SECTION]/'`.
fn as_section(table: &str, section: &str) -> String {
    table
        .lines()
        .map(|l| {
            if l == "[camera]" {
                format!("[{section}]")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

fn tools(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .args(args)
        .output()
        .expect("servo-tools runs")
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

const SMALL_PROTOCOL: &str = "
[protocol]
s_deg = [30.0, 60.0]
e_deg = [90.0]
p_deg = [0.0]
perturbations = 30
perturbation_deg = 6.0
perturbation_joint_scale = [1.0, 1.0, 0.2]

[motion]
step_bound_deg = 10.0
frame_timeout_ms = 30000   # wall time: the test may share the cores

[protocol.plane]
poses = [[87.6, 90.0, 0.0]]
w_min_deg = -25.0
w_max_deg = 25.0
";

/// Median of |measured − projected| effector positions (px) of the data file's approach
/// rows, with the effector projected through `camera` at the row's pose.
fn median_offset_px(csv: &str, camera: &Camera) -> f64 {
    let mut d = Vec::new();
    for line in csv.lines().filter(|l| l.starts_with("approach,")) {
        let f: Vec<f64> = line
            .split(',')
            .skip(2)
            .take(6)
            .map(|v| v.parse().unwrap())
            .collect();
        let q = camera
            .project(tool_point(&[f[0], f[1], f[2], f[3], 0.0]))
            .unwrap();
        d.push((q[0] - f[4]).hypot(q[1] - f[5]));
    }
    assert!(d.len() > 100, "{} approach rows", d.len());
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

#[test]
fn the_readme_steps_relearn_through_the_moved_camera() {
    let dir = tempfile::tempdir().unwrap();
    let table = readme_camera_table();
    let moved = camera_of(&table);
    assert_ne!(
        moved,
        Camera::thesis(),
        "the README's camera is a moved one"
    );

    // collect --sim with [rig.camera].
    let collect_cfg = dir.path().join("collect-moved.toml");
    std::fs::write(
        &collect_cfg,
        format!("{SMALL_PROTOCOL}\n{}", as_section(&table, "rig.camera")),
    )
    .unwrap();
    let data = dir.path().join("moved.csv");
    ok(&tools(&[
        "collect",
        "--sim",
        "--config",
        collect_cfg.to_str().unwrap(),
        "--out",
        data.to_str().unwrap(),
    ]));
    let csv = std::fs::read_to_string(&data).unwrap();
    // The samples were seen through the moved camera, not the thesis one (the disc's
    // centroid sits within a pixel or two of the tool point's projection).
    let through_moved = median_offset_px(&csv, &moved);
    let through_thesis = median_offset_px(&csv, &Camera::thesis());
    assert!(through_moved < 3.0, "{through_moved} px");
    assert!(through_thesis > 30.0, "{through_thesis} px");

    // train --out TMPDIR: the three files, the provenance naming the data and its rows.
    let out = dir.path().join("models");
    ok(&tools(&[
        "train",
        "--data",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let source = std::fs::read_to_string(out.join("src/default_model.rs")).unwrap();
    assert!(source.contains("pub const DEFAULT: ServoModel"), "{source}");
    assert!(source.contains("const ZONE3_JOINT4: ApproachNet = MlpWeights"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("default_model.json")).unwrap())
            .unwrap();
    let rows = csv.lines().filter(|l| l.starts_with("approach,")).count();
    assert_eq!(json["approach_rows"], rows);
    assert_eq!(json["plane_rows"], 51);
    let png = std::fs::read(out.join("training_curves.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");

    // servo --config with [sim.rig.camera]: the loader takes it, camera and all.
    let servo_cfg = as_section(&table, "sim.rig.camera");
    let cfg = servo::config::parse(&servo_cfg, "servo-moved.toml").expect("servo config");
    assert_eq!(cfg.sim.rig.camera, moved);
    let bad = servo_cfg.replace("fx = 380.0", "fx = -380.0");
    let e = servo::config::parse(&bad, "servo-moved.toml").unwrap_err();
    assert!(e.0.contains("camera.fx"), "{}", e.0);
}

#[test]
fn eval_camera_relearns_and_reports_the_placement_or_names_the_bad_key() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("moved-camera.toml");
    std::fs::write(&file, readme_camera_table()).unwrap();
    let md = dir.path().join("eval.md");
    let stdout = ok(&tools(&[
        "eval",
        "--camera",
        file.to_str().unwrap(),
        "--episodes",
        "3",
        "--controllers",
        "learned-thesis,ibvs",
        "--threads",
        "2",
        "--markdown",
        md.to_str().unwrap(),
    ]));
    assert!(stdout.contains("placement 1: collect"), "{stdout}");
    let md_text = std::fs::read_to_string(&md).unwrap();
    // The same tables on one thread.
    let md1 = dir.path().join("eval1.md");
    ok(&tools(&[
        "eval",
        "--camera",
        file.to_str().unwrap(),
        "--episodes",
        "3",
        "--controllers",
        "learned-thesis,ibvs",
        "--threads",
        "1",
        "--markdown",
        md1.to_str().unwrap(),
    ]));
    assert_eq!(std::fs::read_to_string(&md1).unwrap(), md_text);
    let md = md_text;
    assert!(md.contains("#### Placement 1: camera file"), "{md}");
    for name in ["learned-thesis", "ibvs"] {
        let rows = md
            .lines()
            .filter(|l| l.starts_with(&format!("| {name} | ")))
            .count();
        // The summary table and the placement's table.
        assert_eq!(rows, 2, "{name}:\n{md}");
    }
    assert!(
        !md.contains("| learned |"),
        "only the controllers asked for"
    );

    for (text, needle) in [
        ("[camera]\nfx = -1.0\n", "`camera.fx`"),
        ("[camera]\nfocal = 400.0\n", "focal"),
        ("[rig.camera]\nfx = 400.0\n", "`rig`"),
        (
            "[camera]\nposition = [350.0, 700.0, 5000.0]\n",
            "not in view",
        ),
    ] {
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, text).unwrap();
        let o = tools(&["eval", "--camera", bad.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(
            err.contains(needle) && err.contains("bad.toml"),
            "{text}: {err}"
        );
    }
    let o = tools(&["eval", "--cameras", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--cameras 0"));
}
