//! `servo --print-config`: prints TOML that reads back to the same config, command-line
//! overrides included, and f32 settings as written (`0.46`, not the f64 widening
//! `0.46000000834465027`).
mod cli;

use cli::*;
use std::fs;
// ---------------------------------------------------------------------------------------------
// --print-config.

/// `servo <args> --print-config`: exit 0, TOML on stdout, nothing on stderr.
fn print_config(args: &[&str]) -> String {
    let mut all = args.to_vec();
    all.push("--print-config");
    let out = servo(&all);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{all:?}: stderr {}",
        stderr_of(&out)
    );
    assert!(out.stderr.is_empty(), "{all:?}: stderr {}", stderr_of(&out));
    String::from_utf8(out.stdout).expect("utf-8 TOML")
}

/// Prints with `args`, reads the printed file back with `--config`, prints again: same text.
fn assert_round_trip(args: &[&str], name: &str) -> toml::Table {
    let dir = tempdir();
    let first = print_config(args);
    let table: toml::Table = toml::from_str(&first).expect("printed config is TOML");
    let path = dir.path().join(name);
    fs::write(&path, &first).expect("write printed config");
    let second = print_config(&["--config", path_str(&path)]);
    assert_eq!(
        first, second,
        "{args:?}: printed config does not read back the same"
    );
    table
}

fn get<'a>(t: &'a toml::Table, dotted: &str) -> &'a toml::Value {
    let mut parts = dotted.split('.');
    let first = parts.next().expect("key");
    let mut v = t.get(first).unwrap_or_else(|| panic!("no {dotted}"));
    for p in parts {
        v = v.get(p).unwrap_or_else(|| panic!("no {dotted}"));
    }
    v
}

#[test]
fn print_config_of_the_default_reads_back() {
    let t = assert_round_trip(&[], "default.toml");
    assert_eq!(get(&t, "camera.backend").as_str(), Some("builtin"));
    // MJ's resolution is stated: 0.1° by default (the RV-M1's; the E3J's is unconfirmed).
    assert_eq!(get(&t, "control.mj_decimals").as_integer(), Some(1));
    // The camera's tolerance of bad frames and its warm-up are stated.
    assert_eq!(get(&t, "camera.max_bad_frames").as_integer(), Some(5));
    assert_eq!(get(&t, "camera.bad_frame_window").as_integer(), Some(100));
    assert_eq!(
        get(&t, "camera.first_frame_timeout_ms").as_integer(),
        Some(5000)
    );
    // Nothing is published by default; the rate is stated.
    assert_eq!(get(&t, "console.rate_hz").as_integer(), Some(5));
    assert!(get(&t, "console").get("socket").is_none());
    // The rig's webcam habits are listed, off.
    assert_eq!(
        get(&t, "sim.rig.render.exposure_drift").as_float(),
        Some(0.0)
    );
    assert_eq!(
        get(&t, "sim.rig.faults.camera.drop_probability").as_float(),
        Some(0.0)
    );
    // Every section is printed, so a technician sees every key.
    for section in [
        "camera",
        "serial",
        "control",
        "markers",
        "realtime",
        "telemetry",
        "sim",
        "console",
    ] {
        assert!(t.contains_key(section), "section [{section}] printed");
    }
}

#[test]
fn print_config_shows_command_line_overrides_and_reads_back() {
    let t = assert_round_trip(
        &["--cube", "500,0,-126", "--fast", "--console", "/tmp/c.sock"],
        "overrides.toml",
    );
    assert_eq!(get(&t, "console.socket").as_str(), Some("/tmp/c.sock"));
    let centre: Vec<f64> = get(&t, "sim.rig.scene.object.centre")
        .as_array()
        .expect("centre array")
        .iter()
        .map(|v| v.as_float().expect("float"))
        .collect();
    assert_eq!(centre, vec![500.0, 0.0, -126.0]);
    assert_eq!(get(&t, "sim.pace").as_str(), Some("fast"));
}

/// The lab template with its `# KEY = MEASURE …` lines written, as the walkthrough has it.
fn measured_lab_config(dir: &std::path::Path) -> std::path::PathBuf {
    let template = include_str!("../tools/deploy/lab.toml");
    let mut text = template.to_string();
    for (key, value) in [
        (
            "joint_limits_deg",
            "[[-150.0, 150.0], [-60.0, 100.0], [0.0, 130.0], [-110.0, 110.0], [-180.0, 180.0]]",
        ),
        ("start_pose_deg", "[0.0, 30.0, 90.0, 0.0, 0.0]"),
        ("expected_wh", "[657.01, 0.0, 340.2]"),
        ("floor_mm", "-146.0"),
    ] {
        let line = template
            .lines()
            .find(|l| l.starts_with(&format!("# {key} = MEASURE")))
            .unwrap_or_else(|| panic!("lab.toml leaves {key} to measure"));
        text = text.replace(line, &format!("{key} = {value}"));
    }
    let path = dir.join("lab.toml");
    fs::write(&path, text).expect("write the measured lab config");
    path
}

