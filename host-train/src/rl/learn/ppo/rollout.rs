//! Rollout collection: every env steps in chunks on its own rayon task with
//! the folded `agent-core` actor, then one batched burn forward gives the
//! old log-probabilities and values PPO needs.

use std::time::Instant;

use agent_core::{FoldedF32, Provenance, Scratch};
use burn::module::Module;
use burn::tensor::Device;
use rayon::prelude::*;
use vo_core::report::MAP_STATS;

use super::{IterationStats, Trainer};
use crate::agent_policy::fold;
use crate::rl::env::{Action, Env, Observation, Step, N_GRID, N_KEYFRAME};
use crate::rl::learn::actor_params::{model_f32, normaliser};
use crate::rl::learn::buffer::{Entry, RolloutBuffer};
use crate::rl::learn::model::{ActorCritic, Batch, N_LOGITS};
use crate::rl::learn::normalizer::RunningNorm;
use crate::rl::rng::Rng;

fn log_softmax_slice(logits: &[f32]) -> Vec<f32> {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let lse = logits.iter().map(|l| (l - max).exp()).sum::<f32>().ln() + max;
    logits.iter().map(|l| l - lse).collect()
}

/// Steps every env runs on its own rayon task between two updates of the
/// observation normaliser (see [`Trainer::collect_rollout`]).
pub const ROLLOUT_CHUNK: usize = 8;

/// Observations per batched burn forward when evaluating a rollout.
const EVAL_BATCH: usize = 512;

/// One env step of a rollout chunk.
struct Record {
    /// The observation the action was chosen from, normalised.
    observation: Observation,
    /// Its fixed values before normalisation (the normaliser's input).
    raw_stats: [f32; MAP_STATS],
    action: Action,
    /// The step's result (its observation moved into the env's slot).
    step: Step,
    by_expert: bool,
}

/// An action sampled from the folded actor's logits for `obs` (raw stats:
/// the actor normalises, as onboard); the default action at an invalid
/// step, where the env's heuristic decides anyway.
fn sample_action(
    actor: Option<&FoldedF32>,
    obs: &Observation,
    scratch: &mut Scratch,
    rng: &mut Rng,
) -> Action {
    let Some(actor) = actor.filter(|_| obs.valid) else {
        return Action::default();
    };
    let logits = actor.logits(&obs.to_agent(), scratch);
    let (kf, grid) = logits.split_at(N_KEYFRAME);
    Action {
        keyframe: rng.categorical(kf),
        grid: rng.categorical(grid),
    }
}

/// What every env worker of a rollout chunk shares (read-only).
#[derive(Clone, Copy)]
struct ChunkPolicy<'a> {
    /// Let the env's expert act (imitation warm-up).
    expert: bool,
    /// The folded actor (`None`: default actions).
    actor: Option<&'a FoldedF32>,
    /// The normaliser, frozen for the chunk.
    norm: &'a RunningNorm,
}

/// Run `len` steps of `env` from its current observation `obs` (updated in
/// place): the env worker's part of a rollout. Returns the records and the
/// seconds spent in the actor.
fn run_chunk<E: Env>(
    env: &mut E,
    obs: &mut Observation,
    len: usize,
    policy: ChunkPolicy<'_>,
    scratch: &mut Scratch,
    mut rng: Rng,
) -> (Vec<Record>, f64) {
    let ChunkPolicy {
        expert,
        actor,
        norm,
    } = policy;
    let mut records = Vec::with_capacity(len);
    let mut actor_s = 0.0f64;
    for _ in 0..len {
        let t0 = Instant::now();
        let sampled = sample_action(actor, obs, scratch, &mut rng);
        actor_s += t0.elapsed().as_secs_f64();
        let (mut step, action, by_expert) = match expert.then(|| env.step_expert()).flatten() {
            Some((step, action)) => (step, action, true),
            None => (env.step(sampled), sampled, false),
        };
        let next = if step.done {
            env.reset()
        } else {
            std::mem::take(&mut step.observation)
        };
        let raw_stats = obs.stats;
        let mut observation = std::mem::replace(obs, next);
        observation.stats = norm.normalize(&raw_stats);
        records.push(Record {
            observation,
            raw_stats,
            action,
            step,
            by_expert,
        });
    }
    (records, actor_s)
}

impl<E: Env> Trainer<E> {
    /// The actor that chooses the rollout's actions: `agent-core`'s folded
    /// f32 network of the current model (the network that flies), with the
    /// export normaliser, so every env worker runs its own forward.
    fn rollout_actor(&self) -> Option<Box<FoldedF32>> {
        let provenance = Provenance {
            config_hash: 0,
            training_steps: self.env_steps,
        };
        let model = model_f32(&self.model.valid(), &self.export_norm(), provenance).ok()?;
        Some(fold(&model))
    }

