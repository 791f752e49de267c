//! The failure of a workbench command (`servo-tools arm …`, `servo-tools camera …`): an exit
//! code and the one line for stderr.
//!
//! Owns: [`Failure`] and [`finish`], which prints `servo-tools GROUP WHAT: line` and maps it
//! to the exit code. Never: prints more than one line for a failure.
use std::process::ExitCode;

/// A failure: the exit code and one line for stderr.
#[derive(Debug)]
pub struct Failure {
    pub code: u8,
    pub line: String,
}

impl Failure {
    /// Bad usage, config, port or device: exit 2.
    pub fn input(line: impl Into<String>) -> Failure {
        Failure {
            code: 2,
            line: line.into(),
        }
    }
    /// The device failed while in use (the arm refused or stopped answering during a move,
    /// the camera stopped): exit 1.
    pub fn runtime(line: impl Into<String>) -> Failure {
        Failure {
            code: 1,
            line: line.into(),
        }
    }
}

/// Prints `servo-tools GROUP WHAT: line` for a failure and returns the exit code.
pub fn finish(group: &str, what: &str, r: Result<(), Failure>) -> ExitCode {
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("servo-tools {group} {what}: {}", f.line);
            ExitCode::from(f.code)
        }
    }
}
