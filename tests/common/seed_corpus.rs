//! The seed-corpus walker shared by the crates' `fuzz_seeds` tests: every
//! file of a fuzz target's `fuzz/seeds/<target>/` through the target's own
//! harness, in every `cargo test`, so the cases the fuzzer starts from (and
//! any crash it found, once fixed, added there) keep running without a
//! panic even where cargo-fuzz is not installed. Included by path
//! (`#[path = "../../tests/common/seed_corpus.rs"]`), as each crate's
//! harness is.

use std::path::{Path, PathBuf};

/// `fuzz/seeds/<target>` of the crate at `manifest_dir`.
pub fn seed_dir(manifest_dir: &str, target: &str) -> PathBuf {
    Path::new(manifest_dir).join("fuzz/seeds").join(target)
}

/// Feed every seed file of `dir` (directory order) to `run`; the number of
/// seeds. Panics (failing the test) when the directory or a seed cannot be
/// read.
pub fn run_seeds(dir: &Path, mut run: impl FnMut(&[u8])) -> usize {
    let mut n = 0;
    for entry in std::fs::read_dir(dir).expect("seed directory") {
        let path = entry.expect("seed entry").path();
        let data = std::fs::read(&path).expect("seed file");
        run(&data);
        n += 1;
    }
    n
}
