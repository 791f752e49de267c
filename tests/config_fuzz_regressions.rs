//! Replays the fuzz inputs of the `config_loader` target (the `servo` binary's TOML config
//! loader) through the fuzz target's own check, in plain `cargo test`: every kept crash input
//! (tests/fuzz/regressions/config_loader/) and the seed corpus (tests/fuzz/corpus/config_loader/).
//!
//! The loader is the library's `servo::config` (feature `std`), as the fuzz target uses it.
#![cfg(feature = "std")]

#[path = "fuzz/checks/config_loader.rs"]
mod config_loader;
#[path = "fuzz/checks/replay.rs"]
mod replay;

#[test]
fn config_loader_inputs() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz");
    replay::replay(&dir, "config_loader", config_loader::check);
}

/// The lab's deployed config is among the seeds, and it is accepted (not only "no panic").
#[test]
fn lab_config_seed_loads() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz");
    let text = match std::fs::read_to_string(dir.join("corpus/config_loader/lab")) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    if let Err(e) = servo::config::parse(&text, "lab") {
        panic!("{e}");
    }
}
