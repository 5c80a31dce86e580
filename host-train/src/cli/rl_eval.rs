//! `rlvo rl-eval`: agent (greedy, from a checkpoint) vs random vs heuristic
//! on the held-out VO clips of a `train.toml`; and `rlvo rl-bench`: rollout
//! throughput with its time breakdown.

use std::path::PathBuf;
use std::time::Instant;

use burn::tensor::Device;
use clap::Args;

use crate::rl::checkpoint::Checkpoint;
use crate::rl::env::{Action, GRID_ACTIONS, KEYFRAME_ACTIONS};
use crate::rl::ppo::{IterationStats, Trainer};
use crate::rl::rng::Rng;
use crate::rl::session::load_vo_pools;
use crate::rl::train_config::TrainConfig;
use crate::rl::vo_env::VoEnv;
use crate::rl::vo_eval::{evaluate, EvalSummary};

/// Arguments of `rlvo rl-eval`.
#[derive(Args, Debug)]
pub struct RlEvalArgs {
    /// Training configuration with a `[vo]` section.
    #[arg(long)]
    pub config: PathBuf,
    /// Checkpoint of the agent (default: the run directory's).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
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

fn trainer_for(config: &TrainConfig, envs: Vec<VoEnv>) -> Trainer<VoEnv> {
    Trainer::new(config.ppo.clone(), envs, Device::flex().autodiff())
}

/// Run `rlvo rl-eval`.
pub fn run_eval(args: RlEvalArgs) -> Result<(), Box<dyn std::error::Error>> {
    let (config, _) = TrainConfig::load(&args.config)?;
    let (train, validation) = load_vo_pools(&config)?;
    let clips: Vec<_> = (0..validation.len())
        .map(|i| (i, 0, validation[i].len()))
        .collect();
    if clips.is_empty() {
        return Err("the configuration has no validation_frames".into());
    }
    let vo = vo_core::Config::default();
    let env = &config.vo.env;
    let ckpt_path = args
        .checkpoint
        .unwrap_or_else(|| config.run.out_dir.join(crate::rl::session::CHECKPOINT_FILE));
    let ckpt = Checkpoint::load(&ckpt_path)?;
    let mut trainer = trainer_for(&config, vec![VoEnv::new(train, env.clone(), vo, 0)]);
    trainer.restore(ckpt.state)?;
    println!(
        "{} validation clips ({} frames); agent from {} (iteration {})",
        clips.len(),
        clips.iter().map(|c| c.2 - c.1).sum::<usize>(),
        ckpt_path.display(),
        trainer.iteration()
    );
    let agent = evaluate(&validation, &clips, env, vo, &mut |o| {
        trainer.act_greedy(std::slice::from_ref(o)).first().copied()
    });
    let mut rng = Rng::new(7);
    let random = evaluate(&validation, &clips, env, vo, &mut |_| {
        Some(Action {
            keyframe: rng.below(KEYFRAME_ACTIONS),
            grid: rng.below(GRID_ACTIONS),
        })
    });
    // Heuristic: the VO decides every frame (agent steps get no decision).
    let heuristic = evaluate(&validation, &clips, env, vo, &mut |_| None);
    line("agent", &agent);
    line("random", &random);
    line("heuristic", &heuristic);
    Ok(())
}

/// Arguments of `rlvo rl-bench`.
#[derive(Args, Debug)]
pub struct RlBenchArgs {
    /// Training configuration with a `[vo]` section (its `n_envs` envs).
    #[arg(long)]
    pub config: PathBuf,
    /// Rollout steps per env to time.
    #[arg(long, default_value_t = 20)]
    pub steps: usize,
}

/// Run `rlvo rl-bench`.
pub fn run_bench(args: RlBenchArgs) -> Result<(), Box<dyn std::error::Error>> {
    let (mut config, _) = TrainConfig::load(&args.config)?;
    config.ppo.n_steps = args.steps;
    let (train, _) = load_vo_pools(&config)?;
    let vo = vo_core::Config::default();
    let envs: Vec<VoEnv> = (0..config.ppo.n_envs)
        .map(|i| VoEnv::new(train.clone(), config.vo.env.clone(), vo, i as u64))
        .collect();
    let mut trainer = trainer_for(&config, envs);
    let mut stats = IterationStats::default();
    let t0 = Instant::now();
    let buffer = trainer.collect_rollout(&mut stats);
    let rollout = t0.elapsed().as_secs_f64();
    let steps = (config.ppo.n_envs * args.steps) as f64;
    let t1 = Instant::now();
    trainer.update(&buffer, &mut stats);
    let update = t1.elapsed().as_secs_f64();
    let cores = rayon::current_num_threads() as f64;
    println!(
        "{} envs x {} steps = {} env-steps, {} threads",
        config.ppo.n_envs, args.steps, steps, cores
    );
    println!(
        "rollout: {:.0} env-steps/s ({rollout:.2} s)",
        steps / rollout
    );
    println!(
        "  env stepping (wall) {:.2} s: VO {:.2} s CPU, frame fetch/render {:.3} s CPU (summed over envs)",
        stats.time_env_s, stats.time_vo_cpu_s, stats.time_render_cpu_s
    );
    println!(
        "  network forward {:.3} s ({:.1} us per env-step)",
        stats.time_network_s,
        1e6 * f64::from(stats.time_network_s) / steps
    );
    println!(
        "update ({} epochs over {} valid samples): {update:.2} s; whole iteration {:.0} env-steps/s",
        config.ppo.epochs,
        buffer.valid_indices().len(),
        steps / (rollout + update)
    );
    Ok(())
}
