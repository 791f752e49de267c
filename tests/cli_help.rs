//! `servo --help` is readable: wrapped to 100 columns, an example and the exit codes, no
//! internal module path or design-document reference; a bad command line is one line with
//! clap's suggestion kept, exit 2.
#![forbid(unsafe_code)]

use std::process::{Command, Output};

fn servo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servo"))
        .args(args)
        .output()
        .expect("servo runs")
}

#[test]
fn help_is_wrapped_and_has_an_example_and_the_exit_codes() {
    for flag in ["--help", "-h"] {
        let out = servo(&[flag]);
        assert_eq!(out.status.code(), Some(0), "{flag}");
        let text = String::from_utf8(out.stdout).expect("utf-8");
        for line in text.lines() {
            assert!(line.chars().count() <= 100, "{flag}: {line:?}");
            for internal in ["DESIGN.md", "§", "::"] {
                assert!(!line.contains(internal), "{flag}: {line:?}");
            }
        }
        assert!(text.contains("Exit codes:"), "{flag}: {text}");
    }
    let long = String::from_utf8(servo(&["--help"]).stdout).expect("utf-8");
    assert!(long.contains("Examples:\n  servo "), "{long}");
    for code in ["  0  ", "  1  ", "  2  "] {
        assert!(long.contains(code), "exit code {code:?}: {long}");
    }
}

#[test]
fn a_misspelt_option_is_one_line_with_the_suggestion_and_exit_2() {
    let out = servo(&["--confg", "x.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).expect("utf-8");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("servo: unexpected argument '--confg'"),
        "{err}"
    );
    assert!(
        err.contains("tip: a similar argument exists: '--config'"),
        "{err}"
    );
    assert!(err.trim_end().ends_with("(see servo --help)"), "{err}");
}
