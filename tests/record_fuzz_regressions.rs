//! Replays the fuzz inputs of the `recording_reader` target (the recording reader that
//! `servo-tools replay` reads `run.srec` with) through the fuzz target's own check, in plain
//! `cargo test`: every kept crash input (tests/fuzz/regressions/recording_reader/) and the
//! seed corpus (tests/fuzz/corpus/recording_reader/).
#![cfg(feature = "std")]

#[path = "fuzz/checks/recording_reader.rs"]
mod recording_reader;
#[path = "fuzz/checks/replay.rs"]
mod replay;

#[test]
fn recording_reader_inputs() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz");
    replay::replay(&dir, "recording_reader", recording_reader::check);
}
