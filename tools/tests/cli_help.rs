//! `servo-tools` help is readable and its usage errors look like `servo`'s: every command's
//! help wrapped to 100 columns with no internal module path or design-document reference; a
//! bad command line is one line (`servo-tools: …; tip: … (see servo-tools … --help)`), exit 2.
#![forbid(unsafe_code)]

use std::process::{Command, Output};

fn tools(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .args(args)
        .output()
        .expect("servo-tools runs")
}

/// The commands `servo-tools --help` lists, and their subcommands (`arm probe`, …).
fn commands() -> Vec<Vec<String>> {
    fn listed(args: &[String]) -> Vec<String> {
        let argv: Vec<&str> = args.iter().map(String::as_str).chain(["--help"]).collect();
        let text = String::from_utf8(tools(&argv).stdout).expect("utf-8");
        let Some((_, rest)) = text.split_once("Commands:\n") else {
            return Vec::new();
        };
        rest.lines()
            .take_while(|l| l.starts_with("  "))
            // A command's row, not its description's continuation.
            .filter(|l| !l[2..].starts_with(' '))
            .filter_map(|l| l.split_whitespace().next())
            .filter(|c| *c != "help")
            .map(str::to_string)
            .collect()
    }
    let mut out = vec![Vec::new()];
    for c in listed(&[]) {
        let path = vec![c];
        let subs = listed(&path);
        out.push(path.clone());
        out.extend(subs.into_iter().map(|s| vec![path[0].clone(), s]));
    }
    out
}

#[test]
fn every_commands_help_is_wrapped_and_names_no_internals() {
    let commands = commands();
    assert!(commands.len() > 8, "{commands:?}");
    for command in &commands {
        for flag in ["--help", "-h"] {
            let mut argv: Vec<&str> = command.iter().map(String::as_str).collect();
            argv.push(flag);
            let out = tools(&argv);
            assert_eq!(out.status.code(), Some(0), "{argv:?}");
            let text = String::from_utf8(out.stdout).expect("utf-8");
            for line in text.lines() {
                assert!(line.chars().count() <= 100, "{argv:?}: {line:?}");
                for internal in ["DESIGN.md", "§", "::"] {
                    assert!(!line.contains(internal), "{argv:?}: {line:?}");
                }
            }
        }
    }
}

#[test]
fn a_bad_command_line_is_one_line_like_servos() {
    let out = tools(&["eval", "--episods", "3"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).expect("utf-8");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("servo-tools: unexpected argument '--episods' found"),
        "{err}"
    );
    assert!(
        err.contains("tip: a similar argument exists: '--episodes'"),
        "{err}"
    );
    assert!(
        err.trim_end().ends_with("(see servo-tools eval --help)"),
        "{err}"
    );
}

/// A command's own refusal names the program and the command, as `servo: …` and
/// `servo-tools arm probe: …` do (not a bare `error: …`).
#[test]
fn a_commands_refusal_names_the_command() {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = dir.path().join("d.csv");
    std::fs::write(&data, "x\n").expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .args(["train", "--hidden", "0", "--data"])
        .arg(&data)
        .output()
        .expect("servo-tools runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).expect("utf-8");
    assert!(err.starts_with("servo-tools train: --hidden 0"), "{err}");
}
