//! The folded f32 fast path: the same network as [`crate::reference`], with
//! LayerNorm, queries, keys, values, the output projection and the encoder
//! block of the first actor layer folded together at load time (maths in
//! the crate docs, "Folding"). Per keypoint it costs about 280 flops and 16
//! `expf`; the first layer shrinks from `[256][280]` to `[256][88]`.

use crate::dims::*;
use crate::model::ModelF32;
use crate::observation::Normaliser;
use crate::observation::Observation;
use crate::reference::{dot, keypoint_input};

/// The folded per-keypoint constants shared by the f32 and int8 fast paths.
#[derive(Clone, Debug, PartialEq)]
pub struct KeypointFold {
    /// LayerNorm variance factor: with the QR decomposition `C = Q R` of
    /// the row-centred encoder weight and `c = Q d + c_perp` (`c_perp`
    /// orthogonal to `Q`), `|C x + c|^2 = |R x + d|^2 + |c_perp|^2`, a sum of
    /// non-negative terms (no cancellation). `r` is upper triangular.
    pub r: [[f32; KP_FEATURES]; KP_FEATURES],
    /// `d = Q^T c`.
    pub d: [f32; KP_FEATURES],
    /// `|c_perp|^2` (>= 0).
    pub c_perp2: f32,
    /// Score weights, transposed: `score[mh] = sum_k pi[k][mh] * y[k]` with
    /// `y = (r x, r)` and `mh = m * H + h`.
    pub pi: [[f32; N_QH]; KP_FEATURES + 1],
    /// LayerNorm epsilon.
    pub ln_eps: f32,
}

/// Working memory of the fast paths for `K` keypoints: fixed, caller-owned
/// (e.g. a `static`), reused across calls, shared by the folded f32 and the
/// int8 paths. [`Scratch::BYTES`] is `80 K + 3,600` bytes: 14,400 bytes of
/// per-keypoint buffers (`y` and the 16 scores) plus 2,400 bytes of f32 and
/// 1,200 of int16 layer buffers, 18,000 bytes for `K = 180`. The forward
/// functions add about 1 KiB of stack
/// (the 16 x 4 pooling accumulators and 24 statistics).
#[derive(Clone, Debug)]
pub struct Scratch<const K: usize = DEFAULT_KEYPOINTS> {
    /// Per keypoint `y_j = (r_j x_j, r_j)`.
    pub(crate) y: [[f32; KP_FEATURES + 1]; K],
    /// Per keypoint attention scores (the max pass computes them, the
    /// pooling pass reuses them instead of recomputing 64 multiply-adds).
    pub(crate) s: [[f32; N_QH]; K],
    /// First-layer input `[s; ybar]`.
    pub(crate) t: [f32; FOLDED_IN],
    /// Hidden activations.
    pub(crate) h1: [f32; HIDDEN],
    /// Hidden activations.
    pub(crate) h2: [f32; HIDDEN],
    /// Quantised first-layer input (int8 path, int16 activations).
    pub(crate) qt: [i16; FOLDED_IN],
    /// Quantised hidden activations (int8 path, int16 activations).
    pub(crate) q1: [i16; HIDDEN],
    /// Quantised hidden activations (int8 path, int16 activations).
    pub(crate) q2: [i16; HIDDEN],
}

impl<const K: usize> Scratch<K> {
    /// Size in bytes of this working memory.
    pub const BYTES: usize = core::mem::size_of::<Scratch<K>>();

    /// Zeroed scratch (usable in a `static`).
    pub const fn new() -> Self {
        Scratch {
            y: [[0.0; KP_FEATURES + 1]; K],
            s: [[0.0; N_QH]; K],
            t: [0.0; FOLDED_IN],
            h1: [0.0; HIDDEN],
            h2: [0.0; HIDDEN],
            qt: [0; FOLDED_IN],
            q1: [0; HIDDEN],
            q2: [0; HIDDEN],
        }
    }
}

// The fast paths' working-memory budget (32 KiB) holds at the default capacity.
const _: () = assert!(Scratch::<DEFAULT_KEYPOINTS>::BYTES <= 32 * 1024);

impl<const K: usize> Default for Scratch<K> {
    fn default() -> Self {
        Self::new()
    }
}

