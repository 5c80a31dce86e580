//! The int8 path: the folded network of [`crate::folded`] with
//! per-output-channel symmetric int8 weights, int16 activations, int32
//! accumulation and f32 requantisation (W8A16); the per-keypoint part
//! (LayerNorm scale, scores, softmax, pooling: about 280 flops per keypoint
//! after folding) stays f32, as the Cortex-M4F/M7 have FPUs.
//!
//! Why int16 activations: with int8 weights *and* int8 activations the
//! logit error of a randomly initialised policy was about twice as large
//! (1.6% action disagreement on the hardest seed, mostly from the pooled
//! keypoint features, which carry a large common offset); int16 activations
//! cost nothing extra on the targets (x86 `pmaddwd` and Cortex-M `SMLAD`
//! multiply 16-bit lanes anyway, int8 activations would be widened first).
//! The blob stays int8 (weights are 93% of it).
//!
//! Quantisation, for a layer `y = W x + b` with activation scale `a_i` per
//! input feature (the export uses one scale per layer input: `a = 4 x
//! max |x|` over the calibration set [`calibrate`], at least `clip` for
//! the statistics, divided by 32767; the format allows per-feature scales):
//! the scales are folded into the weight columns, `W~[o][i] = W[o][i] a_i`,
//! then each output row is quantised symmetrically, `s_o = max_i
//! |W~[o][i]| / 127`, `qW = round(W~ / s_o)`, and the bias is corrected
//! for the mean rounding error over the calibration set, `b'_o = b_o -
//! sum_i (s_o qW[o][i] / a_i - W[o][i]) mean(x_i)` (Nagel et al. 2019).
//! At run time `q_i = clamp(round(x_i / a_i), -32767, 32767)`, `acc_o =
//! sum_i qW[o][i] q_i` (int32; at most 256 * 128 * 32768 < 2^31, so no
//! blob can overflow it) and `y_o = s_o acc_o + b'_o`. The hidden layers
//! requantise straight into the next layer's scale with one multiply-add per
//! channel, `q'_o = clamp(round(mul_o acc_o + add_o), 0, 32767)` (`mul_o =
//! s_o / a'_o`, `add_o = b'_o / a'_o`; the lower bound 0 is the ReLU). The
//! logit layer outputs `s_o acc_o + b'_o` in f32.

use crate::blob::{payload, Reader, Writer};
use crate::dims::*;
use crate::folded::{FoldedF32, KeypointFold, Scratch};
use crate::model::{Header, Quantisation};
use crate::observation::Observation;
use crate::Error;

/// Names and lengths of the int8 blob tensors, in blob order (`(i8)`: one
/// byte per element, otherwise f32).
pub const INT8_TENSORS: [(&str, usize); 15] = [
    ("kp_r", KP_FEATURES * KP_FEATURES),
    ("kp_d", KP_FEATURES),
    ("kp_c_perp2", 1),
    ("kp_pi", (KP_FEATURES + 1) * N_QH),
    ("in_inv_scale", FOLDED_IN),
    ("w1 (i8)", HIDDEN * FOLDED_IN),
    ("mul1", HIDDEN),
    ("add1", HIDDEN),
    ("add1_kp", HIDDEN),
    ("w2 (i8)", HIDDEN * HIDDEN),
    ("mul2", HIDDEN),
    ("add2", HIDDEN),
    ("w3 (i8)", N_LOGITS * HIDDEN),
    ("mul3", N_LOGITS),
    ("add3", N_LOGITS),
];

/// Upper bound on the size of an int8 blob (about 97 KiB for the reference
/// dimensions; exact size: [`encode_int8`]'s return value).
pub const INT8_BLOB_MAX_LEN: usize = {
    let mut n = crate::blob::PREAMBLE_LEN + crate::blob::HEADER_MAX_LEN + crate::blob::TRAILER_LEN;
    let mut i = 0;
    while i < INT8_TENSORS.len() {
        let elem = if i == 5 || i == 9 || i == 12 { 1 } else { 4 };
        n += crate::blob::varint_len(INT8_TENSORS[i].1) + elem * INT8_TENSORS[i].1;
        i += 1;
    }
    n
};

