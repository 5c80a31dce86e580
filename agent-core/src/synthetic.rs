//! Deterministic synthetic models and observations for tests, benchmarks,
//! the fuzz target and host-side parity tests. Not used by the device path.
//!
//! Observations mimic what `vo-core` reports while tracking: 40-180 tracked
//! landmarks, a few frames since the last keyframe, small relative poses
//! with near-identity unit quaternions, keypoints spread over the image with
//! inverse depths of a scene 1-10 map units away (about 10% without a
//! converged depth, reported as 0).

use vo_core::Keypoint;

use crate::dims::*;
use crate::model::{Header, ModelF32, Provenance, Quantisation};
use crate::observation::{Normaliser, Observation};
use crate::policy::{Pcg32, Rng};

fn uniform(rng: &mut Pcg32, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * rng.next_f32()
}

/// Approximately standard normal (sum of 4 uniforms, variance matched).
fn normal(rng: &mut Pcg32) -> f32 {
    let s: f32 = (0..4).map(|_| rng.next_f32()).sum();
    (s - 2.0) * libm::sqrtf(3.0)
}

fn fill(rng: &mut Pcg32, t: &mut [f32], bound: f32) {
    for v in t {
        *v = uniform(rng, -bound, bound);
    }
}

/// A randomly initialised model: every `Linear` uniform in
/// `+-sqrt(3 / fan_in)` (unit-variance preserving, so logits are O(1) like a
/// trained policy's), LayerNorm `gamma` in `[0.8, 1.2]`, `beta` in
/// `+-0.1`, queries uniform `+-1`, normaliser fitted to
/// [`tracking_observation`] statistics.
pub fn random_model(seed: u64, model: &mut ModelF32) {
    let mut rng = Pcg32::with_stream(seed, 0x5eed);
    let rng = &mut rng;
    let lin = |fan_in: usize| libm::sqrtf(3.0 / fan_in as f32);
    fill(rng, model.enc_w.as_flattened_mut(), lin(KP_FEATURES));
    fill(rng, &mut model.enc_b, lin(KP_FEATURES));
    for g in &mut model.ln_gamma {
        *g = uniform(rng, 0.8, 1.2);
    }
    fill(rng, &mut model.ln_beta, 0.1);
    fill(rng, model.queries.as_flattened_mut(), 1.0);
    for (w, b) in [
        (&mut model.wq, &mut model.bq),
        (&mut model.wk, &mut model.bk),
        (&mut model.wv, &mut model.bv),
        (&mut model.wo, &mut model.bo),
    ] {
        fill(rng, w.as_flattened_mut(), lin(D_MODEL));
        fill(rng, b, lin(D_MODEL));
    }
    fill(rng, model.w1.as_flattened_mut(), lin(ACTOR_IN));
    fill(rng, &mut model.b1, lin(ACTOR_IN));
    fill(rng, model.w2.as_flattened_mut(), lin(HIDDEN));
    fill(rng, &mut model.b2, lin(HIDDEN));
    fill(rng, model.w3.as_flattened_mut(), lin(HIDDEN));
    fill(rng, &mut model.b3, lin(HIDDEN));
    model.header = Header::new(
        Quantisation::F32,
        Provenance {
            config_hash: seed,
            training_steps: 0,
        },
    );
    model.header.normaliser = fitted_normaliser(seed);
}

/// The normaliser of 2,000 [`tracking_observation`]s (population variance).
pub fn fitted_normaliser(seed: u64) -> Normaliser {
    let mut rng = Pcg32::with_stream(seed, 0x4e0e);
    let mut sum = [0.0f64; N_STATS];
    let mut sq = [0.0f64; N_STATS];
    let n = 2000;
    for _ in 0..n {
        let s = tracking_stats(&mut rng);
        for ((a, b), x) in sum.iter_mut().zip(sq.iter_mut()).zip(s) {
            *a += f64::from(x);
            *b += f64::from(x) * f64::from(x);
        }
    }
    let mut norm = Normaliser::IDENTITY;
    for i in 0..N_STATS {
        let mean = sum[i] / f64::from(n);
        norm.mean[i] = mean as f32;
        norm.var[i] = (sq[i] / f64::from(n) - mean * mean).max(0.0) as f32;
    }
    norm
}

fn push_pose(rng: &mut Pcg32, out: &mut [f32], t_scale: f32, r_scale: f32) {
    let mut q = [0.0f32; 4];
    for (o, qv) in out.iter_mut().zip(q.iter_mut()).take(3) {
        *o = t_scale * normal(rng);
        *qv = r_scale * normal(rng);
    }
    q[3] = 1.0;
    let n = libm::sqrtf(q.iter().map(|v| v * v).sum());
    for (o, qv) in out.iter_mut().skip(3).zip(q) {
        *o = qv / n;
    }
}

/// The 24 map statistics of a tracking frame (layout of
/// `vo_core::FrameReport::map_stats`).
pub fn tracking_stats(rng: &mut Pcg32) -> [f32; N_STATS] {
    let mut s = [0.0f32; N_STATS];
    s[0] = libm::floorf(uniform(rng, 40.0, 180.0));
    let since_kf = libm::floorf(uniform(rng, 0.0, 12.0));
    s[1] = since_kf;
    push_pose(
        rng,
        &mut s[2..9],
        0.05 * (since_kf + 1.0),
        0.01 * (since_kf + 1.0),
    );
    s[9] = since_kf + libm::floorf(uniform(rng, 5.0, 60.0));
    push_pose(rng, &mut s[10..17], 0.5, 0.1);
    push_pose(rng, &mut s[17..24], 0.05, 0.01);
    s
}

/// A tracking observation with exactly `n` keypoints (at most `K`).
pub fn tracking_observation<const K: usize>(rng: &mut Pcg32, n: usize) -> Observation<K> {
    let mut obs = Observation::new(tracking_stats(rng));
    let depth_scale = uniform(rng, 1.0, 4.0);
    for _ in 0..n.min(K) {
        let inv_depth = if rng.next_f32() < 0.1 {
            0.0
        } else {
            (1.0 / (depth_scale * uniform(rng, 0.5, 3.0))).min(vo_core::report::MAX_INV_DEPTH)
        };
        let kp = Keypoint {
            inv_depth,
            u: rng.next_f32(),
            v: rng.next_f32(),
        };
        let _ = obs.keypoints.push(kp);
    }
    obs
}

/// A tracking observation with a uniformly random keypoint count in `0..=K`.
pub fn random_observation<const K: usize>(rng: &mut Pcg32) -> Observation<K> {
    let n = (rng.next_u32() as usize) % (K + 1);
    tracking_observation(rng, n)
}
