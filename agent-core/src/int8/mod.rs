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
use crate::folded::{KeypointFold, Scratch};
use crate::model::{Header, Quantisation};
use crate::observation::Observation;
use crate::Error;

mod quantise;

pub use quantise::{calibrate, quantize_int8, Calibration, Hessians};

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

/// The f32 part of the int8 actor and its header: everything but the
/// three int8 weight matrices (about 6 KiB). [`ModelInt8`] owns one with
/// the weights; [`ModelInt8View`] borrows one and reads the weights in
/// place from the blob bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Int8Params {
    /// Blob header (quantisation [`Quantisation::Int8`]).
    pub header: Header,
    /// Per-keypoint f32 constants.
    pub kp: KeypointFold,
    /// `1 / a_i` of the first-layer inputs.
    pub in_inv_scale: [f32; FOLDED_IN],
    /// First layer requantisation multiplier.
    pub mul1: [f32; HIDDEN],
    /// First layer requantisation offset without keypoints.
    pub add1: [f32; HIDDEN],
    /// First layer requantisation offset with keypoints.
    pub add1_kp: [f32; HIDDEN],
    /// Second layer requantisation multiplier.
    pub mul2: [f32; HIDDEN],
    /// Second layer requantisation offset.
    pub add2: [f32; HIDDEN],
    /// Logit scale `s_o`.
    pub mul3: [f32; N_LOGITS],
    /// Logit bias.
    pub add3: [f32; N_LOGITS],
}

/// The int8 actor with its weights in RAM (about 94 KiB).
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInt8 {
    /// Header and f32 constants.
    pub params: Int8Params,
    /// First layer weights.
    pub w1: [[i8; FOLDED_IN]; HIDDEN],
    /// Second layer weights.
    pub w2: [[i8; HIDDEN]; HIDDEN],
    /// Logit layer weights.
    pub w3: [[i8; HIDDEN]; N_LOGITS],
}

/// The int8 actor over an int8 blob's bytes: the weight matrices are read in
/// place (e.g. from flash, where a firmware keeps the blob), only the f32
/// constants ([`Int8Params`]) are decoded into RAM. Built by [`view_int8`],
/// which checks the blob as [`decode_int8`] does; its logits are bit for
/// bit those of the decoded [`ModelInt8`] (one forward pass serves both).
#[derive(Clone, Copy, Debug)]
pub struct ModelInt8View<'a> {
    params: &'a Int8Params,
    w1: &'a [u8],
    w2: &'a [u8],
    w3: &'a [u8],
}

/// Bytes of the first, second and logit weight matrices.
const W1_LEN: usize = HIDDEN * FOLDED_IN;
const W2_LEN: usize = HIDDEN * HIDDEN;
const W3_LEN: usize = N_LOGITS * HIDDEN;

/// One int8 weight as stored: `i8` in a decoded model, a blob byte (its
/// two's complement) in a view. Widening is exact either way.
trait Weight: Copy {
    fn widen(self) -> i32;
}

impl Weight for i8 {
    #[inline(always)]
    fn widen(self) -> i32 {
        i32::from(self)
    }
}

impl Weight for u8 {
    #[inline(always)]
    fn widen(self) -> i32 {
        i32::from(i8::from_le_bytes([self]))
    }
}