/// Activation statistics recorded by [`calibrate`]: max absolute value and
/// mean per first-layer input feature and per hidden unit (means of the 64
/// pooled features only over observations with keypoints).
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Max |x| per folded first-layer input (24 stats, then 64 pooled values).
    pub input_max: [f32; FOLDED_IN],
    /// Mean per folded first-layer input.
    pub input_mean: [f32; FOLDED_IN],
    /// Max first hidden activation per unit (post-ReLU).
    pub h1_max: [f32; HIDDEN],
    /// Mean first hidden activation per unit.
    pub h1_mean: [f32; HIDDEN],
    /// Max second hidden activation per unit (post-ReLU).
    pub h2_max: [f32; HIDDEN],
    /// Mean second hidden activation per unit.
    pub h2_mean: [f32; HIDDEN],
    /// Observations seen.
    pub count: u32,
    /// Observations with at least one keypoint.
    pub count_with_keypoints: u32,
}

/// The int8 actor (about 99 KiB).
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInt8 {
    /// Blob header (quantisation [`Quantisation::Int8`]).
    pub header: Header,
    /// Per-keypoint f32 constants.
    pub kp: KeypointFold,
    /// `1 / a_i` of the first-layer inputs.
    pub in_inv_scale: [f32; FOLDED_IN],
    /// First layer weights.
    pub w1: [[i8; FOLDED_IN]; HIDDEN],
    /// First layer requantisation multiplier.
    pub mul1: [f32; HIDDEN],
    /// First layer requantisation offset without keypoints.
    pub add1: [f32; HIDDEN],
    /// First layer requantisation offset with keypoints.
    pub add1_kp: [f32; HIDDEN],
    /// Second layer weights.
    pub w2: [[i8; HIDDEN]; HIDDEN],
    /// Second layer requantisation multiplier.
    pub mul2: [f32; HIDDEN],
    /// Second layer requantisation offset.
    pub add2: [f32; HIDDEN],
    /// Logit layer weights.
    pub w3: [[i8; HIDDEN]; N_LOGITS],
    /// Logit scale `s_o`.
    pub mul3: [f32; N_LOGITS],
    /// Logit bias.
    pub add3: [f32; N_LOGITS],
}

/// Largest int16 magnitude used for the first-layer input.
const I16_MAX: f32 = 32767.0;

/// Calibrated ranges are widened by this factor, so observations beyond
/// the calibration set rarely saturate (int16 keeps 2^13 levels below the
/// calibrated maximum).
const HEADROOM: f32 = 4.0;

/// Floor of an activation range, so unseen features get a finite scale.
const MIN_RANGE: f32 = 1e-6;

