//! Fuzz target: the text parsers of datasets and trajectories, and the
//! evaluation of parsed trajectories; see `harness/text.rs`.
#![no_main]

#[path = "../harness/text.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::run(data));
