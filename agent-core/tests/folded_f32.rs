//! The folded fast path against the unfolded reference.

mod common;

use agent_core::observation::Observation;
use agent_core::synthetic::{random_observation, tracking_observation};
use agent_core::{forward_f32_logits, FoldedF32, Pcg32, Scratch};
use common::*;

#[test]
fn folded_matches_reference_to_1e5() {
    big_stack(|| {
        for seed in [31u64, 32] {
            let m = model(seed);
            let mut fm = Box::new(FoldedF32::zeroed());
            fm.fold_from(&m);
            let mut scratch = Box::new(Scratch::<180>::new());
            let mut rng = Pcg32::with_stream(seed, 9);
            let mut worst = 0.0f32;
            for i in 0..1000 {
                let obs: Observation = match i {
                    0 => tracking_observation(&mut rng, 0),
                    1 => tracking_observation(&mut rng, 1),
                    2 => tracking_observation(&mut rng, 180),
                    _ => random_observation(&mut rng),
                };
                let a = forward_f32_logits(&m, &obs);
                let b = fm.logits(&obs, &mut scratch);
                for (x, y) in a.iter().zip(b) {
                    worst = worst.max((x - y).abs());
                }
            }
            println!("seed {seed}: max |folded - reference| = {worst:e}");
            assert!(worst < 1e-5, "{worst}");
        }
    });
}

#[test]
fn folded_zero_keypoints_use_plain_bias() {
    big_stack(|| {
        let m = model(33);
        let mut fm = Box::new(FoldedF32::zeroed());
        fm.fold_from(&m);
        let mut scratch = Box::new(Scratch::<180>::new());
        let mut rng = Pcg32::with_stream(33, 0);
        let obs: Observation = tracking_observation(&mut rng, 0);
        let a = forward_f32_logits(&m, &obs);
        let b = fm.logits(&obs, &mut scratch);
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-6);
        }
        assert_ne!(fm.b1, fm.b1_kp);
    });
}

#[test]
fn scratch_is_small() {
    println!("Scratch<180> = {} bytes", Scratch::<180>::BYTES);
    // per keypoint y (4 f32) and the 16 scores (16 f32)
    assert_eq!(
        Scratch::<180>::BYTES,
        180 * (16 + 64) + (88 + 256 + 256) * 6
    );
}

/// Rank-deficient encoder weights (a zero column, a column parallel to
/// another, a bias in the column space) and extreme inputs still fold.
#[test]
fn folded_handles_degenerate_encoders() {
    big_stack(|| {
        let mut m = model(34);
        for r in 0..64 {
            m.enc_w[r][1] = 0.0;
            m.enc_w[r][2] = 2.0 * m.enc_w[r][0];
            m.enc_b[r] = -0.5 * m.enc_w[r][0];
        }
        let mut fm = Box::new(FoldedF32::zeroed());
        fm.fold_from(&m);
        assert!(fm.kp.c_perp2 >= 0.0);
        let mut scratch = Box::new(Scratch::<180>::new());
        let mut rng = Pcg32::with_stream(34, 1);
        let mut worst = 0.0f32;
        for i in 0..200 {
            let mut obs: Observation = random_observation(&mut rng);
            if i % 2 == 0 {
                // (0.5, 0, 0) makes W_e x + b_e = 0 (variance 0: eps only).
                obs.push(0.5, 0.0, 0.0);
                obs.push(20.0, 0.999, 0.999);
            }
            let a = forward_f32_logits(&m, &obs);
            let b = fm.logits(&obs, &mut scratch);
            for (x, y) in a.iter().zip(b) {
                worst = worst.max((x - y).abs());
            }
        }
        println!("degenerate encoder: max |folded - reference| = {worst:e}");
        assert!(worst < 1e-5, "{worst}");
    });
}
