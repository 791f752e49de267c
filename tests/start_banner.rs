//! The start-up banner (issue 25 item 6): before any device is opened, `servo` says on stderr
//! what this run is — version and mode, config file, serial port and settings, camera and
//! mode, the compiled-in model's hash, the controller's mode, the fault latch — one `start:`
//! line each, so the journal of every start shows them.
#![forbid(unsafe_code)]

use std::process::Command;

#[test]
fn a_run_says_what_it_runs_with_before_anything_else() {
    let dir = tempfile::tempdir().expect("temp dir");
    let latch = dir.path().join("fault.latch");
    let cfg = dir.path().join("bench.toml");
    std::fs::write(
        &cfg,
        format!(
            "[safety]\nfault_latch = \"{}\"\n\n[control]\nmode = \"once\"\n",
            latch.display()
        ),
    )
    .expect("write config");
    let out = Command::new(env!("CARGO_BIN_EXE_servo"))
        .arg("--config")
        .arg(&cfg)
        .args(["--fast", "--max-frames", "3"])
        .env_remove("NOTIFY_SOCKET")
        .output()
        .expect("spawn servo");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "stderr:\n{err}");
    let lines: Vec<&str> = err.lines().collect();
    let banner: Vec<&str> = lines
        .iter()
        .copied()
        .take_while(|l| l.starts_with("start: "))
        .collect();
    let expect = [
        format!("start: servo {} on the built-in simulated rig (unpaced: --fast), a run", env!("CARGO_PKG_VERSION")),
        format!("start: config: {}", cfg.display()),
        "start: serial: the built-in rig's PTY, 9600 baud, 8 data bits, even parity, 2 stop bits, no flow control".into(),
        "start: camera: the built-in rig's camera, 640x480 YUYV at 30 fps".into(),
        format!(
            "start: model: sha256 {} (compiled in; provenance: models/default_model.json)",
            servo::record::model_sha256(&servo_models::DEFAULT)
        ),
        "start: control: mode once (stop at the first convergence), tolerance 1 px, speed 4".into(),
        format!("start: fault latch: {}", latch.display()),
    ];
    assert_eq!(banner, expect, "the first stderr lines:\n{err}");
    // Said once, first: nothing of the run comes before it.
    assert_eq!(
        lines.iter().filter(|l| l.starts_with("start: ")).count(),
        expect.len(),
        "{err}"
    );
}
