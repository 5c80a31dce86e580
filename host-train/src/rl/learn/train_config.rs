//! The training configuration file (`train.toml`): run layout, PPO
//! hyper-parameters and the environment; and the VO env's episode sources
//! a `[vo]` section names (dataset pools or synthetic worlds).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::ppo::PpoConfig;
use crate::ablation::Ablation;
use crate::dataset::Sequence;
use crate::error::{Error, Result};
use crate::rl::env::prerendered::PrerenderedPool;
use crate::rl::env::synth_source::{SynthEnvConfig, SynthEpisodes};
use crate::rl::env::vo_env::{Episode, Frames, Source, VoEnvConfig};

/// Most environments a run may step (`ppo.n_envs`).
pub const MAX_ENVS: usize = 1024;
/// Most env steps one iteration may collect (`ppo.n_envs * ppo.n_steps`):
/// the rollout buffer holds them all.
pub const MAX_STEPS_PER_ITERATION: usize = 1 << 20;

/// Which environment to train on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnvKind {
    /// CartPole-v1 (algorithm check).
    Cartpole,
    /// The synthetic keypoint task (network input check).
    Keypoints,
    /// The VO on dataset sequences or synthetic worlds (`[vo]` section).
    Vo,
}

/// The VO env's data and settings (`[vo]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VoTrainConfig {
    /// Dataset sequence directories (any layout `dataset::Sequence` reads,
    /// with ground truth), relative to the working directory.
    pub sequences: Vec<PathBuf>,
    /// Frames `[start, end)` of every sequence used for training (all when absent).
    pub train_frames: Option<[usize; 2]>,
    /// Frames `[start, end)` held out for validation (none when absent).
    pub validation_frames: Option<[usize; 2]>,
    /// Train and validate at half resolution.
    pub half_resolution: bool,
    /// Episode clips and reward.
    pub env: VoEnvConfig,
    /// Train on synthetic worlds instead of `sequences` (a new random
    /// sequence per episode; held-out synthetic validation sequences).
    pub synth: Option<SynthEnvConfig>,
    /// VO configuration overrides (`[vo.config]`, `name = value` with the
    /// names of `vo_core::Config::FIELDS`) for training, validation,
    /// `rl-eval` and `rl-bench`: e.g. thresholds sized for a training
    /// resolution. Deploy the agent with the same VO configuration.
    pub config: BTreeMap<String, f64>,
}

impl VoTrainConfig {
    /// The VO configuration: defaults with the `[vo.config]` overrides.
    pub fn vo_config(&self) -> std::result::Result<vo_core::Config, String> {
        let mut c = vo_core::Config::default();
        for (k, v) in &self.config {
            c.set(k, *v).map_err(|e| match e {
                vo_core::ConfigError::UnknownName => {
                    format!("vo.config: {k} = {v}: unknown VO configuration name")
                }
                vo_core::ConfigError::OutOfRange { allowed, .. } => {
                    format!("vo.config: {k} = {v}: must be {allowed}")
                }
            })?;
        }
        Ok(c)
    }
}

impl Default for VoTrainConfig {
    fn default() -> Self {
        VoTrainConfig {
            sequences: Vec::new(),
            train_frames: None,
            validation_frames: None,
            half_resolution: true,
            env: VoEnvConfig::default(),
            synth: None,
            config: BTreeMap::new(),
        }
    }
}

/// Run layout and schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Directory of checkpoint, metrics and curve (relative to the working
    /// directory).
    pub out_dir: PathBuf,
    /// Environment kind.
    pub env: EnvKind,
    /// Validate every this many iterations (0: never).
    pub validate_every: usize,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            out_dir: PathBuf::from("runs/train"),
            env: EnvKind::Cartpole,
            validate_every: 10,
        }
    }
}

/// The whole `train.toml`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Run layout.
    pub run: RunConfig,
    /// PPO hyper-parameters (`iterations` is the length of the run).
    pub ppo: PpoConfig,
    /// VO environment (for `run.env = "vo"`).
    pub vo: VoTrainConfig,
}

/// 1-based line of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text.get(..at.min(text.len()))
        .map(|s| s.matches('\n').count() + 1)
        .unwrap_or(0)
}

impl TrainConfig {
    /// Parse TOML `text` (from `path`, for error messages) and check values.
    pub fn parse(text: &str, path: &Path) -> Result<TrainConfig> {
        let config: TrainConfig = toml::from_str(text).map_err(|e| Error::Malformed {
            path: path.to_path_buf(),
            line: e.span().map(|s| line_of(text, s.start)).unwrap_or(0),
            msg: e.message().to_string(),
        })?;
        config.validate(path)?;
        Ok(config)
    }

