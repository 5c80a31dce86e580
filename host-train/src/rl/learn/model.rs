//! The agent network on burn: a Perceiver-style keypoint encoder, the actor
//! and the privileged critic (the architecture of `agent-core`).
//!
//! Encoder: per keypoint `LayerNorm(Linear(3 -> 64))`; 4 learned queries of
//! width 64; one 4-head (x16) cross-attention over the valid keypoints with
//! query/key/value/output projections and no residual or feed-forward; the
//! 4 x 64 result flattened to 256, all zeros when no keypoint is valid.
//! Actor: `[24 normalised stats, 256] -> 256 ReLU -> 256 ReLU -> 7` logits
//! (2 keyframe + 5 grid). Critic: `[24, 256, 7 privileged] -> 256 ReLU -> 256
//! ReLU -> 1`. The critic shares the actor's encoder or has its own.
//!
//! Training uses an algebraically equal, cheaper form of the attention (the
//! same folding `agent-core` uses at inference): the key bias only shifts all
//! scores of a query head equally and drops out of the softmax, the query
//! folds into the key weight (`score = x . (W_k,h q_h)`), and since the
//! attention weights sum to one the value projection applies after pooling
//! the normalised keypoint features. On top of that, LayerNorm of the affine
//! 3 -> 64 embedding is evaluated through 4-wide per-keypoint quantities (see
//! `KeypointEncoder::forward`), so no `[B, K, 64]` tensor is built: forward
//! plus backward of a 256-sample minibatch with 180 keypoints takes 23 ms
//! instead of 84 ms. A test checks values and gradients against the
//! encoder as written in the reference.

use burn::module::{Module, Param};
use burn::nn::{LayerNorm, LayerNormConfig, Linear};
use burn::tensor::activation::{relu, softmax};
use burn::tensor::{Device, Tensor, TensorData};
use vo_core::report::MAP_STATS;

pub use agent_core::dims::{
    ACTOR_IN, D_MODEL, ENC_OUT, HEAD_DIM, HIDDEN, KP_FEATURES, N_HEADS, N_LOGITS, N_QUERIES,
};

use crate::rl::env::{Observation, PRIVILEGED};
use crate::rl::rng::Rng;

/// Critic input width (the actor's input and the privileged values; the
/// critic is host-only, so not an `agent-core` dimension).
pub const CRITIC_IN: usize = ACTOR_IN + PRIVILEGED;
/// LayerNorm epsilon (burn's and PyTorch's default; the encoder's forward
/// uses it directly, and the exported blob header carries it).
pub const LN_EPS: f32 = 1e-5;

/// Model options.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ModelConfig {
    /// The critic uses the actor's keypoint encoder (reference) instead of
    /// its own.
    pub shared_encoder: bool,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            shared_encoder: true,
        }
    }
}

/// A dense layer initialised from our own RNG (deterministic across runs):
/// weights uniform in `±gain / sqrt(d_in)`, zero bias.
fn dense(d_in: usize, d_out: usize, gain: f64, rng: &mut Rng, device: &Device) -> Linear {
    let bound = gain / (d_in as f64).sqrt();
    let w: Vec<f32> = (0..d_in * d_out)
        .map(|_| rng.range(-bound, bound) as f32)
        .collect();
    Linear {
        weight: Param::from_tensor(Tensor::from_data(TensorData::new(w, [d_in, d_out]), device)),
        bias: Some(Param::from_tensor(Tensor::zeros([d_out], device))),
    }
}

/// The keypoint encoder (cross-attention of learned queries over keypoints).
#[derive(Module, Debug)]
pub struct KeypointEncoder {
    /// `Linear(3 -> 64)` per keypoint.
    pub embed: Linear,
    /// `LayerNorm(64)` after the embedding.
    pub norm: LayerNorm,
    /// The learned query tokens, `[N_QUERIES, D_MODEL]`.
    pub queries: Param<Tensor<2>>,
    /// Query projection.
    pub q_proj: Linear,
    /// Key projection.
    pub k_proj: Linear,
    /// Value projection.
    pub v_proj: Linear,
    /// Output projection (applied per query token).
    pub out_proj: Linear,
}

