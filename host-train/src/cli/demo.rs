//! `rlvo demo`: the default job, with nothing to download.
//!
//! Renders a short built-in synthetic sequence ([`crate::scene`]: a textured
//! room flown along a smooth path, EuRoC-sized frames), runs the VO with its
//! SVO heuristic and ground-truth initialisation, prints ATE, completion,
//! keyframes and ms/frame, and writes the trajectory, stats and a plot.

use std::path::PathBuf;

use clap::Args;

use crate::error::{Error, Result};
use crate::eval::{evaluate, EvalConfig};
use crate::plot::plot_pair;
use crate::runner::{run_vo, BuiltinPolicy, FrameSource};
use crate::scene::RoomSequence;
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
    /// Decision policy: heuristic-svo, heuristic-dso, always, never.
    #[arg(long, default_value = "heuristic-svo")]
    pub policy: String,
    /// Override configuration values, e.g. `--set min_tracked=50`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
}

/// Run the demo.
pub fn run(args: &DemoArgs) -> Result<()> {
    let seq = RoomSequence {
        frames: args.frames.max(10),
        ..RoomSequence::default()
    };
    let (cfg, mut policy): (_, BuiltinPolicy) =
        super::run::config_and_policy(&args.policy, "gt", &args.set)?;
    println!(
        "demo: built-in synthetic room, {} frames of {}x{} at {} Hz, policy {}",
        seq.frames, seq.camera.width, seq.camera.height, seq.rate, args.policy
    );
    let out = run_vo(&seq, cfg, &mut policy, None, true)?;
    let gt = Trajectory::new(
        (0..seq.len()).map(|i| i as f64 / seq.rate).collect(),
        (0..seq.len()).map(|i| seq.pose(i)).collect(),
    )?;
    std::fs::create_dir_all(&args.out_dir).map_err(|e| Error::io(&args.out_dir, e))?;
    let est_path = args.out_dir.join("estimate.tum");
    out.trajectory.write_tum(&est_path)?;
    gt.write_tum(args.out_dir.join("ground_truth.tum"))?;
    let stats = args.out_dir.join("stats.csv");
    std::fs::write(&stats, out.stats_csv()).map_err(|e| Error::io(&stats, e))?;
    if out.trajectory.len() < 3 {
        println!(
            "the VO tracked only {} frames: nothing to evaluate",
            out.trajectory.len()
        );
        return Ok(());
    }
    let cfg = EvalConfig::default();
    let report = evaluate(&gt, &out.trajectory, &cfg)?;
    println!(
        "ATE (Sim3) {:.4} m over {:.2} m | completed: {} (tracked {}/{} frames, {} resets) | keyframes {} | {:.2} ms/frame median",
        report.ate.rmse,
        report.path_length,
        if out.completed() { "yes" } else { "no" },
        out.trajectory.len(),
        seq.len(),
        out.resets,
        out.keyframes,
        out.median_ms()
    );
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
        "wrote {}, {}, {}, {}",
        est_path.display(),
        stats.display(),
        json.display(),
        png.display()
    );
    Ok(())
}
