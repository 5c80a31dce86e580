//! Proximal policy optimisation (clipped objective, value loss, entropy
//! bonus, global gradient-norm clipping, Adam with linear learning-rate
//! decay) over any [`Env`], with a masked rollout buffer.

use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer, OptimizerRecord};
use burn::tensor::activation::log_softmax;
use burn::tensor::{Bytes, Device, Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};

mod rollout;

pub use rollout::ROLLOUT_CHUNK;

use agent_core::Scratch;

use super::buffer::RolloutBuffer;
use super::grad_clip::clip_global_norm;
use super::model::{ActorCritic, Batch, ModelConfig, N_LOGITS};
use super::normalizer::RunningNorm;
use super::weights::{self, SavedParam};
use crate::rl::env::{Action, Env, Observation, N_GRID, N_KEYFRAME};
use crate::rl::rng::Rng;

/// PPO hyper-parameters; defaults are the reference's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Parallel environments.
    pub n_envs: usize,
    /// Steps per environment per rollout.
    pub n_steps: usize,
    /// Discount factor.
    pub gamma: f32,
    /// GAE lambda.
    pub gae_lambda: f32,
    /// PPO clip range.
    pub clip_range: f32,
    /// Entropy bonus coefficient.
    pub ent_coef: f32,
    /// Value loss coefficient.
    pub vf_coef: f32,
    /// Global gradient-norm limit.
    pub max_grad_norm: f32,
    /// Learning rate at the first iteration.
    pub lr_start: f64,
    /// Learning rate at the last iteration (linear in between).
    pub lr_end: f64,
    /// Passes over the valid samples per rollout.
    pub epochs: usize,
    /// Samples per gradient step (the reference uses one batch of all valid
    /// samples; on a CPU smaller batches bound memory).
    pub minibatch_size: usize,
    /// Planned iterations (the learning-rate schedule spans them).
    pub iterations: usize,
    /// Normalise advantages per minibatch.
    pub normalize_advantages: bool,
    /// Normalise the 24 fixed observation values with running statistics.
    pub normalize_observations: bool,
    /// Seed of network initialisation and action sampling.
    pub seed: u64,
    /// Network options.
    pub model: ModelConfig,
    /// Warm-up iterations of imitation before PPO: the rollout follows the
    /// env's expert (the VO's heuristic, [`Env::step_expert`]) and the
    /// update minimises the cross-entropy of the actor to the expert's
    /// actions plus the value loss on the expert's returns, so PPO starts
    /// from the heuristic and a critic that knows its value instead of from
    /// a uniform policy (0: off, as in the reference).
    pub imitation_iterations: usize,
    /// Passes over each imitation rollout (0: `epochs`); cloning a rule
    /// from a few thousand samples needs more passes than a PPO step may
    /// take.
    pub imitation_epochs: usize,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            n_envs: 100,
            n_steps: 250,
            gamma: 0.6,
            gae_lambda: 0.95,
            clip_range: 0.2,
            ent_coef: 0.0025,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            lr_start: 3e-4,
            lr_end: 3e-5,
            epochs: 10,
            minibatch_size: 2048,
            iterations: 1000,
            normalize_advantages: true,
            normalize_observations: true,
            seed: 0,
            model: ModelConfig::default(),
            imitation_iterations: 0,
            imitation_epochs: 0,
        }
    }
}