    /// Read and parse `path`; returns the config and its text.
    pub fn load(path: &Path) -> Result<(TrainConfig, String)> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Ok((TrainConfig::parse(&text, path)?, text))
    }

    fn validate(&self, path: &Path) -> Result<()> {
        let p = &self.ppo;
        let bad = |message: &str| Error::Malformed {
            path: path.to_path_buf(),
            line: 0,
            msg: message.to_string(),
        };
        if p.n_envs == 0 || p.n_steps == 0 || p.epochs == 0 || p.minibatch_size < 2 {
            return Err(bad(
                "ppo: n_envs, n_steps, epochs must be > 0 and minibatch_size >= 2",
            ));
        }
        // checked before any env or rollout buffer is sized from them
        let limit = |what: &str, value: usize, limit: usize| {
            if value > limit {
                Err(Error::Limit {
                    what: format!("{}: ppo.{what}", path.display()),
                    value: value as u64,
                    limit: limit as u64,
                })
            } else {
                Ok(())
            }
        };
        limit("n_envs", p.n_envs, MAX_ENVS)?;
        limit("n_steps", p.n_steps, MAX_STEPS_PER_ITERATION)?;
        limit(
            "n_envs * n_steps",
            p.n_envs.saturating_mul(p.n_steps),
            MAX_STEPS_PER_ITERATION,
        )?;
        if !(0.0..=1.0).contains(&p.gamma) || !(0.0..=1.0).contains(&p.gae_lambda) {
            return Err(bad("ppo: gamma and gae_lambda must be in [0, 1]"));
        }
        if !(p.clip_range > 0.0 && p.max_grad_norm > 0.0 && p.lr_start > 0.0 && p.lr_end > 0.0) {
            return Err(bad(
                "ppo: clip_range, max_grad_norm and learning rates must be > 0",
            ));
        }
        if self.run.env == EnvKind::Vo {
            self.vo.vo_config().map_err(|e| bad(&e))?;
            self.vo
                .env
                .ablation
                .check()
                .map_err(|e| bad(&format!("vo.env.{e}")))?;
            match &self.vo.synth {
                None if self.vo.sequences.is_empty() => {
                    return Err(bad(
                        "vo: `sequences` must list at least one dataset directory (or add [vo.synth])",
                    ));
                }
                Some(_) if !self.vo.sequences.is_empty() => {
                    return Err(bad("vo: give either `sequences` or [vo.synth], not both"));
                }
                Some(synth) => {
                    let episodes = SynthEpisodes::new(synth).map_err(|e| bad(&e.to_string()))?;
                    if synth.pool > 0 || synth.pool_refresh > 0 {
                        // sizes only: nothing is rendered before training
                        PrerenderedPool::new(episodes, synth.pool, synth.pool_refresh, 0)
                            .map_err(|e| bad(&e.to_string()))?;
                    }
                }
                None => {}
            }
        }
        Ok(())
    }
}

/// Sequences shared by all envs.
pub type Pool = Arc<Vec<Frames>>;

/// Load the training and validation frames of a `[vo]` section.
pub fn load_vo_pools(config: &TrainConfig) -> Result<(Pool, Pool)> {
    let vo = &config.vo;
    let mut train = Vec::new();
    let mut validation = Vec::new();
    for path in &vo.sequences {
        let seq = Sequence::open(path, None)?;
        let [a, b] = vo.train_frames.unwrap_or([0, seq.len()]);
        train.push(Frames::from_sequence(
            &seq,
            a..b.min(seq.len()),
            vo.half_resolution,
        )?);
        if let Some([a, b]) = vo.validation_frames {
            validation.push(Frames::from_sequence(
                &seq,
                a..b.min(seq.len()),
                vo.half_resolution,
            )?);
        }
    }
    Ok((Arc::new(train), Arc::new(validation)))
}

impl TrainConfig {
    /// Apply a command-line ablation (`--ablation`) to this configuration:
    /// the env removes its parts and the run directory becomes
    /// `OUT_DIR-<ablation>`. Refused when the configuration sets a
    /// `[vo.env.ablation]` of its own (two sources for one setting).
    pub fn ablate(&mut self, ablation: Ablation) -> std::result::Result<(), String> {
        if ablation.is_full() {
            return Ok(());
        }
        if !self.vo.env.ablation.is_full() {
            return Err(format!(
                "--ablation {}: the configuration already sets [vo.env.ablation] ({})",
                ablation.label(),
                self.vo.env.ablation.label()
            ));
        }
        self.vo.env.ablation = ablation;
        self.run.out_dir = ablation.out_dir(&self.run.out_dir);
        Ok(())
    }
}

