//! Evaluator tests: numpy/evo semantics on hand cases, known answers on
//! synthetic trajectories, and agreement with evo on KITTI 07.

use vo_core::{Se3, Sim3, So3, Vec3};

use super::*;
use crate::perturb::{perturbed_copy, Perturbation};
use crate::testutil::{shared_data, TempDir};

fn traj(stamps: &[f64]) -> Trajectory {
    Trajectory {
        stamps: stamps.to_vec(),
        poses: stamps
            .iter()
            .map(|&t| Se3::new(So3::identity(), Vec3::new(t, 0.0, 0.0)))
            .collect(),
    }
}

#[test]
fn stats_follow_numpy() {
    let s = Stats::of(&[4.0, 1.0, 3.0, 2.0]).unwrap();
    assert_eq!(
        (s.median, s.mean, s.min, s.max, s.count),
        (2.5, 2.5, 1.0, 4.0, 4)
    );
    assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
    assert!((s.rmse - 7.5f64.sqrt()).abs() < 1e-15);
    assert_eq!(s.sse, 30.0);
    assert_eq!(Stats::of(&[3.0, 1.0, 2.0]).unwrap().median, 2.0);
    assert!(Stats::of(&[]).is_none());
}

#[test]
fn association_matches_evo_nearest_time() {
    let gt = traj(&[0.0, 0.1, 0.2, 0.3, 0.4, 0.5]);
    // 0.105 is 5 ms from 0.1; 0.25 is 50 ms from both; 0.395 is closer to 0.4;
    // 0.52 is 20 ms past the end
    let est = traj(&[0.105, 0.25, 0.395, 0.52]);
    let a = associate(&gt, &est, 0.01);
    assert_eq!(a.reference, vec![1, 4]);
    assert_eq!(a.estimate, vec![0, 2]);
    // tie: evo prefers the earlier stamp (diff_lb <= diff_ub)
    let tie = traj(&[0.15]);
    let a = associate(&gt, &tie, 0.05 + 1e-12);
    assert_eq!((a.reference[0], a.estimate[0]), (1, 0));
    // the estimate longer than the reference: iterate the reference instead
    let dense = traj(&(0..60).map(|i| i as f64 * 0.01).collect::<Vec<_>>());
    let a = associate(&gt, &dense, 0.001);
    assert_eq!(a.reference, vec![0, 1, 2, 3, 4, 5]);
    assert_eq!(a.estimate, vec![0, 10, 20, 30, 40, 50]);
    assert!(associate(&gt, &traj(&[9.0]), 0.01).is_empty());
    // unsorted stamps (built by hand, bypassing the readers): evo's linear search
    let unsorted = traj(&[0.3, 0.1, 0.2, 0.0, 0.5, 0.4, 0.6]);
    let a = associate(&unsorted, &traj(&[0.101, 0.399]), 0.01);
    assert_eq!(a.reference, vec![1, 5]);
    assert_eq!(a.estimate, vec![0, 1]);
}

fn wavy(n: usize) -> Trajectory {
    let mut t = Trajectory::default();
    for i in 0..n {
        let a = i as f64 * 0.1;
        t.stamps.push(a);
        t.poses.push(Se3::new(
            So3::exp(&Vec3::new(0.05 * a.sin(), 0.3 * a, 0.02 * a)),
            Vec3::new(3.0 * a.cos(), 0.2 * a, 2.0 * a.sin() + a),
        ));
    }
    t
}

#[test]
fn sim3_alignment_recovers_a_similarity_exactly() {
    let gt = wavy(50);
    let s = Sim3::new(
        0.37,
        So3::exp(&Vec3::new(0.3, -1.0, 0.2)),
        Vec3::new(5.0, -2.0, 1.0),
    );
    let est = Trajectory {
        stamps: gt.stamps.clone(),
        poses: gt.poses.iter().map(|p| s.transform_pose(p)).collect(),
    };
    let r = evaluate(&gt, &est, &EvalConfig::default()).unwrap();
    assert!(r.ate.max < 1e-9, "{}", r.ate.max);
    assert!(r.ate_rotation_deg.max < 1e-6);
    assert!(r.rpe_translation.unwrap().max < 1e-9);
    assert!((r.alignment.scale - 1.0 / 0.37).abs() < 1e-9);
    assert_eq!(r.completion, 1.0);
    // without scale the error stays
    let cfg = EvalConfig {
        alignment: Alignment::Se3,
        ..EvalConfig::default()
    };
    let r = evaluate(&gt, &est, &cfg).unwrap();
    assert!(r.ate.rmse > 0.1 && r.alignment.scale == 1.0);
}