/// The folded f32 actor (about 361 KiB).
#[derive(Clone, Debug, PartialEq)]
pub struct FoldedF32 {
    /// Normaliser of the statistics.
    pub normaliser: Normaliser,
    /// Grid-cell table of the grid head.
    pub grid_cell_px: [u16; N_GRID],
    /// Per-keypoint constants.
    pub kp: KeypointFold,
    /// Folded first layer `[W_1s | T_00 .. T_33]`, `[256][88]`.
    pub w1: [[f32; FOLDED_IN]; HIDDEN],
    /// First-layer bias without keypoints (`b_1`).
    pub b1: [f32; HIDDEN],
    /// First-layer bias with keypoints (`b_1 + b_enc`).
    pub b1_kp: [f32; HIDDEN],
    /// Second layer `[256][256]`.
    pub w2: [[f32; HIDDEN]; HIDDEN],
    /// Second-layer bias.
    pub b2: [f32; HIDDEN],
    /// Logit layer `[7][256]`.
    pub w3: [[f32; HIDDEN]; N_LOGITS],
    /// Logit bias.
    pub b3: [f32; N_LOGITS],
}

impl KeypointFold {
    /// Zeroed constants.
    pub const fn zeroed() -> Self {
        KeypointFold {
            r: [[0.0; KP_FEATURES]; KP_FEATURES],
            d: [0.0; KP_FEATURES],
            c_perp2: 0.0,
            pi: [[0.0; N_QH]; KP_FEATURES + 1],
            ln_eps: 1e-5,
        }
    }

    /// `y = (r x, r)` of one keypoint input, `r` the LayerNorm scale.
    #[inline]
    fn y(&self, x: &[f32; KP_FEATURES]) -> [f32; KP_FEATURES + 1] {
        let mut sq = self.c_perp2;
        for (row, dk) in self.r.iter().zip(&self.d) {
            let u = row[0] * x[0] + row[1] * x[1] + row[2] * x[2] + dk;
            sq += u * u;
        }
        let r = 1.0 / libm::sqrtf(sq / D_MODEL as f32 + self.ln_eps);
        [r * x[0], r * x[1], r * x[2], r]
    }

    #[inline]
    fn scores(&self, y: &[f32; KP_FEATURES + 1]) -> [f32; N_QH] {
        let mut s = [0.0f32; N_QH];
        for (yk, row) in y.iter().zip(&self.pi) {
            for (sv, p) in s.iter_mut().zip(row) {
                *sv += yk * p;
            }
        }
        s
    }

    /// Attention pooling: writes `ybar_mh` (`[mh * 4 + k]`) into `out` and
    /// returns whether any keypoint exists (`out` is zero otherwise).
    pub(crate) fn pool<const K: usize>(
        &self,
        obs: &Observation<K>,
        ys: &mut [[f32; KP_FEATURES + 1]; K],
        scores: &mut [[f32; N_QH]; K],
        out: &mut [f32; N_QH * (KP_FEATURES + 1)],
    ) -> bool {
        *out = [0.0; N_QH * (KP_FEATURES + 1)];
        let n = obs.keypoints.len().min(K);
        if n == 0 {
            return false;
        }
        let mut max = [f32::NEG_INFINITY; N_QH];
        for (j, (yj, sj)) in ys.iter_mut().zip(scores.iter_mut()).enumerate().take(n) {
            *yj = self.y(&keypoint_input(obs, j));
            *sj = self.scores(yj);
            for (m, v) in max.iter_mut().zip(sj.iter()) {
                *m = m.max(*v);
            }
        }
        let mut sum = [0.0f32; N_QH];
        let mut acc = [[0.0f32; N_QH]; KP_FEATURES + 1];
        for (yj, s) in ys.iter().zip(scores.iter()).take(n) {
            let mut w = [0.0f32; N_QH];
            for ((wv, &sv), m) in w.iter_mut().zip(s).zip(max) {
                *wv = crate::math::exp_softmax(sv - m);
            }
            for (tot, wv) in sum.iter_mut().zip(w) {
                *tot += wv;
            }
            for (row, yk) in acc.iter_mut().zip(yj) {
                for (a, wv) in row.iter_mut().zip(w) {
                    *a += wv * yk;
                }
            }
        }
        for (mh, tot) in sum.iter().enumerate() {
            let inv = 1.0 / tot;
            for (k, row) in acc.iter().enumerate() {
                if let (Some(o), Some(a)) = (out.get_mut(mh * (KP_FEATURES + 1) + k), row.get(mh)) {
                    *o = a * inv;
                }
            }
        }
        true
    }
}

/// `y = relu(W x + b)` or `y = W x + b`.
#[inline]
fn dense<const I: usize, const O: usize>(
    w: &[[f32; I]; O],
    b: &[f32; O],
    x: &[f32; I],
    relu: bool,
    y: &mut [f32; O],
) {
    for ((yo, row), bo) in y.iter_mut().zip(w).zip(b) {
        let v = dot(row, x) + bo;
        *yo = if relu { v.max(0.0) } else { v };
    }
}