/// The VO env's episode sources of a `[vo]` section.
pub struct VoSetup {
    /// Where training episodes come from.
    pub train: Source,
    /// Held-out validation episodes (dataset frames or synthetic sequences).
    pub validation: Vec<Episode>,
}

/// Build the training source and validation episodes of a `[vo]` section:
/// synthetic worlds when `[vo.synth]` is present, else the dataset pools.
pub fn vo_setup(config: &TrainConfig) -> Result<VoSetup> {
    if let Some(synth) = &config.vo.synth {
        let episodes = SynthEpisodes::new(synth)?;
        let validation = episodes
            .validation()?
            .into_iter()
            .map(Episode::Rendered)
            .collect();
        let train = if synth.pool > 0 {
            let pool =
                PrerenderedPool::new(episodes, synth.pool, synth.pool_refresh, config.ppo.seed)?;
            Source::Prerendered(Arc::new(pool))
        } else {
            Source::Synth(Arc::new(episodes))
        };
        return Ok(VoSetup { train, validation });
    }
    let (train, validation) = load_vo_pools(config)?;
    let episodes = (0..validation.len())
        .map(|seq| Episode::Stored {
            pool: validation.clone(),
            seq,
            start: 0,
            end: validation[seq].len(),
        })
        .collect();
    Ok(VoSetup {
        train: Source::Pool(train),
        validation: episodes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vo_config_overrides_apply_and_bad_names_fail() {
        let base = "[run]\nenv = \"vo\"\n[vo.synth]\nworlds = [\"office\"]\nscale = 0.5\n";
        let c = TrainConfig::parse(
            &format!("{base}[vo.config]\ngrid_cell_px = 20\ninit_min_features = 30\n"),
            Path::new("t.toml"),
        )
        .unwrap();
        let vo = c.vo.vo_config().unwrap();
        assert_eq!(vo.grid_cell_px, 20);
        assert_eq!(vo.init_min_features, 30);
        assert_eq!(vo.min_tracked, vo_core::Config::default().min_tracked);
        let e = TrainConfig::parse(
            &format!("{base}[vo.config]\ngrid_size = 20\n"),
            Path::new("t.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("grid_size"), "{e}");
        // 21 px is not one of the grid sizes: the error says which are
        let e = TrainConfig::parse(
            &format!("{base}[vo.config]\ngrid_cell_px = 21\n"),
            Path::new("t.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("t.toml")
                && e.contains("grid_cell_px = 21: must be one of the grid cell sizes 20, 25"),
            "{e}"
        );
    }

    #[test]
    fn a_command_line_ablation_renames_the_run_and_is_given_once() {
        let base = "[run]\nenv = \"vo\"\nout_dir = \"runs/x\"\n[vo.synth]\nworlds = [\"office\"]\n";
        let mut c = TrainConfig::parse(base, Path::new("t.toml")).unwrap();
        c.ablate(Ablation::FULL).unwrap();
        assert_eq!(c.run.out_dir, PathBuf::from("runs/x"));
        c.ablate(Ablation::parse("no-grid").unwrap()).unwrap();
        assert!(!c.vo.env.ablation.grid_action);
        assert_eq!(c.run.out_dir, PathBuf::from("runs/x-no-grid"));
        let e = c
            .ablate(Ablation::parse("no-keypoints").unwrap())
            .unwrap_err();
        assert!(e.contains("already sets") && e.contains("no-grid"), "{e}");
    }

    #[test]
    fn defaults_are_the_reference_and_errors_name_the_line() {
        let c = TrainConfig::parse("[run]\nenv = \"keypoints\"\n", Path::new("t.toml")).unwrap();
        assert_eq!(c.ppo.gamma, 0.6);
        assert_eq!(c.ppo.n_envs, 100);
        assert_eq!(c.run.env, EnvKind::Keypoints);
        let e = TrainConfig::parse(
            "[run]\nenv = \"keypoints\"\n[ppo]\ngama = 0.9\n",
            Path::new("t.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("t.toml:4:"), "{e}");
        let e = TrainConfig::parse("[ppo]\ngamma = 1.5\n", Path::new("t.toml")).unwrap_err();
        assert!(e.to_string().contains("gamma"));
        let synth =
            "[run]\nenv = \"vo\"\n[vo.synth]\nworlds = [\"office\", \"hall\"]\nscale = 0.5\n";
        let c = TrainConfig::parse(synth, Path::new("t.toml")).unwrap();
        assert_eq!(c.vo.synth.unwrap().worlds.len(), 2);
        let e = TrainConfig::parse(
            "[run]\nenv = \"vo\"\n[vo.synth]\nworlds = [\"moon\"]\n",
            Path::new("t.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("moon"), "{e}");
    }
}