#[test]
fn drift_of_a_uniformly_scaled_line_is_the_scale_error() {
    // 300 m straight, 1 m per frame; the estimate runs 2 % long
    let mut gt = Trajectory::default();
    let mut est = Trajectory::default();
    for i in 0..301 {
        gt.stamps.push(i as f64);
        est.stamps.push(i as f64);
        gt.poses
            .push(Se3::new(So3::identity(), Vec3::new(0.0, 0.0, i as f64)));
        est.poses.push(Se3::new(
            So3::identity(),
            Vec3::new(0.0, 0.0, 1.02 * i as f64),
        ));
    }
    let cfg = EvalConfig {
        alignment: Alignment::None,
        drift_lengths: DriftLengths::Fixed(vec![50.0, 100.0]),
        ..EvalConfig::default()
    };
    let d = evaluate(&gt, &est, &cfg).unwrap().drift.unwrap();
    // segments end at the first frame beyond the length: 51 and 101 m
    let expect50 = 2.0 * 51.0 / 50.0;
    let expect100 = 2.0 * 101.0 / 100.0;
    assert_eq!(d.per_length[0].0, 50.0);
    assert!(
        (d.per_length[0].2 - expect50).abs() < 1e-9,
        "{:?}",
        d.per_length
    );
    assert!((d.per_length[1].2 - expect100).abs() < 1e-9);
    // starts every 10 frames while a segment fits: 0..=240 and 0..=190
    assert_eq!((d.per_length[0].1, d.per_length[1].1), (25, 20));
    assert!(d.rotation_deg_per_100m.abs() < 1e-12);
    // auto lengths: KITTI ones that fit, else 8 round fractions of the path
    assert_eq!(auto_lengths(300.0), vec![100.0, 200.0]);
    assert_eq!(
        auto_lengths(92.0),
        vec![5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0]
    );
    assert_eq!(auto_lengths(0.02)[0], 0.002);
    assert!(auto_lengths(0.0).is_empty());
}

#[test]
fn bad_evaluation_input_is_a_typed_error() {
    let gt = wavy(10);
    let far = Trajectory {
        stamps: gt.stamps.iter().map(|t| t + 100.0).collect(),
        poses: gt.poses.clone(),
    };
    assert!(matches!(
        evaluate(&gt, &far, &EvalConfig::default()),
        Err(Error::TooFewAssociations { found: 0, .. })
    ));
    let cfg = EvalConfig {
        rpe_delta: 0,
        ..EvalConfig::default()
    };
    assert!(matches!(
        evaluate(&gt, &gt, &cfg),
        Err(Error::InvalidArgument(_))
    ));
    let cfg = EvalConfig {
        max_diff: f64::NAN,
        ..EvalConfig::default()
    };
    assert!(evaluate(&gt, &gt, &cfg).is_err());
    // all estimated positions equal: Umeyama is degenerate, not a panic
    let still = Trajectory {
        stamps: gt.stamps.clone(),
        poses: vec![Se3::identity(); 10],
    };
    assert!(matches!(
        evaluate(&gt, &still, &EvalConfig::default()),
        Err(Error::DegenerateAlignment(_))
    ));
    assert!("sim4".parse::<Alignment>().is_err());
}

