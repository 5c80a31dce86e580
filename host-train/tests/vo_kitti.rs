//! The VO on the real KITTI 07 slice (`../shared/data/kitti`, 160 frames,
//! 1226x370, ~90 m with two sharp turns), both initialisations, default
//! configuration: the whole slice is tracked without a reset and the Sim3
//! ATE stays far below the bound of 2 % of the distance (1.8 m);
//! measured 0.36 m (ground-truth init) and 0.68 m (own init), see
//! `docs/vo.md`. DSO on the same slice: 0.42 m.
use std::path::Path;

use host_train::dataset::Sequence;
use host_train::eval::{evaluate, EvalConfig};
use host_train::runner::{run_vo, BuiltinPolicy};
use vo_core::{Config, InitMode};

fn kitti07() -> Option<Sequence> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/kitti/sequences/07");
    if !root.exists() {
        eprintln!("skipping: ../shared/data not found");
        return None;
    }
    Some(Sequence::open(&root, None).unwrap())
}

fn run(seq: &Sequence, init: InitMode) -> (usize, usize, f64, f64) {
    let cfg = Config {
        init,
        ..Config::default()
    };
    let out = run_vo(seq, cfg, &mut BuiltinPolicy::Heuristic, None, false).unwrap();
    let report = evaluate(
        &seq.ground_truth_trajectory(),
        &out.trajectory,
        &EvalConfig::default(),
    )
    .unwrap();
    eprintln!(
        "KITTI 07 {init:?}: tracked {}/{}, resets {}, keyframes {}, ATE {:.3} m over {:.1} m",
        out.trajectory.len(),
        seq.len(),
        out.resets,
        out.keyframes,
        report.ate.rmse,
        report.path_length
    );
    (
        out.trajectory.len(),
        out.resets,
        report.ate.rmse,
        report.path_length,
    )
}

#[test]
fn kitti07_completes_with_ground_truth_init() {
    let Some(seq) = kitti07() else { return };
    let (tracked, resets, ate, path) = run(&seq, InitMode::GroundTruth);
    assert_eq!(resets, 0);
    // a few frames go to initialisation
    assert!(tracked >= 150, "tracked {tracked}");
    assert!(ate < 0.02 * path, "ATE {ate} over {path} m");
    assert!(ate < 0.6, "ATE {ate}: regressed from 0.36 m");
}

#[test]
fn kitti07_completes_with_own_init() {
    let Some(seq) = kitti07() else { return };
    let (tracked, resets, ate, path) = run(&seq, InitMode::TwoView);
    assert_eq!(resets, 0);
    assert!(tracked >= 145, "tracked {tracked}");
    assert!(ate < 0.02 * path, "ATE {ate} over {path} m");
}
