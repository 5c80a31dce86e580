//! The actor's parameters in `agent-core`'s layout: every matrix row-major
//! `[out][in]` (burn stores `Linear` weights `[in][out]`, so they are
//! transposed here), tensors named and ordered as `agent_core::model::F32_TENSORS`;
//! and the `agent-core` model, header and f32 blob built from them (the
//! trainer's rollout actor and the exporter share these).

use agent_core::blob::{encode_f32, F32_BLOB_MAX_LEN};
use agent_core::{ActorParamsF32, Header, ModelF32, Normaliser, Provenance, Quantisation};
use burn::module::Param;
use burn::nn::Linear;
use burn::tensor::Tensor;

use super::model::{ActorCritic, LN_EPS};
use super::normalizer::{RunningNorm, NORM_CLIP, NORM_EPSILON};
use super::weights::values;
use crate::error::{Error, Result};

/// Owned actor parameters, row-major `[out][in]`.
#[derive(Clone, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct ActorParams {
    pub enc_w: Vec<f32>,
    pub enc_b: Vec<f32>,
    pub ln_gamma: Vec<f32>,
    pub ln_beta: Vec<f32>,
    pub queries: Vec<f32>,
    pub wq: Vec<f32>,
    pub bq: Vec<f32>,
    pub wk: Vec<f32>,
    pub bk: Vec<f32>,
    pub wv: Vec<f32>,
    pub bv: Vec<f32>,
    pub wo: Vec<f32>,
    pub bo: Vec<f32>,
    pub w1: Vec<f32>,
    pub b1: Vec<f32>,
    pub w2: Vec<f32>,
    pub b2: Vec<f32>,
    pub w3: Vec<f32>,
    pub b3: Vec<f32>,
}

/// burn `[in][out]` weight -> row-major `[out][in]`.
fn transposed(param: &Param<Tensor<2>>) -> Vec<f32> {
    let [d_in, d_out] = param.val().dims();
    let v = values(param);
    let mut t = vec![0.0f32; v.len()];
    for i in 0..d_in {
        for o in 0..d_out {
            t[o * d_in + i] = v[i * d_out + o];
        }
    }
    t
}

fn weight_bias(l: &Linear) -> (Vec<f32>, Vec<f32>) {
    let b = l.bias.as_ref().map(values).unwrap_or_else(|| {
        let [_, d_out] = l.weight.val().dims();
        vec![0.0; d_out]
    });
    (transposed(&l.weight), b)
}

impl ActorParams {
    /// The actor part of `model` (the critic is not exported).
    pub fn from_model(model: &ActorCritic) -> ActorParams {
        let e = &model.encoder;
        let (enc_w, enc_b) = weight_bias(&e.embed);
        let (wq, bq) = weight_bias(&e.q_proj);
        let (wk, bk) = weight_bias(&e.k_proj);
        let (wv, bv) = weight_bias(&e.v_proj);
        let (wo, bo) = weight_bias(&e.out_proj);
        let (w1, b1) = weight_bias(&model.actor.l1);
        let (w2, b2) = weight_bias(&model.actor.l2);
        let (w3, b3) = weight_bias(&model.actor.out);
        ActorParams {
            enc_w,
            enc_b,
            ln_gamma: values(&e.norm.gamma),
            ln_beta: e
                .norm
                .beta
                .as_ref()
                .map(values)
                .unwrap_or_else(|| vec![0.0; 64]),
            queries: values(&e.queries),
            wq,
            bq,
            wk,
            bk,
            wv,
            bv,
            wo,
            bo,
            w1,
            b1,
            w2,
            b2,
            w3,
            b3,
        }
    }
}

/// The blob normaliser of `norm` (frozen running statistics).
pub fn normaliser(norm: &RunningNorm) -> Normaliser {
    let (mean, var) = norm.mean_var_f32();
    Normaliser {
        mean,
        var,
        eps: NORM_EPSILON as f32,
        clip: NORM_CLIP,
    }
}

/// Blob header for an actor trained with `norm`.
pub fn header(norm: &RunningNorm, quantisation: Quantisation, provenance: Provenance) -> Header {
    let mut h = Header::new(quantisation, provenance);
    h.normaliser = normaliser(norm);
    h.layer_norm_eps = LN_EPS;
    h
}

impl ActorParams {
    /// Borrowed view in `agent-core`'s parameter struct.
    pub fn as_agent(&self) -> ActorParamsF32<'_> {
        ActorParamsF32 {
            enc_w: &self.enc_w,
            enc_b: &self.enc_b,
            ln_gamma: &self.ln_gamma,
            ln_beta: &self.ln_beta,
            queries: &self.queries,
            wq: &self.wq,
            bq: &self.bq,
            wk: &self.wk,
            bk: &self.bk,
            wv: &self.wv,
            bv: &self.bv,
            wo: &self.wo,
            bo: &self.bo,
            w1: &self.w1,
            b1: &self.b1,
            w2: &self.w2,
            b2: &self.b2,
            w3: &self.w3,
            b3: &self.b3,
        }
    }
}

/// An f32 blob of `model`'s actor with `norm`'s statistics.
pub fn f32_blob(
    model: &ActorCritic,
    norm: &RunningNorm,
    provenance: Provenance,
) -> Result<Vec<u8>> {
    let params = ActorParams::from_model(model);
    let header = header(norm, Quantisation::F32, provenance);
    let mut out = vec![0u8; F32_BLOB_MAX_LEN];
    let n = encode_f32(&params.as_agent(), &header, &mut out)
        .map_err(|e| Error::Export(format!("encoding the f32 blob: {e}")))?;
    out.truncate(n);
    Ok(out)
}

/// `agent-core`'s f32 model of `model`'s actor (boxed: about 613 KiB).
pub fn model_f32(
    model: &ActorCritic,
    norm: &RunningNorm,
    provenance: Provenance,
) -> Result<Box<ModelF32>> {
    let params = ActorParams::from_model(model);
    let header = header(norm, Quantisation::F32, provenance);
    let mut m = Box::new(ModelF32::zeroed());
    m.set_params(&params.as_agent(), &header)
        .map_err(|e| Error::Export(format!("actor parameters: {e}")))?;
    Ok(m)
}