#[test]
fn kitti_lengths_on_the_full_kitti_00_ground_truth() {
    let Some(data) = shared_data() else { return };
    let root = data.join("trajectories/kitti");
    let gt =
        Trajectory::read_kitti(root.join("poses/00.txt"), Some(root.join("times/00.txt"))).unwrap();
    let p = Perturbation {
        frame: Sim3::identity(),
        step_drift: Vec3::zeros(),
        step_translation_sigma: 0.0,
        step_rotation_sigma: 0.0,
        position_jitter: 0.0,
        stamp_jitter: 0.0,
        drop_every: 0,
        ..Perturbation::default()
    };
    let est = perturbed_copy(&gt, &p, 1);
    let cfg = EvalConfig {
        alignment: Alignment::None,
        ..EvalConfig::default()
    };
    let r = evaluate(&gt, &est, &cfg).unwrap();
    let d = r.drift.unwrap();
    assert_eq!(d.lengths, KITTI_LENGTHS.to_vec());
    assert!(r.path_length > 3000.0, "{}", r.path_length);
    // every step 3 % too long and nothing else: the relative translation of
    // each segment is 1.03 times the true one, so its error is 3 % of the
    // chord (not of the path length); recompute that with a plain search
    let dist = gt.distances();
    let (mut sum, mut n) = (0.0, 0);
    for first in (0..gt.len()).step_by(KITTI_STEP) {
        for len in KITTI_LENGTHS {
            if let Some(last) = (first..gt.len()).find(|&i| dist[i] > dist[first] + len) {
                let chord = (gt.poses[last].translation - gt.poses[first].translation).norm();
                sum += 0.03 * chord / len;
                n += 1;
            }
        }
    }
    assert_eq!(d.segments, n);
    let expect = 100.0 * sum / n as f64;
    assert!(
        (d.translation_percent - expect).abs() < 1e-9 * expect,
        "{} vs {expect}",
        d.translation_percent
    );
    // short segments are nearly straight: close to the full 3 %
    assert!(
        d.per_length[0].2 > 2.5 && d.per_length[0].2 < 3.0,
        "{:?}",
        d.per_length
    );
    assert!(d.rotation_deg_per_100m < 1e-6);
    assert_eq!(d.per_length.len(), 8);
    assert_eq!(r.completion, 1.0);
    let same = evaluate(&gt, &gt, &cfg).unwrap();
    assert!(same.drift.unwrap().translation_percent < 1e-9 && same.ate.max < 1e-9);
}

// ------------------------------------------------------------ evo agreement

/// KITTI 07 ground truth (first 160 poses) stamped with `times.txt`, and its
/// perturbed copy, both after a round trip through TUM files (what evo reads).
fn kitti07_pair(dir: &std::path::Path) -> Option<(Trajectory, Trajectory)> {
    let data = shared_data()?;
    let gt = Trajectory::read_kitti(
        data.join("kitti/poses/07.txt"),
        Some(data.join("kitti/sequences/07/times.txt")),
    )
    .unwrap();
    // the seed and recipe the evo numbers below were computed with
    let est = perturbed_copy(&gt, &Perturbation::default(), 0x5EED_0007);
    gt.write_tum(dir.join("gt.tum")).unwrap();
    est.write_tum(dir.join("est.tum")).unwrap();
    Some((
        Trajectory::read_tum(dir.join("gt.tum")).unwrap(),
        Trajectory::read_tum(dir.join("est.tum")).unwrap(),
    ))
}

/// Writes `gt.tum` and `est.tum` for running evo by hand:
/// `RLVO_EVO_DIR=/tmp/evo cargo test -p host-train --no-default-features --lib write_evo_inputs -- --ignored`
#[test]
#[ignore]
fn write_evo_inputs() {
    let out =
        std::path::PathBuf::from(std::env::var("RLVO_EVO_DIR").unwrap_or("evo_inputs".into()));
    std::fs::create_dir_all(&out).unwrap();
    kitti07_pair(&out).expect("../shared/data needed");
    eprintln!("wrote {}", out.display());
}

fn rel_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * b.abs().max(1e-300)
}

fn check(name: &str, got: &Stats, evo: [f64; 7]) {
    let [rmse, mean, median, std, min, max, sse] = evo;
    for (what, g, e) in [
        ("rmse", got.rmse, rmse),
        ("mean", got.mean, mean),
        ("median", got.median, median),
        ("std", got.std, std),
        ("min", got.min, min),
        ("max", got.max, max),
        ("sse", got.sse, sse),
    ] {
        assert!(
            rel_close(g, e),
            "{name} {what}: ours {g:.17e}, evo {e:.17e}"
        );
    }
}

