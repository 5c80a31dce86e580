//! The Cortex-M7 image against its STM32H743-class budget: instruction
//! counting under QEMU `-icount` is exact and deterministic, the report
//! lines carry the counts, and inputs that do not fit the image's memory
//! end with a typed error, never a hang (skipped without QEMU or the image,
//! unless `RLVO_REQUIRE_QEMU=1`).

mod common;

use std::time::Duration;

/// Value of `key=` in a report line.
fn field(line: &str, key: &str) -> Option<u64> {
    line.split_whitespace()
        .find_map(|w| w.strip_prefix(key))
        .and_then(|v| v.parse().ok())
}

#[test]
fn instruction_counts_are_exact_and_deterministic() {
    let Some(elf) = common::firmware_elf() else {
        return;
    };
    let dir = common::scratch("firmware_budget_counts");
    let (rp, bp) = (dir.join("seq.replay"), dir.join("int8.postcard"));
    std::fs::write(&rp, common::synthetic_replay(320, 240, 12)).unwrap();
    std::fs::write(&bp, common::shipped_blob("int8")).unwrap();
    let runs: Vec<_> = (0..2)
        .map(|_| common::run_qemu(&elf, &[&rp, &bp], Duration::from_secs(300)))
        .collect();
    for run in &runs {
        assert_eq!(run.code, 0, "firmware failed:\n{}", run.stdout);
    }
    let out = &runs[0].stdout;
    println!("{out}");
    // the method's self-check: a loop of 2,000,000 instructions counted
    // through SysTick gives 2,000,000 (to one 40-instruction tick)
    let clock = out.lines().find(|l| l.starts_with("clock:")).unwrap();
    let counted: u64 = clock
        .rsplit("counted ")
        .next()
        .and_then(|v| v.trim_end_matches(')').parse().ok())
        .unwrap();
    assert!(counted.abs_diff(2_000_000) <= 40, "{clock}");
    // every frame line carries the count, the stages add up, the tracking
    // frames cost something, and a second run counts the same
    let frames: Vec<&str> = out.lines().filter(|l| l.starts_with("frame ")).collect();
    assert_eq!(frames.len(), 12);
    for l in &frames {
        let total = field(l, "insn=").unwrap();
        let track = field(l, "track_insn=").unwrap();
        let decide = field(l, "decide_insn=").unwrap();
        let forward = field(l, "forward_insn=").unwrap();
        let finish = field(l, "finish_insn=").unwrap();
        assert_eq!(total, track + decide + finish, "{l}");
        assert!(forward <= decide, "{l}");
        assert!(track > 100_000, "{l}");
        if l.contains("decision=agent") {
            assert!(forward > 10_000, "{l}");
        } else {
            assert_eq!(forward, 0, "{l}");
        }
    }
    let again: Vec<&str> = runs[1]
        .stdout
        .lines()
        .filter(|l| l.starts_with("frame ") || l.starts_with("totals:"))
        .collect();
    let first: Vec<&str> = out
        .lines()
        .filter(|l| l.starts_with("frame ") || l.starts_with("totals:"))
        .collect();
    assert_eq!(first, again, "instruction counts differ between two runs");
}

#[test]
fn a_blob_larger_than_the_model_partition_is_a_typed_error() {
    let Some(elf) = common::firmware_elf() else {
        return;
    };
    let dir = common::scratch("firmware_budget_blob");
    let rp = dir.join("seq.replay");
    std::fs::write(&rp, common::synthetic_replay(320, 240, 2)).unwrap();
    // flash bank 2 (the model partition) is 1 MiB: one byte more, with a
    // valid int8 blob in front so only the size is wrong
    let mut big = common::shipped_blob("int8");
    big.resize((1 << 20) + 1, 0xA5);
    let bp = dir.join("big.blob");
    std::fs::write(&bp, &big).unwrap();
    let run = common::run_qemu(&elf, &[&rp, &bp], Duration::from_secs(120));
    assert_eq!(run.code, 1, "{}", run.stdout);
    assert_eq!(
        run.error_line(),
        Some(
            format!(
                "{:?}",
                firmware_sim::Error::BlobTooLarge {
                    needed: (1 << 20) + 1,
                    capacity: 1 << 20
                }
            )
            .as_str()
        )
    );
    // larger than any int8 blob but inside the partition: refused as well
    let mut long = common::shipped_blob("int8");
    long.resize(agent_core::int8::INT8_BLOB_MAX_LEN + 1, 0);
    std::fs::write(&bp, &long).unwrap();
    let run = common::run_qemu(&elf, &[&rp, &bp], Duration::from_secs(120));
    assert_eq!(run.code, 1, "{}", run.stdout);
    assert!(
        run.error_line()
            .is_some_and(|l| l.starts_with("BlobTooLarge")),
        "{}",
        run.stdout
    );
}