/// Records activation statistics of the folded f32 network over
/// observations (the export step; on the host typically a few thousand
/// observations recorded from VO runs). Errors with
/// [`Error::NoCalibrationData`] on an empty iterator.
pub fn calibrate<'o, const K: usize, I>(
    folded: &FoldedF32,
    observations: I,
    scratch: &mut Scratch<K>,
) -> Result<Calibration, Error>
where
    I: IntoIterator<Item = &'o Observation<K>>,
{
    let mut max_in = [0.0f32; FOLDED_IN];
    let mut max1 = [0.0f32; HIDDEN];
    let mut max2 = [0.0f32; HIDDEN];
    let mut sum_in = [0.0f64; FOLDED_IN];
    let mut sum1 = [0.0f64; HIDDEN];
    let mut sum2 = [0.0f64; HIDDEN];
    let (mut count, mut count_kp) = (0u32, 0u32);
    let upd = |m: &mut [f32], s: &mut [f64], x: &[f32]| {
        for ((mv, sv), xv) in m.iter_mut().zip(s.iter_mut()).zip(x) {
            *mv = mv.max(libm::fabsf(*xv));
            *sv += f64::from(*xv);
        }
    };
    for obs in observations {
        let _ = folded.logits(obs, scratch);
        let (stats, pooled) = scratch.t.split_at(N_STATS);
        upd(&mut max_in[..N_STATS], &mut sum_in[..N_STATS], stats);
        if !obs.keypoints.is_empty() {
            upd(&mut max_in[N_STATS..], &mut sum_in[N_STATS..], pooled);
            count_kp = count_kp.saturating_add(1);
        }
        upd(&mut max1, &mut sum1, &scratch.h1);
        upd(&mut max2, &mut sum2, &scratch.h2);
        count = count.saturating_add(1);
    }
    if count == 0 {
        return Err(Error::NoCalibrationData);
    }
    let mean = |s: f64, n: u32| {
        if n == 0 {
            0.0
        } else {
            (s / f64::from(n)) as f32
        }
    };
    Ok(Calibration {
        input_max: max_in,
        input_mean: core::array::from_fn(|i| {
            mean(sum_in[i], if i < N_STATS { count } else { count_kp })
        }),
        h1_max: max1,
        h1_mean: core::array::from_fn(|i| mean(sum1[i], count)),
        h2_max: max2,
        h2_mean: core::array::from_fn(|i| mean(sum2[i], count)),
        count,
        count_with_keypoints: count_kp,
    })
}

/// Activation scale of a calibrated range, with [`HEADROOM`].
#[inline]
fn act_scale(max: f32) -> f32 {
    HEADROOM * max.max(MIN_RANGE) / I16_MAX
}

/// Quantises one layer: writes `qW` and `s_o` per row. Without `u` each
/// weight is rounded to nearest; with `u` (the upper Cholesky factor of the
/// inverse input second-moment matrix, [`Hessians`]) the rounding error of
/// each column is spread over the columns not yet quantised (GPTQ, Frantar
/// et al. 2023), which lowers the output error for the calibrated inputs.
fn quantise_layer<const I: usize, const O: usize>(
    w: &[[f32; I]; O],
    in_scale: &[f32; I],
    u: Option<&[[f64; I]; I]>,
    qw: &mut [[i8; I]; O],
    s_out: &mut [f32; O],
) {
    #[allow(clippy::needless_range_loop)]
    for ((row, qrow), s) in w.iter().zip(qw.iter_mut()).zip(s_out.iter_mut()) {
        let maxw = row
            .iter()
            .zip(in_scale)
            .fold(0.0f32, |m, (&wv, &a)| m.max(libm::fabsf(wv * a)));
        *s = if maxw > 0.0 { maxw / 127.0 } else { 1.0 };
        let sc = f64::from(*s);
        let mut rem: [f64; I] =
            core::array::from_fn(|i| f64::from(row[i]) * f64::from(in_scale[i]));
        for i in 0..I {
            let q = libm::round((rem[i] / sc).clamp(-127.0, 127.0));
            qrow[i] = q as i8;
            if let Some(u) = u {
                let d = u[i][i];
                if d > 0.0 {
                    let err = (rem[i] - q * sc) / d;
                    for k in i + 1..I {
                        rem[k] -= err * u[i][k];
                    }
                }
            }
        }
    }
}

/// Per row, the expected output error `sum_i (dequantised W - W)[o][i]
/// mean_i` over the inputs in `range` (the bias correction of Nagel et al.
/// 2019).
fn mean_error<const I: usize, const O: usize>(
    w: &[[f32; I]; O],
    qw: &[[i8; I]; O],
    s: &[f32; O],
    in_scale: &[f32; I],
    mean: &[f32; I],
    range: core::ops::Range<usize>,
) -> [f32; O] {
    core::array::from_fn(|o| {
        let mut acc = 0.0f64;
        for i in range.clone() {
            let deq = f64::from(qw[o][i]) * f64::from(s[o]) / f64::from(in_scale[i]);
            acc += (deq - f64::from(w[o][i])) * f64::from(mean[i]);
        }
        acc as f32
    })
}

