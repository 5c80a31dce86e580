//! The actor's parameters in `agent-core`'s layout: every matrix row-major
//! `[out][in]` (burn stores `Linear` weights `[in][out]`, so they are
//! transposed here), tensors named and ordered as `agent_core::model::F32_TENSORS`.

use burn::module::Param;
use burn::nn::Linear;
use burn::tensor::Tensor;

use super::model::ActorCritic;
use super::weights::values;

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
