//! The seed corpus of the `text` fuzz target (`fuzz/seeds/text/`) through
//! the target's own harness, in every `cargo test`: the cases the fuzzer
//! starts from (and any crash it found, once fixed, added there) keep
//! running without a panic even where cargo-fuzz is not installed.

use std::path::Path;

#[path = "../fuzz/harness/text.rs"]
mod harness;

#[test]
fn text_seed_corpus_runs_without_a_panic() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/text");
    let mut modes = std::collections::BTreeSet::new();
    for entry in std::fs::read_dir(&dir).expect("seed directory") {
        let path = entry.expect("seed entry").path();
        let data = std::fs::read(&path).expect("seed file");
        if let Some(&m) = data.first() {
            modes.insert(usize::from(m) % harness::PARSERS.len());
        }
        harness::run(&data);
    }
    // at least one seed for every parser
    assert_eq!(modes.len(), harness::PARSERS.len(), "{modes:?}");
}