/// Input second-moment matrices `E[x x^T]` of the three layers, recorded by
/// [`Hessians::record`] and turned into GPTQ factors by
/// [`Hessians::factorise`]. Host-side export helper: about 1.6 MiB, so
/// allocate it on the heap (it has no allocation of its own).
#[derive(Clone, Debug)]
pub struct Hessians {
    /// First-layer inputs (88 x 88).
    pub h_in: [[f64; FOLDED_IN]; FOLDED_IN],
    /// Second-layer inputs (256 x 256).
    pub h1: [[f64; HIDDEN]; HIDDEN],
    /// Logit-layer inputs (256 x 256).
    pub h2: [[f64; HIDDEN]; HIDDEN],
    tmp: [[f64; HIDDEN]; HIDDEN],
    count: u32,
    factorised: bool,
}

impl Hessians {
    /// All zero.
    pub fn zeroed() -> Self {
        Hessians {
            h_in: [[0.0; FOLDED_IN]; FOLDED_IN],
            h1: [[0.0; HIDDEN]; HIDDEN],
            h2: [[0.0; HIDDEN]; HIDDEN],
            tmp: [[0.0; HIDDEN]; HIDDEN],
            count: 0,
            factorised: false,
        }
    }

    /// Adds the layer inputs of the folded f32 network on `observations`.
    pub fn record<'o, const K: usize, I>(
        &mut self,
        folded: &FoldedF32,
        observations: I,
        scratch: &mut Scratch<K>,
    ) where
        I: IntoIterator<Item = &'o Observation<K>>,
    {
        fn add<const N: usize>(h: &mut [[f64; N]; N], x: &[f32; N]) {
            for (row, &xi) in h.iter_mut().zip(x) {
                if xi != 0.0 {
                    for (v, &xk) in row.iter_mut().zip(x) {
                        *v += f64::from(xi) * f64::from(xk);
                    }
                }
            }
        }
        for obs in observations {
            let _ = folded.logits(obs, scratch);
            add(&mut self.h_in, &scratch.t);
            add(&mut self.h1, &scratch.h1);
            add(&mut self.h2, &scratch.h2);
            self.count = self.count.saturating_add(1);
        }
        self.factorised = false;
    }

    /// Replaces each matrix by the upper Cholesky factor `U` of its damped
    /// inverse (`(H + 0.01 mean(diag H) I)^-1 = U^T U`). Errors with
    /// [`Error::NoCalibrationData`] when nothing was recorded.
    pub fn factorise(&mut self) -> Result<(), Error> {
        if self.count == 0 {
            return Err(Error::NoCalibrationData);
        }
        if !self.factorised {
            inverse_factor(&mut self.h_in, &mut self.tmp);
            inverse_factor(&mut self.h1, &mut self.tmp);
            inverse_factor(&mut self.h2, &mut self.tmp);
            self.factorised = true;
        }
        Ok(())
    }
}

/// In-place lower Cholesky factor of the top-left `n x n` block of `a`
/// (symmetric positive definite after damping).
#[allow(clippy::needless_range_loop)]
fn cholesky_lower<const N: usize>(a: &mut [[f64; N]; N], n: usize) {
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        let d = libm::sqrt(d.max(1e-300));
        a[j][j] = d;
        for i in j + 1..n {
            let mut v = a[i][j];
            for k in 0..j {
                v -= a[i][k] * a[j][k];
            }
            a[i][j] = v / d;
        }
        for k in j + 1..n {
            a[j][k] = 0.0;
        }
    }
}

