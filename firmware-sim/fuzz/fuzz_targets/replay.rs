//! Fuzz target: the replay reader on arbitrary bytes; see `harness/replay.rs`.
#![no_main]

#[path = "../harness/replay.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::run(data));
