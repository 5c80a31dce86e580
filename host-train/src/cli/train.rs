//! `rlvo train`: PPO training from a `train.toml`.

use std::path::PathBuf;

use clap::Args;

use crate::rl::session::{self, SessionOptions};

/// Arguments of `rlvo train`.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Training configuration (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Continue from the checkpoint in the run directory.
    #[arg(long)]
    pub resume: bool,
    /// Stop after this many iterations of this invocation.
    #[arg(long)]
    pub max_iterations: Option<usize>,
    /// No progress bar (for logs).
    #[arg(long)]
    pub quiet: bool,
}

/// Run `rlvo train`.
pub fn run(args: TrainArgs) -> Result<(), Box<dyn std::error::Error>> {
    let summary = session::run(
        &args.config,
        &SessionOptions {
            resume: args.resume,
            max_iterations: args.max_iterations,
            progress: !args.quiet,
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
