//! cargo-fuzz target `config_loader`: the `servo` config loader (`servo::config`, feature
//! `std`, src/config/) under the checks of `checks/config_loader.rs`.
#![no_main]

#[path = "../checks/config_loader.rs"]
mod config_loader;

libfuzzer_sys::fuzz_target!(|data: &[u8]| config_loader::check(data));
