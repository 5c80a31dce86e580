//! The seed corpus of the `text` fuzz target (`fuzz/seeds/text/`)
//! through the target's own harness, in every `cargo test` (the walker:
//! `tests/common/seed_corpus.rs` at the repository root).

#[path = "../fuzz/harness/text.rs"]
mod harness;
#[path = "../../tests/common/seed_corpus.rs"]
mod seed_corpus;

#[test]
fn text_seed_corpus_runs_without_a_panic() {
    let dir = seed_corpus::seed_dir(env!("CARGO_MANIFEST_DIR"), "text");
    let mut modes = std::collections::BTreeSet::new();
    seed_corpus::run_seeds(&dir, |data| {
        if let Some(&m) = data.first() {
            modes.insert(usize::from(m) % harness::PARSERS.len());
        }
        harness::run(data);
    });
    // at least one seed for every parser
    assert_eq!(modes.len(), harness::PARSERS.len(), "{modes:?}");
}
