//! `agent-core`: the onboard policy that steers `vo-core`.
//!
//! `#![no_std]`, no allocator, no `unsafe`, no panics on input; maths via
//! `libm`, so host and firmware compute the same bits. The crate holds the
//! observation type ([`Observation`]), the weight-blob format ([`blob`]),
//! the f32 reference network ([`reference`](mod@reference)), a folded fast f32 path
//! ([`folded`]), an int8 path ([`int8`]) and the decision rules ([`policy`]).
//!
//! # The network (exact maths)
//!
//! Notation: matrices are row-major `[out][in]`, `Linear(x) = W x + b`
//! (PyTorch convention; burn stores `[in][out]`, so transpose on export).
//! Dimensions (compiled, checked against the blob header): `S = 24` map
//! statistics, keypoint inputs `3`, `D = 64`, `M = 4` queries, `H = 4` heads
//! of `d = 16`, hidden width `256`, logits `7 = 2 + 5`.
//!
//! 1. **Statistics**: `s_i = clamp((x_i - mean_i) / sqrt(var_i + eps), -clip,
//!    clip)` ([`Normaliser`], SB3 `VecNormalize`; `eps = 1e-8`, `clip = 10`
//!    by default, both stored in the blob). Non-finite inputs read as 0.
//! 2. **Keypoint encoder**, for each of the `n` keypoints `x_j = (inv_depth,
//!    u, v)` (padding is by count: exactly `n = keypoints.len()` exist):
//!    `z_j = W_e x_j + b_e` (`W_e: [64][3]`), then LayerNorm with biased
//!    variance: `mu = mean(z_j)`, `var = mean((z_j - mu)^2)`,
//!    `e_j = gamma * (z_j - mu) / sqrt(var + eps_ln) + beta`
//!    (`eps_ln` in the header, default 1e-5 as PyTorch/burn).
//! 3. **Cross-attention** (one layer, no residual, no feed-forward, all
//!    projections with bias): learned queries `Q: [4][64]`;
//!    `q_m = W_q Q_m + b_q`, `k_j = W_k e_j + b_k`, `v_j = W_v e_j + b_v`.
//!    Head `h` uses channels `16h .. 16h + 16`:
//!    `a_mhj = softmax_j(q_m[h] . k_j[h] / sqrt(16))` over the `n` keypoints,
//!    `o_m[h] = sum_j a_mhj v_j[h]`, `out_m = W_o o_m + b_o`.
//!    Encoder output `enc[64 m + c] = out_m[c]` (256 values, query-major).
//!    If `n = 0`, `enc = 0`.
//! 4. **Actor**: `x = [s (24); enc (256)]`, `h1 = relu(W_1 x + b_1)`,
//!    `h2 = relu(W_2 h1 + b_2)`, `logits = W_3 h2 + b_3`; logits 0-1 are the
//!    keyframe head (0 = no, 1 = yes), 2-6 the grid head (index into the
//!    blob's grid-cell table, default `vo_core::GRID_CELL_SIZES`).
//!    Deterministic decisions take each head's argmax ([`policy::Action`]).
//!
//! [`forward_f32_logits`] computes exactly this, step by step. The critic is
//! not part of the device network.
//!
//! # Folding (fast paths)
//!
//! Because the queries are constants and a keypoint has only 3 inputs, the
//! whole encoder collapses at load/export time ([`folded`]; f64 arithmetic):
//!
//! * LayerNorm: with `C = W_e - 1 mean_rows(W_e)` and `c = b_e - mean(b_e)`,
//!   `z_j - mu_j = C x_j + c`, and with the QR decomposition `C = Q R`,
//!   `c = Q d + c_perp`: `var_j = (|R x_j + d|^2 + |c_perp|^2) / 64` (a
//!   3x3 triangular product, no cancellation), `r_j = 1 / sqrt(var_j +
//!   eps_ln)` and `e_j = r_j G (C x_j + c) + beta` with `G = diag(gamma)`.
//! * Queries into keys: `q_m[h] . k_j[h] = (W_k[h]^T q_m[h]) . e_j + const`;
//!   constants over `j` cancel in the softmax, so with `y_j = (r_j x_j, r_j)`
//!   (4 values) the score is `Pi_mh . y_j`, `Pi_mh = [G C | G c]^T W_k[h]^T
//!   q_m[h] / 4` (4 values per query-head).
//! * Values after the weighted sum: the weights sum to 1, so `o_m[h] =
//!   W_v[h] (sum_j a_mhj e_j) + b_v[h] = F_h ybar_mh + g_h` with
//!   `ybar_mh = sum_j a_mhj y_j`, `F_h = W_v[h] [G C | G c]`,
//!   `g_h = W_v[h] beta + b_v[h]`.
//! * `W_o` and the encoder block of `W_1` are linear too, so
//!   `W_1 x = W_1s s + sum_mh T_mh ybar_mh + [n > 0] b_enc` with
//!   `T_mh = W_1m W_o[:, h] F_h` (`[256][4]`) and `b_enc = sum_m W_1m (W_o g
//!   + b_o)`. The first layer becomes `[256][24 + 16 * 4 = 88]`.
//!
//! Per keypoint the folded path costs about 15 flops for the LayerNorm
//! scale, 2 x 64 multiply-adds for the 16 scores (two-pass softmax), 16
//! exponentials ([`math::exp_softmax`]) and 64 multiply-adds of pooling,
//! instead of about 8.4k multiply-adds unfolded (the simpler fold,
//! queries into keys and values after the sum, would leave about 2.3k); the
//! MLP then costs about 90k multiply-adds instead of 139k + 32k. Folded and
//! reference logits agree to about 1e-6 (tested at 1e-5).
//!
//! # Which path to use
//!
//! * [`forward_f32_logits`] on a [`ModelF32`]: the specification; tests and
//!   trainer parity.
//! * [`FoldedF32::logits`] (fold a decoded [`ModelF32`] with
//!   [`FoldedF32::fold_from`]): the fast f32 path.
//! * [`ModelInt8::logits`] (decoded from an int8 blob, built on the host by
//!   [`calibrate`] + [`quantize_int8`] + [`encode_int8`]): the device path,
//!   95 KiB of weights instead of 361 KiB; [`ModelInt8View::logits`]
//!   ([`view_int8`]) is the same pass with the weights read in place from
//!   the blob (flash on a firmware), only 6 KiB of f32 constants in RAM.
//!
//! Both fast paths implement [`Policy`], whose provided `decide` (argmax per
//! head, then [`Action::decisions`]) is the one way logits become
//! `vo_core::Decisions`; [`LoadedModel`] is a decoded blob of either kind.
//!
//! Working memory of the fast paths: one caller-owned [`Scratch`]
//! (`Scratch::<180>::BYTES` = 18,000 bytes) plus about 1 KiB of stack.
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod blob;
mod crc32;
pub mod dims;
pub mod error;
pub mod folded;
pub mod frame_step;
pub mod int8;
pub mod math;
pub mod model;
pub mod network;
pub mod observation;
pub mod policy;
pub mod reference;
pub mod synthetic;

pub use blob::{decode_f32, encode_f32};
pub use crc32::{crc32, Crc32};
pub use error::Error;
pub use folded::{FoldedF32, Scratch};
pub use frame_step::{Clock, FrameStep, FrameTicks, NoClock};
pub use int8::{
    calibrate, decode_int8, encode_int8, quantize_int8, view_int8, Calibration, Hessians,
    Int8Params, ModelInt8, ModelInt8View,
};
pub use model::{ActorParamsF32, Header, ModelF32, Provenance, Quantisation};
pub use network::{LoadedModel, Policy};
pub use observation::{Normaliser, Observation};
pub use policy::{Action, Pcg32, Rng};
pub use reference::forward_f32_logits;
