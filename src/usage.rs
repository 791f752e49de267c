//! One style for a bad command line in both binaries (`servo`, `servo-tools`): one stderr
//! line `PROGRAM: what is wrong; tip: … (see PROGRAM … --help)` and exit code 2, like every
//! other bad input.
//!
//! Owns: [`usage_error`], turning clap's several-line report into that line with clap's own
//! suggestions (`tip: a similar argument exists: '--config'`) kept, and the help's wrapping
//! at [`HELP_WIDTH`] columns ([`wrap_help`]: clap wraps only with its `wrap_help` feature,
//! whose terminal-size dependency the build does not have), so that no help line of either
//! binary runs on however long its text is.
//! Never: changes what `--help` or `--version` say (exit 0), only where their lines break.
use std::prelude::rust_2021::*;

use std::process::ExitCode;

/// The one line for a usage error (see the module doc); `None` for `--help` / `--version`.
pub fn usage_line(e: &clap::Error, program: &str) -> Option<String> {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        return None;
    }
    let text = e.render().to_string();
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let first = lines.next().unwrap_or("bad command line");
    let mut line = format!(
        "{program}: {}",
        first.strip_prefix("error: ").unwrap_or(first)
    );
    let mut usage = None;
    for l in lines {
        if let Some(tip) = l.strip_prefix("tip: ") {
            line.push_str("; tip: ");
            line.push_str(tip);
        } else if let Some(u) = l.strip_prefix("Usage: ") {
            usage = Some(u);
        }
    }
    // `servo-tools eval --episodes <N>` → see `servo-tools eval --help`.
    let command: Vec<&str> = usage
        .map(|u| {
            u.split_whitespace()
                .take_while(|w| !w.starts_with(['[', '<', '-']))
                .collect()
        })
        .filter(|c: &Vec<&str>| !c.is_empty())
        .unwrap_or_else(|| vec![program]);
    line.push_str(&format!(" (see {} --help)", command.join(" ")));
    Some(line)
}

/// Help lines are wrapped to this many columns.
pub const HELP_WIDTH: usize = 100;

/// `text` with every line longer than `width` broken at spaces; a continuation line is
/// indented like its line's text (an option row's description column, a list item's text).
pub fn wrap_help(text: &str, width: usize) -> String {
    let mut out = String::with_capacity(text.len() + text.len() / 8);
    for line in text.lines() {
        if line.chars().count() <= width {
            out.push_str(line);
            out.push('\n');
            continue;
        }
        let indent = line.len() - line.trim_start().len();
        let body = &line[indent..];
        // `--flag <X>   description` or `command  description` (two columns): under the
        // description; `- name: text` (a value's list item): under its text; else under the
        // line's own start.
        let hang = if body.starts_with("- ") {
            Some(2)
        } else {
            body.find("  ")
                .filter(|&gap| gap < width / 2)
                .map(|gap| gap + body[gap..].len() - body[gap..].trim_start().len())
        };
        let cont = " ".repeat(indent + hang.unwrap_or(0).min(width / 2));
        let mut current = String::from(&line[..indent]);
        let mut fresh = true;
        for word in body.split(' ') {
            let wide = current.chars().count() + 1 + word.chars().count();
            if !fresh && wide > width {
                out.push_str(current.trim_end());
                out.push('\n');
                current = cont.clone();
                fresh = true;
            }
            if !fresh {
                current.push(' ');
            }
            current.push_str(word);
            fresh = false;
        }
        out.push_str(current.trim_end());
        out.push('\n');
    }
    out
}

/// Prints a usage error as one line and returns exit code 2; `--help` and `--version` print
/// on stdout, wrapped ([`wrap_help`]), with exit 0.
pub fn usage_error(e: clap::Error, program: &str) -> ExitCode {
    match usage_line(&e, program) {
        Some(line) => {
            eprintln!("{line}");
            ExitCode::from(2)
        }
        None => {
            use std::io::Write;
            let text = wrap_help(&e.render().to_string(), HELP_WIDTH);
            let mut out = std::io::stdout().lock();
            // A closed stdout (`servo --help | head -1`) is not an error of the help.
            let _ = out.write_all(text.as_bytes()).and_then(|()| out.flush());
            if e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_help_lines_break_under_their_own_text() {
        let text = "      --clear-fault        Clear the fault latch after checking the arm, and exit now\n\
                    short\n          - webcam: A webcam's habits: exposure drifting, distortion, drops\n";
        let wrapped = wrap_help(text, 60);
        for line in wrapped.lines() {
            assert!(line.chars().count() <= 60, "{line:?}");
        }
        let starts = |n: usize| {
            wrapped
                .lines()
                .any(|l| l.len() > n && l[..n].trim().is_empty() && !l[n..].starts_with(' '))
        };
        // The option row's continuation under its description (column 27), the list item's
        // under its text (column 12); a short line as it was.
        assert!(starts(27), "{wrapped}");
        assert!(starts(12), "{wrapped}");
        assert!(wrapped.contains("\nshort\n"), "{wrapped}");
    }
}
