//! A training run: build the envs of a `train.toml`, train with PPO,
//! checkpoint after every iteration, log metrics, resume after a crash.

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use indicatif::{ProgressBar, ProgressStyle};

use super::env::cartpole::CartPole;
use super::env::keypoint_task::KeypointTask;
use super::env::vo_env::{Episode, VoEnv, VoEnvConfig};
use super::env::vo_eval::evaluate_episodes;
use super::env::Env;
use super::export::checkpoint::Checkpoint;
use super::learn::ppo::{IterationStats, Trainer};
use super::learn::train_config::{vo_setup, EnvKind, TrainConfig};
use super::metrics::MetricsLog;
use crate::error::{Error, Result};

/// Name of the checkpoint file inside the run directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.postcard";

/// Options of one invocation.
#[derive(Clone, Debug, Default)]
pub struct SessionOptions {
    /// Continue from the run directory's checkpoint (if there is one).
    pub resume: bool,
    /// Stop after this many iterations of this invocation (tests, smoke runs).
    pub max_iterations: Option<usize>,
    /// Draw a progress bar.
    pub progress: bool,
}

/// What a session did.
#[derive(Clone, Debug)]
pub struct SessionSummary {
    /// Iteration the session started at (0, or the checkpoint's).
    pub started_at: usize,
    /// Completed iterations at the end.
    pub iterations: usize,
    /// Where the checkpoint is.
    pub checkpoint: PathBuf,
    /// Stats of the last iteration of this session.
    pub last: Option<IterationStats>,
}

/// Held-out evaluation of the current policy (`None`: not applicable).
pub trait Validator<E: Env> {
    /// Metric to log as `validation_ate` (lower is better).
    fn validate(&mut self, trainer: &Trainer<E>) -> Option<f64>;
}

/// No validation.
pub struct NoValidation;

impl<E: Env> Validator<E> for NoValidation {
    fn validate(&mut self, _: &Trainer<E>) -> Option<f64> {
        None
    }
}

/// Run `train.toml` at `config_path`.
pub fn run(config_path: &Path, options: &SessionOptions) -> Result<SessionSummary> {
    let (config, text) = TrainConfig::load(config_path)?;
    let n = config.ppo.n_envs;
    let seed = config.ppo.seed;
    match config.run.env {
        EnvKind::Cartpole => {
            let envs = (0..n)
                .map(|i| CartPole::new(seed.wrapping_mul(1000) + i as u64))
                .collect();
            train_envs(&config, &text, envs, &mut NoValidation, options)
        }
        EnvKind::Vo => {
            let setup = vo_setup(&config)?;
            let vo = config.vo.vo_config().map_err(Error::InvalidArgument)?;
            let envs = (0..n)
                .map(|i| {
                    VoEnv::from_source(
                        setup.train.clone(),
                        config.vo.env.clone(),
                        vo,
                        seed.wrapping_mul(1000) + i as u64,
                    )
                })
                .collect();
            let mut validator = VoValidator {
                episodes: setup.validation,
                env: config.vo.env.clone(),
                vo,
            };
            train_envs(&config, &text, envs, &mut validator, options)
        }
        EnvKind::Keypoints => {
            let envs = (0..n)
                .map(|i| KeypointTask::new(seed.wrapping_mul(1000) + i as u64))
                .collect();
            train_envs(&config, &text, envs, &mut NoValidation, options)
        }
    }
}

/// Validation on held-out VO episodes with the greedy policy: mean ATE.
pub struct VoValidator {
    /// The held-out episodes.
    pub episodes: Vec<Episode>,
    /// Env settings (reward).
    pub env: VoEnvConfig,
    /// The VO configuration of the episodes.
    pub vo: vo_core::Config,
}

impl Validator<VoEnv> for VoValidator {
    fn validate(&mut self, trainer: &Trainer<VoEnv>) -> Option<f64> {
        if self.episodes.is_empty() {
            return None;
        }
        let summary = evaluate_episodes(&self.episodes, &self.env, self.vo, &mut |o| {
            trainer.act_greedy(std::slice::from_ref(o)).first().copied()
        });
        summary.mean_ate
    }
}

/// Train `envs` as configured; generic over the environment.
pub fn train_envs<E: Env, V: Validator<E>>(
    config: &TrainConfig,
    config_text: &str,
    envs: Vec<E>,
    validator: &mut V,
    options: &SessionOptions,
) -> Result<SessionSummary> {
    let out = &config.run.out_dir;
    let ckpt_path = out.join(CHECKPOINT_FILE);
    let mut trainer = Trainer::new(config.ppo.clone(), envs, Device::flex().autodiff());
    if options.resume && ckpt_path.exists() {
        let ckpt = Checkpoint::load(&ckpt_path)?;
        // The schedule may be extended on resume; the rest must match.
        let mut stored = ckpt.state.config.clone();
        stored.iterations = config.ppo.iterations;
        stored.n_envs = config.ppo.n_envs;
        if stored != config.ppo {
            return Err(Error::Checkpoint {
                path: ckpt_path.clone(),
                msg: "its PPO settings differ from the configuration (only iterations may change)"
                    .into(),
            });
        }
        let mut state = ckpt.state;
        state.config.iterations = config.ppo.iterations;
        trainer.restore(state).map_err(|msg| Error::Checkpoint {
            path: ckpt_path.clone(),
            msg,
        })?;
    }
    let started_at = trainer.iteration();
    let mut metrics = MetricsLog::open(out, started_at)?;
    let mut end = config.ppo.iterations;
    if let Some(m) = options.max_iterations {
        end = end.min(started_at + m);
    }
    let bar = if options.progress {
        let b = ProgressBar::new(end as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{bar:30} {pos}/{len} it  {elapsed_precise} (eta {eta})  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b.set_position(started_at as u64);
        b
    } else {
        ProgressBar::hidden()
    };
    let mut last = None;
    while trainer.iteration() < end {
        let mut stats = trainer.iterate();
        if !(stats.value_loss.is_finite() && stats.approx_kl.is_finite()) {
            return Err(Error::Training(format!(
                "non-finite losses at iteration {}",
                stats.iteration
            )));
        }
        let k = config.run.validate_every;
        if k > 0 && (trainer.iteration().is_multiple_of(k) || trainer.iteration() == end) {
            stats.validation_ate = validator.validate(&trainer);
        }
        // Metrics first: a resumed run drops rows at or beyond its checkpoint,
        // so a crash between the two writes loses nothing but this iteration.
        metrics.record(&stats)?;
        let state = trainer.state().map_err(Error::Training)?;
        Checkpoint {
            state,
            config_toml: config_text.to_string(),
        }
        .save(&ckpt_path)?;
        bar.set_position(trainer.iteration() as u64);
        bar.set_message(format!(
            "reward {:.4}  valid {:.2}  kf {:.2}  {:.0} steps/s",
            stats.mean_reward, stats.valid_fraction, stats.keyframe_rate, stats.env_steps_per_s
        ));
        last = Some(stats);
    }
    bar.finish();
    Ok(SessionSummary {
        started_at,
        iterations: trainer.iteration(),
        checkpoint: ckpt_path,
        last,
    })
}
