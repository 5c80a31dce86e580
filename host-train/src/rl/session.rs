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
use crate::ablation::Ablation;
use crate::error::{Error, Result};

/// Name of the checkpoint file inside the run directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.postcard";

/// The checkpoint the selection rule picks: the validated iteration with the
/// fewest validation failures, then the lowest mean validation ATE (a
/// validation without an ATE counts as worst); on a tie the earlier one.
pub const BEST_CHECKPOINT_FILE: &str = "best_checkpoint.postcard";

/// What one validation measured on the held-out sequences.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Validation {
    /// Mean ATE over the sequences with an estimate (lower is better).
    pub mean_ate: Option<f64>,
    /// Sequences the VO failed on (reset).
    pub failures: usize,
}

/// Selection key of a validated iteration (lower is better), see
/// [`BEST_CHECKPOINT_FILE`].
fn selection_key(s: &IterationStats) -> Option<(usize, f64)> {
    let failures = s.validation_failures?;
    Some((failures, s.validation_ate.unwrap_or(f64::INFINITY)))
}

/// Whether key `a` is strictly better than `b`.
fn better(a: (usize, f64), b: Option<(usize, f64)>) -> bool {
    b.is_none_or(|b| a.0 < b.0 || (a.0 == b.0 && a.1 < b.1))
}

/// Options of one invocation.
#[derive(Clone, Debug, Default)]
pub struct SessionOptions {
    /// Continue from the run directory's checkpoint (if there is one).
    pub resume: bool,
    /// Stop after this many iterations of this invocation (tests, smoke runs).
    pub max_iterations: Option<usize>,
    /// Draw a progress bar.
    pub progress: bool,
    /// Train with this `[ppo] seed` instead of the configuration's, in the
    /// run directory `OUT_DIR-seedN` (repeated runs of one configuration).
    pub seed: Option<u64>,
    /// Train this ablation (`[vo.env.ablation]`) of the configuration, in
    /// `OUT_DIR-<ablation>` (`Ablation::out_dir`); the checkpoint's
    /// configuration text records it.
    pub ablation: Option<Ablation>,
}

/// The run directory of seed `seed` of a configuration's `out_dir`.
pub fn seed_out_dir(out_dir: &Path, seed: u64) -> PathBuf {
    let mut name = out_dir.as_os_str().to_owned();
    name.push(format!("-seed{seed}"));
    PathBuf::from(name)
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
    /// Score the trainer's greedy policy (logged as `validation_ate` and
    /// `validation_failures`).
    fn validate(&mut self, trainer: &Trainer<E>) -> Option<Validation>;
}

/// No validation.
pub struct NoValidation;

impl<E: Env> Validator<E> for NoValidation {
    fn validate(&mut self, _: &Trainer<E>) -> Option<Validation> {
        None
    }
}

/// Run `train.toml` at `config_path`.
pub fn run(config_path: &Path, options: &SessionOptions) -> Result<SessionSummary> {
    let (mut config, mut text) = TrainConfig::load(config_path)?;
    if let Some(a) = options.ablation.filter(|a| !a.is_full()) {
        config
            .ablate(a)
            .map_err(|e| Error::InvalidArgument(format!("{}: {e}", config_path.display())))?;
        text.push_str(&a.toml_section());
    }
    if let Some(seed) = options.seed {
        config.ppo.seed = seed;
        config.run.out_dir = seed_out_dir(&config.run.out_dir, seed);
    }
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
    fn validate(&mut self, trainer: &Trainer<VoEnv>) -> Option<Validation> {
        if self.episodes.is_empty() {
            return None;
        }
        let summary = evaluate_episodes(&self.episodes, &self.env, self.vo, &mut |o| {
            trainer.act_greedy(std::slice::from_ref(o)).first().copied()
        });
        Some(Validation {
            mean_ate: summary.mean_ate,
            failures: summary.failures,
        })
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
    let best_path = out.join(BEST_CHECKPOINT_FILE);
    if started_at == 0 && best_path.exists() {
        // a run started over: the old run's pick is not this run's
        std::fs::remove_file(&best_path).map_err(|e| Error::io(&best_path, e))?;
    }
    let mut best = metrics.history().iter().filter_map(selection_key).fold(
        None,
        |b: Option<(usize, f64)>, k| if better(k, b) { Some(k) } else { b },
    );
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
            if let Some(v) = validator.validate(&trainer) {
                stats.validation_ate = v.mean_ate;
                stats.validation_failures = Some(v.failures);
            }
        }
        // Metrics first: a resumed run drops rows at or beyond its checkpoint,
        // so a crash between the two writes loses nothing but this iteration.
        metrics.record(&stats)?;
        let state = trainer.state().map_err(Error::Training)?;
        let checkpoint = Checkpoint {
            state,
            config_toml: config_text.to_string(),
        };
        checkpoint.save(&ckpt_path)?;
        if let Some(key) = selection_key(&stats).filter(|&k| better(k, best)) {
            checkpoint.save(&best_path)?;
            best = Some(key);
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TempDir;

    /// Replays a list of scores, one per validation.
    struct Scripted(std::vec::IntoIter<(usize, Option<f64>)>);

    impl Validator<CartPole> for Scripted {
        fn validate(&mut self, _: &Trainer<CartPole>) -> Option<Validation> {
            self.0
                .next()
                .map(|(failures, mean_ate)| Validation { mean_ate, failures })
        }
    }

    fn config(dir: &Path, iterations: usize) -> (TrainConfig, String) {
        let text = format!(
            "[run]\nout_dir = {:?}\nenv = \"cartpole\"\nvalidate_every = 1\n\
             [ppo]\nn_envs = 2\nn_steps = 8\nepochs = 1\nminibatch_size = 8\n\
             iterations = {iterations}\nseed = 3\n",
            dir.to_string_lossy()
        );
        (
            TrainConfig::parse(&text, Path::new("t.toml")).unwrap(),
            text,
        )
    }

    fn train(dir: &Path, iterations: usize, resume: bool, scores: Vec<(usize, Option<f64>)>) {
        let (config, text) = config(dir, iterations);
        let envs = (0..2).map(CartPole::new).collect();
        let options = SessionOptions {
            resume,
            ..SessionOptions::default()
        };
        train_envs(
            &config,
            &text,
            envs,
            &mut Scripted(scores.into_iter()),
            &options,
        )
        .unwrap();
    }

    fn best_iteration(dir: &Path) -> usize {
        Checkpoint::load(&dir.join(BEST_CHECKPOINT_FILE))
            .unwrap()
            .state
            .iteration
    }

    #[test]
    fn the_best_checkpoint_follows_the_selection_rule_across_a_resume() {
        let tmp = TempDir::new("best_ckpt");
        let dir = tmp.path().join("run");
        // fewer failures beat a lower ATE; a missing ATE is the worst;
        // the first of equal keys stays
        train(
            &dir,
            4,
            false,
            vec![(2, Some(0.1)), (1, None), (1, Some(0.5)), (1, Some(0.5))],
        );
        // the checkpoint's iteration counts completed iterations
        assert_eq!(best_iteration(&dir), 3);
        // a resumed run compares with the best of its history
        train(&dir, 6, true, vec![(1, Some(0.6)), (0, Some(0.9))]);
        assert_eq!(best_iteration(&dir), 6);
        // starting over drops the old pick before validating anew
        std::fs::remove_file(dir.join(CHECKPOINT_FILE)).unwrap();
        train(&dir, 1, false, vec![]);
        assert!(!dir.join(BEST_CHECKPOINT_FILE).exists());
    }
}