/// Largest int16 magnitude used for the first-layer input.
pub(crate) const I16_MAX: f32 = 32767.0;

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
/// code compiles to scalar `SMLABB`-style multiply-accumulates. Always
/// inlined: out of line (as LLVM left it for the Cortex-M7 once it was
/// generic over the weight storage) the calls and spills cost 7 % more
/// instructions per forward pass.
#[inline(always)]
fn dot_i8_i16<E: Weight>(a: &[E], b: &[i16]) -> i32 {
    let split = (a.len().min(b.len()) / BLOCK) * BLOCK;
    let (a_blocks, a_rest) = a.split_at(split);
    let (b_blocks, b_rest) = b.split_at(split);
    let mut s = 0i32;
    for (wa, xa) in a_blocks
        .chunks_exact(BLOCK)
        .zip(b_blocks.chunks_exact(BLOCK))
    {
        s = s.wrapping_add(block_dot::<E, BLOCK>(wa, xa));
    }
    let wc = a_rest.chunks_exact(TAIL_BLOCK);
    let xc = b_rest.chunks_exact(TAIL_BLOCK);
    let (wr, xr) = (wc.remainder(), xc.remainder());
    for (wa, xa) in wc.zip(xc) {
        s = s.wrapping_add(block_dot::<E, TAIL_BLOCK>(wa, xa));
    }
    for (&w, &x) in wr.iter().zip(xr) {
        s = s.wrapping_add(w.widen() * i32::from(x));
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
fn block_dot<E: Weight, const N: usize>(w: &[E], x: &[i16]) -> i32 {
    let (Ok(w), Ok(x)) = (<&[E; N]>::try_from(w), <&[i16; N]>::try_from(x)) else {
        return 0;
    };
    let mut t = 0i32;
    for (&wv, &xv) in w.iter().zip(x) {
        t = t.wrapping_add(wv.widen() * i32::from(xv));
    }
    t
}

/// Hidden layer: int8 weights, int16 in and out, ReLU in the clamp.
#[inline]
fn hidden_i8<E: Weight, const I: usize, const O: usize>(
    w: &[E],
    mul: &[f32; O],
    add: &[f32; O],
    x: &[i16; I],
    y: &mut [i16; O],
) {
    // dot products first, then one requantisation loop that vectorises
    // (the same operations per element as interleaving them)
    let mut acc = [0i32; O];
    let (rows, _) = w.as_chunks::<I>();
    for (s, row) in acc.iter_mut().zip(rows) {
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

impl Int8Params {
    /// Zeroed constants (usable in a `static`).
    pub const fn zeroed() -> Self {
        Int8Params {
            header: Header::new(
                Quantisation::Int8,
                crate::model::Provenance {
                    config_hash: 0,
                    training_steps: 0,
                },
            ),
            kp: KeypointFold::zeroed(),
            in_inv_scale: [1.0; FOLDED_IN],
            mul1: [0.0; HIDDEN],
            add1: [0.0; HIDDEN],
            add1_kp: [0.0; HIDDEN],
            mul2: [0.0; HIDDEN],
            add2: [0.0; HIDDEN],
            mul3: [0.0; N_LOGITS],
            add3: [0.0; N_LOGITS],
        }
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

/// The forward pass of the int8 network, over either weight storage
/// (`w1`, `w2`, `w3` row-major, lengths [`W1_LEN`], [`W2_LEN`], [`W3_LEN`]).
fn forward<E: Weight, const K: usize>(
    p: &Int8Params,
    (w1, w2, w3): (&[E], &[E], &[E]),
    obs: &Observation<K>,
    scratch: &mut Scratch<K>,
) -> [f32; N_LOGITS] {
    let stats = p.header.normaliser.apply(&obs.stats);
    let mut ybar = [0.0f32; N_QH * (KP_FEATURES + 1)];
    let any = p.kp.pool(obs, &mut scratch.y, &mut scratch.s, &mut ybar);
    let t = stats.iter().chain(&ybar);
    for ((q, &x), inv) in scratch.qt.iter_mut().zip(t).zip(&p.in_inv_scale) {
        *q = round_i16((x * inv).clamp(-I16_MAX, I16_MAX));
    }
    let add1 = if any { &p.add1_kp } else { &p.add1 };
    hidden_i8(w1, &p.mul1, add1, &scratch.qt, &mut scratch.q1);
    hidden_i8(w2, &p.mul2, &p.add2, &scratch.q1, &mut scratch.q2);
    let mut out = [0.0f32; N_LOGITS];
    let (rows, _) = w3.as_chunks::<HIDDEN>();
    for (((o, row), m), a) in out.iter_mut().zip(rows).zip(&p.mul3).zip(&p.add3) {
        *o = *m * dot_i8_i16(row, &scratch.q2) as f32 + a;
    }
    out
}

impl ModelInt8 {
    /// Zeroed model (usable in a `static`).
    pub const fn zeroed() -> Self {
        ModelInt8 {
            params: Int8Params::zeroed(),
            w1: [[0; FOLDED_IN]; HIDDEN],
            w2: [[0; HIDDEN]; HIDDEN],
            w3: [[0; HIDDEN]; N_LOGITS],
        }
    }

    /// The blob header.
    pub fn header(&self) -> &Header {
        &self.params.header
    }

    /// Logits of the int8 network (layout of [`crate::forward_f32_logits`]).
    pub fn logits<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> [f32; N_LOGITS] {
        let w = (
            self.w1.as_flattened(),
            self.w2.as_flattened(),
            self.w3.as_flattened(),
        );
        forward(&self.params, w, obs, scratch)
    }
}

impl ModelInt8View<'_> {
    /// Header and f32 constants.
    pub fn params(&self) -> &Int8Params {
        self.params
    }

    /// The blob header.
    pub fn header(&self) -> &Header {
        &self.params.header
    }

    /// Logits of the int8 network, bit for bit [`ModelInt8::logits`] of the
    /// same blob.
    pub fn logits<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> [f32; N_LOGITS] {
        forward(self.params, (self.w1, self.w2, self.w3), obs, scratch)
    }
}

/// Writes an int8 blob of `model` into `out`; returns the bytes written
/// ([`INT8_BLOB_MAX_LEN`] always suffices).
pub fn encode_int8(model: &ModelInt8, out: &mut [u8]) -> Result<usize, Error> {
    let p = &model.params;
    p.header.validate()?;
    if p.f32_tensors()
        .iter()
        .any(|t| t.iter().any(|v| !v.is_finite()))
    {
        return Err(Error::NonFinite);
    }
    let mut h = p.header;
    h.quantisation = Quantisation::Int8;
    let mut w = Writer::start(out, &h)?;
    w.f32s(p.kp.r.as_flattened())?;
    w.f32s(&p.kp.d)?;
    w.f32s(core::slice::from_ref(&p.kp.c_perp2))?;
    w.f32s(p.kp.pi.as_flattened())?;
    w.f32s(&p.in_inv_scale)?;
    w.i8s(model.w1.as_flattened())?;
    w.f32s(&p.mul1)?;
    w.f32s(&p.add1)?;
    w.f32s(&p.add1_kp)?;
    w.i8s(model.w2.as_flattened())?;
    w.f32s(&p.mul2)?;
    w.f32s(&p.add2)?;
    w.i8s(model.w3.as_flattened())?;
    w.f32s(&p.mul3)?;
    w.f32s(&p.add3)?;
    w.finish()
}

/// The weight matrices of a checked int8 blob, as its bytes.
struct BlobWeights<'a> {
    w1: &'a [u8],
    w2: &'a [u8],
    w3: &'a [u8],
}

/// Checks an int8 blob and decodes its f32 constants into `p`; returns its
/// weight bytes. The one parser of int8 blobs: [`decode_int8`] copies the
/// weights, [`view_int8`] keeps them in place. Error order as for
/// [`crate::blob::decode_f32`]; non-positive input scales or multipliers
/// are [`Error::InvalidValue`].
fn parse_int8<'a>(bytes: &'a [u8], p: &mut Int8Params) -> Result<BlobWeights<'a>, Error> {
    let payload = payload(bytes)?;
    let (header, mut r) = Reader::open(payload, Quantisation::Int8)?;
    r.f32s(p.kp.r.as_flattened_mut())?;
    r.f32s(&mut p.kp.d)?;
    r.f32s(core::slice::from_mut(&mut p.kp.c_perp2))?;
    r.f32s(p.kp.pi.as_flattened_mut())?;
    r.f32s(&mut p.in_inv_scale)?;
    let w1 = r.bytes(W1_LEN)?;
    r.f32s(&mut p.mul1)?;
    r.f32s(&mut p.add1)?;
    r.f32s(&mut p.add1_kp)?;
    let w2 = r.bytes(W2_LEN)?;
    r.f32s(&mut p.mul2)?;
    r.f32s(&mut p.add2)?;
    let w3 = r.bytes(W3_LEN)?;
    r.f32s(&mut p.mul3)?;
    r.f32s(&mut p.add3)?;
    r.finish()?;
    let positive = p
        .in_inv_scale
        .iter()
        .chain(&p.mul1)
        .chain(&p.mul2)
        .chain(&p.mul3)
        .all(|&v| v > 0.0);
    if !positive || p.kp.c_perp2 < 0.0 {
        return Err(Error::InvalidValue);
    }
    p.header = header;
    p.kp.ln_eps = header.layer_norm_eps;
    Ok(BlobWeights { w1, w2, w3 })
}

/// Decodes an int8 blob into `model` (no allocation). Error order as for
/// [`crate::blob::decode_f32`]; non-positive input scales or multipliers
/// are [`Error::InvalidValue`]. On error `model` is left partly written.
pub fn decode_int8(bytes: &[u8], model: &mut ModelInt8) -> Result<(), Error> {
    let w = parse_int8(bytes, &mut model.params)?;
    let copy = |dst: &mut [i8], src: &[u8]| {
        for (d, &b) in dst.iter_mut().zip(src) {
            *d = i8::from_le_bytes([b]);
        }
    };
    copy(model.w1.as_flattened_mut(), w.w1);
    copy(model.w2.as_flattened_mut(), w.w2);
    copy(model.w3.as_flattened_mut(), w.w3);
    Ok(())
}

/// Checks an int8 blob as [`decode_int8`] does (same errors, same order),
/// decodes its f32 constants into `params` and returns the network over the
/// blob's weight bytes, read in place: no copy of the 89,856 weight bytes.
/// On error `params` is left partly written.
pub fn view_int8<'a>(
    bytes: &'a [u8],
    params: &'a mut Int8Params,
) -> Result<ModelInt8View<'a>, Error> {
    let w = parse_int8(bytes, params)?;
    Ok(ModelInt8View {
        params,
        w1: w.w1,
        w2: w.w2,
        w3: w.w3,
    })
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