/// `H -> U` with `(H + damp I)^-1 = U^T U`, `U` upper triangular.
#[allow(clippy::needless_range_loop)]
fn inverse_factor<const N: usize, const M: usize>(h: &mut [[f64; N]; N], tmp: &mut [[f64; M]; M]) {
    let mean_diag = (0..N).map(|i| h[i][i]).sum::<f64>() / N as f64;
    let damp = 0.01 * mean_diag.max(1e-12);
    for i in 0..N {
        h[i][i] += damp;
    }
    cholesky_lower(h, N);
    // Inverse of the lower factor L, into the upper part transposed: tmp = L^-1.
    for i in 0..N {
        for j in 0..N {
            tmp[i][j] = 0.0;
        }
    }
    for i in 0..N {
        tmp[i][i] = 1.0 / h[i][i];
        for j in 0..i {
            let mut v = 0.0;
            for k in j..i {
                v -= h[i][k] * tmp[k][j];
            }
            tmp[i][j] = v / h[i][i];
        }
    }
    // H^-1 = L^-T L^-1, into h.
    for i in 0..N {
        for j in 0..N {
            let mut v = 0.0;
            for k in i.max(j)..N {
                v += tmp[k][i] * tmp[k][j];
            }
            h[i][j] = v;
        }
    }
    // Lower Cholesky of H^-1 = M M^T, then U = M^T.
    cholesky_lower(h, N);
    for i in 0..N {
        for j in i + 1..N {
            h[i][j] = h[j][i];
            h[j][i] = 0.0;
        }
    }
}

/// Quantises a folded model with calibrated activation statistics into
/// `out` (no allocation). Each layer input gets one activation scale
/// (`4 x` the calibrated max over its features, or the normaliser clip for
/// the statistics, whichever is larger, over 32767), biases are corrected
/// for the mean weight-rounding error. With `hessians` (recorded and
/// [`Hessians::factorise`]d) weights are rounded by GPTQ, otherwise to
/// nearest. Errors: [`Error::NonFinite`] if a calibration value is not
/// finite, [`Error::NoCalibrationData`] for unfactorised hessians, and
/// those of [`Header::validate`].
pub fn quantize_int8(
    folded: &FoldedF32,
    header: &Header,
    cal: &Calibration,
    hessians: Option<&Hessians>,
    out: &mut ModelInt8,
) -> Result<(), Error> {
    let all = cal
        .input_max
        .iter()
        .chain(&cal.h1_max)
        .chain(&cal.h2_max)
        .chain(&cal.input_mean)
        .chain(&cal.h1_mean)
        .chain(&cal.h2_mean);
    if all.clone().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite);
    }
    header.validate()?;
    out.header = *header;
    out.header.quantisation = Quantisation::Int8;
    out.header.normaliser = folded.normaliser;
    out.header.grid_cell_px = folded.grid_cell_px;
    out.header.layer_norm_eps = folded.kp.ln_eps;
    out.kp = folded.kp.clone();
    let max_of = |x: &[f32]| x.iter().fold(0.0f32, |m, &v| m.max(v));
    let a_in = [act_scale(max_of(&cal.input_max[N_STATS..])).max(folded.normaliser.clip / I16_MAX);
        FOLDED_IN];
    let a1 = [act_scale(max_of(&cal.h1_max)); HIDDEN];
    let a2 = [act_scale(max_of(&cal.h2_max)); HIDDEN];
    for (inv, a) in out.in_inv_scale.iter_mut().zip(&a_in) {
        *inv = 1.0 / a;
    }
    let (u_in, u1, u2) = match hessians {
        Some(h) if h.factorised => (Some(&h.h_in), Some(&h.h1), Some(&h.h2)),
        Some(_) => return Err(Error::NoCalibrationData),
        None => (None, None, None),
    };
    let mut s1 = [0.0f32; HIDDEN];
    quantise_layer(&folded.w1, &a_in, u_in, &mut out.w1, &mut s1);
    // Without keypoints the pooled inputs are exactly 0: correct with the
    // statistics only. The kp-bias correction covers all inputs.
    let e1_stats = mean_error(&folded.w1, &out.w1, &s1, &a_in, &cal.input_mean, 0..N_STATS);
    let e1_all = mean_error(
        &folded.w1,
        &out.w1,
        &s1,
        &a_in,
        &cal.input_mean,
        0..FOLDED_IN,
    );
    for o in 0..HIDDEN {
        out.mul1[o] = s1[o] / a1[o];
        out.add1[o] = (folded.b1[o] - e1_stats[o]) / a1[o];
        out.add1_kp[o] = (folded.b1_kp[o] - e1_all[o]) / a1[o];
    }
    let mut s2 = [0.0f32; HIDDEN];
    quantise_layer(&folded.w2, &a1, u1, &mut out.w2, &mut s2);
    let e2 = mean_error(&folded.w2, &out.w2, &s2, &a1, &cal.h1_mean, 0..HIDDEN);
    for o in 0..HIDDEN {
        out.mul2[o] = s2[o] / a2[o];
        out.add2[o] = (folded.b2[o] - e2[o]) / a2[o];
    }
    quantise_layer(&folded.w3, &a2, u2, &mut out.w3, &mut out.mul3);
    let e3 = mean_error(&folded.w3, &out.w3, &out.mul3, &a2, &cal.h2_mean, 0..HIDDEN);
    for ((a, b), e) in out.add3.iter_mut().zip(&folded.b3).zip(&e3) {
        *a = b - e;
    }
    Ok(())
}

