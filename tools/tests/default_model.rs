//! The committed default model is reproducible: running the command recorded in its header
//! on the committed data file regenerates `models/src/default_model.rs` and
//! `models/default_model.json` byte for byte.

use std::path::Path;
use std::process::Command;

#[test]
fn default_model_regenerates_byte_identically() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tools/ has a parent");
    let source_path = root.join("models/src/default_model.rs");
    let json_path = root.join("models/default_model.json");
    let source = std::fs::read_to_string(&source_path).unwrap();
    // Line 4 of the header is the command (see tools/src/export.rs).
    let command = source
        .lines()
        .nth(3)
        .and_then(|l| l.strip_prefix("//! "))
        .expect("the generated header names its command on line 4");
    let args: Vec<&str> = command.split_whitespace().collect();
    assert_eq!(
        &args[..2],
        ["servo-tools", "train"],
        "header command: {command}"
    );
    assert!(args.contains(&"--data"), "header command: {command}");

    let out = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .current_dir(root)
        .args(&args[1..])
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "train failed: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let report = String::from_utf8_lossy(&o.stdout);
    assert!(report.contains("Table 1"), "{report}");

    let again = std::fs::read_to_string(out.path().join("src/default_model.rs")).unwrap();
    assert!(
        again == source,
        "models/src/default_model.rs differs from a regeneration with `{command}`"
    );
    let json = std::fs::read_to_string(&json_path).unwrap();
    let json_again = std::fs::read_to_string(out.path().join("default_model.json")).unwrap();
    assert!(
        json_again == json,
        "models/default_model.json differs from a regeneration with `{command}`"
    );
    let png = std::fs::read(out.path().join("training_curves.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}
