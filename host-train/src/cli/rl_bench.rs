//! `rlvo rl-bench`: PPO iteration throughput of a VO `train.toml` (dataset
//! or synthetic source) in env-steps/s, with its time breakdown: VO,
//! frame rendering / fetching, the actor forward in the env workers, the
//! batched network forward over the rollout, the update.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::rl_eval::trainer_for;
use crate::rl::env::vo_env::VoEnv;
use crate::rl::learn::ppo::IterationStats;
use crate::rl::learn::train_config::vo_setup;
use crate::rl::learn::train_config::TrainConfig;

/// Arguments of `rlvo rl-bench`.
#[derive(Args, Debug)]
pub struct RlBenchArgs {
    /// Training configuration with a `[vo]` section.
    #[arg(long)]
    pub config: PathBuf,
    /// Environments (default: the config's `n_envs`).
    #[arg(long)]
    pub envs: Option<usize>,
    /// Rollout steps per env to time.
    #[arg(long, default_value_t = 20)]
    pub steps: usize,
    /// Untimed rollout steps per env first (episode starts, VO initialisation).
    #[arg(long, default_value_t = 5)]
    pub warmup: usize,
}

/// Run `rlvo rl-bench`.
pub fn run(args: RlBenchArgs) -> Result<(), Box<dyn std::error::Error>> {
    let (mut config, _) = TrainConfig::load(&args.config)?;
    if let Some(n) = args.envs {
        config.ppo.n_envs = n.max(1);
    }
    let setup = vo_setup(&config)?;
    let vo = config.vo.vo_config()?;
    let n_envs = config.ppo.n_envs;
    let envs: Vec<VoEnv> = (0..n_envs)
        .map(|i| VoEnv::from_source(setup.train.clone(), config.vo.env.clone(), vo, i as u64))
        .collect();
    let mut trainer = trainer_for(&config, envs);
    if args.warmup > 0 {
        // a whole (short) iteration, so the timed rollout below is the
        // second one: a pre-rendered pool then pays only its refresh, as in
        // every iteration of a run but the first
        trainer.set_rollout_steps(args.warmup);
        trainer.iterate();
    }
    trainer.set_rollout_steps(args.steps);
    let n_steps = trainer.config().n_steps;
    let mut stats = IterationStats::default();
    let t0 = Instant::now();
    let buffer = trainer.collect_rollout(&mut stats);
    let rollout = t0.elapsed().as_secs_f64();
    let steps = (n_envs * n_steps) as f64;
    let t1 = Instant::now();
    trainer.update(&buffer, &mut stats);
    let update = t1.elapsed().as_secs_f64();
    let threads = rayon::current_num_threads();
    let per_step_ms = |s: f64| 1e3 * s / steps;
    let camera = trainer
        .envs()
        .first()
        .and_then(|e| e.camera())
        .map(|c| format!("{}x{}", c.width, c.height))
        .unwrap_or_else(|| "?".into());
    println!(
        "{n_envs} envs x {} steps = {steps} env-steps at {camera}, {threads} threads; valid fraction {:.2}",
        n_steps, stats.valid_fraction
    );
    println!(
        "rollout: {:.0} env-steps/s ({rollout:.2} s wall)",
        steps / rollout
    );
    let (vo, render) = (
        f64::from(stats.time_vo_cpu_s),
        f64::from(stats.time_render_cpu_s),
    );
    let (env_wall, net) = (f64::from(stats.time_env_s), f64::from(stats.time_network_s));
    println!(
        "  per env-step: VO {:.3} ms, render {:.3} ms (thread time summed over envs); env stepping {:.3} ms wall ({threads} threads)",
        per_step_ms(vo),
        per_step_ms(render),
        per_step_ms(env_wall)
    );
    let actor = f64::from(stats.time_actor_cpu_s);
    let prepare = f64::from(stats.time_prepare_s);
    if prepare > 0.0005 {
        println!(
            "  pool refresh before the rollout {:.3} ms wall per env-step ({prepare:.2} s)",
            per_step_ms(prepare)
        );
    }
    println!(
        "  actor forward (folded f32, in the env workers) {:.3} ms thread time per env-step",
        per_step_ms(actor)
    );
    println!(
        "  batched burn forward (old log-probs, values) {:.3} ms wall per env-step ({net:.2} s); other rollout work {:.3} ms",
        per_step_ms(net),
        per_step_ms((rollout - env_wall - net - prepare).max(0.0))
    );
    println!(
        "update ({} epochs over {} valid samples): {update:.2} s = {:.3} ms per env-step",
        config.ppo.epochs,
        buffer.valid_indices().len(),
        per_step_ms(update)
    );
    println!(
        "whole iteration: {:.0} env-steps/s",
        steps / (rollout + update)
    );
    Ok(())
}