/// What one iteration (rollout + update) measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IterationStats {
    /// Iteration index (0-based) just completed.
    pub iteration: usize,
    /// Environment steps collected so far (all envs, all iterations).
    pub env_steps: u64,
    /// Learning rate used by this update.
    pub lr: f64,
    /// This iteration imitated the env's expert (warm-up) instead of PPO.
    #[serde(default)]
    pub imitation: bool,
    /// Mean reward per step over the rollout.
    pub mean_reward: f32,
    /// Fraction of valid (agent-decided) steps.
    pub valid_fraction: f32,
    /// Fraction of valid steps where the agent (the expert, during
    /// imitation) asked for a keyframe.
    pub keyframe_rate: f32,
    /// Fraction of steps where the env inserted a keyframe (any reason).
    pub keyframe_inserted_rate: f32,
    /// Grid-head choices at valid steps (one count per cell size).
    pub grid_histogram: [u32; N_GRID],
    /// Episodes finished during the rollout.
    pub episodes: usize,
    /// Episodes that ended by env failure (VO lost).
    pub failures: usize,
    /// Mean undiscounted return of the finished episodes.
    pub mean_episode_return: Option<f32>,
    /// Mean length of the finished episodes.
    pub mean_episode_length: Option<f32>,
    /// Mean translation error the env reported.
    pub mean_e_tran: Option<f32>,
    /// Mean policy entropy (of the heads in use) over the update.
    pub entropy: f32,
    /// Approximate KL divergence rollout policy -> updated policy.
    pub approx_kl: f32,
    /// Fraction of samples whose ratio was clipped.
    pub clip_fraction: f32,
    /// Mean value loss.
    pub value_loss: f32,
    /// Mean clipped policy loss.
    pub policy_loss: f32,
    /// Mean global gradient norm before clipping.
    pub grad_norm: f32,
    /// Environment steps per second over the whole iteration.
    pub env_steps_per_s: f32,
    /// Wall time stepping environments.
    pub time_env_s: f32,
    /// Wall time preparing the envs' shared sources before the rollout
    /// (re-rendering the replaced sequences of a pre-rendered pool).
    pub time_prepare_s: f32,
    /// CPU time the envs spent in their VO (summed over envs).
    pub time_vo_cpu_s: f32,
    /// CPU time the envs spent rendering (summed over envs).
    pub time_render_cpu_s: f32,
    /// Wall time of the batched burn forward over the rollout (old
    /// log-probabilities and values of the valid steps, bootstrap values).
    pub time_network_s: f32,
    /// CPU time of the actor forwards that chose the rollout's actions
    /// (agent-core's folded f32 network inside the env workers, summed
    /// over envs).
    pub time_actor_cpu_s: f32,
    /// Wall time of the PPO update.
    pub time_update_s: f32,
    /// Validation ATE (held-out sequences), when evaluated this iteration.
    pub validation_ate: Option<f64>,
    /// Validation sequences failed (held-out), when evaluated this iteration.
    pub validation_failures: Option<usize>,
}

/// What a checkpoint holds to resume training: the network, the Adam
/// state, the observation normaliser, the sampling RNG and the counters,
/// all restored bit for bit. The environments are not saved: a resumed run
/// rebuilds them from their seeds and they start fresh episodes, so the
/// iterations after a resume are not bit-identical to those of an
/// uninterrupted run (the schedule, metrics and counters stay contiguous).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainerState {
    /// Completed iterations.
    pub iteration: usize,
    /// Environment steps collected so far.
    pub env_steps: u64,
    /// Hyper-parameters the run uses.
    pub config: PpoConfig,
    /// Observation normalisation statistics.
    pub norm: RunningNorm,
    /// Sampling RNG state.
    pub rng: Rng,
    /// Network parameters in visiting order.
    pub params: Vec<SavedParam>,
    /// burn's Adam state (`OptimizerRecord` bytes).
    pub optimizer: Vec<u8>,
}

/// The PPO trainer over `n_envs` environments of type `E`.
pub struct Trainer<E: Env> {
    config: PpoConfig,
    device: Device,
    model: ActorCritic,
    optim: ModuleOptimizer,
    norm: RunningNorm,
    rng: Rng,
    envs: Vec<E>,
    /// Each env's current observation (empty until the first rollout starts
    /// the episodes).
    observations: Vec<Observation>,
    episode_return: Vec<f32>,
    episode_length: Vec<usize>,
    /// Each env worker's actor working memory (kept across chunks).
    scratch: Vec<Box<Scratch>>,
    uses_grid: bool,
    uses_keyframe: bool,
    iteration: usize,
    env_steps: u64,
}

