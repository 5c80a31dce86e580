//! Puts the memory map where cortex-m-rt's `link.x` finds it as `memory.x`:
//! the STM32H743-class map (`memory-h743.x`), or for the folded-f32 image
//! (cargo feature `f32`, too large for that part) all of QEMU mps2-an500's
//! RAM (`memory-mps2.x`). Both include `regions.x`.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let map = if env::var_os("CARGO_FEATURE_F32").is_some() {
        "memory-mps2.x"
    } else {
        "memory-h743.x"
    };
    fs::copy(map, out.join("memory.x")).expect("memory maps are next to build.rs");
    fs::copy("regions.x", out.join("regions.x")).expect("regions.x is next to build.rs");
    println!("cargo:rustc-link-search={}", out.display());
    for f in ["memory-h743.x", "memory-mps2.x", "regions.x", "build.rs"] {
        println!("cargo:rerun-if-changed={f}");
    }
}
