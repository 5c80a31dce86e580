//! The unfolded f32 reference path against an independent f64 transcription
//! of the crate-doc maths, plus its structural properties.

mod common;

use agent_core::observation::Observation;
use agent_core::reference::encoder_f32;
use agent_core::synthetic::{random_observation, tracking_observation};
use agent_core::{forward_f32_logits, ModelF32, Pcg32};
use common::*;

/// The crate-doc network in f64 with whole matrices, written from the docs.
fn naive_f64(m: &ModelF32, obs: &Observation) -> [f64; 7] {
    let f = |x: f32| f64::from(x);
    let lin = |w: &[f32], b: &[f32], x: &[f64]| -> Vec<f64> {
        let n_in = x.len();
        b.iter()
            .enumerate()
            .map(|(o, &bo)| f(bo) + (0..n_in).map(|i| f(w[o * n_in + i]) * x[i]).sum::<f64>())
            .collect()
    };
    let nrm = &m.header.normaliser;
    let s: Vec<f64> = (0..24)
        .map(|i| {
            ((f(obs.stats[i]) - f(nrm.mean[i])) / (f(nrm.var[i]) + f(nrm.eps)).sqrt())
                .clamp(-f(nrm.clip), f(nrm.clip))
        })
        .collect();
    let p = m.params();
    let mut enc = vec![0.0f64; 256];
    let n = obs.keypoints.len();
    if n > 0 {
        let e: Vec<Vec<f64>> = obs
            .keypoints
            .iter()
            .map(|k| {
                let z = lin(p.enc_w, p.enc_b, &[f(k.inv_depth), f(k.u), f(k.v)]);
                let mu = z.iter().sum::<f64>() / 64.0;
                let var = z.iter().map(|v| (v - mu).powi(2)).sum::<f64>() / 64.0;
                let r = 1.0 / (var + f(m.header.layer_norm_eps)).sqrt();
                (0..64)
                    .map(|c| (z[c] - mu) * r * f(p.ln_gamma[c]) + f(p.ln_beta[c]))
                    .collect()
            })
            .collect();
        let keys: Vec<Vec<f64>> = e.iter().map(|x| lin(p.wk, p.bk, x)).collect();
        let vals: Vec<Vec<f64>> = e.iter().map(|x| lin(p.wv, p.bv, x)).collect();
        for mq in 0..4 {
            let tok: Vec<f64> = p.queries[mq * 64..(mq + 1) * 64]
                .iter()
                .map(|&v| f(v))
                .collect();
            let q = lin(p.wq, p.bq, &tok);
            let mut o = vec![0.0f64; 64];
            for h in 0..4 {
                let r = h * 16..(h + 1) * 16;
                let sc: Vec<f64> = keys
                    .iter()
                    .map(|k| r.clone().map(|c| q[c] * k[c]).sum::<f64>() / 4.0)
                    .collect();
                let mx = sc.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let w: Vec<f64> = sc.iter().map(|v| (v - mx).exp()).collect();
                let tot: f64 = w.iter().sum();
                for c in r {
                    o[c] = (0..n).map(|j| w[j] / tot * vals[j][c]).sum();
                }
            }
            let out = lin(p.wo, p.bo, &o);
            enc[mq * 64..(mq + 1) * 64].copy_from_slice(&out);
        }
    }
    let x: Vec<f64> = s.into_iter().chain(enc).collect();
    let h1: Vec<f64> = lin(p.w1, p.b1, &x)
        .into_iter()
        .map(|v| v.max(0.0))
        .collect();
    let h2: Vec<f64> = lin(p.w2, p.b2, &h1)
        .into_iter()
        .map(|v| v.max(0.0))
        .collect();
    let l = lin(p.w3, p.b3, &h2);
    core::array::from_fn(|i| l[i])
}

#[test]
fn matches_independent_f64_transcription() {
    big_stack(|| {
        let m = model(21);
        let mut rng = Pcg32::with_stream(21, 3);
        let mut worst = 0.0f64;
        for i in 0..60 {
            let obs: Observation = if i < 3 {
                tracking_observation(&mut rng, [0, 1, 180][i])
            } else {
                random_observation(&mut rng)
            };
            let a = forward_f32_logits(&m, &obs);
            let b = naive_f64(&m, &obs);
            for (x, y) in a.iter().zip(b) {
                worst = worst.max((f64::from(*x) - y).abs());
            }
        }
        println!("max |f32 reference - f64 naive| = {worst:e}");
        assert!(worst < 1e-5, "{worst}");
    });
}

#[test]
fn zero_keypoints_give_zero_encoding() {
    big_stack(|| {
        let m = model(22);
        let mut rng = Pcg32::with_stream(22, 0);
        let obs: Observation = tracking_observation(&mut rng, 0);
        assert!(encoder_f32(&m, &obs).iter().all(|&v| v == 0.0));
        // Padding is by count: one all-zero keypoint is a real keypoint.
        let mut one = obs.clone();
        assert!(one.push(0.0, 0.0, 0.0));
        assert!(encoder_f32(&m, &one).iter().any(|&v| v != 0.0));
        assert_ne!(forward_f32_logits(&m, &one), forward_f32_logits(&m, &obs));
    });
}

#[test]
fn keypoint_order_does_not_matter() {
    big_stack(|| {
        let m = model(23);
        let mut rng = Pcg32::with_stream(23, 0);
        let obs: Observation = tracking_observation(&mut rng, 50);
        let mut rev = obs.clone();
        rev.keypoints.reverse();
        let (a, b) = (forward_f32_logits(&m, &obs), forward_f32_logits(&m, &rev));
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-5);
        }
    });
}

#[test]
fn non_finite_inputs_read_as_zero() {
    big_stack(|| {
        let m = model(24);
        let mut rng = Pcg32::with_stream(24, 0);
        let obs: Observation = tracking_observation(&mut rng, 10);
        let mut bad = obs.clone();
        bad.stats[5] = f32::NAN;
        bad.keypoints[3].u = f32::INFINITY;
        let mut zeroed = obs.clone();
        zeroed.stats[5] = 0.0;
        zeroed.keypoints[3].u = 0.0;
        assert_eq!(
            forward_f32_logits(&m, &bad),
            forward_f32_logits(&m, &zeroed)
        );
        assert!(forward_f32_logits(&m, &bad).iter().all(|v| v.is_finite()));
    });
}

#[test]
fn observation_from_report() {
    let mut report = vo_core::FrameReport::<180>::default();
    report.map_stats[0] = 120.0;
    for i in 0..30 {
        let kp = vo_core::Keypoint {
            inv_depth: 0.5,
            u: i as f32 / 30.0,
            v: 0.5,
        };
        report.keypoints.push(kp).unwrap();
    }
    let obs: Observation = Observation::from_report(&report);
    assert_eq!(obs.stats, report.map_stats);
    assert_eq!(&obs.keypoints[..], &report.keypoints[..]);
    let small: Observation<8> = Observation::from_report(&report);
    assert_eq!(small.keypoints.len(), 8);
    assert_eq!(&small.keypoints[..], &report.keypoints[..8]);
}