impl KeypointEncoder {
    fn new(rng: &mut Rng, device: &Device) -> KeypointEncoder {
        let q: Vec<f32> = (0..N_QUERIES * D_MODEL)
            .map(|_| rng.normal() as f32)
            .collect();
        KeypointEncoder {
            embed: dense(KP_FEATURES, D_MODEL, 1.0, rng, device),
            norm: LayerNormConfig::new(D_MODEL)
                .with_epsilon(f64::from(LN_EPS))
                .init(device),
            queries: Param::from_tensor(Tensor::from_data(
                TensorData::new(q, [N_QUERIES, D_MODEL]),
                device,
            )),
            q_proj: dense(D_MODEL, D_MODEL, 1.0, rng, device),
            k_proj: dense(D_MODEL, D_MODEL, 1.0, rng, device),
            v_proj: dense(D_MODEL, D_MODEL, 1.0, rng, device),
            out_proj: dense(D_MODEL, D_MODEL, 1.0, rng, device),
        }
    }

    /// Encode `keypoints` `[B, K, 3]` with `mask` `[B, K]` (1 valid, 0
    /// padding) into `[B, 256]`; `K == 0` gives zeros.
    pub fn forward(&self, keypoints: Tensor<3>, mask: Tensor<2>) -> Tensor<2> {
        let [b, k, _] = keypoints.dims();
        let device = keypoints.device();
        if k == 0 || b == 0 {
            return Tensor::zeros([b, ENC_OUT], &device);
        }
        // Folded per-(query, head) key vectors: fold[i, m*H + h] = sum_d Wk[i, h*16 + d] q[m, h*16 + d].
        let q = self.q_proj.forward(self.queries.val()); // [M, 64]
        let wk = self
            .k_proj
            .weight
            .val()
            .reshape([D_MODEL, N_HEADS, HEAD_DIM])
            .swap_dims(0, 1); // [H, 64, 16]
        let qh = q.reshape([N_QUERIES, N_HEADS, HEAD_DIM]).permute([1, 2, 0]); // [H, 16, M]
        let fold = wk
            .matmul(qh) // [H, 64, M]
            .permute([1, 2, 0]) // [64, M, H]
            .reshape([D_MODEL, N_QUERIES * N_HEADS]);
        // The embedding is affine in the 3 keypoint values, so LayerNorm's
        // centred activation is h = [p, 1] A with A = [W; b] centred over
        // the 64 channels, its variance the quadratic form [p, 1] G [p, 1]
        // (G = A A^T / 64), and everything the attention needs from the
        // normalised features x = gamma * h / std + beta is 4-wide per
        // keypoint: scores = [p, 1] (A diag(gamma) fold) / std + beta fold,
        // pooled = gamma * (sum_k a_k [p_k, 1] / std_k) A + beta. Equal to
        // LayerNorm(Linear(p)) followed by the attention, without the
        // [B, K, 64] tensors that made the encoder 95 % of an update.
        let w = self.embed.weight.val(); // [3, 64]
        let bias = match &self.embed.bias {
            Some(b) => b.val().unsqueeze_dim::<2>(0),
            None => Tensor::zeros([1, D_MODEL], &device),
        };
        let a = Tensor::cat(vec![w, bias], 0); // [4, 64]
        let a = a.clone() - a.mean_dim(1); // centred over channels
        let g = a
            .clone()
            .matmul(a.clone().transpose())
            .div_scalar(D_MODEL as f32); // [4, 4]
        let gamma = self.norm.gamma.val().unsqueeze_dim::<2>(0); // [1, 64]
        let beta = match &self.norm.beta {
            Some(b) => b.val().unsqueeze_dim::<2>(0),
            None => Tensor::zeros([1, D_MODEL], &device),
        };
        let score_w = (a.clone() * gamma.clone()).matmul(fold.clone()); // [4, M*H]
        let score_b = beta.clone().matmul(fold); // [1, M*H]
        let p1 = Tensor::cat(vec![keypoints, Tensor::ones([b, k, 1], &device)], 2) // [B, K, 4]
            .reshape([b * k, KP_FEATURES + 1]);
        let var = (p1.clone().matmul(g) * p1.clone()).sum_dim(1); // [B*K, 1]
        let inv_std = var.add_scalar(LN_EPS).sqrt().recip(); // [B*K, 1]
        let scale = 1.0 / (HEAD_DIM as f32).sqrt();
        let scores = (p1.clone().matmul(score_w) * inv_std.clone() + score_b)
            .reshape([b, k, N_QUERIES * N_HEADS])
            .mul_scalar(scale);
        // Padding gets a large negative score (not -inf: a fully padded row must stay finite).
        let pad = mask
            .clone()
            .sub_scalar(1.0)
            .mul_scalar(1e9)
            .unsqueeze_dim::<3>(2);
        let attn = softmax(scores + pad, 1); // [B, K, M*H]
        let weighted = attn * inv_std.reshape([b, k, 1]); // [B, K, M*H]
        let moments = weighted
            .swap_dims(1, 2)
            .matmul(p1.reshape([b, k, KP_FEATURES + 1])); // [B, M*H, 4]
                                                          // attention weights sum to one, so beta passes through unchanged
        let pooled = moments
            .reshape([b * N_QUERIES * N_HEADS, KP_FEATURES + 1])
            .matmul(a)
            * gamma
            + beta; // [B*M*H, 64]
        let pooled = pooled.reshape([b, N_QUERIES, N_HEADS, D_MODEL]);
        let wv = self.v_proj.weight.val(); // [64, 64]
        let mut heads = Vec::with_capacity(N_HEADS);
        for h in 0..N_HEADS {
            let ph = pooled
                .clone()
                .slice([0..b, 0..N_QUERIES, h..h + 1, 0..D_MODEL])
                .reshape([b * N_QUERIES, D_MODEL]);
            let wvh = wv
                .clone()
                .slice([0..D_MODEL, h * HEAD_DIM..(h + 1) * HEAD_DIM]);
            heads.push(ph.matmul(wvh)); // [B*M, 16]
        }
        let mut values = Tensor::cat(heads, 1); // [B*M, 64]
        if let Some(bv) = &self.v_proj.bias {
            values = values + bv.val().unsqueeze_dim::<2>(0);
        }
        let out = self.out_proj.forward(values).reshape([b, ENC_OUT]);
        let any_valid = mask.sum_dim(1).clamp_max(1.0); // [B, 1]
        out * any_valid
    }
}

