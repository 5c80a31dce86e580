//! `rlvo train`: PPO training from a `train.toml`.
//!
//! A run directory is never clobbered by accident: the configuration must
//! name it (`[run] out_dir`), and a directory that already holds a run
//! (checkpoint or metrics) is refused unless `--resume` continues it or
//! `--overwrite` starts it over. `--resume` of a directory with metrics but
//! no checkpoint is refused too (it would restart from iteration 0 and
//! drop the metrics).

use std::path::{Path, PathBuf};

use clap::Args;

use crate::ablation::Ablation;
use crate::error::Error;
use crate::rl::learn::train_config::TrainConfig;
use crate::rl::session::{self, SessionOptions, BEST_CHECKPOINT_FILE, CHECKPOINT_FILE};

/// Files of a run directory that mark it as holding a run.
pub const RUN_FILES: [&str; 4] = [
    CHECKPOINT_FILE,
    BEST_CHECKPOINT_FILE,
    "metrics.csv",
    "metrics.jsonl",
];

/// Arguments of `rlvo train`.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Training configuration (TOML; must set `[run] out_dir`).
    #[arg(long)]
    pub config: PathBuf,
    /// Continue from the checkpoint in the run directory.
    #[arg(long, conflicts_with = "overwrite")]
    pub resume: bool,
    /// Start over in a run directory that already holds a run (its
    /// checkpoint and metrics are replaced).
    #[arg(long)]
    pub overwrite: bool,
    /// Stop after this many iterations of this invocation.
    #[arg(long)]
    pub max_iterations: Option<usize>,
    /// No progress bar (for logs).
    #[arg(long)]
    pub quiet: bool,
    /// Train with this seed instead of `[ppo] seed`, in `OUT_DIR-seedN`
    /// (repeated runs of one configuration; give it again to resume).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Train an ablation of the configuration's agent, in
    /// `OUT_DIR-<ablation>` (before any `-seedN`): a comma-separated list
    /// of no-keypoints, no-privileged, no-keyframe, no-grid (give it again
    /// to resume).
    #[arg(long)]
    pub ablation: Option<String>,
}

/// The run directory `[run] out_dir` of the configuration text, which must
/// be given explicitly (defaults would train into `runs/train` unasked).
pub fn required_out_dir(text: &str, config: &Path) -> Result<PathBuf, Error> {
    let table: toml::Table = toml::from_str(text).map_err(|e| Error::Malformed {
        path: config.to_path_buf(),
        line: 0,
        msg: e.message().to_string(),
    })?;
    table
        .get("run")
        .and_then(|r| r.get("out_dir"))
        .and_then(|d| d.as_str())
        .map(PathBuf::from)
        .ok_or_else(|| Error::Malformed {
            path: config.to_path_buf(),
            line: 0,
            msg: "`[run] out_dir` is required: name the run directory \
                  (a configuration without it would train into runs/train)"
                .into(),
        })
}

/// Refuse to start in `dir` unless the flags say what to do with a run it
/// already holds.
pub fn check_run_dir(dir: &Path, resume: bool, overwrite: bool) -> Result<(), Error> {
    let present: Vec<&str> = RUN_FILES
        .iter()
        .copied()
        .filter(|f| dir.join(f).exists())
        .collect();
    if present.is_empty() || overwrite {
        return Ok(());
    }
    if !resume {
        return Err(Error::InvalidArgument(format!(
            "{}: already holds a training run ({}); give --resume to continue it \
             or --overwrite to start over",
            dir.display(),
            present.join(", ")
        )));
    }
    if !present.contains(&CHECKPOINT_FILE) {
        return Err(Error::InvalidArgument(format!(
            "{}: --resume, but there is no {CHECKPOINT_FILE} (only {}): resuming would \
             restart at iteration 0 and drop the metrics; give --overwrite to start over",
            dir.display(),
            present.join(", ")
        )));
    }
    Ok(())
}

/// Run `rlvo train`.
pub fn run(args: TrainArgs) -> Result<(), Box<dyn std::error::Error>> {
    let text = std::fs::read_to_string(&args.config).map_err(|e| Error::io(&args.config, e))?;
    // bad values first (reported with their line), then the run directory
    let mut config = TrainConfig::parse(&text, &args.config)?;
    required_out_dir(&text, &args.config)?;
    let ablation = args
        .ablation
        .as_deref()
        .map(Ablation::parse_flag)
        .transpose()?;
    if let Some(a) = ablation {
        config
            .ablate(a)
            .map_err(|e| Error::InvalidArgument(format!("{}: {e}", args.config.display())))?;
    }
    let mut out_dir = config.run.out_dir;
    if let Some(seed) = args.seed {
        out_dir = session::seed_out_dir(&out_dir, seed);
    }
    check_run_dir(&out_dir, args.resume, args.overwrite)?;
    let summary = session::run(
        &args.config,
        &SessionOptions {
            resume: args.resume,
            max_iterations: args.max_iterations,
            progress: !args.quiet,
            seed: args.seed,
            ablation,
        },
    )?;
    println!(
        "trained iterations {} -> {}; checkpoint {}",
        summary.started_at,
        summary.iterations,
        summary.checkpoint.display()
    );
    if let Some(s) = summary.last {
        println!(
            "last iteration: mean reward {:.5}, valid {:.3}, keyframe rate {:.3}, episode return {:?}, {:.0} env-steps/s",
            s.mean_reward, s.valid_fraction, s.keyframe_rate, s.mean_episode_return, s.env_steps_per_s
        );
    }
    Ok(())
}
