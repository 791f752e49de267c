//! cargo-fuzz target `reply_parser`: the checks of `checks/reply_parser.rs` on every input.
#![no_main]

#[path = "../checks/reply_parser.rs"]
mod reply_parser;

libfuzzer_sys::fuzz_target!(|data: &[u8]| reply_parser::check(data));
