//! The seed corpus of the `vo_frames` fuzz target (`fuzz/seeds/vo_frames/`)
//! through the target's own harness, in every `cargo test`: the cases the
//! fuzzer starts from (and any crash it found, once fixed, added there) keep
//! running without a panic even where cargo-fuzz is not installed.

use std::path::Path;

#[path = "../fuzz/harness/vo_frames.rs"]
mod harness;

#[test]
fn vo_frames_seed_corpus_runs_without_a_panic() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/vo_frames");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("seed directory") {
        let path = entry.expect("seed entry").path();
        let data = std::fs::read(&path).expect("seed file");
        harness::run(&data);
        n += 1;
    }
    assert!(n >= 7, "only {n} seeds in {}", dir.display());
}