impl FoldedF32 {
    /// Zeroed parameters (usable in a `static`).
    pub const fn zeroed() -> Self {
        FoldedF32 {
            normaliser: Normaliser::IDENTITY,
            grid_cell_px: vo_core::GRID_CELL_SIZES,
            kp: KeypointFold::zeroed(),
            w1: [[0.0; FOLDED_IN]; HIDDEN],
            b1: [0.0; HIDDEN],
            b1_kp: [0.0; HIDDEN],
            w2: [[0.0; HIDDEN]; HIDDEN],
            b2: [0.0; HIDDEN],
            w3: [[0.0; HIDDEN]; N_LOGITS],
            b3: [0.0; N_LOGITS],
        }
    }

    /// Folds an unfolded model into `self` (f64 accumulation; about 1.1M
    /// multiply-adds, done once at load time or export).
    // Matrix algebra over fixed small dimensions reads clearer with indices.
    #[allow(clippy::needless_range_loop)]
    pub fn fold_from(&mut self, m: &ModelF32) {
        let f = f64::from;
        self.normaliser = m.header.normaliser;
        self.grid_cell_px = m.header.grid_cell_px;
        self.kp.ln_eps = m.header.layer_norm_eps;
        // B = [G C | G c] : [64][4].
        let mut wbar = [0.0f64; KP_FEATURES];
        for row in &m.enc_w {
            for (a, w) in wbar.iter_mut().zip(row) {
                *a += f(*w) / D_MODEL as f64;
            }
        }
        let bbar = m.enc_b.iter().map(|&b| f(b)).sum::<f64>() / D_MODEL as f64;
        let mut bmat = [[0.0f64; KP_FEATURES + 1]; D_MODEL];
        // Columns of C (row-centred W_e) and c, for the QR below.
        let mut cols = [[0.0f64; D_MODEL]; KP_FEATURES + 1];
        for (r, brow) in bmat.iter_mut().enumerate() {
            let g = f(m.ln_gamma[r]);
            for i in 0..KP_FEATURES {
                let cv = f(m.enc_w[r][i]) - wbar[i];
                cols[i][r] = cv;
                brow[i] = g * cv;
            }
            let cb = f(m.enc_b[r]) - bbar;
            cols[KP_FEATURES][r] = cb;
            brow[KP_FEATURES] = g * cb;
        }
        self.fold_variance(&cols);
        // Queries through W_q, then into the keys: Pi_mh = B^T W_k[h]^T q_m[h] / sqrt(d).
        let scale = 1.0 / libm::sqrt(HEAD_DIM as f64);
        for mq in 0..N_QUERIES {
            let mut q = [0.0f64; D_MODEL];
            for (c, qc) in q.iter_mut().enumerate() {
                *qc = f(m.bq[c])
                    + (0..D_MODEL)
                        .map(|i| f(m.wq[c][i]) * f(m.queries[mq][i]))
                        .sum::<f64>();
            }
            for h in 0..N_HEADS {
                let mut a = [0.0f64; D_MODEL];
                for (i, ai) in a.iter_mut().enumerate() {
                    *ai = (h * HEAD_DIM..(h + 1) * HEAD_DIM)
                        .map(|c| f(m.wk[c][i]) * q[c])
                        .sum::<f64>()
                        * scale;
                }
                for k in 0..=KP_FEATURES {
                    self.kp.pi[k][mq * N_HEADS + h] =
                        (0..D_MODEL).map(|r| bmat[r][k] * a[r]).sum::<f64>() as f32;
                }
            }
        }
        // Values: F = W_v B ([64][4]), g = W_v beta + b_v; then W_o F and W_o g + b_o.
        let mut fm = [[0.0f64; KP_FEATURES + 1]; D_MODEL];
        let mut g = [0.0f64; D_MODEL];
        for c in 0..D_MODEL {
            for k in 0..=KP_FEATURES {
                fm[c][k] = (0..D_MODEL).map(|r| f(m.wv[c][r]) * bmat[r][k]).sum();
            }
            g[c] = f(m.bv[c])
                + (0..D_MODEL)
                    .map(|r| f(m.wv[c][r]) * f(m.ln_beta[r]))
                    .sum::<f64>();
        }
        // wof[h][o][k] = sum_{c in head h} W_o[o][c] F[c][k].
        let mut wof = [[[0.0f64; KP_FEATURES + 1]; D_MODEL]; N_HEADS];
        let mut ob = [0.0f64; D_MODEL];
        for o in 0..D_MODEL {
            for h in 0..N_HEADS {
                for k in 0..=KP_FEATURES {
                    wof[h][o][k] = (h * HEAD_DIM..(h + 1) * HEAD_DIM)
                        .map(|c| f(m.wo[o][c]) * fm[c][k])
                        .sum();
                }
            }
            ob[o] = f(m.bo[o]) + (0..D_MODEL).map(|c| f(m.wo[o][c]) * g[c]).sum::<f64>();
        }
        // First layer: T_mh = W_1m wof_h, b_enc = sum_m W_1m ob.
        for u in 0..HIDDEN {
            let row = &m.w1[u];
            self.w1[u][..N_STATS].copy_from_slice(&row[..N_STATS]);
            let mut benc = 0.0f64;
            for mq in 0..N_QUERIES {
                let blk = &row[N_STATS + mq * D_MODEL..N_STATS + (mq + 1) * D_MODEL];
                benc += blk.iter().zip(&ob).map(|(&w, &b)| f(w) * b).sum::<f64>();
                for h in 0..N_HEADS {
                    for k in 0..=KP_FEATURES {
                        let v: f64 = blk.iter().zip(&wof[h]).map(|(&w, fo)| f(w) * fo[k]).sum();
                        self.w1[u][N_STATS + (mq * N_HEADS + h) * (KP_FEATURES + 1) + k] = v as f32;
                    }
                }
            }
            self.b1[u] = m.b1[u];
            self.b1_kp[u] = (f(m.b1[u]) + benc) as f32;
        }
        self.w2 = m.w2;
        self.b2 = m.b2;
        self.w3 = m.w3;
        self.b3 = m.b3;
    }