impl<E: Env> Trainer<E> {
    /// A fresh trainer on `device` (an autodiff device, e.g.
    /// `Device::flex().autodiff()`); `envs.len()` overrides `n_envs`.
    pub fn new(mut config: PpoConfig, envs: Vec<E>, device: Device) -> Trainer<E> {
        config.n_envs = envs.len();
        let model = ActorCritic::new(config.model, config.seed, &device);
        Trainer {
            optim: AdamConfig::new().init(),
            model,
            norm: RunningNorm::default(),
            rng: Rng::new(config.seed ^ 0x5EED),
            uses_grid: envs.first().is_none_or(|e| e.uses_grid_head()),
            uses_keyframe: envs.first().is_none_or(|e| e.uses_keyframe_head()),
            observations: Vec::new(),
            episode_return: vec![0.0; envs.len()],
            episode_length: vec![0; envs.len()],
            scratch: (0..envs.len()).map(|_| Box::new(Scratch::new())).collect(),
            envs,
            config,
            device,
            iteration: 0,
            env_steps: 0,
        }
    }

    /// Hyper-parameters.
    pub fn config(&self) -> &PpoConfig {
        &self.config
    }

    /// Completed iterations.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// Environment steps so far.
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// The network being trained.
    pub fn model(&self) -> &ActorCritic {
        &self.model
    }

    /// The observation normaliser.
    pub fn norm(&self) -> &RunningNorm {
        &self.norm
    }

    /// The environments (e.g. to read their counters).
    pub fn envs(&self) -> &[E] {
        &self.envs
    }

    /// Change the rollout length (benchmarks: an untimed warm-up rollout,
    /// then a timed one over the same envs).
    pub fn set_rollout_steps(&mut self, n_steps: usize) {
        self.config.n_steps = n_steps.max(1);
    }

    /// Whether the current iteration is an imitation warm-up iteration.
    pub fn imitating(&self) -> bool {
        self.iteration < self.config.imitation_iterations
    }

    /// Learning rate of iteration `it` (linear decay over `iterations`).
    pub fn learning_rate(&self, it: usize) -> f64 {
        let frac = if self.config.iterations <= 1 {
            0.0
        } else {
            (it as f64 / (self.config.iterations - 1) as f64).min(1.0)
        };
        self.config.lr_start + (self.config.lr_end - self.config.lr_start) * frac
    }

    /// Snapshot for a checkpoint.
    pub fn state(&self) -> Result<TrainerState, String> {
        let optimizer = self
            .optim
            .to_record()
            .into_bytes()
            .map_err(|e| format!("optimizer state: {e:?}"))?;
        Ok(TrainerState {
            iteration: self.iteration,
            env_steps: self.env_steps,
            config: self.config.clone(),
            norm: self.norm.clone(),
            rng: self.rng.clone(),
            params: weights::collect(&self.model),
            optimizer: optimizer.to_vec(),
        })
    }

    /// Restore from a checkpoint (environments restart their episodes; the
    /// network, optimizer, normaliser, RNG and counters continue).
    pub fn restore(&mut self, state: TrainerState) -> Result<(), String> {
        let fresh = ActorCritic::new(state.config.model, state.config.seed, &self.device);
        self.model = weights::load(fresh, &state.params)?;
        let record = OptimizerRecord::from_bytes(Bytes::from_bytes_vec(state.optimizer))
            .map_err(|e| format!("optimizer state: {e:?}"))?;
        self.optim = AdamConfig::new().init().load_record(record);
        self.norm = state.norm;
        self.rng = state.rng;
        self.iteration = state.iteration;
        self.env_steps = state.env_steps;
        let n_envs = self.envs.len();
        self.config = state.config;
        self.config.n_envs = n_envs;
        Ok(())
    }

    /// `obs` with its fixed values normalised as the exported agent will
    /// (identity statistics, still clipped, when normalisation is off).
    pub fn normalized(&self, obs: &Observation) -> Observation {
        let mut o = obs.clone();
        o.stats = self.export_norm().normalize(&obs.stats);
        o
    }

    /// The envs' current observations, normalised (one normaliser for all).
    fn normalized_current(&self) -> Vec<Observation> {
        let norm = self.export_norm();
        self.observations
            .iter()
            .map(|o| {
                let mut n = o.clone();
                n.stats = norm.normalize(&o.stats);
                n
            })
            .collect()
    }

