//! `rlvo run`: the VO over a dataset, writing a TUM trajectory and per-frame
//! statistics, and evaluating against the ground truth when there is one.

use std::path::PathBuf;

use clap::Args;
use vo_core::{Config, InitMode, KeyframeHeuristic};

use crate::dataset::{Format, Sequence};
use crate::error::{Error, Result};
use crate::eval::{evaluate, EvalConfig};
use crate::runner::{run_vo, BuiltinPolicy, DecisionPolicy};

/// Arguments of `rlvo run`.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Dataset directory (EuRoC, TUM, KITTI or TartanAir layout).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Dataset layout (detected when omitted).
    #[arg(long)]
    pub format: Option<Format>,
    /// Decision policy: heuristic-svo, heuristic-dso, always, never, or the
    /// path of an agent blob (f32 or int8, e.g. `models/agent_vo_kitti_f32.postcard`).
    #[arg(long, default_value = "heuristic-svo")]
    pub policy: String,
    /// Initialisation: gt (ground-truth relative pose) or own (two-view).
    #[arg(long, default_value = "gt")]
    pub init: String,
    /// Override configuration values, e.g. `--set min_tracked=50`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Process at most this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Output TUM trajectory (stats go beside it as `<out>.stats.csv`).
    #[arg(long)]
    pub out: PathBuf,
}

/// The configuration and policy a `--policy` / `--init` / `--set` choice means.
pub fn config_and_policy(
    policy: &str,
    init: &str,
    set: &[String],
) -> Result<(Config, BuiltinPolicy)> {
    let mut cfg = Config::default();
    let p = match policy {
        "heuristic-svo" => BuiltinPolicy::Heuristic,
        "heuristic-dso" => {
            cfg.heuristic = KeyframeHeuristic::Dso;
            BuiltinPolicy::Heuristic
        }
        "always" => BuiltinPolicy::Always,
        "never" => BuiltinPolicy::Never,
        other => {
            return Err(Error::InvalidArgument(format!(
            "unknown policy `{other}` (heuristic-svo, heuristic-dso, always, never; agent blobs \
                 plug in through runner::DecisionPolicy)"
        )))
        }
    };
    cfg.init = match init {
        "gt" => InitMode::GroundTruth,
        "own" => InitMode::TwoView,
        other => {
            return Err(Error::InvalidArgument(format!(
                "unknown init `{other}` (gt, own)"
            )))
        }
    };
    for kv in set {
        let (k, v) = kv.split_once('=').ok_or_else(|| {
            Error::InvalidArgument(format!("--set expects NAME=VALUE, got `{kv}`"))
        })?;
        let x: f64 = v
            .parse()
            .map_err(|_| Error::InvalidArgument(format!("--set {k}: `{v}` is not a number")))?;
        cfg.set(k, x).map_err(|_| {
            Error::InvalidArgument(format!("--set {k}={v}: unknown name or bad value"))
        })?;
    }
    Ok((cfg, p))
}

/// Run `rlvo run`.
pub fn run(args: &RunArgs) -> Result<()> {
    let mut agent = crate::agent_policy::from_policy_arg(&args.policy)?;
    let builtin = if agent.is_some() {
        "heuristic-svo"
    } else {
        &args.policy
    };
    let (cfg, mut builtin) = config_and_policy(builtin, &args.init, &args.set)?;
    let policy: &mut dyn DecisionPolicy = match agent.as_mut() {
        Some(a) => a,
        None => &mut builtin,
    };
    let seq = Sequence::open(&args.dataset, args.format)?;
    println!(
        "run: {} ({:?}, {} frames, {}x{}), policy {}",
        seq.name(),
        seq.format(),
        seq.len(),
        seq.camera().width,
        seq.camera().height,
        policy.name()
    );
    let out = run_vo(&seq, cfg, policy, args.max_frames, true)?;
    out.trajectory.write_tum(&args.out)?;
    let stats = args.out.with_extension("stats.csv");
    std::fs::write(&stats, out.stats_csv()).map_err(|e| Error::io(&stats, e))?;
    println!(
        "frames {}, tracked {}, resets {}, keyframes {}, median {:.2} ms/frame -> {}, {}",
        out.rows.len(),
        out.trajectory.len(),
        out.resets,
        out.keyframes,
        out.median_ms(),
        args.out.display(),
        stats.display()
    );
    if seq.has_ground_truth() && out.trajectory.len() >= 3 {
        let report = evaluate(
            &seq.ground_truth_trajectory(),
            &out.trajectory,
            &EvalConfig::default(),
        )?;
        println!("{}", report.table());
    }
    Ok(())
}