/// Integer dot product of int8 weights with int16 activations (int32
/// accumulation: at most 256 * 127 * 32767 < 2^31, so the sum is exact and
/// its order free).
///
/// Written for the auto-vectoriser: each fixed-size block is one
/// `i8 x i16 -> i32` reduction, which LLVM lowers on x86-64 (SSE2) to
/// sign-extension plus `pmaddwd` (8 products and pairwise sums per
/// instruction) and one horizontal add per block; the plain iterator form
/// interleaved zeros and used half of each `pmaddwd`. 32-element blocks
/// were fastest on the host (16 and 64 lose to shuffles / spills), 8-element
/// blocks take the rest of the 88-input first layer. On Cortex-M the same
/// code compiles to scalar `SMLABB`-style multiply-accumulates.
#[inline]
fn dot_i8_i16(a: &[i8], b: &[i16]) -> i32 {
    let split = (a.len().min(b.len()) / BLOCK) * BLOCK;
    let (a_blocks, a_rest) = a.split_at(split);
    let (b_blocks, b_rest) = b.split_at(split);
    let mut s = 0i32;
    for (wa, xa) in a_blocks
        .chunks_exact(BLOCK)
        .zip(b_blocks.chunks_exact(BLOCK))
    {
        s = s.wrapping_add(block_dot::<BLOCK>(wa, xa));
    }
    let wc = a_rest.chunks_exact(TAIL_BLOCK);
    let xc = b_rest.chunks_exact(TAIL_BLOCK);
    let (wr, xr) = (wc.remainder(), xc.remainder());
    for (wa, xa) in wc.zip(xc) {
        s = s.wrapping_add(block_dot::<TAIL_BLOCK>(wa, xa));
    }
    for (&w, &x) in wr.iter().zip(xr) {
        s = s.wrapping_add(i32::from(w) * i32::from(x));
    }
    s
}

/// Block length of [`dot_i8_i16`].
const BLOCK: usize = 32;
/// Block length of the remainder in [`dot_i8_i16`].
const TAIL_BLOCK: usize = 8;

/// One fixed-length block of [`dot_i8_i16`] (slices of length `N`; other
/// lengths give 0, which the callers never pass).
#[inline(always)]
fn block_dot<const N: usize>(w: &[i8], x: &[i16]) -> i32 {
    let (Ok(w), Ok(x)) = (<&[i8; N]>::try_from(w), <&[i16; N]>::try_from(x)) else {
        return 0;
    };
    let mut t = 0i32;
    for (&wv, &xv) in w.iter().zip(x) {
        t = t.wrapping_add(i32::from(wv) * i32::from(xv));
    }
    t
}

