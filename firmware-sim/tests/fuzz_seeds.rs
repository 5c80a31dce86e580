//! The seed corpus of the `replay` fuzz target (`fuzz/seeds/replay/`)
//! through the target's own harness, in every `cargo test`: the cases the
//! fuzzer starts from (and any crash it found, once fixed, added there) keep
//! running without a panic even where cargo-fuzz is not installed.

use std::path::Path;

#[path = "../fuzz/harness/replay.rs"]
mod harness;

#[test]
fn replay_seed_corpus_runs_without_a_panic() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/replay");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("seed directory") {
        let path = entry.expect("seed entry").path();
        let data = std::fs::read(&path).expect("seed file");
        harness::run(&data);
        n += 1;
    }
    assert!(n >= 6, "only {n} seeds in {}", dir.display());
}