    /// Modified Gram-Schmidt on `[C | c]` (f64): `R`, `d = Q^T c` and
    /// `|c_perp|^2`. A column dependent on the previous ones gets a zero `Q`
    /// column (its part is already in `R`).
    #[allow(clippy::needless_range_loop)]
    fn fold_variance(&mut self, cols: &[[f64; D_MODEL]; KP_FEATURES + 1]) {
        let dot64 = |a: &[f64; D_MODEL], b: &[f64; D_MODEL]| {
            a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>()
        };
        let mut q = [[0.0f64; D_MODEL]; KP_FEATURES];
        let mut r = [[0.0f64; KP_FEATURES]; KP_FEATURES];
        let mut d = [0.0f64; KP_FEATURES];
        for j in 0..=KP_FEATURES {
            let mut v = cols[j];
            let norm0 = libm::sqrt(dot64(&v, &v));
            for k in 0..j.min(KP_FEATURES) {
                let p = dot64(&q[k], &v);
                for (vi, qi) in v.iter_mut().zip(&q[k]) {
                    *vi -= p * qi;
                }
                if j < KP_FEATURES {
                    r[k][j] = p;
                } else {
                    d[k] = p;
                }
            }
            let nv = libm::sqrt(dot64(&v, &v));
            if j < KP_FEATURES {
                if nv > 1e-9 * norm0 && nv > 0.0 {
                    r[j][j] = nv;
                    for (qi, vi) in q[j].iter_mut().zip(&v) {
                        *qi = vi / nv;
                    }
                }
            } else {
                self.kp.c_perp2 = (nv * nv) as f32;
            }
        }
        for k in 0..KP_FEATURES {
            for i in 0..KP_FEATURES {
                self.kp.r[k][i] = r[k][i] as f32;
            }
            self.kp.d[k] = d[k] as f32;
        }
    }

    /// The first-layer input `[s; ybar]` into `scratch.t`; returns whether a
    /// keypoint exists.
    pub(crate) fn first_input<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> bool {
        let stats = self.normaliser.apply(&obs.stats);
        let mut ybar = [0.0f32; N_QH * (KP_FEATURES + 1)];
        let any = self.kp.pool(obs, &mut scratch.y, &mut scratch.s, &mut ybar);
        scratch.t[..N_STATS].copy_from_slice(&stats);
        scratch.t[N_STATS..].copy_from_slice(&ybar);
        any
    }

    /// Logits (same layout as [`crate::forward_f32_logits`], agreeing to
    /// about 1e-6).
    pub fn logits<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> [f32; N_LOGITS] {
        let any = self.first_input(obs, scratch);
        let b1 = if any { &self.b1_kp } else { &self.b1 };
        dense(&self.w1, b1, &scratch.t, true, &mut scratch.h1);
        dense(&self.w2, &self.b2, &scratch.h1, true, &mut scratch.h2);
        let mut out = [0.0f32; N_LOGITS];
        dense(&self.w3, &self.b3, &scratch.h2, false, &mut out);
        out
    }
}