/// Hidden layer: int8 weights, int16 in and out, ReLU in the clamp.
#[inline]
fn hidden_i8<const I: usize, const O: usize>(
    w: &[[i8; I]; O],
    mul: &[f32; O],
    add: &[f32; O],
    x: &[i16; I],
    y: &mut [i16; O],
) {
    // dot products first, then one requantisation loop that vectorises
    // (the same operations per element as interleaving them)
    let mut acc = [0i32; O];
    for (s, row) in acc.iter_mut().zip(w) {
        *s = dot_i8_i16(row, x);
    }
    for (((yo, &s), m), a) in y.iter_mut().zip(&acc).zip(mul).zip(add) {
        let v = (*m * s as f32 + a).clamp(0.0, I16_MAX);
        *yo = (v + 0.5) as i16;
    }
}

/// `libm::roundf(v) as i16` (half away from zero) for `|v| <= 32767` or NaN
/// (0), without the libm call, so the input quantisation vectorises:
/// `t = trunc(v)` and `v - t` are exact below 2^23.
#[inline(always)]
fn round_i16(v: f32) -> i16 {
    let t = v as i32;
    let f = v - t as f32;
    (t + i32::from(f >= 0.5) - i32::from(f <= -0.5)) as i16
}

impl ModelInt8 {
    /// Zeroed model (usable in a `static`).
    pub const fn zeroed() -> Self {
        ModelInt8 {
            header: Header::new(
                Quantisation::Int8,
                crate::model::Provenance {
                    config_hash: 0,
                    training_steps: 0,
                },
            ),
            kp: KeypointFold::zeroed(),
            in_inv_scale: [1.0; FOLDED_IN],
            w1: [[0; FOLDED_IN]; HIDDEN],
            mul1: [0.0; HIDDEN],
            add1: [0.0; HIDDEN],
            add1_kp: [0.0; HIDDEN],
            w2: [[0; HIDDEN]; HIDDEN],
            mul2: [0.0; HIDDEN],
            add2: [0.0; HIDDEN],
            w3: [[0; HIDDEN]; N_LOGITS],
            mul3: [0.0; N_LOGITS],
            add3: [0.0; N_LOGITS],
        }
    }

    /// Logits of the int8 network (layout of [`crate::forward_f32_logits`]).
    pub fn logits<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> [f32; N_LOGITS] {
        let stats = self.header.normaliser.apply(&obs.stats);
        let mut ybar = [0.0f32; N_QH * (KP_FEATURES + 1)];
        let any = self.kp.pool(obs, &mut scratch.y, &mut scratch.s, &mut ybar);
        let t = stats.iter().chain(&ybar);
        for ((q, &x), inv) in scratch.qt.iter_mut().zip(t).zip(&self.in_inv_scale) {
            *q = round_i16((x * inv).clamp(-I16_MAX, I16_MAX));
        }
        let add1 = if any { &self.add1_kp } else { &self.add1 };
        hidden_i8(&self.w1, &self.mul1, add1, &scratch.qt, &mut scratch.q1);
        hidden_i8(
            &self.w2,
            &self.mul2,
            &self.add2,
            &scratch.q1,
            &mut scratch.q2,
        );
        let mut out = [0.0f32; N_LOGITS];
        for (((o, row), m), a) in out.iter_mut().zip(&self.w3).zip(&self.mul3).zip(&self.add3) {
            *o = *m * dot_i8_i16(row, &scratch.q2) as f32 + a;
        }
        out
    }

    fn f32_tensors(&self) -> [&[f32]; 12] {
        [
            self.kp.r.as_flattened(),
            &self.kp.d,
            core::slice::from_ref(&self.kp.c_perp2),
            self.kp.pi.as_flattened(),
            &self.in_inv_scale,
            &self.mul1,
            &self.add1,
            &self.add1_kp,
            &self.mul2,
            &self.add2,
            &self.mul3,
            &self.add3,
        ]
    }
}

