//! The config reference: the meaning (and unit) of every key of the `servo` config file, and
//! `servo --print-config`'s annotated output built from it.
//!
//! Owns: `reference.txt` (one line per key: `key | meaning`, or `key = EXAMPLE | meaning` for
//! a key without a default), its reading ([`sections`]) and [`annotate`]: the effective config
//! as TOML with each key's meaning above it, and every key without a default printed
//! commented out with its example, in its section (lists of tables and tables absent by
//! default at the end), so that the printed text is the complete reference and still reads
//! back as the same config.
//! Never: decides a default or checks a value (that is the schema's, `super`); the plain TOML
//! a recording's header keeps is [`super::Config::to_toml`], without comments.
//! `tests/config_reference.rs` checks this file against the loader both ways.
use std::prelude::rust_2021::*;

use std::collections::BTreeSet;

const REFERENCE: &str = include_str!("reference.txt");

/// Comment lines are wrapped to this width.
const WIDTH: usize = 96;

/// What a section of the reference is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A table printed with its defaults.
    Table,
    /// A table absent by default (` ?`): every key has an example.
    Optional,
    /// A list of tables (`[[name]]`), empty by default: every key has an example.
    List,
    /// A table of free names (` *`, e.g. `[camera.controls]`): its keys are examples.
    Free,
}

/// One key of the reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Entry {
    pub key: &'static str,
    /// The value printed (commented out) for a key without a default.
    pub example: Option<&'static str>,
    pub meaning: &'static str,
}

/// One section: its dotted name, kind and keys, in the order the schema prints them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Section {
    pub name: &'static str,
    pub kind: Kind,
    pub keys: Vec<Entry>,
}

/// The reference, section by section.
pub fn sections() -> Vec<Section> {
    let mut out: Vec<Section> = Vec::new();
    for line in REFERENCE.lines() {
        let line = line.trim_end();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if let Some(head) = line.strip_prefix('[') {
            let list = head.starts_with('[');
            let (name, mark) = head
                .trim_start_matches('[')
                .split_once(']')
                .unwrap_or((head, ""));
            let kind = match (list, mark.trim_start_matches(']').trim()) {
                (true, _) => Kind::List,
                (false, "?") => Kind::Optional,
                (false, "*") => Kind::Free,
                _ => Kind::Table,
            };
            out.push(Section {
                name,
                kind,
                keys: Vec::new(),
            });
            continue;
        }
        let (head, meaning) = line.split_once(" | ").unwrap_or((line, ""));
        let (key, example) = match head.split_once(" = ") {
            Some((k, e)) => (k.trim(), Some(e.trim())),
            None => (head.trim(), None),
        };
        if let Some(s) = out.last_mut() {
            s.keys.push(Entry {
                key,
                example,
                meaning,
            });
        }
    }
    out
}

/// The unit a key's name says (`timeout_ms` → ms), when its meaning does not say it already.
fn unit(key: &str, meaning: &str) -> Option<&'static str> {
    let unit = [
        ("_ms", "ms"),
        ("_us", "µs"),
        ("_deg", "degrees"),
        ("_px2", "px²"),
        ("_px", "px"),
        ("_mm", "mm"),
        ("_hz", "Hz"),
        ("_mb", "MB"),
        ("_s", "s"),
    ]
    .into_iter()
    .find(|(suffix, _)| key.ends_with(suffix))
    .map(|(_, u)| u)?;
    let said = meaning
        .split(|c: char| !(c.is_alphanumeric() || c == '²' || c == 'µ'))
        .any(|w| w == unit || (unit == "degrees" && w == "degree"));
    (!said).then_some(unit)
}

/// `# meaning (unit)`, wrapped to [`WIDTH`].
fn comment(out: &mut String, e: &Entry) {
    let mut text = e.meaning.to_string();
    if let Some(u) = unit(e.key, e.meaning) {
        text.push_str(&format!(" Unit: {u}."));
    }
    let mut line = String::from("#");
    for word in text.split_whitespace() {
        if line.len() + 1 + word.len() > WIDTH && line.len() > 1 {
            out.push_str(&line);
            out.push('\n');
            line = String::from("#");
        }
        line.push(' ');
        line.push_str(word);
    }
    out.push_str(&line);
    out.push('\n');
}

/// A key printed commented out with its example.
fn commented_out(out: &mut String, e: &Entry) {
    comment(out, e);
    out.push_str(&format!("# {} = {}\n", e.key, e.example.unwrap_or("")));
}

