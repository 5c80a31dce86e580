//! Calibration and quantisation of the folded f32 network into the int8
//! model (the export step, host side; `no_std` like the rest of the crate).

use super::{ModelInt8, I16_MAX};
use crate::dims::*;
use crate::folded::{FoldedF32, Scratch};
use crate::model::{Header, Quantisation};
use crate::observation::Observation;
use crate::Error;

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
    out.params.header = *header;
    out.params.header.quantisation = Quantisation::Int8;
    out.params.header.normaliser = folded.normaliser;
    out.params.header.grid_cell_px = folded.grid_cell_px;
    out.params.header.layer_norm_eps = folded.kp.ln_eps;
    out.params.kp = folded.kp.clone();
    let max_of = |x: &[f32]| x.iter().fold(0.0f32, |m, &v| m.max(v));
    let a_in = [act_scale(max_of(&cal.input_max[N_STATS..])).max(folded.normaliser.clip / I16_MAX);
        FOLDED_IN];
    let a1 = [act_scale(max_of(&cal.h1_max)); HIDDEN];
    let a2 = [act_scale(max_of(&cal.h2_max)); HIDDEN];
    for (inv, a) in out.params.in_inv_scale.iter_mut().zip(&a_in) {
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
        out.params.mul1[o] = s1[o] / a1[o];
        out.params.add1[o] = (folded.b1[o] - e1_stats[o]) / a1[o];
        out.params.add1_kp[o] = (folded.b1_kp[o] - e1_all[o]) / a1[o];
    }
    let mut s2 = [0.0f32; HIDDEN];
    quantise_layer(&folded.w2, &a1, u1, &mut out.w2, &mut s2);
    let e2 = mean_error(&folded.w2, &out.w2, &s2, &a1, &cal.h1_mean, 0..HIDDEN);
    for o in 0..HIDDEN {
        out.params.mul2[o] = s2[o] / a2[o];
        out.params.add2[o] = (folded.b2[o] - e2[o]) / a2[o];
    }
    quantise_layer(&folded.w3, &a2, u2, &mut out.w3, &mut out.params.mul3);
    let e3 = mean_error(
        &folded.w3,
        &out.w3,
        &out.params.mul3,
        &a2,
        &cal.h2_mean,
        0..HIDDEN,
    );
    for ((a, b), e) in out.params.add3.iter_mut().zip(&folded.b3).zip(&e3) {
        *a = b - e;
    }
    Ok(())
}
