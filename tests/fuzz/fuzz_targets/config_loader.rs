//! cargo-fuzz target `config_loader`: the `servo` binary's config loader (src/app/config.rs,
//! included as it is, with the `realtime` module it uses) under the checks of
//! `checks/config_loader.rs`.
#![no_main]

/// The binary's modules the loader needs, from their own files (not copies).
#[allow(dead_code)]
#[path = "../../../src/app"]
mod app {
    pub mod config;
    pub mod realtime;
}

#[path = "../checks/config_loader.rs"]
mod config_loader;

libfuzzer_sys::fuzz_target!(|data: &[u8]| config_loader::check(data));