/// A 2-hidden-layer ReLU MLP.
#[derive(Module, Debug)]
pub struct Mlp {
    /// First hidden layer.
    pub l1: Linear,
    /// Second hidden layer.
    pub l2: Linear,
    /// Output layer.
    pub out: Linear,
}

impl Mlp {
    fn new(d_in: usize, d_out: usize, out_gain: f64, rng: &mut Rng, device: &Device) -> Mlp {
        Mlp {
            l1: dense(d_in, HIDDEN, 1.0, rng, device),
            l2: dense(HIDDEN, HIDDEN, 1.0, rng, device),
            out: dense(HIDDEN, d_out, out_gain, rng, device),
        }
    }

    /// Apply the MLP to `[B, d_in]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let h = relu(self.l1.forward(x));
        let h = relu(self.l2.forward(h));
        self.out.forward(h)
    }
}

/// Actor-critic with privileged critic.
#[derive(Module, Debug)]
pub struct ActorCritic {
    /// Keypoint encoder of the actor (and of the critic when shared).
    pub encoder: KeypointEncoder,
    /// The critic's own encoder when not shared.
    pub critic_encoder: Option<KeypointEncoder>,
    /// Actor MLP, 280 -> 7.
    pub actor: Mlp,
    /// Critic MLP, 287 -> 1.
    pub critic: Mlp,
}

/// A batch of observations as tensors.
#[derive(Clone, Debug)]
pub struct Batch {
    /// Normalised fixed values `[B, 24]`.
    pub stats: Tensor<2>,
    /// Keypoints padded to the batch's largest count, `[B, K, 3]`.
    pub keypoints: Tensor<3>,
    /// 1 for real keypoints, 0 for padding, `[B, K]`.
    pub mask: Tensor<2>,
    /// Privileged critic inputs `[B, 7]`.
    pub privileged: Tensor<2>,
}

