//! The seed corpus of the `vo_frames` fuzz target (`fuzz/seeds/vo_frames/`)
//! through the target's own harness, in every `cargo test` (the walker:
//! `tests/common/seed_corpus.rs` at the repository root).

#[path = "../fuzz/harness/vo_frames.rs"]
mod harness;
#[path = "../../tests/common/seed_corpus.rs"]
mod seed_corpus;

#[test]
fn vo_frames_seed_corpus_runs_without_a_panic() {
    let dir = seed_corpus::seed_dir(env!("CARGO_MANIFEST_DIR"), "vo_frames");
    let n = seed_corpus::run_seeds(&dir, harness::run);
    assert!(n >= 7, "only {n} seeds in {}", dir.display());
}