#[test]
fn print_config_of_the_lab_config_reads_back() {
    let dir = tempdir();
    let lab = measured_lab_config(dir.path());
    let t = assert_round_trip(&["--config", path_str(&lab)], "lab.toml");
    assert_eq!(get(&t, "camera.backend").as_str(), Some("v4l"));
    assert!(
        get(&t, "serial.path")
            .as_str()
            .is_some_and(|p| p.starts_with("/dev/serial/by-id/")),
        "the port by its stable name"
    );
    let limits = get(&t, "control.joint_limits_deg")
        .as_array()
        .expect("limits written");
    assert_eq!(limits.len(), 5);
    let w: Vec<f64> = limits[0]
        .as_array()
        .expect("pair")
        .iter()
        .map(|v| v.as_float().expect("float"))
        .collect();
    assert_eq!(w, vec![-150.0, 150.0], "lab.toml's W limits survive");
    // The locked exposure and white balance survive, required and optional alike.
    assert_eq!(
        get(&t, "camera.controls.exposure_auto").as_integer(),
        Some(1)
    );
    assert_eq!(
        get(&t, "camera.controls.white_balance_temperature_auto").as_integer(),
        Some(0)
    );
    assert_eq!(
        get(&t, "camera.controls.gain.optional").as_bool(),
        Some(true)
    );
    assert_eq!(get(&t, "camera.max_bad_frames").as_integer(), Some(5));
    assert_eq!(
        get(&t, "camera.first_frame_timeout_ms").as_integer(),
        Some(5000)
    );
    assert_eq!(get(&t, "control.mj_decimals").as_integer(), Some(1));
    assert_eq!(
        get(&t, "console.socket").as_str(),
        Some("/run/servo/console.sock")
    );
}

/// Every float of a printed config, with its dotted path.
fn floats(path: &str, v: &toml::Value, out: &mut Vec<(String, f64)>) {
    match v {
        toml::Value::Float(f) => out.push((path.to_string(), *f)),
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                floats(&format!("{path}[{i}]"), v, out);
            }
        }
        toml::Value::Table(t) => {
            for (k, v) in t {
                floats(&format!("{path}.{k}"), v, out);
            }
        }
        _ => {}
    }
}

/// An f32 widened to f64 and printed with every digit (`0.46000000834465027`): exactly an
/// f32 value, whose shortest decimal as an f32 is shorter than as an f64.
fn widened_f32(v: f64) -> bool {
    let f = v as f32;
    f64::from(f) == v && f.to_string() != v.to_string()
}

#[test]
fn print_config_shows_f32_settings_as_written() {
    let dir = tempdir();
    let path = ConfigText::default()
        .set("control", "gain = 0.3")
        .set("control", "tolerance_px = 2.7")
        .set(
            "control",
            "joint_limits_deg = [[-150.1, 150.1], [-60.1, 100.1], [0.1, 130.1], [-110.1, 110.1], [-180.1, 180.1]]",
        )
        .set("markers.effector", "hue = [350.3, 10.7]")
        .set("markers.effector", "saturation = [0.46, 1.0]")
        .set("markers.effector", "value = [0.33, 0.9]")
        .set("markers.effector", "min_area = 40")
        .write(dir.path(), "written.toml");
    let text = print_config(&["--config", path_str(&path)]);
    assert!(
        text.lines().any(|l| l.trim() == "0.46,"),
        "saturation 0.46 is not printed as 0.46:\n{text}"
    );
    let t = assert_round_trip(&["--config", path_str(&path)], "again.toml");
    let pair = |key: &str| -> Vec<f64> {
        get(&t, key)
            .as_array()
            .expect("array")
            .iter()
            .map(|v| v.as_float().expect("float"))
            .collect()
    };
    assert_eq!(pair("markers.effector.saturation"), [0.46, 1.0]);
    assert_eq!(pair("markers.effector.hue"), [350.3, 10.7]);
    assert_eq!(get(&t, "control.gain").as_float(), Some(0.3));
    let limits = get(&t, "control.joint_limits_deg")
        .as_array()
        .expect("limits");
    assert_eq!(
        limits[1].as_array().expect("pair")[0].as_float(),
        Some(-60.1)
    );
    // No f32 anywhere comes out widened: not in this config, not in the defaults.
    let defaults: toml::Table = toml::from_str(&print_config(&[])).expect("TOML");
    for table in [t, defaults] {
        let mut all = Vec::new();
        floats("", &toml::Value::Table(table), &mut all);
        assert!(all.len() > 20, "{all:?}");
        let widened: Vec<_> = all.iter().filter(|(_, v)| widened_f32(*v)).collect();
        assert!(widened.is_empty(), "printed widened: {widened:?}");
    }
}

/// `--print-config` is the complete reference: each key's meaning above it, and the keys
/// without a default (here the serial port, the joint limits, the start pose's `WH`)
/// commented out with an example, so that nothing needs looking up elsewhere.
#[test]
fn print_config_lists_keys_without_a_default_commented_out_with_their_meaning() {
    let text = print_config(&[]);
    for key in [
        "path = ",
        "joint_limits_deg = ",
        "expected_wh = ",
        "fault_latch = ",
    ] {
        let at = text
            .find(&format!("\n# {key}"))
            .unwrap_or_else(|| panic!("{key} is not commented out in:\n{text}"));
        let before = text[..at].lines().last().unwrap_or("");
        assert!(
            before.starts_with("# ") && servo::config::reference::key_of(&before[2..]).is_none(),
            "{key} has no meaning above it: {before:?}"
        );
    }
    // Every printed key has its meaning on the line above.
    let lines: Vec<&str> = text.lines().collect();
    for w in lines.windows(2) {
        if w[1].contains(" = ") && !w[1].starts_with('#') && !w[1].starts_with(' ') {
            assert!(w[0].starts_with("# "), "no meaning above {:?}", w[1]);
        }
    }
}
