//! cargo-fuzz target `command_parser`: the checks of `checks/command_parser.rs` on every input.
#![no_main]

#[path = "../checks/command_parser.rs"]
mod command_parser;

libfuzzer_sys::fuzz_target!(|data: &[u8]| command_parser::check(data));
