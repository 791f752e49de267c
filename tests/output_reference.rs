//! The README's output reference cannot drift from what servo prints: every field of the
//! iteration, result and `loop:` lines of a real run on the built-in rig, every controller
//! state those lines name and every guard name is explained in the README's "Output
//! reference" section.
#![forbid(unsafe_code)]

use std::process::Command;

/// The README's "Output reference" section, with markdown's escaped table pipes undone.
fn reference() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/README.md");
    let readme = std::fs::read_to_string(path).expect("README.md");
    let start = readme
        .find("### Output reference")
        .expect("README.md has an \"Output reference\" section");
    let rest = &readme[start..];
    let end = rest[4..].find("\n## ").map_or(rest.len(), |i| i + 4);
    rest[..end].replace("\\|", "|")
}

/// The names of a line's `name=value` fields.
fn fields(line: &str) -> Vec<&str> {
    line.split_whitespace()
        .filter_map(|w| w.split_once('=').map(|(k, _)| k))
        .filter(|k| !k.is_empty())
        .collect()
}

#[test]
fn every_field_servo_prints_is_in_the_output_reference() {
    let out = Command::new(env!("CARGO_BIN_EXE_servo"))
        .arg("--fast")
        .env_remove("NOTIFY_SOCKET")
        .output()
        .expect("servo runs");
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let reference = reference();
    let explained = |name: &str| reference.contains(&format!("`{name}`"));

    let iterations: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("iteration "))
        .collect();
    assert!(!iterations.is_empty(), "{stdout}");
    let result = stdout
        .lines()
        .find(|l| l.starts_with("result: "))
        .unwrap_or_else(|| panic!("no result line: {stdout}"));
    let loop_line = stderr
        .lines()
        .find(|l| l.starts_with("loop: "))
        .unwrap_or_else(|| panic!("no loop: line: {stderr}"));
    let mut missing = Vec::new();
    for line in iterations.iter().chain([&result, &loop_line]) {
        for name in fields(line) {
            if !explained(name) {
                missing.push(format!("{name} (in {line:?})"));
            }
        }
    }
    // The state word after `iteration N:`.
    for line in &iterations {
        let state = line.split_whitespace().nth(2).unwrap_or("");
        if !explained(state) {
            missing.push(format!("state {state} (in {line:?})"));
        }
    }
    for (_, name) in servo::control::GuardReport::NAMES {
        if !explained(name) {
            missing.push(format!("guard {name}"));
        }
    }
    assert!(
        missing.is_empty(),
        "not explained in README.md's Output reference: {missing:?}"
    );
}

/// The README stays a manual: at most 350 lines, none over 100 characters outside code
/// blocks and tables, and the quick start's two commands as they are.
#[test]
fn readme_is_a_manual_of_at_most_350_lines() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/README.md");
    let readme = std::fs::read_to_string(path).expect("README.md");
    let lines: Vec<&str> = readme.lines().collect();
    assert!(lines.len() <= 350, "README.md has {} lines", lines.len());
    let mut in_code = false;
    for (n, line) in lines.iter().enumerate() {
        if line.starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if !in_code && !line.starts_with('|') {
            let width = line.chars().count();
            assert!(width <= 100, "README.md line {}: {width} characters", n + 1);
        }
    }
    for command in ["cargo run --release   #", "cargo test            #"] {
        assert!(
            lines.iter().any(|l| l.starts_with(command)),
            "the quick start's `{command}` is gone"
        );
    }
}