/// The list of tables (`[[section.key]]`) an empty `key = []` of `section` stands for.
pub fn list_of<'s>(sections: &'s [Section], section: &str, key: &str) -> Option<&'s Section> {
    sections.iter().find(|s| {
        s.kind == Kind::List
            && s.name
                .strip_prefix(section)
                .and_then(|rest| rest.strip_prefix('.'))
                == Some(key)
    })
}

/// The key of a `key = value` line (bare or quoted), if it is one.
pub fn key_of(line: &str) -> Option<&str> {
    let (key, _) = line.split_once(" = ")?;
    let bare = !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    let quoted = key.len() >= 2 && key.starts_with('"') && key.ends_with('"');
    (bare || quoted).then_some(key)
}

/// The section a `[name]` or `[[name]]` header line opens.
pub fn header_of(line: &str) -> Option<&str> {
    let name = line.strip_prefix('[')?.trim_start_matches('[');
    Some(name.split(']').next().unwrap_or(name))
}

/// `printed` (the effective config as TOML) with each key's meaning above it and every key
/// without a default commented out with its example (see the module doc).
pub fn annotate(printed: &str) -> String {
    let sections = sections();
    let find = |name: &str| sections.iter().find(|s| s.name == name);
    let mut out = String::with_capacity(printed.len() * 4);
    out.push_str(
        "# The effective servo configuration: every key with its meaning. A key without a\n\
         # default is commented out with an example: remove the `# ` to set it. Lists of\n\
         # tables and tables absent by default follow at the end.\n\n",
    );
    let mut seen_sections: BTreeSet<&str> = BTreeSet::new();
    let mut seen_keys: BTreeSet<&str> = BTreeSet::new();
    let mut current: Option<&Section> = None;
    let flush = |out: &mut String, section: Option<&Section>, seen: &BTreeSet<&str>| {
        let Some(s) = section else { return };
        if s.kind == Kind::List {
            return;
        }
        for e in &s.keys {
            if e.example.is_some() && !seen.contains(e.key) {
                commented_out(out, e);
            }
        }
    };
    for line in printed.lines() {
        if let Some(name) = header_of(line) {
            // The last section's commented-out keys go before the blank line that ends it.
            let blank = out.ends_with("\n\n");
            if blank {
                out.pop();
            }
            flush(&mut out, current, &seen_keys);
            if blank {
                out.push('\n');
            }
            seen_keys.clear();
            current = find(name);
            seen_sections.insert(name);
        } else if let (Some(key), Some(s)) = (key_of(line), current) {
            if let Some(e) = s.keys.iter().find(|e| e.key == key) {
                comment(&mut out, e);
                seen_keys.insert(e.key);
            } else if let Some(list) = list_of(&sections, s.name, key) {
                out.push_str(&format!(
                    "# A list of tables, empty by default: `[[{}]]`, at the end.\n",
                    list.name
                ));
            }
        }
        out.push_str(line);
        out.push('\n');
    }
    flush(&mut out, current, &seen_keys);
    for s in &sections {
        if seen_sections.contains(s.name) || s.keys.is_empty() {
            continue;
        }
        match s.kind {
            Kind::List => out.push_str(&format!(
                "\n# [[{}]]   (a list, empty by default: one such table per entry)\n",
                s.name
            )),
            _ => out.push_str(&format!("\n# [{}]   (absent by default)\n", s.name)),
        }
        for e in &s.keys {
            commented_out(&mut out, e);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_without_a_default_has_an_example_where_it_must() {
        for s in sections() {
            for e in &s.keys {
                if matches!(s.kind, Kind::Optional | Kind::List | Kind::Free) {
                    assert!(
                        e.example.is_some(),
                        "[{}] {} needs an example",
                        s.name,
                        e.key
                    );
                }
                assert!(
                    !e.meaning.is_empty(),
                    "[{}] {} has no meaning",
                    s.name,
                    e.key
                );
            }
        }
    }

    #[test]
    fn meanings_are_printed_above_keys_and_missing_keys_commented_out() {
        let printed = "[serial]\nbaud = 9600\n\n[control]\ngain = 0.7\n";
        let text = annotate(printed);
        let baud = text.find("\nbaud = 9600").expect("baud printed");
        assert!(text[..baud].ends_with("# Baud rate."), "{text}");
        assert!(text.contains("\n# path = \"/dev/serial/by-id/"), "{text}");
        assert!(text.contains("\n# [[sim.rig.scene_events]]"), "{text}");
        assert!(text.contains("\n# joint_limits_deg = [["), "{text}");
        // A unit the key's name says and its meaning does not: added.
        assert!(text.contains("Unit: ms."), "{text}");
        // Still the same TOML.
        let a: toml::Table = toml::from_str(printed).unwrap();
        let b: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(a, b);
    }
}