/// Writes an int8 blob of `model` into `out`; returns the bytes written
/// ([`INT8_BLOB_MAX_LEN`] always suffices).
pub fn encode_int8(model: &ModelInt8, out: &mut [u8]) -> Result<usize, Error> {
    model.header.validate()?;
    if model
        .f32_tensors()
        .iter()
        .any(|t| t.iter().any(|v| !v.is_finite()))
    {
        return Err(Error::NonFinite);
    }
    let mut h = model.header;
    h.quantisation = Quantisation::Int8;
    let mut w = Writer::start(out, &h)?;
    w.f32s(model.kp.r.as_flattened())?;
    w.f32s(&model.kp.d)?;
    w.f32s(core::slice::from_ref(&model.kp.c_perp2))?;
    w.f32s(model.kp.pi.as_flattened())?;
    w.f32s(&model.in_inv_scale)?;
    w.i8s(model.w1.as_flattened())?;
    w.f32s(&model.mul1)?;
    w.f32s(&model.add1)?;
    w.f32s(&model.add1_kp)?;
    w.i8s(model.w2.as_flattened())?;
    w.f32s(&model.mul2)?;
    w.f32s(&model.add2)?;
    w.i8s(model.w3.as_flattened())?;
    w.f32s(&model.mul3)?;
    w.f32s(&model.add3)?;
    w.finish()
}

/// Decodes an int8 blob into `model` (no allocation). Error order as for
/// [`crate::blob::decode_f32`]; non-positive input scales or multipliers
/// are [`Error::InvalidValue`].
pub fn decode_int8(bytes: &[u8], model: &mut ModelInt8) -> Result<(), Error> {
    let payload = payload(bytes)?;
    let (header, mut r) = Reader::open(payload, Quantisation::Int8)?;
    r.f32s(model.kp.r.as_flattened_mut())?;
    r.f32s(&mut model.kp.d)?;
    r.f32s(core::slice::from_mut(&mut model.kp.c_perp2))?;
    r.f32s(model.kp.pi.as_flattened_mut())?;
    r.f32s(&mut model.in_inv_scale)?;
    r.i8s(model.w1.as_flattened_mut())?;
    r.f32s(&mut model.mul1)?;
    r.f32s(&mut model.add1)?;
    r.f32s(&mut model.add1_kp)?;
    r.i8s(model.w2.as_flattened_mut())?;
    r.f32s(&mut model.mul2)?;
    r.f32s(&mut model.add2)?;
    r.i8s(model.w3.as_flattened_mut())?;
    r.f32s(&mut model.mul3)?;
    r.f32s(&mut model.add3)?;
    r.finish()?;
    let positive = model
        .in_inv_scale
        .iter()
        .chain(&model.mul1)
        .chain(&model.mul2)
        .chain(&model.mul3)
        .all(|&v| v > 0.0);
    if !positive || model.kp.c_perp2 < 0.0 {
        return Err(Error::InvalidValue);
    }
    model.header = header;
    model.kp.ln_eps = header.layer_norm_eps;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_i16_is_roundf() {
        let check = |v: f32| {
            let want = libm::roundf(v) as i16;
            assert_eq!(round_i16(v), want, "{v:e} ({:#x})", v.to_bits());
        };
        for v in [
            0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, 32767.0, -32767.0, 32766.5,
        ] {
            check(v);
        }
        check(f32::NAN);
        // both neighbours of every half in a range, and a sweep of the range
        for k in -2000..2000 {
            let h = k as f32 + 0.5;
            check(h);
            check(f32::from_bits(h.to_bits() + 1));
            check(f32::from_bits(h.to_bits() - 1));
        }
        for h in [0.5f32, 16383.5, 32766.5, -32766.5] {
            check(f32::from_bits(h.to_bits() + 1));
            check(f32::from_bits(h.to_bits() - 1));
        }
        let mut x = 0x1234_5678u32;
        for _ in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            check((x as f32 / u32::MAX as f32 - 0.5) * 2.0 * 32767.0);
        }
    }
}
