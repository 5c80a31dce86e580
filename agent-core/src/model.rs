//! The f32 actor parameters: the owned fixed-size [`ModelF32`] a blob
//! decodes into, and the borrowed host-side view [`ActorParamsF32`] a
//! trainer fills from its own tensors to write a blob.
//!
//! Every matrix is row-major `[out][in]` (the PyTorch `nn.Linear.weight`
//! convention, `y = W x + b`). burn's `Linear` stores its weight as
//! `[d_input, d_output]`: transpose it when exporting from burn.

use serde::{Deserialize, Serialize};

use crate::dims::*;
use crate::observation::Normaliser;
use crate::Error;

/// How the tensors of a blob are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Quantisation {
    /// Plain f32 parameters of the unfolded network ([`ModelF32`]).
    F32,
    /// Folded network with int8 weights ([`crate::int8::ModelInt8`]).
    Int8,
}

/// Where the weights came from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    /// Hash of the training configuration (chosen by the trainer).
    pub config_hash: u64,
    /// Environment steps the policy was trained for.
    pub training_steps: u64,
}

/// Blob header: everything but the tensors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Architecture dimensions (must equal [`Dims::COMPILED`] to load).
    pub dims: Dims,
    /// Tensor storage kind.
    pub quantisation: Quantisation,
    /// Normaliser of the 24 map statistics.
    pub normaliser: Normaliser,
    /// Grid cell sizes (level-0 pixels) of the grid head, in logit order.
    pub grid_cell_px: [u16; N_GRID],
    /// Epsilon of the keypoint LayerNorm (PyTorch and burn default 1e-5).
    pub layer_norm_eps: f32,
    /// Training provenance.
    pub provenance: Provenance,
}

impl Header {
    /// A header for the compiled dimensions with default normaliser, the
    /// `vo_core` grid table and LayerNorm epsilon 1e-5.
    pub const fn new(quantisation: Quantisation, provenance: Provenance) -> Header {
        Header {
            dims: Dims::COMPILED,
            quantisation,
            normaliser: Normaliser::IDENTITY,
            grid_cell_px: vo_core::GRID_CELL_SIZES,
            layer_norm_eps: 1e-5,
            provenance,
        }
    }

    /// Checks dimensions and values (not the quantisation kind).
    pub fn validate(&self) -> Result<(), Error> {
        if !self.dims.matches_compiled() {
            return Err(Error::DimensionMismatch);
        }
        self.normaliser.validate()?;
        if !self.layer_norm_eps.is_finite() {
            return Err(Error::NonFinite);
        }
        if self.layer_norm_eps <= 0.0 || self.grid_cell_px.contains(&0) {
            return Err(Error::InvalidValue);
        }
        Ok(())
    }
}

/// Number of tensors in an f32 blob.
pub const N_F32_TENSORS: usize = 19;

/// Names and lengths of the f32 tensors, in blob order. Each is row-major
/// `[out][in]` for matrices.
pub const F32_TENSORS: [(&str, usize); N_F32_TENSORS] = [
    ("enc_w", D_MODEL * KP_FEATURES),
    ("enc_b", D_MODEL),
    ("ln_gamma", D_MODEL),
    ("ln_beta", D_MODEL),
    ("queries", N_QUERIES * D_MODEL),
    ("wq", D_MODEL * D_MODEL),
    ("bq", D_MODEL),
    ("wk", D_MODEL * D_MODEL),
    ("bk", D_MODEL),
    ("wv", D_MODEL * D_MODEL),
    ("bv", D_MODEL),
    ("wo", D_MODEL * D_MODEL),
    ("bo", D_MODEL),
    ("w1", HIDDEN * ACTOR_IN),
    ("b1", HIDDEN),
    ("w2", HIDDEN * HIDDEN),
    ("b2", HIDDEN),
    ("w3", N_LOGITS * HIDDEN),
    ("b3", N_LOGITS),
];

/// Number of f32 actor parameters (156,807 for the reference dimensions).
pub const N_PARAMS_F32: usize = {
    let mut n = 0;
    let mut i = 0;
    while i < F32_TENSORS.len() {
        n += F32_TENSORS[i].1;
        i += 1;
    }
    n
};

