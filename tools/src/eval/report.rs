//! What `servo-tools eval` says on its way: the plan before it runs (stderr), the short
//! summary (stdout), and where the full report goes (`--markdown FILE`, or `-` for stdout).
//!
//! Owns: the plan line (what the run includes: random episodes × controllers, thesis runs,
//! thesis seed runs, the `learned` nets' training), the one-line-per-controller summary,
//! and the writing of the markdown report.
//! Never: computes a number of the tables (they are `summary`'s and `formats`'), or prints
//! the full report on stdout unless asked with `--markdown -`.

use super::formats::{opt, percent};
use super::summary::Summary;
use super::Args;
use crate::controllers::ControllerName;
use std::path::Path;

/// Episode runs of one evaluation on one camera: (random, thesis, thesis seeds).
pub fn run_counts(args: &Args, names: &[ControllerName], thesis_seeds: usize) -> [usize; 3] {
    let n = names.len();
    [args.episodes * n, 2 * n, 2 * thesis_seeds * n]
}

/// The plan of the run, before anything runs (stderr).
pub fn plan_line(args: &Args, names: &[ControllerName], thesis_seeds: usize) -> String {
    let [random, thesis, seeds] = run_counts(args, names, thesis_seeds);
    let learned = if names.iter().any(|n| n.needs_learned_nets()) {
        format!(
            "; first the `learned` nets are trained ({} babbling poses per zone)",
            args.learned.learned_poses
        )
    } else {
        String::new()
    };
    format!(
        "eval: {} random episodes x {} controllers = {random} runs, + {thesis} thesis runs, + \
         {seeds} thesis seed runs (--thesis-seeds {thesis_seeds}) = {} episode runs{learned}",
        args.episodes,
        names.len(),
        random + thesis + seeds
    )
}

/// One line per controller: converged share, median iterations and final |e|, faults and
/// invariant breaches.
pub fn summary(summaries: &[Summary]) -> String {
    let mut s = String::from(
        "summary: controller, converged, iterations median, final |e| median (px), faults, \
         safety-invariant breaches\n",
    );
    for m in summaries {
        s.push_str(&format!(
            "summary: {} {}/{} ({:.1} %) {} {} {} {}\n",
            m.name.as_str(),
            m.converged,
            m.episodes,
            percent(m),
            opt(m.iterations_median, 0),
            opt(m.error_median, 1),
            m.faults,
            m.invariant_breaches
        ));
    }
    s
}

/// Writes the markdown to `--markdown FILE` (`-`: stdout) and says where it went.
pub fn write_markdown(markdown: Option<&Path>, md: &str) -> Result<(), (u8, String)> {
    match markdown {
        Some(p) if p.as_os_str() == "-" => println!("{md}"),
        Some(p) => {
            std::fs::write(p, md.as_bytes())
                .map_err(|e| (1u8, format!("{}: cannot write: {e}", p.display())))?;
            println!(
                "report: {} ({} bytes of markdown tables)",
                p.display(),
                md.len()
            );
        }
        None => println!(
            "report: not written ({} bytes of markdown tables): give --markdown FILE, or \
             --markdown - to print it here",
            md.len()
        ),
    }
    Ok(())
}
