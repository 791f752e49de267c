//! The config reference cannot drift from the loader: every key `servo --print-config` prints
//! is in the reference (`src/config/reference.txt`, whose meanings it prints), every key of
//! the reference is printed (as a key, or commented out with its example), and every example
//! is a key the loader reads and prints back under the same name.
#![forbid(unsafe_code)]

use std::collections::BTreeSet;
use std::process::Command;

use servo::config::reference::{annotate, header_of, key_of, list_of, sections, Kind, Section};

/// `servo --print-config` with no config: the defaults.
fn printed_defaults() -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_servo"))
        .arg("--print-config")
        .output()
        .expect("servo runs");
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    String::from_utf8(out.stdout).expect("utf-8")
}

/// `(section, key)` pairs.
type Keys = BTreeSet<(String, String)>;

/// `(section, key)` of every uncommented `key = value` line, and of every commented-out
/// `# key = value` line, of a printed config.
fn keys(text: &str) -> (Keys, Keys) {
    let (mut real, mut commented) = (BTreeSet::new(), BTreeSet::new());
    let mut section = String::new();
    for line in text.lines() {
        if let Some(name) = header_of(line) {
            section = name.to_string();
        } else if let Some(k) = key_of(line) {
            real.insert((section.clone(), k.to_string()));
        } else if let Some(name) = commented_header(line) {
            section = name.to_string();
        } else if let Some(k) = line.strip_prefix("# ").and_then(key_of) {
            commented.insert((section.clone(), k.to_string()));
        }
    }
    (real, commented)
}

/// The section a commented-out `# [name]   (absent by default)` or `# [[name]]   (a list, …`
/// header opens (what `annotate` prints for a section the config does not have).
fn commented_header(line: &str) -> Option<&str> {
    let rest = line.strip_prefix("# ")?;
    let ours = rest.contains("   (absent by default)") || rest.contains("   (a list, empty");
    ours.then(|| header_of(rest)).flatten()
}

fn find<'a>(sections: &'a [Section], name: &str) -> Option<&'a Section> {
    sections.iter().find(|s| s.name == name)
}

#[test]
fn every_printed_key_is_in_the_reference_and_every_reference_key_is_printed() {
    let sections = sections();
    let text = printed_defaults();
    let (real, commented) = keys(&text);
    for (section, key) in &real {
        let s = find(&sections, section)
            .unwrap_or_else(|| panic!("[{section}] is printed but not in the reference"));
        assert!(
            s.kind == Kind::Free
                || s.keys.iter().any(|e| e.key == key)
                || list_of(&sections, section, key).is_some(),
            "[{section}] {key} is printed but not in the reference (src/config/reference.txt)"
        );
    }
    for s in &sections {
        for e in &s.keys {
            let at = (s.name.to_string(), e.key.to_string());
            match e.example {
                None => assert!(
                    real.contains(&at),
                    "the reference's [{}] {} has a default but is not printed",
                    s.name,
                    e.key
                ),
                Some(_) => assert!(
                    real.contains(&at) || commented.contains(&at),
                    "the reference's [{}] {} is printed neither as a key nor commented out",
                    s.name,
                    e.key
                ),
            }
        }
    }
}

/// The table at dotted `path` of `t`, made where missing.
fn table_at<'t>(t: &'t mut toml::Table, path: &str) -> &'t mut toml::Table {
    path.split('.').fold(t, |t, part| {
        t.entry(part)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .unwrap_or_else(|| panic!("{path}: {part} is not a table"))
    })
}

/// Every example, set in the default config, is read by the loader as a key of its schema (no
/// unknown key, no wrong type), and printed back under its own name.
#[test]
fn every_example_is_a_key_the_loader_reads_and_prints() {
    let sections = sections();
    let defaults = servo::config::Config::default().to_toml().expect("prints");
    let mut doc: toml::Table = toml::from_str(&defaults).expect("TOML");
    for s in &sections {
        let mut set = toml::Table::new();
        for e in &s.keys {
            if let Some(example) = e.example {
                let v: toml::Table = toml::from_str(&format!("v = {example}"))
                    .unwrap_or_else(|err| panic!("[{}] {} = {example}: {err}", s.name, e.key));
                set.insert(e.key.to_string(), v["v"].clone());
            }
        }
        if set.is_empty() {
            continue;
        }
        if s.kind == Kind::List {
            let (parent, key) = s.name.rsplit_once('.').expect("a list inside a table");
            table_at(&mut doc, parent).insert(
                key.to_string(),
                toml::Value::Array(vec![toml::Value::Table(set)]),
            );
        } else {
            table_at(&mut doc, s.name).extend(set);
        }
    }
    let text = toml::to_string(&doc).expect("TOML");
    let cfg: servo::config::Config = servo_hal::strict_toml::from_str(&text)
        .unwrap_or_else(|e| panic!("the reference's examples do not load: {e}\n{text}"));
    let printed = annotate(&cfg.to_toml().expect("prints"));
    let (real, _) = keys(&printed);
    for s in &sections {
        for e in &s.keys {
            let at = (s.name.to_string(), e.key.to_string());
            assert!(
                real.contains(&at),
                "[{}] {} set in the file is not printed back as a key:\n{printed}",
                s.name,
                e.key
            );
        }
    }
}
