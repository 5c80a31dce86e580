//! The seed corpus of the `replay` fuzz target (`fuzz/seeds/replay/`)
//! through the target's own harness, in every `cargo test` (the walker:
//! `tests/common/seed_corpus.rs` at the repository root).

#[path = "../fuzz/harness/replay.rs"]
mod harness;
#[path = "../../tests/common/seed_corpus.rs"]
mod seed_corpus;

#[test]
fn replay_seed_corpus_runs_without_a_panic() {
    let dir = seed_corpus::seed_dir(env!("CARGO_MANIFEST_DIR"), "replay");
    let n = seed_corpus::run_seeds(&dir, harness::run);
    assert!(n >= 6, "only {n} seeds in {}", dir.display());
}
