//! `rlvo plot`: top-down PNG of an estimate against ground truth.

use std::path::PathBuf;

use clap::Args;

use super::eval::{about, load_estimate, load_ground_truth, pair};
use crate::error::Result;
use crate::eval::{Alignment, DEFAULT_MAX_DIFF};
use crate::plot::plot_pair;
use crate::trajectory::TrajectoryFormat;

/// Arguments of `rlvo plot`.
#[derive(Args, Debug, Clone)]
pub struct PlotArgs {
    /// Ground truth: a trajectory file or a dataset directory.
    #[arg(long)]
    pub gt: PathBuf,
    /// Estimated trajectory file.
    #[arg(long)]
    pub est: PathBuf,
    /// Output PNG.
    #[arg(long, default_value = "plot.png")]
    pub out: PathBuf,
    /// File format (as for `rlvo eval`): tum, kitti or euroc.
    #[arg(long, default_value = "tum")]
    pub format: TrajectoryFormat,
    /// times.txt for a KITTI ground-truth file.
    #[arg(long)]
    pub gt_times: Option<PathBuf>,
    /// times.txt for a KITTI estimate file.
    #[arg(long)]
    pub est_times: Option<PathBuf>,
    /// Alignment of the estimate: sim3, se3 or none.
    #[arg(long, default_value = "sim3")]
    pub align: Alignment,
    /// Maximum timestamp difference for association (s).
    #[arg(long, default_value_t = DEFAULT_MAX_DIFF)]
    pub max_diff: f64,
}

/// Load both trajectories, align, draw, write.
pub fn run(args: &PlotArgs) -> Result<()> {
    let gt = load_ground_truth(&args.gt, args.format, args.gt_times.as_deref())?;
    let est = load_estimate(&args.est, args.format, args.est_times.as_deref())?;
    let title = args
        .est
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    plot_pair(&gt, &est, args.max_diff, args.align, &args.out, &title)
        .map_err(|e| about(e, || pair(&args.gt, &args.est)))?;
    println!("wrote {}", args.out.display());
    Ok(())
}