    /// The normaliser an exported agent must use.
    pub fn export_norm(&self) -> RunningNorm {
        if self.config.normalize_observations {
            self.norm.clone()
        } else {
            RunningNorm::default()
        }
    }

    /// PPO update from `buffer`; fills the update part of `stats`.
    pub fn update(&mut self, buffer: &RolloutBuffer, stats: &mut IterationStats) {
        let t0 = Instant::now();
        let lr = self.learning_rate(self.iteration);
        stats.lr = lr;
        let mut indices = buffer.valid_indices();
        let entries = buffer.entries();
        let adv_all = buffer.advantages();
        let ret_all = buffer.returns();
        let mb = self.config.minibatch_size.max(1);
        let clip = self.config.clip_range;
        // a head without effect (CartPole's grid, an ablated action) is
        // out of the loss: its log-probability and its entropy
        let grid_w = if self.uses_grid { 1.0f32 } else { 0.0 };
        let kf_w = if self.uses_keyframe { 1.0f32 } else { 0.0 };
        let imitation = buffer.is_expert();
        stats.imitation = imitation;
        let (mut n_mb, mut ent_sum, mut kl_sum, mut clip_sum, mut vl_sum, mut pl_sum, mut gn_sum) =
            (0usize, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let epochs = match self.config.imitation_epochs {
            e if imitation && e > 0 => e,
            _ => self.config.epochs,
        };
        for _ in 0..epochs {
            self.rng.shuffle(&mut indices);
            for chunk in indices.chunks(mb) {
                // A one-sample tail batch has no advantage spread; skip it.
                if chunk.len() < 2 {
                    continue;
                }
                let b = chunk.len();
                let obs: Vec<&Observation> =
                    chunk.iter().map(|&i| &entries[i].observation).collect();
                let batch = Batch::new(&obs, &self.device);
                let mut adv: Vec<f32> = chunk.iter().map(|&i| adv_all[i]).collect();
                if self.config.normalize_advantages {
                    let m = adv.iter().sum::<f32>() / b as f32;
                    let v = adv.iter().map(|a| (a - m) * (a - m)).sum::<f32>() / (b - 1) as f32;
                    let s = v.sqrt() + 1e-8;
                    adv.iter_mut().for_each(|a| *a = (*a - m) / s);
                }
                let col =
                    |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v, [b, 1]), &self.device);
                let idx = |v: Vec<i64>| {
                    Tensor::<2, Int>::from_data(TensorData::new(v, [b, 1]), &self.device)
                };
                let adv = col(adv);
                let ret = col(chunk.iter().map(|&i| ret_all[i]).collect());
                let old_lp = col(chunk.iter().map(|&i| entries[i].log_prob).collect());
                let kf_idx = idx(chunk
                    .iter()
                    .map(|&i| entries[i].action.keyframe as i64)
                    .collect());
                let grid_idx = idx(chunk
                    .iter()
                    .map(|&i| entries[i].action.grid as i64)
                    .collect());

                let (logits, value) = self.model.forward(&batch);
                let lp_kf = log_softmax(logits.clone().slice([0..b, 0..N_KEYFRAME]), 1);
                let lp_grid = log_softmax(logits.slice([0..b, N_KEYFRAME..N_LOGITS]), 1);
                let log_prob = lp_kf.clone().gather(1, kf_idx.clone()).mul_scalar(kf_w)
                    + lp_grid.clone().gather(1, grid_idx).mul_scalar(grid_w);
                let ent_kf = (lp_kf.clone().exp() * lp_kf.clone()).sum_dim(1).neg();
                let ent_grid = (lp_grid.clone().exp() * lp_grid).sum_dim(1).neg();
                let entropy = (ent_kf.mul_scalar(kf_w) + ent_grid.mul_scalar(grid_w)).mean();
                let log_ratio = log_prob.clone() - old_lp;
                let ratio = log_ratio.clone().exp();
                let pg1 = adv.clone() * ratio.clone();
                let pg2 = adv * ratio.clone().clamp(1.0 - clip, 1.0 + clip);
                let policy_loss = if imitation {
                    // Cross-entropy to the expert's keyframe decisions only.
                    // The expert (the VO's rule) has no grid decision: it
                    // detects with one fixed cell, and cloning that taught
                    // the grid head a constant that PPO never moved (the
                    // shipped agent picks 25 px on every step). The grid
                    // head stays as initialised, for PPO to learn.
                    lp_kf
                        .clone()
                        .gather(1, kf_idx.clone())
                        .mean()
                        .neg()
                        .mul_scalar(kf_w)
                } else {
                    pg1.min_pair(pg2).mean().neg()
                };
                let value_loss = (ret - value).square().mean();
                let loss = policy_loss.clone() + value_loss.clone().mul_scalar(self.config.vf_coef)
                    - entropy.clone().mul_scalar(self.config.ent_coef);

                let mut grads = GradientsParams::from_grads(loss.backward(), &self.model);
                let gn = clip_global_norm(&self.model, &mut grads, self.config.max_grad_norm);
                self.model = self.optim.step(lr, self.model.clone(), grads);

                // Diagnostics (detached).
                let ratio = ratio.detach();
                let log_ratio = log_ratio.detach();
                let kl: f32 = ((ratio.clone() - 1.0) - log_ratio).mean().into_scalar();
                let clipped: f32 = (ratio - 1.0)
                    .abs()
                    .greater_elem(clip)
                    .float()
                    .mean()
                    .into_scalar();
                n_mb += 1;
                ent_sum += f64::from(entropy.detach().into_scalar::<f32>());
                kl_sum += f64::from(kl);
                clip_sum += f64::from(clipped);
                vl_sum += f64::from(value_loss.detach().into_scalar::<f32>());
                pl_sum += f64::from(policy_loss.detach().into_scalar::<f32>());
                gn_sum += f64::from(gn);
            }
        }
        let k = n_mb.max(1) as f64;
        stats.entropy = (ent_sum / k) as f32;
        stats.approx_kl = (kl_sum / k) as f32;
        stats.clip_fraction = (clip_sum / k) as f32;
        stats.value_loss = (vl_sum / k) as f32;
        stats.policy_loss = (pl_sum / k) as f32;
        stats.grad_norm = (gn_sum / k) as f32;
        stats.time_update_s = t0.elapsed().as_secs_f32();
    }

    /// One full iteration: rollout, update, counters.
    pub fn iterate(&mut self) -> IterationStats {
        let t0 = Instant::now();
        let mut stats = IterationStats {
            iteration: self.iteration,
            ..IterationStats::default()
        };
        let buffer = self.collect_rollout(&mut stats);
        self.update(&buffer, &mut stats);
        self.iteration += 1;
        let steps = (self.config.n_steps * self.envs.len()) as f32;
        stats.env_steps_per_s = steps / t0.elapsed().as_secs_f32().max(1e-9);
        stats
    }

    /// Greedy (argmax) actions for normalised-by-the-trainer observations:
    /// the deterministic evaluation policy.
    pub fn act_greedy(&self, observations: &[Observation]) -> Vec<Action> {
        let inference = self.model.valid();
        let device = self.device.clone().inner();
        let normed: Vec<Observation> = observations.iter().map(|o| self.normalized(o)).collect();
        let refs: Vec<&Observation> = normed.iter().collect();
        let logits = inference
            .logits(&Batch::new(&refs, &device))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        logits.chunks(N_LOGITS).map(greedy).collect()
    }
}

/// Argmax of each head of one row of logits.
pub fn greedy(row: &[f32]) -> Action {
    let argmax = |s: &[f32]| {
        s.iter()
            .enumerate()
            .fold(
                (0, f32::NEG_INFINITY),
                |acc, (i, &v)| if v > acc.1 { (i, v) } else { acc },
            )
            .0
    };
    Action {
        keyframe: argmax(row.get(..N_KEYFRAME).unwrap_or(&[])),
        grid: argmax(row.get(N_KEYFRAME..).unwrap_or(&[])),
    }
}