    /// Batched burn forward over `obs` (normalised): `(logits, values)` per
    /// observation, in chunks that bound the attention's memory.
    fn evaluate(
        &self,
        model: &ActorCritic,
        obs: &[&Observation],
        device: &Device,
    ) -> (Vec<f32>, Vec<f32>) {
        let (mut logits, mut values) = (Vec::new(), Vec::new());
        for chunk in obs.chunks(EVAL_BATCH) {
            let batch = Batch::new(chunk, device);
            let (l, v) = model.forward(&batch);
            let l = l.into_data().try_to_vec::<f32>().unwrap_or_default();
            let v = v.into_data().try_to_vec::<f32>().unwrap_or_default();
            // a failed read-back must not shift later rows
            logits.extend(
                l.into_iter()
                    .chain(std::iter::repeat(0.0))
                    .take(chunk.len() * N_LOGITS),
            );
            values.extend(
                v.into_iter()
                    .chain(std::iter::repeat(0.0))
                    .take(chunk.len()),
            );
        }
        (logits, values)
    }

    /// Collect one rollout of `n_steps` steps per env into a buffer (GAE
    /// computed) and fill the rollout part of `stats`.
    ///
    /// Each env runs [`ROLLOUT_CHUNK`] steps on its own rayon task, choosing
    /// its actions with the folded `agent-core` actor and its own sampling
    /// stream (forked from the trainer's RNG, so the rollout does not depend
    /// on thread scheduling): one env's VO, world and frame stay in cache
    /// over consecutive frames instead of 100 envs being visited per frame,
    /// and no thread waits at a per-step barrier for the slowest env. The
    /// observation normaliser is frozen within a chunk and updated after it
    /// with the chunk's valid observations, step by step. The old
    /// log-probabilities and values PPO needs come from one batched burn
    /// forward over the valid steps at the end (the folded actor agrees
    /// with burn to about 1e-6 in the logits, `tests/export_parity.rs`).
    pub fn collect_rollout(&mut self, stats: &mut IterationStats) -> RolloutBuffer {
        let n = self.envs.len();
        let n_steps = self.config.n_steps;
        let mut buffer = RolloutBuffer::new(n);
        let mut steps: Vec<Vec<Entry>> = Vec::with_capacity(n_steps);
        let mut t_env = 0.0f64;
        let (mut vo_cpu, mut render_cpu, mut actor_cpu) = (0.0f64, 0.0f64, 0.0f64);
        let (mut reward_sum, mut valid_count, mut kf_requests, mut kf_inserted) =
            (0.0f64, 0usize, 0usize, 0usize);
        let mut e_tran = (0.0f64, 0usize);
        let mut grid_hist = [0u32; N_GRID];
        let mut finished: Vec<(f32, usize)> = Vec::new();
        let mut failures = 0usize;
        let mut all_expert = true;
        // shared episode sources (a pre-rendered pool) change only here,
        // before the parallel stepping, so the rollout stays deterministic
        let t_prepare = Instant::now();
        let iteration = self.iteration;
        for env in &mut self.envs {
            env.begin_iteration(iteration);
        }
        stats.time_prepare_s = t_prepare.elapsed().as_secs_f32();
        if self.observations.len() != n {
            // The first episodes start at the first rollout, not when the
            // trainer is made: a resumed run draws them from the sources
            // of the iteration it resumes at, and a pre-rendered pool is
            // rendered once for it, not for iteration 0 and then again
            // (twice the render time, and twice the pool's memory held).
            self.observations = self.envs.iter_mut().map(|e| e.reset()).collect();
        }
        let mut actor = self.rollout_actor();
        let expert = self.imitating();
        let mut done_steps = 0;
        while done_steps < n_steps {
            let len = ROLLOUT_CHUNK.min(n_steps - done_steps);
            done_steps += len;
            let norm = self.export_norm();
            if let Some(a) = actor.as_mut() {
                a.normaliser = normaliser(&norm);
            }
            let seeds: Vec<u64> = (0..n).map(|_| self.rng.next_u64()).collect();
            let t0 = Instant::now();
            let policy = ChunkPolicy {
                expert,
                actor: actor.as_deref(),
                norm: &norm,
            };
            let chunks: Vec<(Vec<Record>, f64)> = self
                .envs
                .par_iter_mut()
                .zip(self.observations.par_iter_mut())
                .zip(self.scratch.par_iter_mut())
                .zip(seeds.into_par_iter())
                .map(|(((env, obs), scratch), seed)| {
                    run_chunk(env, obs, len, policy, scratch, Rng::new(seed))
                })
                .collect();
            t_env += t0.elapsed().as_secs_f64();
            let mut chunks: Vec<_> = chunks
                .into_iter()
                .map(|(records, actor_s)| {
                    actor_cpu += actor_s;
                    records.into_iter()
                })
                .collect();
            for _ in 0..len {
                let mut entries = Vec::with_capacity(n);
                let mut valid_stats = Vec::new();
                for (i, records) in chunks.iter_mut().enumerate() {
                    let Some(r) = records.next() else {
                        continue;
                    };
                    // An env without an expert has nothing to imitate: its
                    // rollout then trains with PPO (cross-entropy to the
                    // policy's own samples would only collapse its entropy).
                    all_expert &= r.by_expert;
                    let (step, action, obs) = (r.step, r.action, r.observation);
                    if obs.valid {
                        valid_count += 1;
                        kf_requests += action.keyframe;
                        if let Some(c) = grid_hist.get_mut(action.grid) {
                            *c += 1;
                        }
                        valid_stats.push(r.raw_stats);
                    }
                    reward_sum += f64::from(step.reward);
                    kf_inserted += usize::from(step.info.keyframe_inserted);
                    vo_cpu += f64::from(step.info.vo_s);
                    render_cpu += f64::from(step.info.render_s);
                    if let Some(e) = step.info.e_tran {
                        e_tran.0 += f64::from(e);
                        e_tran.1 += 1;
                    }
                    self.episode_return[i] += step.reward;
                    self.episode_length[i] += 1;
                    if step.done {
                        finished.push((self.episode_return[i], self.episode_length[i]));
                        failures += usize::from(step.info.failed);
                        self.episode_return[i] = 0.0;
                        self.episode_length[i] = 0;
                    }
                    entries.push(Entry {
                        observation: obs,
                        action,
                        log_prob: 0.0,
                        value: 0.0,
                        reward: step.reward,
                        done: step.done,
                    });
                }
                if self.config.normalize_observations {
                    self.norm.update(&valid_stats);
                }
                steps.push(entries);
            }
        }

        // Old log-probabilities and values of the valid steps, and the
        // bootstrap values, in one batched forward.
        let t0 = Instant::now();
        let inference = self.model.valid();
        let device = self.device.clone().inner();
        let last = self.normalized_current();
        let valid: Vec<&Observation> = steps
            .iter()
            .flatten()
            .map(|e| &e.observation)
            .filter(|o| o.valid)
            .chain(last.iter())
            .collect();
        let (logits, values) = self.evaluate(&inference, &valid, &device);
        let n_valid = valid.len() - last.len();
        let mut rows = logits.chunks(N_LOGITS).zip(values.iter().copied());
        for e in steps.iter_mut().flatten().filter(|e| e.observation.valid) {
            let Some((row, value)) = rows.next() else {
                break;
            };
            e.value = value;
            let (kf, grid) = row.split_at(N_KEYFRAME.min(row.len()));
            let mut lp = 0.0;
            if self.uses_keyframe {
                lp += log_softmax_slice(kf)
                    .get(e.action.keyframe)
                    .copied()
                    .unwrap_or(0.0);
            }
            if self.uses_grid {
                lp += log_softmax_slice(grid)
                    .get(e.action.grid)
                    .copied()
                    .unwrap_or(0.0);
            }
            e.log_prob = lp;
        }
        let last_values = values.get(n_valid..).unwrap_or_default();
        let t_net = t0.elapsed().as_secs_f64();
        for entries in steps {
            buffer.push_step(entries);
        }
        buffer.compute_advantages(last_values, self.config.gamma, self.config.gae_lambda);
        buffer.set_expert(all_expert && expert);

        let total = (n_steps * n).max(1);
        self.env_steps += (n_steps * n) as u64;
        stats.env_steps = self.env_steps;
        stats.mean_reward = (reward_sum / total as f64) as f32;
        stats.valid_fraction = valid_count as f32 / total as f32;
        stats.keyframe_rate = kf_requests as f32 / valid_count.max(1) as f32;
        stats.keyframe_inserted_rate = kf_inserted as f32 / total as f32;
        stats.grid_histogram = grid_hist;
        stats.episodes = finished.len();
        stats.failures = failures;
        if !finished.is_empty() {
            let k = finished.len() as f32;
            stats.mean_episode_return = Some(finished.iter().map(|f| f.0).sum::<f32>() / k);
            stats.mean_episode_length = Some(finished.iter().map(|f| f.1 as f32).sum::<f32>() / k);
        }
        stats.mean_e_tran = (e_tran.1 > 0).then(|| (e_tran.0 / e_tran.1 as f64) as f32);
        stats.time_env_s = t_env as f32;
        stats.time_network_s = t_net as f32;
        stats.time_actor_cpu_s = actor_cpu as f32;
        stats.time_vo_cpu_s = vo_cpu as f32;
        stats.time_render_cpu_s = render_cpu as f32;
        buffer
    }
}