/// Expected values from evo 1.38.1 (`pip install evo==1.38.1`, Python 3.11,
/// numpy 2.4.6), run on the files [`write_evo_inputs`] writes:
///
/// ```text
/// evo_ape tum gt.tum est.tum -a -s                  --save_results ape_sim3.zip
/// evo_ape tum gt.tum est.tum -a -s -r angle_deg     --save_results aper_sim3.zip
/// evo_ape tum gt.tum est.tum -a                     --save_results ape_se3.zip
/// evo_ape tum gt.tum est.tum -a -r angle_deg        --save_results aper_se3.zip
/// evo_ape tum gt.tum est.tum                        --save_results ape_none.zip
/// evo_ape tum gt.tum est.tum -r angle_deg           --save_results aper_none.zip
/// evo_rpe tum gt.tum est.tum -a -s --delta 1 --delta_unit f             --save_results rpe_sim3.zip
/// evo_rpe tum gt.tum est.tum -a -s --delta 1 --delta_unit f -r angle_deg --save_results rper_sim3.zip
/// evo_rpe tum gt.tum est.tum --delta 1 --delta_unit f                    --save_results rpe_none.zip
/// evo_rpe tum gt.tum est.tum --delta 1 --delta_unit f -r angle_deg       --save_results rper_none.zip
/// evo_rpe tum gt.tum est.tum -a -s --delta 5 --delta_unit f             --save_results rpe5_sim3.zip
/// ```
///
/// (default `--t_max_diff 0.01`; the numbers are `stats.json` in each zip,
/// `[rmse, mean, median, std, min, max, sse]`).
#[test]
fn agrees_with_evo_on_perturbed_kitti07() {
    let dir = TempDir::new("evo_kitti07");
    let Some((gt, est)) = kitti07_pair(dir.path()) else {
        return;
    };
    let run = |alignment, rpe_delta| {
        evaluate(
            &gt,
            &est,
            &EvalConfig {
                alignment,
                rpe_delta,
                ..EvalConfig::default()
            },
        )
        .unwrap()
    };
    let sim3 = run(Alignment::Sim3, 1);
    let se3 = run(Alignment::Se3, 1);
    let none = run(Alignment::None, 1);
    let sim3_d5 = run(Alignment::Sim3, 5);
    assert_eq!(sim3.associated, EVO_ASSOCIATED);
    check("ape sim3", &sim3.ate, EVO_APE_SIM3);
    check("ape rot sim3", &sim3.ate_rotation_deg, EVO_APE_ROT_SIM3);
    check("ape se3", &se3.ate, EVO_APE_SE3);
    check("ape rot se3", &se3.ate_rotation_deg, EVO_APE_ROT_SE3);
    check("ape none", &none.ate, EVO_APE_NONE);
    check("ape rot none", &none.ate_rotation_deg, EVO_APE_ROT_NONE);
    check(
        "rpe sim3",
        sim3.rpe_translation.as_ref().unwrap(),
        EVO_RPE_SIM3,
    );
    check(
        "rpe rot sim3",
        sim3.rpe_rotation_deg.as_ref().unwrap(),
        EVO_RPE_ROT_SIM3,
    );
    check(
        "rpe none",
        none.rpe_translation.as_ref().unwrap(),
        EVO_RPE_NONE,
    );
    check(
        "rpe rot none",
        none.rpe_rotation_deg.as_ref().unwrap(),
        EVO_RPE_ROT_NONE,
    );
    check(
        "rpe d5 sim3",
        sim3_d5.rpe_translation.as_ref().unwrap(),
        EVO_RPE5_SIM3,
    );
    // the perturbation is what it claims: scale 0.5 undone, 3 % too long steps
    assert!(
        (sim3.alignment.scale - 2.0 / 1.03).abs() < 0.1,
        "{}",
        sim3.alignment.scale
    );
    assert!(sim3.completion < 1.0 && sim3.completion > 0.9);
}

