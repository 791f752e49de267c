//! cargo-fuzz target `rig_config`: the checks of `checks/rig_config.rs` on every input.
#![no_main]

#[path = "../checks/rig_config.rs"]
mod rig_config;

libfuzzer_sys::fuzz_target!(|data: &[u8]| rig_config::check(data));
