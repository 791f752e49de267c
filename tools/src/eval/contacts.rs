//! The contacts of `servo-tools eval --contacts`: how often each controller drove the arm into
//! the rig's solids, by kind.
//!
//! Owns: the contacts table of the markdown (episodes with a contact, contacts by kind — per
//! controller over the random episodes, and the thesis runs'), and the words `--contacts` and
//! `--mounting` add to the command sentence.
//! Never: counts anything (that is `summary`) or appears without `--contacts` (the tables of
//! a run without it stay byte for byte as before).

use super::summary::{Summary, ARM_PARTS};
use super::{Args, MarkerMounting};
use crate::controllers::ControllerName;
use crate::episode::EpisodeResult;
use servo_hal::sim::contact::CONTACT_KINDS;
use std::fmt::Write;

/// ` --contacts` and ` --mounting gripper` when given (nothing for the defaults).
pub(super) fn rig_flags(args: &Args) -> String {
    let mut s = String::new();
    if args.contacts {
        s.push_str(" --contacts");
    }
    if args.mounting != MarkerMounting::Thesis {
        let _ = write!(s, " --mounting {}", args.mounting.as_str());
    }
    s
}

/// `n (finger a, palm b, wrist c)`, the parts left out when 0; `0` alone.
fn cell(parts: &[usize; 3]) -> String {
    let total: usize = parts.iter().sum();
    let named: Vec<String> = ARM_PARTS
        .iter()
        .zip(parts)
        .filter(|(_, n)| **n > 0)
        .map(|(p, n)| format!("{} {n}", p.name()))
        .collect();
    if named.is_empty() {
        total.to_string()
    } else {
        format!("{total} ({})", named.join(", "))
    }
}

/// The contacts table (only with `--contacts`).
pub(super) fn table(
    s: &mut String,
    args: &Args,
    summaries: &[Summary],
    thesis: &[(char, ControllerName, EpisodeResult)],
) {
    if !args.contacts {
        return;
    }
    let kinds: Vec<&str> = CONTACT_KINDS.iter().map(|k| k.name()).collect();
    let _ = writeln!(
        s,
        "#### Contacts (`--contacts`: the gripper's fingers and palm and the forearm's end \
         against the table and the cube; a contact stops the move and the controller answers \
         `ER 1`)\n"
    );
    let _ = writeln!(
        s,
        "| controller | episodes with a contact | {} | thesis runs with a contact |",
        kinds.join(" | ")
    );
    let _ = writeln!(s, "|---|---|{}---|", "---|".repeat(kinds.len()));
    for m in summaries {
        let mine: Vec<&EpisodeResult> = thesis
            .iter()
            .filter(|(_, n, _)| *n == m.name)
            .map(|(_, _, r)| r)
            .collect();
        let thesis_hits = mine.iter().filter(|r| !r.contacts.is_empty()).count();
        let counts: Vec<String> = m.contacts.iter().map(cell).collect();
        let _ = writeln!(
            s,
            "| {} | {}/{} | {} | {}/{} |",
            m.name.as_str(),
            m.contact_episodes,
            m.episodes,
            counts.join(" | "),
            thesis_hits,
            mine.len()
        );
    }
    let _ = writeln!(s);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_names_the_parts_that_touched() {
        assert_eq!(cell(&[0, 0, 0]), "0");
        assert_eq!(cell(&[4, 0, 2]), "6 (finger 4, wrist 2)");
    }
}