/// Pairs evo associated (`Compared 153 absolute pose pairs`).
const EVO_ASSOCIATED: usize = 153;
/// `ape_sim3.zip`.
const EVO_APE_SIM3: [f64; 7] = [
    0.35746688655040737,
    0.32556443883862846,
    0.31038711683001646,
    0.14761561957913108,
    0.06073205844875896,
    0.7736781498585604,
    19.550733971946396,
];
/// `aper_sim3.zip`.
const EVO_APE_ROT_SIM3: [f64; 7] = [
    2.0963647150223665,
    1.9357536913209896,
    2.0762208791288823,
    0.8047376373253405,
    0.40936496648139187,
    3.5744681255961086,
    672.3959878137936,
];
/// `ape_se3.zip`.
const EVO_APE_SE3: [f64; 7] = [
    13.8979087513182,
    12.617989337111672,
    14.44631835794837,
    5.825651272476163,
    0.1492969173271105,
    20.744367272578344,
    29552.235751974957,
];
/// `aper_se3.zip`.
const EVO_APE_ROT_SE3: [f64; 7] = [
    2.0963647150223665,
    1.9357536913209896,
    2.0762208791288823,
    0.8047376373253405,
    0.40936496648139187,
    3.5744681255961086,
    672.3959878137936,
];
/// `ape_none.zip`.
const EVO_APE_NONE: [f64; 7] = [
    42.339972236026014,
    37.14331238829744,
    35.78007978226096,
    20.323572367396523,
    10.635626698414283,
    67.64734382444219,
    274279.00708896044,
];
/// `aper_none.zip`.
const EVO_APE_ROT_NONE: [f64; 7] = [
    45.54991152459758,
    45.506558635748384,
    45.24624151384273,
    1.9868470071602025,
    42.1036272666185,
    48.44204443551864,
    317443.5493044961,
];
/// `rpe_sim3.zip`.
const EVO_RPE_SIM3: [f64; 7] = [
    0.0496469306624625,
    0.04579283574177126,
    0.04187679253775475,
    0.019178996817626196,
    0.012110782189603484,
    0.0973738879831842,
    0.3746522940789106,
];
/// `rper_sim3.zip`.
const EVO_RPE_ROT_SIM3: [f64; 7] = [
    0.19144178465169365,
    0.1748907979644898,
    0.16773053520253856,
    0.07786633224937106,
    0.03338947205302259,
    0.40053406155192106,
    5.570793450415067,
];
/// `rpe_none.zip`.
const EVO_RPE_NONE: [f64; 7] = [
    0.3181061397363443,
    0.29039526270478216,
    0.30805984668045205,
    0.12985417797121168,
    0.03325369253110709,
    0.8173006964627806,
    15.381110452969704,
];
/// `rper_none.zip`.
const EVO_RPE_ROT_NONE: [f64; 7] = [
    0.1914417846516938,
    0.17489079796449,
    0.16773053520253706,
    0.07786633224937112,
    0.03338947205302336,
    0.40053406155192084,
    5.570793450415078,
];
/// `rpe5_sim3.zip`.
const EVO_RPE5_SIM3: [f64; 7] = [
    0.06253448378416886,
    0.05871104435773057,
    0.05986953684298618,
    0.021530790337957236,
    0.022804191463696652,
    0.11260217575117605,
    0.11731684986457433,
];

#[test]
fn degenerate_alignment_is_an_error_not_a_score() {
    // all estimate poses identical (a VO that never moved): Umeyama used to
    // return a scale and an ATE from rounding noise
    let gt = traj(&[0.0, 0.1, 0.2, 0.3, 0.4]);
    let mut est = gt.clone();
    for p in &mut est.poses {
        *p = Se3::new(So3::identity(), Vec3::new(0.3, -1.7, 2.9));
    }
    for alignment in [Alignment::Sim3, Alignment::Se3] {
        let config = EvalConfig {
            alignment,
            ..EvalConfig::default()
        };
        let e = evaluate(&gt, &est, &config).unwrap_err();
        assert!(matches!(e, Error::DegenerateAlignment(_)), "{e:?}");
        assert!(e.to_string().contains("estimated"), "{e}");
    }
    // the same for a ground truth that never moves
    let e = evaluate(&est, &gt, &EvalConfig::default()).unwrap_err();
    assert!(e.to_string().contains("ground-truth"), "{e}");
    // without alignment the comparison is still meaningful
    let config = EvalConfig {
        alignment: Alignment::None,
        ..EvalConfig::default()
    };
    assert!(evaluate(&gt, &est, &config).is_ok());
    // a real (tiny) motion is not degenerate
    let mut small = gt.clone();
    for (i, p) in small.poses.iter_mut().enumerate() {
        p.translation = Vec3::new(1e-4 * i as f64, 0.0, 0.0);
    }
    assert!(evaluate(&gt, &small, &EvalConfig::default()).is_ok());
}
