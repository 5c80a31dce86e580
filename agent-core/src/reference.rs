//! The plain, unfolded f32 forward pass: the network exactly as specified in
//! the crate docs, one step at a time. It is the ground truth the folded and
//! int8 paths are tested against, and the function the trainer's burn model
//! is compared with ([`forward_f32_logits`]).

use crate::dims::*;
use crate::model::ModelF32;
use crate::observation::{finite_or_zero, Observation};

/// `y = W x + b` for a row-major `[out][in]` weight.
pub(crate) fn linear<const I: usize, const O: usize>(
    w: &[[f32; I]; O],
    b: &[f32; O],
    x: &[f32; I],
) -> [f32; O] {
    let mut y = [0.0f32; O];
    for ((yo, row), bo) in y.iter_mut().zip(w).zip(b) {
        *yo = dot(row, x) + bo;
    }
    y
}

/// Dot product with 8 independent partial sums (vectorisable, and the same
/// summation order on every target).
#[inline]
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0f32;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// The keypoint encoder: `LayerNorm(W_e x + b_e)`.
pub(crate) fn encode_keypoint(model: &ModelF32, x: &[f32; KP_FEATURES]) -> [f32; D_MODEL] {
    let z = linear(&model.enc_w, &model.enc_b, x);
    let mean = z.iter().sum::<f32>() / D_MODEL as f32;
    let var = z.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / D_MODEL as f32;
    let r = 1.0 / libm::sqrtf(var + model.header.layer_norm_eps);
    let mut e = [0.0f32; D_MODEL];
    for (((ei, zi), g), b) in e
        .iter_mut()
        .zip(&z)
        .zip(&model.ln_gamma)
        .zip(&model.ln_beta)
    {
        *ei = (zi - mean) * r * g + b;
    }
    e
}

/// Keypoint `j` of `obs` as the 3 network inputs (non-finite read as 0).
#[inline]
pub(crate) fn keypoint_input<const K: usize>(obs: &Observation<K>, j: usize) -> [f32; KP_FEATURES] {
    match obs.keypoints.get(j) {
        Some(k) => [
            finite_or_zero(k.inv_depth),
            finite_or_zero(k.u),
            finite_or_zero(k.v),
        ],
        None => [0.0; KP_FEATURES],
    }
}

/// The encoder output (`M * D`, query-major) of the unfolded network.
pub fn encoder_f32<const K: usize>(model: &ModelF32, obs: &Observation<K>) -> [f32; ENC_OUT] {
    let mut out = [0.0f32; ENC_OUT];
    let n = obs.keypoints.len();
    if n == 0 {
        return out;
    }
    let scale = 1.0 / libm::sqrtf(HEAD_DIM as f32);
    let mut q = [[0.0f32; D_MODEL]; N_QUERIES];
    for (qm, tok) in q.iter_mut().zip(&model.queries) {
        *qm = linear(&model.wq, &model.bq, tok);
    }
    // Pass 1: scores s[m*H + h][j] and their maxima.
    let mut scores = [[0.0f32; K]; N_QH];
    let mut max = [f32::NEG_INFINITY; N_QH];
    for j in 0..n {
        let e = encode_keypoint(model, &keypoint_input(obs, j));
        let k = linear(&model.wk, &model.bk, &e);
        for (mh, (s, mx)) in scores.iter_mut().zip(max.iter_mut()).enumerate() {
            let (m, h) = (mh / N_HEADS, mh % N_HEADS);
            let r = h * HEAD_DIM..(h + 1) * HEAD_DIM;
            let v = dot(&q[m][r.clone()], &k[r]) * scale;
            if let Some(sj) = s.get_mut(j) {
                *sj = v;
            }
            *mx = mx.max(v);
        }
    }
    // Pass 2: softmax weights, weighted sum of the values.
    let mut sum = [0.0f32; N_QH];
    let mut o = [[0.0f32; D_MODEL]; N_QUERIES];
    for j in 0..n {
        let e = encode_keypoint(model, &keypoint_input(obs, j));
        let v = linear(&model.wv, &model.bv, &e);
        for mh in 0..N_QH {
            let (m, h) = (mh / N_HEADS, mh % N_HEADS);
            let w = libm::expf(scores[mh].get(j).copied().unwrap_or(0.0) - max[mh]);
            sum[mh] += w;
            for c in h * HEAD_DIM..(h + 1) * HEAD_DIM {
                o[m][c] += w * v[c];
            }
        }
    }
    for m in 0..N_QUERIES {
        for h in 0..N_HEADS {
            let inv = 1.0 / sum[m * N_HEADS + h];
            o[m][h * HEAD_DIM..(h + 1) * HEAD_DIM]
                .iter_mut()
                .for_each(|v| *v *= inv);
        }
        let y = linear(&model.wo, &model.bo, &o[m]);
        out[m * D_MODEL..(m + 1) * D_MODEL].copy_from_slice(&y);
    }
    out
}

/// Logits of the unfolded f32 network: `[keyframe no, keyframe yes, grid 0..5]`.
/// The reference implementation (see the crate docs for the exact maths).
pub fn forward_f32_logits<const K: usize>(
    model: &ModelF32,
    obs: &Observation<K>,
) -> [f32; N_LOGITS] {
    let stats = model.header.normaliser.apply(&obs.stats);
    let enc = encoder_f32(model, obs);
    let mut x = [0.0f32; ACTOR_IN];
    x[..N_STATS].copy_from_slice(&stats);
    x[N_STATS..].copy_from_slice(&enc);
    let mut h1 = linear(&model.w1, &model.b1, &x);
    h1.iter_mut().for_each(|v| *v = v.max(0.0));
    let mut h2 = linear(&model.w2, &model.b2, &h1);
    h2.iter_mut().for_each(|v| *v = v.max(0.0));
    linear(&model.w3, &model.b3, &h2)
}