/// Borrowed actor parameters, flattened row-major `[out][in]`, lengths as in
/// [`F32_TENSORS`]. What a trainer hands to [`crate::blob::encode_f32`].
#[derive(Clone, Copy, Debug)]
pub struct ActorParamsF32<'a> {
    /// Keypoint encoder weight `[64][3]`.
    pub enc_w: &'a [f32],
    /// Keypoint encoder bias `[64]`.
    pub enc_b: &'a [f32],
    /// LayerNorm scale `[64]`.
    pub ln_gamma: &'a [f32],
    /// LayerNorm shift `[64]`.
    pub ln_beta: &'a [f32],
    /// Learned query tokens `[4][64]`.
    pub queries: &'a [f32],
    /// Query projection weight `[64][64]`.
    pub wq: &'a [f32],
    /// Query projection bias `[64]`.
    pub bq: &'a [f32],
    /// Key projection weight `[64][64]`.
    pub wk: &'a [f32],
    /// Key projection bias `[64]`.
    pub bk: &'a [f32],
    /// Value projection weight `[64][64]`.
    pub wv: &'a [f32],
    /// Value projection bias `[64]`.
    pub bv: &'a [f32],
    /// Attention output projection weight `[64][64]`.
    pub wo: &'a [f32],
    /// Attention output projection bias `[64]`.
    pub bo: &'a [f32],
    /// First actor layer weight `[256][280]` (input: 24 normalised stats, then
    /// the encoder output, query-major: `enc[m * 64 + c]`).
    pub w1: &'a [f32],
    /// First actor layer bias `[256]`.
    pub b1: &'a [f32],
    /// Second actor layer weight `[256][256]`.
    pub w2: &'a [f32],
    /// Second actor layer bias `[256]`.
    pub b2: &'a [f32],
    /// Logit layer weight `[7][256]` (rows 0-1 keyframe head, 2-6 grid head).
    pub w3: &'a [f32],
    /// Logit layer bias `[7]`.
    pub b3: &'a [f32],
}

impl<'a> ActorParamsF32<'a> {
    /// The tensors in blob order.
    pub fn tensors(&self) -> [&'a [f32]; N_F32_TENSORS] {
        [
            self.enc_w,
            self.enc_b,
            self.ln_gamma,
            self.ln_beta,
            self.queries,
            self.wq,
            self.bq,
            self.wk,
            self.bk,
            self.wv,
            self.bv,
            self.wo,
            self.bo,
            self.w1,
            self.b1,
            self.w2,
            self.b2,
            self.w3,
            self.b3,
        ]
    }

    /// Checks every length against [`F32_TENSORS`] and every value for
    /// finiteness.
    pub fn validate(&self) -> Result<(), Error> {
        for (t, (_, len)) in self.tensors().iter().zip(F32_TENSORS) {
            if t.len() != len {
                return Err(Error::BufferSize);
            }
            if t.iter().any(|x| !x.is_finite()) {
                return Err(Error::NonFinite);
            }
        }
        Ok(())
    }
}

/// The unfolded f32 actor, owned in fixed-size arrays (about 613 KiB).
/// Field meanings as in [`ActorParamsF32`].
#[derive(Clone, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct ModelF32 {
    /// Blob header (normaliser, grid table, provenance...).
    pub header: Header,
    pub enc_w: [[f32; KP_FEATURES]; D_MODEL],
    pub enc_b: [f32; D_MODEL],
    pub ln_gamma: [f32; D_MODEL],
    pub ln_beta: [f32; D_MODEL],
    pub queries: [[f32; D_MODEL]; N_QUERIES],
    pub wq: [[f32; D_MODEL]; D_MODEL],
    pub bq: [f32; D_MODEL],
    pub wk: [[f32; D_MODEL]; D_MODEL],
    pub bk: [f32; D_MODEL],
    pub wv: [[f32; D_MODEL]; D_MODEL],
    pub bv: [f32; D_MODEL],
    pub wo: [[f32; D_MODEL]; D_MODEL],
    pub bo: [f32; D_MODEL],
    pub w1: [[f32; ACTOR_IN]; HIDDEN],
    pub b1: [f32; HIDDEN],
    pub w2: [[f32; HIDDEN]; HIDDEN],
    pub b2: [f32; HIDDEN],
    pub w3: [[f32; HIDDEN]; N_LOGITS],
    pub b3: [f32; N_LOGITS],
}

