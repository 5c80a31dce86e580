//! Shared by the tests that drive the `rlvo` binary: a fresh temporary
//! directory and a runner that captures the exit status and both streams.
//! (A directory module, so cargo does not build it as a test of its own.)

#![allow(dead_code)] // each test binary uses its own subset

use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh, empty temporary directory for one test (`tag`) of this process.
pub fn temp(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("rlvo_test_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

/// Run `rlvo`: (success, stdout, stderr).
pub fn rlvo(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rlvo"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `p` as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}
