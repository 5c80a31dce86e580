//! The VO on the real EuRoC micro-sequence `../shared/data/euroc/
//! V1_01_easy_first95` (95 frames, camera almost static: ~3 mm of motion).
//! With the default thresholds it never initialises (too little parallax,
//! like DSO); with the static-camera setting below it initialises late and
//! then tracks without failure or drift. See `docs/vo.md`.
use std::path::Path;

use host_train::dataset::Sequence;
use host_train::eval::{evaluate, EvalConfig};
use host_train::runner::{run_vo, BuiltinPolicy};
use vo_core::Config;

#[test]
fn euroc_static_micro_sequence_no_failure_no_drift() {
    let root =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/euroc/V1_01_easy_first95");
    if !root.exists() {
        eprintln!("skipping: ../shared/data not found");
        return;
    }
    let seq = Sequence::open(&root, None).unwrap();
    // defaults: no failure, but no initialisation either
    let out = run_vo(
        &seq,
        Config::default(),
        &mut BuiltinPolicy::Heuristic,
        None,
        false,
    )
    .unwrap();
    assert_eq!(out.resets, 0);
    // static-camera setting: initialise on 1 px of median disparity and
    // keep trying for the whole clip
    let mut cfg = Config::default();
    cfg.set("init_min_disparity_px", 1.0).unwrap();
    cfg.set("init_max_frames", 200.0).unwrap();
    let out = run_vo(&seq, cfg, &mut BuiltinPolicy::Heuristic, None, false).unwrap();
    assert_eq!(out.resets, 0);
    assert!(
        out.trajectory.len() >= 10,
        "tracked {}",
        out.trajectory.len()
    );
    let report = evaluate(
        &seq.ground_truth_trajectory(),
        &out.trajectory,
        &EvalConfig::default(),
    )
    .unwrap();
    eprintln!(
        "EuRoC static: tracked {}/{}, ATE {:.5} m",
        out.trajectory.len(),
        seq.len(),
        report.ate.rmse
    );
    assert!(report.ate.rmse < 0.05, "drift {} m", report.ate.rmse);
}
