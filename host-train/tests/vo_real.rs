//! The VO on the real data in `../shared/data` (each test skips with a
//! message when it is absent), default configuration unless stated:
//! - KITTI 07 slice (160 frames, 1226x370, ~90 m with two sharp turns), both
//!   initialisations: the whole slice is tracked without a reset and the
//!   Sim3 ATE stays far below the accuracy bound of 2 % of the distance
//!   (1.8 m); measured 0.36 m (ground-truth init) and 0.68 m (own init).
//!   DSO on the same slice: 0.42 m.
//! - EuRoC micro-sequence V1_01_easy_first95 (camera almost static, ~3 mm
//!   of motion): with the defaults it never initialises (too little
//!   parallax, like DSO) and never fails; with the static-camera setting it
//!   initialises late and then tracks without failure or drift.
//!
//! See `docs/vo.md`.
use std::path::{Path, PathBuf};

use host_train::dataset::Sequence;
use host_train::eval::{evaluate, EvalConfig};
use host_train::runner::{run_vo, BuiltinPolicy};
use vo_core::{Config, InitMode};

/// `../shared/data/rel`, or `None` (with the skip message) when absent.
fn shared(rel: &str) -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data")
        .join(rel);
    if !root.exists() {
        eprintln!("skipping: ../shared/data not found");
        return None;
    }
    Some(root)
}

fn open(rel: &str) -> Option<Sequence> {
    Some(Sequence::open(&shared(rel)?, None).unwrap())
}

/// What a run gives: tracked frames, resets, ATE (m; NaN without poses)
/// and the ground-truth path length over the tracked frames (m).
struct Outcome {
    tracked: usize,
    resets: usize,
    ate: f64,
    path: f64,
}

fn run(seq: &Sequence, cfg: Config, label: &str) -> Outcome {
    let out = run_vo(seq, cfg, &mut BuiltinPolicy::Heuristic, None, false).unwrap();
    let (ate, path) = if out.trajectory.len() >= 3 {
        let r = evaluate(
            &seq.ground_truth_trajectory(),
            &out.trajectory,
            &EvalConfig::default(),
        )
        .unwrap();
        (r.ate.rmse, r.path_length)
    } else {
        (f64::NAN, 0.0)
    };
    eprintln!(
        "{label}: tracked {}/{}, resets {}, keyframes {}, ATE {ate:.4} m over {path:.2} m",
        out.trajectory.len(),
        seq.len(),
        out.resets,
        out.keyframes
    );
    Outcome {
        tracked: out.trajectory.len(),
        resets: out.resets,
        ate,
        path,
    }
}

fn with_init(init: InitMode) -> Config {
    Config {
        init,
        ..Config::default()
    }
}

#[test]
fn kitti07_completes_with_ground_truth_init() {
    let Some(seq) = open("kitti/sequences/07") else {
        return;
    };
    let o = run(&seq, with_init(InitMode::GroundTruth), "KITTI 07, GT init");
    assert_eq!(o.resets, 0);
    // a few frames go to initialisation
    assert!(o.tracked >= 150, "tracked {}", o.tracked);
    assert!(o.ate < 0.02 * o.path, "ATE {} over {} m", o.ate, o.path);
    assert!(o.ate < 0.6, "ATE {}: regressed from 0.36 m", o.ate);
}

#[test]
fn kitti07_completes_with_own_init() {
    let Some(seq) = open("kitti/sequences/07") else {
        return;
    };
    let o = run(&seq, with_init(InitMode::TwoView), "KITTI 07, own init");
    assert_eq!(o.resets, 0);
    assert!(o.tracked >= 145, "tracked {}", o.tracked);
    assert!(o.ate < 0.02 * o.path, "ATE {} over {} m", o.ate, o.path);
}

#[test]
fn euroc_static_micro_sequence_no_failure_no_drift() {
    let Some(seq) = open("euroc/V1_01_easy_first95") else {
        return;
    };
    let o = run(&seq, Config::default(), "EuRoC static, defaults");
    assert_eq!(o.resets, 0);
    // static-camera setting: initialise on 1 px of median disparity and
    // keep trying for the whole clip
    let mut cfg = Config::default();
    cfg.set("init_min_disparity_px", 1.0).unwrap();
    cfg.set("init_max_frames", 200.0).unwrap();
    let o = run(&seq, cfg, "EuRoC static, static-camera setting");
    assert_eq!(o.resets, 0);
    assert!(o.tracked >= 10, "tracked {}", o.tracked);
    assert!(o.ate < 0.05, "drift {} m", o.ate);
}

