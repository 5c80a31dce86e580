//! `rlvo demo`: the default job, with nothing to download.
//!
//! For now: evaluate a trajectory pair and plot it. The ground truth is the
//! KITTI 07 slice in `../shared/data` when present, otherwise a generated
//! drive; the estimate is a deterministic perturbed copy
//! ([`crate::perturb`]). (Later the VO produces the estimate.)

use std::path::{Path, PathBuf};

use clap::Args;
use vo_core::{Se3, So3, Vec3};

use super::eval::write_json;
use crate::error::{Error, Result};
use crate::eval::{evaluate, EvalConfig};
use crate::perturb::{perturbed_copy, Perturbation};
use crate::plot::plot_pair;
use crate::trajectory::Trajectory;

/// Arguments of `rlvo demo`.
#[derive(Args, Debug, Clone)]
pub struct DemoArgs {
    /// Shared data directory (relative to the working directory).
    #[arg(long, default_value = "../shared/data")]
    pub data: PathBuf,
    /// Where the outputs go (estimate, report JSON, plot).
    #[arg(long, default_value = "target/demo")]
    pub out_dir: PathBuf,
    /// Seed of the perturbed estimate.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
}

/// A generated 10 Hz drive of 40 s (a rounded loop of about 400 m) in
/// camera axes: x right, y down, z forward, on the x-z ground plane.
pub fn generated_ground_truth() -> Trajectory {
    let mut t = Trajectory::default();
    let n = 400;
    for i in 0..n {
        let s = i as f64 / n as f64 * std::f64::consts::TAU;
        let pos = Vec3::new(
            60.0 * s.sin(),
            0.5 * (3.0 * s).sin(),
            45.0 * (1.0 - s.cos()) + 8.0 * (2.0 * s).sin(),
        );
        // heading along the path tangent, yaw about the (down) y axis
        let d = Vec3::new(60.0 * s.cos(), 0.0, 45.0 * s.sin() + 16.0 * (2.0 * s).cos());
        let yaw = d.x.atan2(d.z);
        t.stamps.push(i as f64 * 0.1);
        t.poses
            .push(Se3::new(So3::exp(&Vec3::new(0.0, yaw, 0.0)), pos));
    }
    t
}

fn load_kitti07(data: &Path) -> Option<Result<Trajectory>> {
    let poses = data.join("kitti/poses/07.txt");
    let times = data.join("kitti/sequences/07/times.txt");
    (poses.is_file() && times.is_file()).then(|| Trajectory::read_kitti(&poses, Some(&times)))
}

/// Run the demo.
pub fn run(args: &DemoArgs) -> Result<()> {
    let (gt, what) = match load_kitti07(&args.data) {
        Some(gt) => (
            gt?,
            format!(
                "KITTI 07 ground truth ({})",
                args.data.join("kitti").display()
            ),
        ),
        None => {
            println!(
                "{} not found: using a generated trajectory",
                args.data.display()
            );
            (generated_ground_truth(), "generated 400 m loop".to_string())
        }
    };
    let est = perturbed_copy(&gt, &Perturbation::default(), args.seed);
    println!(
        "demo: {what}, {} poses; estimate: perturbed copy (seed {}), {} poses",
        gt.len(),
        args.seed,
        est.len()
    );
    std::fs::create_dir_all(&args.out_dir).map_err(|e| Error::io(&args.out_dir, e))?;
    let est_path = args.out_dir.join("estimate.tum");
    est.write_tum(&est_path)?;
    gt.write_tum(args.out_dir.join("ground_truth.tum"))?;
    let report = evaluate(&gt, &est, &EvalConfig::default())?;
    println!("{}", report.table());
    let json = args.out_dir.join("eval.json");
    write_json(&json, &report)?;
    let png = args.out_dir.join("trajectory.png");
    let cfg = EvalConfig::default();
    plot_pair(
        &gt,
        &est,
        cfg.max_diff,
        cfg.alignment,
        &png,
        "rlvo demo: perturbed estimate vs ground truth",
    )?;
    println!(
        "wrote {}, {}, {}",
        est_path.display(),
        json.display(),
        png.display()
    );
    Ok(())
}
