//! Fuzz target: the VO over short sequences of small frames (sizes, camera,
//! configuration, motion and pixels from the input); see `harness/vo_frames.rs`.
#![no_main]

#[path = "../harness/vo_frames.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::run(data));