/// Ground-truth initialisation on forward driving at 10 Hz: the kitti-motion
/// sequences whose first frames move fastest (KITTI 01 on the highway,
/// KITTI 08) rendered along their real paths. Zero image flow loses almost
/// every first-frame track there, so the tracks are looked for along their
/// epipolar lines (the motion is known, the depth is not); without that
/// they started tracking at frames 29 and 99.
/// The first frame a run tracked.
fn first_tracking(out: &host_train::runner::RunOutput) -> Option<usize> {
    out.rows
        .iter()
        .position(|r| r.stage == vo_core::Stage::Tracking)
}

/// First tracking frame of kitti-motion sequences `names` (their first
/// `frames` frames, the whole street world) with `init`.
fn first_tracking_frames(names: &[&str], init: InitMode, frames: usize) -> Vec<Option<usize>> {
    use host_train::synth::suites::Suite;
    use host_train::synth::SynthSequence;
    let Some(data) = shared("") else {
        return Vec::new();
    };
    let mut firsts = Vec::new();
    for (name, spec) in Suite::KittiMotion.specs(&data).unwrap() {
        if !names.contains(&name.as_str()) {
            continue;
        }
        let seq = SynthSequence::new(spec).unwrap();
        let cfg = Config {
            init,
            ..Config::default()
        };
        let out = run_vo(
            &seq,
            cfg,
            &mut BuiltinPolicy::Heuristic,
            Some(frames),
            false,
        )
        .unwrap();
        let first = first_tracking(&out);
        eprintln!("{name}, {init:?}: first tracking frame {first:?}");
        firsts.push(first);
    }
    firsts
}

#[test]
fn ground_truth_initialisation_under_fast_forward_driving_tracks_by_frame_five() {
    // kitti-01 (highway) and kitti-08 started at frames 29 and 99 before the
    // epipolar search for the first-frame tracks
    for first in first_tracking_frames(&["kitti-01", "kitti-08"], InitMode::GroundTruth, 8) {
        assert!(
            first.is_some_and(|f| f <= 5),
            "first tracking frame {first:?}"
        );
    }
}

#[test]
fn own_initialisation_under_fast_forward_driving_tracks_by_frame_ten() {
    // with the 60 px fit gate kitti-00 started at frame 127 and kitti-05 at
    // 103; before the forward-translation search, the ambiguity test on
    // wide points and the last try before a restart, kitti-01 / 02 / 07 / 10
    // started at 31 / 18 / 43 / 31
    let names = [
        "kitti-00", "kitti-01", "kitti-02", "kitti-05", "kitti-07", "kitti-10",
    ];
    for first in first_tracking_frames(&names, InitMode::TwoView, 12) {
        assert!(
            first.is_some_and(|f| f <= 10),
            "first tracking frame {first:?}"
        );
    }
}

#[test]
fn kitti07_at_320x240_tracks_with_the_defaults_sized_for_the_frames() {
    // the firmware's 320x240 frames of the real KITTI 07 slice (squeezed
    // from 1226x370, as `rlvo record --resize 320 240` makes them)
    let Some(seq) = open("kitti/sequences/07") else {
        return;
    };
    let seq = seq.resized(320, 240).unwrap();
    let run = |cfg: Config| run_vo(&seq, cfg, &mut BuiltinPolicy::Heuristic, None, false).unwrap();
    // the unsized defaults ask for 60 initialisation tracks of a grid of 88
    // cells: no initialisation at all
    assert_eq!(first_tracking(&run(Config::default())), None);
    let out = run(Config::for_image(320, 240));
    let first = first_tracking(&out);
    let before = out.trajectory_before_failure().unwrap();
    let r = evaluate(
        &seq.ground_truth_trajectory(),
        &before,
        &EvalConfig::default(),
    )
    .unwrap();
    eprintln!(
        "KITTI 07 at 320x240, sized defaults: first tracking frame {first:?}, {} poses \
         before the first failure ({:?}), ATE {:.3} m over {:.1} m",
        before.len(),
        out.first_failure(),
        r.ate.rmse,
        r.path_length
    );
    assert!(
        first.is_some_and(|f| f <= 10),
        "first tracking frame {first:?}"
    );
    assert!(
        before.len() >= 80,
        "{} poses before the first failure",
        before.len()
    );
    assert!(r.ate.rmse < 0.02 * r.path_length, "ATE {} m", r.ate.rmse);
}