impl ModelF32 {
    /// All-zero parameters with a default f32 header (usable in a `static`).
    pub const fn zeroed() -> ModelF32 {
        ModelF32 {
            header: Header::new(
                Quantisation::F32,
                Provenance {
                    config_hash: 0,
                    training_steps: 0,
                },
            ),
            enc_w: [[0.0; KP_FEATURES]; D_MODEL],
            enc_b: [0.0; D_MODEL],
            ln_gamma: [0.0; D_MODEL],
            ln_beta: [0.0; D_MODEL],
            queries: [[0.0; D_MODEL]; N_QUERIES],
            wq: [[0.0; D_MODEL]; D_MODEL],
            bq: [0.0; D_MODEL],
            wk: [[0.0; D_MODEL]; D_MODEL],
            bk: [0.0; D_MODEL],
            wv: [[0.0; D_MODEL]; D_MODEL],
            bv: [0.0; D_MODEL],
            wo: [[0.0; D_MODEL]; D_MODEL],
            bo: [0.0; D_MODEL],
            w1: [[0.0; ACTOR_IN]; HIDDEN],
            b1: [0.0; HIDDEN],
            w2: [[0.0; HIDDEN]; HIDDEN],
            b2: [0.0; HIDDEN],
            w3: [[0.0; HIDDEN]; N_LOGITS],
            b3: [0.0; N_LOGITS],
        }
    }

    /// Borrowed flat view of the parameters.
    pub fn params(&self) -> ActorParamsF32<'_> {
        ActorParamsF32 {
            enc_w: self.enc_w.as_flattened(),
            enc_b: &self.enc_b,
            ln_gamma: &self.ln_gamma,
            ln_beta: &self.ln_beta,
            queries: self.queries.as_flattened(),
            wq: self.wq.as_flattened(),
            bq: &self.bq,
            wk: self.wk.as_flattened(),
            bk: &self.bk,
            wv: self.wv.as_flattened(),
            bv: &self.bv,
            wo: self.wo.as_flattened(),
            bo: &self.bo,
            w1: self.w1.as_flattened(),
            b1: &self.b1,
            w2: self.w2.as_flattened(),
            b2: &self.b2,
            w3: self.w3.as_flattened(),
            b3: &self.b3,
        }
    }

    /// Mutable flat views in blob order.
    pub(crate) fn tensors_mut(&mut self) -> [&mut [f32]; N_F32_TENSORS] {
        [
            self.enc_w.as_flattened_mut(),
            &mut self.enc_b,
            &mut self.ln_gamma,
            &mut self.ln_beta,
            self.queries.as_flattened_mut(),
            self.wq.as_flattened_mut(),
            &mut self.bq,
            self.wk.as_flattened_mut(),
            &mut self.bk,
            self.wv.as_flattened_mut(),
            &mut self.bv,
            self.wo.as_flattened_mut(),
            &mut self.bo,
            self.w1.as_flattened_mut(),
            &mut self.b1,
            self.w2.as_flattened_mut(),
            &mut self.b2,
            self.w3.as_flattened_mut(),
            &mut self.b3,
        ]
    }

    /// Fills `self` from borrowed parameters and a header (validated).
    pub fn set_params(
        &mut self,
        params: &ActorParamsF32<'_>,
        header: &Header,
    ) -> Result<(), Error> {
        params.validate()?;
        header.validate()?;
        for (dst, src) in self.tensors_mut().into_iter().zip(params.tensors()) {
            for (d, s) in dst.iter_mut().zip(src) {
                *d = *s;
            }
        }
        self.header = *header;
        self.header.quantisation = Quantisation::F32;
        Ok(())
    }
}