impl Batch {
    /// Build a batch from observations whose `stats` are already normalised.
    /// Keypoints beyond [`crate::rl::env::MAX_KEYPOINTS`] are ignored.
    pub fn new(observations: &[&Observation], device: &Device) -> Batch {
        let b = observations.len();
        let k = observations
            .iter()
            .map(|o| o.keypoints.len().min(crate::rl::env::MAX_KEYPOINTS))
            .max()
            .unwrap_or(0);
        let mut stats = Vec::with_capacity(b * MAP_STATS);
        let mut kp = vec![0.0f32; b * k * KP_FEATURES];
        let mut mask = vec![0.0f32; b * k];
        let mut privileged = Vec::with_capacity(b * PRIVILEGED);
        for (i, o) in observations.iter().enumerate() {
            stats.extend_from_slice(&o.stats);
            privileged.extend_from_slice(&o.privileged);
            for (j, p) in o.keypoints.iter().take(k).enumerate() {
                let base = (i * k + j) * KP_FEATURES;
                kp[base..base + KP_FEATURES].copy_from_slice(p);
                mask[i * k + j] = 1.0;
            }
        }
        Batch {
            stats: Tensor::from_data(TensorData::new(stats, [b, MAP_STATS]), device),
            keypoints: Tensor::from_data(TensorData::new(kp, [b, k, KP_FEATURES]), device),
            mask: Tensor::from_data(TensorData::new(mask, [b, k]), device),
            privileged: Tensor::from_data(TensorData::new(privileged, [b, PRIVILEGED]), device),
        }
    }
}

impl ActorCritic {
    /// A freshly initialised network (deterministic in `seed`).
    pub fn new(config: ModelConfig, seed: u64, device: &Device) -> ActorCritic {
        let mut rng = Rng::new(seed);
        let encoder = KeypointEncoder::new(&mut rng, device);
        let critic_encoder =
            (!config.shared_encoder).then(|| KeypointEncoder::new(&mut rng, device));
        ActorCritic {
            encoder,
            critic_encoder,
            actor: Mlp::new(ACTOR_IN, N_LOGITS, 0.01, &mut rng, device),
            critic: Mlp::new(CRITIC_IN, 1, 1.0, &mut rng, device),
        }
    }

    /// Whether the critic shares the actor's encoder.
    pub fn config(&self) -> ModelConfig {
        ModelConfig {
            shared_encoder: self.critic_encoder.is_none(),
        }
    }

    /// Actor logits `[B, 7]` only (what the onboard agent computes).
    pub fn logits(&self, batch: &Batch) -> Tensor<2> {
        let enc = self
            .encoder
            .forward(batch.keypoints.clone(), batch.mask.clone());
        self.actor
            .forward(Tensor::cat(vec![batch.stats.clone(), enc], 1))
    }

