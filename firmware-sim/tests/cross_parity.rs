//! Cross-architecture parity of the host firmware loop: the same replay and
//! blob give the same telemetry bytes on every target this test runs on
//! (x86_64 natively, aarch64 under `qemu-aarch64` user mode in `.ci/run`).
//!
//! Each run writes its replay and telemetry streams to
//! `PARITY_DIR/<target arch>/` (`PARITY_DIR` is `RLVO_PARITY_DIR` or a
//! folder under cargo's target directory); with `RLVO_PARITY_EXPECT=ARCH`
//! it compares them byte for byte with those ARCH wrote there, and a
//! missing reference is a failure. `.ci/run` runs it on x86_64, then the
//! aarch64 build under `qemu-aarch64` with `RLVO_PARITY_EXPECT=x86_64`. Extra replays (for
//! example KITTI 07 recorded at 320x240) join the comparison through
//! `RLVO_PARITY_REPLAYS=FILE[:FILE...]`.
//!
//! Why byte identity is expected: both targets do IEEE 754 binary32 and
//! binary64 arithmetic with round-to-nearest, Rust never contracts
//! `a * b + c` into a fused multiply-add on its own (aarch64 has FMA
//! instructions, but only `mul_add` emits them), the maths functions are
//! `libm`'s on every target, and nothing in the loop depends on pointer
//! width or endianness (postcard encodes little-endian varints).

use std::path::{Path, PathBuf};

use firmware_sim::host::{run_host_sized, synthetic_wall_replay};

/// The shipped blob of `kind` ("int8" or "f32").
fn shipped_blob(kind: &str) -> Vec<u8> {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../models/agent_vo_{kind}.postcard"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn parity_dir() -> PathBuf {
    std::env::var_os("RLVO_PARITY_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_TARGET_TMPDIR")).join("cross_parity"))
}

#[test]
fn telemetry_is_byte_identical_across_architectures() {
    let mut replays = vec![(
        "wall24".to_string(),
        synthetic_wall_replay(320, 240, 24).unwrap(),
    )];
    if let Some(list) = std::env::var_os("RLVO_PARITY_REPLAYS") {
        for p in std::env::split_paths(&list) {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            replays.push((name, bytes));
        }
    }
    // name -> bytes of everything this run produced
    let mut outputs: Vec<(String, Vec<u8>)> = Vec::new();
    for (name, replay) in &replays {
        outputs.push((format!("{name}.replay"), replay.clone()));
        for kind in ["int8", "f32"] {
            let run = run_host_sized(replay, &shipped_blob(kind))
                .unwrap_or_else(|e| panic!("{name} with the {kind} blob: {e}"));
            println!("{name} {kind}: {:?}", run.totals);
            outputs.push((format!("{name}.{kind}.telemetry"), run.telemetry));
        }
    }
    // a meaningful comparison: the synthetic replay tracks and the agent decides
    let wall = run_host_sized(&replays[0].1, &shipped_blob("int8")).unwrap();
    assert!(wall.totals.agent_steps >= 15, "{:?}", wall.totals);

    let arch = std::env::consts::ARCH;
    let root = parity_dir();
    let mine = root.join(arch);
    std::fs::create_dir_all(&mine).unwrap();
    for (name, bytes) in &outputs {
        std::fs::write(mine.join(name), bytes).unwrap();
    }
    // compare with the reference architecture's outputs, when one is named
    let Ok(other) = std::env::var("RLVO_PARITY_EXPECT") else {
        println!(
            "wrote {} files to {} (set RLVO_PARITY_EXPECT=ARCH to compare)",
            outputs.len(),
            mine.display()
        );
        return;
    };
    assert_ne!(other, arch, "RLVO_PARITY_EXPECT names this architecture");
    for (name, bytes) in &outputs {
        let theirs = root.join(&other).join(name);
        let reference = std::fs::read(&theirs).unwrap_or_else(|e| {
            panic!("{}: {e} (run this test on {other} first)", theirs.display())
        });
        assert!(
            reference == *bytes,
            "{name}: {arch} differs from {other} ({} vs {} bytes)",
            bytes.len(),
            reference.len()
        );
    }
    println!("{arch} = {other}: {} files byte-identical", outputs.len());
}
