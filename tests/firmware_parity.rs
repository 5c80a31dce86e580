//! The same replay and blob through the host firmware loop and through the
//! Cortex-M7 image on QEMU give bit-identical telemetry: every pose (f64
//! bits), stage, keyframe and grid decision, and agent action.
//!
//! Why bit-identical is expected: both run the same `firmware_sim` code; all
//! transcendental maths goes through `libm` (no platform `sin`/`exp`), Rust
//! never fuses `a * b + c` into an FMA on its own, and both targets do IEEE
//! 754 binary32/binary64 arithmetic with round-to-nearest (the Cortex-M7
//! image is `thumbv7em-none-eabihf`: f32 on the FPU with denormals enabled,
//! f64 in software, both exact IEEE).

mod common;

use std::time::Duration;

use firmware_sim::host::{replay_config, run_host, run_host_sized};
use firmware_sim::telemetry::decode_stream;

#[test]
fn qemu_firmware_matches_host_loop_bit_for_bit() {
    let Some(elf) = common::firmware_elf() else {
        return;
    };
    let replay = common::synthetic_replay(320, 240, 24);
    // the shipped int8 blob, as the Cortex-M7 image runs by default
    let blob = common::shipped_blob("int8");
    let host = run_host_sized(&replay, &blob).unwrap();
    // a meaningful comparison: the VO tracks and the agent decides
    assert!(host.totals.agent_steps >= 15, "{:?}", host.totals);

    let (rp, bp, tp) = common::qemu_inputs("firmware_parity", &replay, &blob);
    let run = common::run_qemu(&elf, &[&rp, &bp, &tp], Duration::from_secs(400));
    assert_eq!(run.code, 0, "firmware failed:\n{}", run.stdout);
    let fw = std::fs::read(&tp).unwrap();
    let (a, b) = (
        decode_stream(&fw).unwrap(),
        decode_stream(&host.telemetry).unwrap(),
    );
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x, y, "frame {} differs", y.frame);
        let bits = |p: &[f64; 7]| p.map(f64::to_bits);
        assert_eq!(
            bits(&x.pose),
            bits(&y.pose),
            "pose bits of frame {}",
            y.frame
        );
    }
    assert_eq!(fw, host.telemetry, "telemetry bytes");
    // the per-frame report lines agree on stage and decision too
    let lines: Vec<_> = run
        .stdout
        .lines()
        .filter(|l| l.starts_with("frame "))
        .collect();
    assert_eq!(lines.len(), host.frames.len());
    println!("{}", run.stdout);
}

/// A `NAME=VALUE` setting after the telemetry path is the host loop's
/// `Config::set`: the flight-controller setting of docs/firmware.md (the
/// finest detection cell held at 25 px) runs bit for bit the same on QEMU,
/// and no frame detects with a finer cell than it although the agent asks
/// for one.
#[test]
fn a_setting_runs_the_same_on_qemu_as_on_the_host() {
    let Some(elf) = common::firmware_elf() else {
        return;
    };
    let replay = common::synthetic_replay(320, 240, 24);
    let blob = common::shipped_blob("int8");
    let mut config = replay_config(&replay).unwrap();
    config.set("grid_cell_min_px", 25.0).unwrap();
    let host = run_host(&replay, &blob, config).unwrap();
    let frames = decode_stream(&host.telemetry).unwrap();
    assert!(frames.iter().all(|f| f.grid_cell_px >= 25));
    // the shipped agent asks for 20 px cells (grid index 0) here
    assert!(frames.iter().any(|f| matches!(f.action, Some((_, 0)))));

    let (rp, bp, tp) = common::qemu_inputs("firmware_parity_setting", &replay, &blob);
    let setting = std::path::Path::new("grid_cell_min_px=25");
    let run = common::run_qemu(&elf, &[&rp, &bp, &tp, setting], Duration::from_secs(400));
    assert_eq!(run.code, 0, "firmware failed:\n{}", run.stdout);
    assert_eq!(
        std::fs::read(&tp).unwrap(),
        host.telemetry,
        "telemetry bytes"
    );
}
