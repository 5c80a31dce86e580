//! `rlvo rl-eval`: agent (greedy, from a checkpoint) vs random vs heuristic
//! on the held-out VO episodes of a `train.toml` (dataset clips or
//! synthetic validation sequences).

use std::path::PathBuf;

use burn::tensor::Device;
use clap::Args;

use crate::ablation::Ablation;
use crate::agent_policy::AgentPolicy;
use crate::rl::env::vo_env::VoEnv;
use crate::rl::env::vo_eval::{evaluate_episodes, EvalSummary};
use crate::rl::env::{Action, N_GRID, N_KEYFRAME};
use crate::rl::export::checkpoint::Checkpoint;
use crate::rl::learn::ppo::Trainer;
use crate::rl::learn::train_config::vo_setup;
use crate::rl::learn::train_config::TrainConfig;
use crate::rl::rng::Rng;

/// Arguments of `rlvo rl-eval`.
#[derive(Args, Debug)]
pub struct RlEvalArgs {
    /// Training configuration with a `[vo]` section.
    #[arg(long)]
    pub config: PathBuf,
    /// Checkpoint of the agent (default: the run directory's).
    #[arg(long, conflicts_with = "blob")]
    pub checkpoint: Option<PathBuf>,
    /// Evaluate an exported agent blob (f32 or int8, e.g. the shipped
    /// `models/agent_vo_int8.postcard`) instead of a checkpoint: the network
    /// that flies, greedy.
    #[arg(long)]
    pub blob: Option<PathBuf>,
    /// Evaluate only the agent (e.g. to pick a checkpoint of a run by its
    /// validation score), not the baselines.
    #[arg(long)]
    pub agent_only: bool,
    /// Evaluate an agent trained with `rlvo train --ablation` (same list):
    /// the env removes the same inputs and actions.
    #[arg(long)]
    pub ablation: Option<String>,
}

fn line(name: &str, s: &EvalSummary) {
    println!(
        "{name:<10} reward/step {:>9.5}  ATE {:>8}  tracked {:>5.3}  valid {:>5.3}  kf/100 {:>5.1}  failures {}/{}",
        s.mean_reward,
        s.mean_ate.map(|a| format!("{a:.4}")).unwrap_or_else(|| "-".into()),
        s.tracked_fraction,
        s.valid_fraction,
        s.keyframes_per_100,
        s.failures,
        s.clips
    );
}

pub(crate) fn trainer_for(config: &TrainConfig, envs: Vec<VoEnv>) -> Trainer<VoEnv> {
    Trainer::new(config.ppo.clone(), envs, Device::flex().autodiff())
}

/// Run `rlvo rl-eval`.
pub fn run_eval(args: RlEvalArgs) -> Result<(), Box<dyn std::error::Error>> {
    let (mut config, _) = TrainConfig::load(&args.config)?;
    if let Some(list) = &args.ablation {
        config
            .ablate(Ablation::parse_flag(list)?)
            .map_err(|e| format!("{}: {e}", args.config.display()))?;
    }
    let setup = vo_setup(&config)?;
    let episodes = setup.validation;
    if episodes.is_empty() {
        return Err("the configuration has no validation episodes".into());
    }
    let vo = config.vo.vo_config()?;
    let env = &config.vo.env;
    let agent = match &args.blob {
        Some(path) => {
            let mut policy = AgentPolicy::load(path)?;
            println!(
                "{} validation episodes; agent from {}",
                episodes.len(),
                path.display()
            );
            evaluate_episodes(&episodes, env, vo, &mut |o| {
                let d = policy.decide_observation(&o.to_agent());
                Some(Action {
                    keyframe: usize::from(d.keyframe == Some(true)),
                    grid: vo_core::GRID_CELL_SIZES
                        .iter()
                        .position(|&c| Some(c) == d.grid_cell_px)
                        .unwrap_or(0),
                })
            })
        }
        None => checkpoint_agent(&args, &config, setup.train, &episodes)?,
    };
    if args.agent_only {
        line("agent", &agent);
        return Ok(());
    }
    baselines(&agent, &episodes, &config)
}

/// The greedy agent of a training checkpoint on `episodes`.
fn checkpoint_agent(
    args: &RlEvalArgs,
    config: &TrainConfig,
    train: crate::rl::env::vo_env::Source,
    episodes: &[crate::rl::env::vo_env::Episode],
) -> Result<EvalSummary, Box<dyn std::error::Error>> {
    let vo = config.vo.vo_config()?;
    let env = &config.vo.env;
    let ckpt_path = args
        .checkpoint
        .clone()
        .unwrap_or_else(|| config.run.out_dir.join(crate::rl::session::CHECKPOINT_FILE));
    let ckpt = Checkpoint::load(&ckpt_path)?;
    let mut trainer = trainer_for(config, vec![VoEnv::from_source(train, env.clone(), vo, 0)]);
    trainer.restore(ckpt.state)?;
    println!(
        "{} validation episodes; agent from {} (iteration {})",
        episodes.len(),
        ckpt_path.display(),
        trainer.iteration()
    );
    Ok(evaluate_episodes(episodes, env, vo, &mut |o| {
        trainer.act_greedy(std::slice::from_ref(o)).first().copied()
    }))
}

/// The agent's line and the baselines' (random, heuristic, never, always).
fn baselines(
    agent: &EvalSummary,
    episodes: &[crate::rl::env::vo_env::Episode],
    config: &TrainConfig,
) -> Result<(), Box<dyn std::error::Error>> {
    let vo = config.vo.vo_config()?;
    let env = &config.vo.env;
    let mut rng = Rng::new(7);
    let random = evaluate_episodes(episodes, env, vo, &mut |_| {
        Some(Action {
            keyframe: rng.below(N_KEYFRAME),
            grid: rng.below(N_GRID),
        })
    });
    // Heuristic: the VO's own rule decides every frame (the baseline).
    let heuristic = evaluate_episodes(episodes, env, vo, &mut |_| None);
    // The two extremes of the keyframe head, at the configured cell size.
    let grid = vo_core::GRID_CELL_SIZES
        .iter()
        .position(|&c| c == vo.grid_cell_px)
        .unwrap_or(0);
    let fixed = |keyframe| move |_: &_| Some(Action { keyframe, grid });
    let never = evaluate_episodes(episodes, env, vo, &mut fixed(0));
    let always = evaluate_episodes(episodes, env, vo, &mut fixed(1));
    line("agent", agent);
    line("random", &random);
    line("heuristic", &heuristic);
    line("never", &never);
    line("always", &always);
    Ok(())
}
