//! cargo-fuzz target `recording_reader`: the recording reader (`servo::record::read_bytes`,
//! src/record/) on kept recordings edited structurally and byte-wise, under the checks of
//! `checks/recording_reader.rs`.
#![no_main]

#[path = "../checks/recording_reader.rs"]
mod recording_reader;

libfuzzer_sys::fuzz_target!(|data: &[u8]| recording_reader::check(data));
