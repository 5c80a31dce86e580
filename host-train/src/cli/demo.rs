//! `rlvo demo`: the default job, with nothing to download.
//!
//! Renders a short built-in synthetic sequence with [`crate::synth`] (an
//! office or hall world flown along random motion from a fixed procedural
//! validation seed, never a training one; EuRoC-sized pinhole frames), runs
//! the VO with its SVO heuristic and ground-truth initialisation, then the
//! agent-guided VO with the shipped agent blobs (f32 and int8) on the same
//! frames, prints one comparison table (ATE, tracked / completed,
//! keyframes, ms/frame, agent µs/decision), and writes the trajectories,
//! stats and a plot.

use std::path::PathBuf;

use clap::Args;

use crate::agent_policy::{AgentPolicy, PolicyChoice};
use crate::demo::{demo_sequence, DemoWorld, DEMO_SEED, SHIPPED_AGENTS};
use crate::error::{Error, Result};
use crate::eval::{evaluate, EvalConfig};
use crate::plot::plot_pair;
use crate::run_config::{config_and_policy, overrides, policy_label};
use crate::runner::{run_vo, DecisionPolicy, RenderedFrames, RunOutput};
use crate::trajectory::Trajectory;

/// Arguments of `rlvo demo`.
#[derive(Args, Debug, Clone)]
pub struct DemoArgs {
    /// Where the outputs go (trajectory, stats, report JSON, plot).
    #[arg(long, default_value = "target/demo")]
    pub out_dir: PathBuf,
    /// Number of frames to render.
    #[arg(long, default_value_t = 150)]
    pub frames: usize,
    /// Baseline decision policy: heuristic-svo, heuristic-dso, always, never.
    #[arg(long, default_value = "heuristic-svo")]
    pub policy: String,
    /// Agent blobs compared with the baseline: `shipped` (the f32 and int8
    /// blobs of `models/`, built into the binary), comma-separated paths, or
    /// `none` for the baseline alone.
    #[arg(long, default_value = "shipped")]
    pub agents: String,
    /// World family.
    #[arg(long, value_enum, default_value = "office")]
    pub world: DemoWorld,
    /// TOML file of configuration overrides (as `rlvo grid-search` writes).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override configuration values, e.g. `--set min_tracked=50`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
}

/// The agents an `--agents` value names, with their table labels.
fn agents(arg: &str) -> Result<Vec<(String, AgentPolicy)>> {
    let label = |name: &str, a: &AgentPolicy| format!("agent {name} ({})", a.kind());
    match arg.trim() {
        "none" => Ok(Vec::new()),
        "shipped" => SHIPPED_AGENTS
            .iter()
            .map(|(name, bytes)| {
                let a = AgentPolicy::from_blob(bytes, name)?;
                Ok((label(name, &a), a))
            })
            .collect(),
        list => list
            .split(',')
            .map(|path| {
                let a = AgentPolicy::load(std::path::Path::new(path.trim()))?;
                Ok((label(&policy_label(path.trim()), &a), a))
            })
            .collect(),
    }
}

/// One row of the demo's comparison table.
struct Row {
    policy: String,
    out: RunOutput,
    ate_m: Option<f64>,
    agent_us: Option<f64>,
}

impl Row {
    fn line(&self, frames: usize) -> String {
        format!(
            "| {} | {} | {}/{} | {} | {} | {} | {:.2} | {} |",
            self.policy,
            self.ate_m.map_or("-".into(), |v| format!("{v:.4}")),
            self.out.trajectory.len(),
            frames,
            if self.out.completed() { "yes" } else { "no" },
            self.out.resets,
            self.out.keyframes,
            self.out.median_ms(),
            self.agent_us.map_or("-".into(), |v| format!("{v:.1}")),
        )
    }
}

fn ate(gt: &Trajectory, est: &Trajectory) -> Option<f64> {
    (est.len() >= 3)
        .then(|| evaluate(gt, est, &EvalConfig::default()).ok())
        .flatten()
        .map(|r| r.ate.rmse)
}

/// Run the demo.
pub fn run(args: &DemoArgs) -> Result<()> {
    let seq = demo_sequence(args.world, args.frames.max(10))?;
    let set = overrides(args.config.as_deref(), &args.set)?;
    let (cfg, baseline) = config_and_policy(&args.policy, "gt", &set)?;
    let mut policies = vec![(args.policy.clone(), PolicyChoice::Builtin(baseline))];
    for (label, agent) in agents(&args.agents)? {
        policies.push((label, PolicyChoice::Agent(agent)));
    }
    let gt = seq.ground_truth()?;
    println!(
        "demo: synthetic {:?} world (validation seed {DEMO_SEED}), {} frames of {}x{} at {} Hz, {:.2} m path",
        args.world,
        seq.len(),
        seq.camera().width,
        seq.camera().height,
        seq.spec().fps,
        gt.path_length(),
    );
    // rendered once: every policy sees the same frames
    let frames = RenderedFrames::new(&seq, None)?;
    std::fs::create_dir_all(&args.out_dir).map_err(|e| Error::io(&args.out_dir, e))?;
    gt.write_tum(args.out_dir.join("ground_truth.tum"))?;
    let mut rows = Vec::new();
    for (i, (label, mut policy)) in policies.into_iter().enumerate() {
        println!("running {}", policy.name());
        let out = run_vo(&frames, cfg, &mut policy, None, true)?;
        let stem = if i == 0 {
            "estimate".to_string()
        } else {
            format!(
                "estimate_{}",
                label.split_whitespace().nth(1).unwrap_or("agent")
            )
        };
        out.trajectory
            .write_tum(args.out_dir.join(format!("{stem}.tum")))?;
        let stats = args.out_dir.join(format!("{stem}.stats.csv"));
        std::fs::write(&stats, out.stats_csv()).map_err(|e| Error::io(&stats, e))?;
        let agent_us = match &policy {
            PolicyChoice::Agent(a) if a.steps > 0 => Some(a.mean_decide_us()),
            _ => None,
        };
        rows.push(Row {
            ate_m: ate(&gt, &out.trajectory),
            policy: label,
            out,
            agent_us,
        });
    }
    println!(
        "\n| policy | ATE Sim3 (m) | tracked | completed | resets | keyframes | ms/frame (median) | agent us/decision |\n\
         |---|---|---|---|---|---|---|---|"
    );
    for r in &rows {
        println!("{}", r.line(seq.len()));
    }
    let Some(base) = rows.first() else {
        return Ok(());
    };
    let out = &base.out;
    if out.trajectory.len() < 3 {
        println!(
            "the baseline VO tracked only {} frames: nothing to plot",
            out.trajectory.len()
        );
        return Ok(());
    }
    let cfg = EvalConfig::default();
    let report = evaluate(&gt, &out.trajectory, &cfg)?;
    let json = args.out_dir.join("eval.json");
    std::fs::write(&json, report.to_json()).map_err(|e| Error::io(&json, e))?;
    let png = args.out_dir.join("trajectory.png");
    plot_pair(
        &gt,
        &out.trajectory,
        cfg.max_diff,
        cfg.alignment,
        &png,
        "rlvo demo: VO vs ground truth",
    )?;
    println!(
        "wrote {}/{{estimate*.tum, estimate*.stats.csv, ground_truth.tum}}, {}, {}",
        args.out_dir.display(),
        json.display(),
        png.display()
    );
    Ok(())
}