    /// Actor logits `[B, 7]` and critic values `[B, 1]`.
    pub fn forward(&self, batch: &Batch) -> (Tensor<2>, Tensor<2>) {
        let enc = self
            .encoder
            .forward(batch.keypoints.clone(), batch.mask.clone());
        let critic_enc = match &self.critic_encoder {
            Some(e) => e.forward(batch.keypoints.clone(), batch.mask.clone()),
            None => enc.clone(),
        };
        let logits = self
            .actor
            .forward(Tensor::cat(vec![batch.stats.clone(), enc], 1));
        let value = self.critic.forward(Tensor::cat(
            vec![batch.stats.clone(), critic_enc, batch.privileged.clone()],
            1,
        ));
        (logits, value)
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::Distribution;

    use super::*;

    /// The encoder as written in the reference: `LayerNorm(Linear(p))`,
    /// query/key/value projections, 4-head attention, output projection.
    fn reference_encoder(e: &KeypointEncoder, keypoints: Tensor<3>, mask: Tensor<2>) -> Tensor<2> {
        let [b, k, _] = keypoints.dims();
        let x = e.norm.forward(e.embed.forward(keypoints)); // [B, K, 64]
        let q = e.q_proj.forward(e.queries.val()); // [M, 64]
        let keys = e.k_proj.forward(x.clone());
        let values = e.v_proj.forward(x);
        let pad = mask
            .clone()
            .sub_scalar(1.0)
            .mul_scalar(1e9)
            .unsqueeze_dim::<3>(1); // [B, 1, K]
        let mut heads = Vec::new();
        for h in 0..N_HEADS {
            let r = h * HEAD_DIM..(h + 1) * HEAD_DIM;
            let qh = q
                .clone()
                .slice([0..N_QUERIES, r.clone()])
                .unsqueeze_dim::<3>(0); // [1, M, 16]
            let kh = keys.clone().slice([0..b, 0..k, r.clone()]); // [B, K, 16]
            let vh = values.clone().slice([0..b, 0..k, r]);
            let scores = qh
                .matmul(kh.swap_dims(1, 2))
                .div_scalar((HEAD_DIM as f32).sqrt()); // [B, M, K]
            heads.push(softmax(scores + pad.clone(), 2).matmul(vh)); // [B, M, 16]
        }
        let out = e
            .out_proj
            .forward(Tensor::cat(heads, 2))
            .reshape([b, ENC_OUT]);
        out * mask.sum_dim(1).clamp_max(1.0)
    }

    #[test]
    fn folded_encoder_equals_the_reference_in_value_and_gradient() {
        let device = Device::flex().autodiff();
        let mut rng = Rng::new(7);
        let mut e = KeypointEncoder::new(&mut rng, &device);
        // non-trivial LayerNorm and embedding bias (a fresh module has gamma 1, beta 0, bias 0)
        let random = |n: usize| {
            Param::from_tensor(Tensor::<1>::random(
                [n],
                Distribution::Uniform(-1.0, 1.0),
                &device,
            ))
        };
        e.norm.gamma = random(D_MODEL);
        e.norm.beta = Some(random(D_MODEL));
        e.embed.bias = Some(random(D_MODEL));
        let (b, k) = (5, 9);
        let kp = Tensor::<3>::random(
            [b, k, KP_FEATURES],
            Distribution::Uniform(0.0, 3.0),
            &device,
        );
        // row 0 fully valid, row 1 fully padded, the others partly
        let mask: Vec<f32> = (0..b * k)
            .map(|i| {
                let (row, col) = (i / k, i % k);
                f32::from(row != 1 && (row == 0 || col < 2 + row))
            })
            .collect();
        let mask = Tensor::<2>::from_data(TensorData::new(mask, [b, k]), &device);
        let w = Tensor::<2>::random([b, ENC_OUT], Distribution::Uniform(-1.0, 1.0), &device);
        let ours = e.forward(kp.clone(), mask.clone());
        let reference = reference_encoder(&e, kp, mask);
        let diff: f32 = (ours.clone() - reference.clone()).abs().max().into_scalar();
        let size: f32 = reference.clone().abs().max().into_scalar();
        assert!(size > 0.1, "degenerate test: outputs {size}");
        assert!(diff < 1e-5, "value: max abs difference {diff}");
        let g_ours = (ours * w.clone()).sum().backward();
        let g_ref = (reference * w).sum().backward();
        let check = |name: &str, a: Option<Tensor<2>>, b: Option<Tensor<2>>| {
            let (a, b) = (a.expect("gradient"), b.expect("gradient"));
            let d: f32 = (a - b.clone()).abs().max().into_scalar();
            let s: f32 = b.abs().max().into_scalar();
            assert!(
                s > 1e-3 && d <= 1e-4 * s.max(1.0),
                "{name}: gradient differs by {d} (size {s})"
            );
        };
        check(
            "embed.weight",
            e.embed.weight.grad(&g_ours),
            e.embed.weight.grad(&g_ref),
        );
        check(
            "k_proj.weight",
            e.k_proj.weight.grad(&g_ours),
            e.k_proj.weight.grad(&g_ref),
        );
        check(
            "v_proj.weight",
            e.v_proj.weight.grad(&g_ours),
            e.v_proj.weight.grad(&g_ref),
        );
        check("queries", e.queries.grad(&g_ours), e.queries.grad(&g_ref));
        let g1 = |g: &burn::tensor::Gradients, p: &Param<Tensor<1>>| {
            p.grad(g).map(|t| t.unsqueeze_dim::<2>(0))
        };
        check(
            "norm.gamma",
            g1(&g_ours, &e.norm.gamma),
            g1(&g_ref, &e.norm.gamma),
        );
        let beta = e.norm.beta.as_ref().expect("beta");
        check("norm.beta", g1(&g_ours, beta), g1(&g_ref, beta));
    }
}
