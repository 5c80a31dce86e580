//! `rlvo demo`: the default job, with nothing to download.
//!
//! Renders a short built-in synthetic sequence with [`crate::synth`] (an
//! office or hall world flown along random motion from a fixed procedural
//! validation seed, never a training one; EuRoC-sized pinhole frames), runs
//! the VO with its SVO heuristic and ground-truth initialisation, prints ATE,
//! completion, keyframes and ms/frame, and writes the trajectory, stats and
//! a plot.

use std::path::PathBuf;

use clap::Args;

use crate::error::{Error, Result};
use crate::eval::{evaluate, EvalConfig};
use crate::plot::plot_pair;
use crate::runner::{run_vo, BuiltinPolicy};
use crate::synth::{SynthSequence, SynthSpec, WorldFamily, TRAIN_SEED_END};
use vo_core::Camera;

/// Seed of the demo's world and motion: procedural validation range
/// `[TRAIN_SEED_END, SUITE_SEED_BASE)`, so the demo never shows a training
/// sequence nor an evaluation-suite one.
pub const DEMO_SEED: u64 = TRAIN_SEED_END + 17;
const _: () = assert!(DEMO_SEED < crate::synth::suites::SUITE_SEED_BASE);

/// The demo camera: EuRoC cam0's size and focal length, ideal pinhole.
pub fn demo_camera() -> Camera {
    Camera::pinhole(752, 480, 458.654, 457.296, 367.215, 248.375)
}

/// The demo world families.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum DemoWorld {
    /// Office room (TUM fr1 / EuRoC Vicon room like).
    Office,
    /// Machine hall (EuRoC MH like).
    Hall,
}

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

/// The demo's sequence.
pub fn demo_sequence(world: DemoWorld, frames: usize) -> Result<SynthSequence> {
    let family = match world {
        DemoWorld::Office => WorldFamily::Office,
        DemoWorld::Hall => WorldFamily::Hall,
    };
    SynthSequence::new(
        SynthSpec::new(family, DEMO_SEED)
            .with_frames(frames)
            .with_camera(demo_camera()),
    )
}

/// Run the demo.
pub fn run(args: &DemoArgs) -> Result<()> {
    let seq = demo_sequence(args.world, args.frames.max(10))?;
    let set = super::run::overrides(args.config.as_deref(), &args.set)?;
    let (cfg, mut policy): (_, BuiltinPolicy) =
        super::run::config_and_policy(&args.policy, "gt", &set)?;
    let gt = seq.ground_truth()?;
    println!(
        "demo: synthetic {:?} world (validation seed {DEMO_SEED}), {} frames of {}x{} at {} Hz, {:.2} m path, policy {}",
        args.world,
        seq.len(),
        seq.camera().width,
        seq.camera().height,
        seq.spec().fps,
        gt.path_length(),
        args.policy
    );
    let out = run_vo(&seq, cfg, &mut policy, None, true)?;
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
