//! `rlvo eval`: ATE / RPE / drift of an estimate against ground truth.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::dataset::Sequence;
use crate::error::{Error, Result};
use crate::eval::{
    evaluate, Alignment, DriftLengths, EvalConfig, EvalReport, DEFAULT_MAX_DIFF, KITTI_STEP,
};
use crate::trajectory::{Trajectory, TrajectoryFormat};

/// Arguments of `rlvo eval`.
#[derive(Args, Debug, Clone)]
pub struct EvalArgs {
    /// Ground truth: a trajectory file, or a dataset directory (its
    /// ground truth at the image times).
    #[arg(long)]
    pub gt: PathBuf,
    /// Estimated trajectory file.
    #[arg(long)]
    pub est: PathBuf,
    /// File format: tum (both TUM), kitti (both KITTI, stamps from
    /// --gt-times/--est-times or the frame index), euroc (ground truth a
    /// EuRoC state_groundtruth_estimate0/data.csv, estimate TUM).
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
    /// RPE frame delta.
    #[arg(long, default_value_t = 1)]
    pub delta: usize,
    /// Drift segment lengths in metres, comma separated (default: the KITTI
    /// lengths 100..800 that fit, else eight round fractions of the path).
    #[arg(long, value_delimiter = ',')]
    pub drift_lengths: Option<Vec<f64>>,
    /// Frames between drift segment starts.
    #[arg(long, default_value_t = KITTI_STEP)]
    pub drift_step: usize,
    /// Write the report as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Per-frame statistics of the run (`<out>.stats.csv` of `rlvo run`):
    /// also report the ATE before the first tracking failure and the frames
    /// until it.
    #[arg(long)]
    pub stats: Option<PathBuf>,
}

impl EvalArgs {
    /// The evaluator settings these arguments select.
    pub fn config(&self) -> EvalConfig {
        EvalConfig {
            max_diff: self.max_diff,
            alignment: self.align,
            rpe_delta: self.delta,
            drift_lengths: match &self.drift_lengths {
                Some(v) => DriftLengths::Fixed(v.clone()),
                None => DriftLengths::Auto,
            },
            drift_step: self.drift_step,
        }
    }
}

/// Load a ground-truth trajectory: a dataset directory or a file of `format`.
pub fn load_ground_truth(
    path: &Path,
    format: TrajectoryFormat,
    times: Option<&Path>,
) -> Result<Trajectory> {
    if path.is_dir() {
        let seq = Sequence::open(path, None)?;
        let gt = seq.ground_truth_trajectory();
        if gt.is_empty() {
            return Err(Error::Empty {
                path: path.to_path_buf(),
            });
        }
        return Ok(gt);
    }
    load_file(path, format, times)
}

/// Load an estimate: TUM for the `euroc` format (as evo), else `format`.
pub fn load_estimate(
    path: &Path,
    format: TrajectoryFormat,
    times: Option<&Path>,
) -> Result<Trajectory> {
    let format = if format == TrajectoryFormat::Euroc {
        TrajectoryFormat::Tum
    } else {
        format
    };
    load_file(path, format, times)
}

fn load_file(path: &Path, format: TrajectoryFormat, times: Option<&Path>) -> Result<Trajectory> {
    let t = match format {
        TrajectoryFormat::Kitti => Trajectory::read_kitti(path, times)?,
        f => Trajectory::read(path, f)?,
    };
    if t.is_empty() {
        return Err(Error::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(t)
}

/// An association or alignment error named after what it is about
/// (`inputs`, e.g. the two trajectory files); other errors name their file
/// already.
pub(crate) fn about(e: Error, inputs: impl FnOnce() -> String) -> Error {
    match e {
        e @ (Error::DegenerateAlignment(_)
        | Error::Geometry(_)
        | Error::TooFewAssociations { .. }) => e.about(inputs()),
        e => e,
    }
}

/// The two trajectory files of `eval` and `plot`.
pub(crate) fn pair(gt: &Path, est: &Path) -> String {
    format!("{} (--gt) and {} (--est)", gt.display(), est.display())
}

/// Evaluate, print the table, write JSON if asked.
pub fn run(args: &EvalArgs) -> Result<EvalReport> {
    let gt = load_ground_truth(&args.gt, args.format, args.gt_times.as_deref())?;
    let est = load_estimate(&args.est, args.format, args.est_times.as_deref())?;
    let report =
        evaluate(&gt, &est, &args.config()).map_err(|e| about(e, || pair(&args.gt, &args.est)))?;
    println!("{}", report.table());
    if let Some(stats) = &args.stats {
        match first_failure(stats)? {
            None => println!("no tracking failure ({})", stats.display()),
            Some((frame, t)) => {
                let n = est.stamps.partition_point(|&s| s < t);
                let before = Trajectory::new(est.stamps[..n].to_vec(), est.poses[..n].to_vec())?;
                let ate = (before.len() >= 3)
                    .then(|| evaluate(&gt, &before, &args.config()).ok())
                    .flatten()
                    .map_or("-".into(), |r| format!("{:.4} m", r.ate.rmse));
                println!(
                    "first tracking failure at frame {frame}: ATE before it {ate} over {n} poses"
                );
            }
        }
    }
    if let Some(out) = &args.json {
        write_json(out, &report)?;
        println!("wrote {}", out.display());
    }
    Ok(report)
}

/// The first frame of a `rlvo run` statistics file whose `failure` column is
/// set: (frame, timestamp), or `None` when tracking never failed.
pub fn first_failure(path: &Path) -> Result<Option<(usize, f64)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let bad = |line: usize, what: &str| {
        Error::InvalidArgument(format!("{}: line {line}: {what}", path.display()))
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).ok_or_else(|| {
            bad(
                1,
                &format!("no `{name}` column (not a `rlvo run` stats file)"),
            )
        })
    };
    let (fc, tc, xc) = (col("frame")?, col("timestamp")?, col("failure")?);
    for (i, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != header.len() {
            return Err(bad(
                i + 2,
                &format!("{} fields, expected {}", cells.len(), header.len()),
            ));
        }
        if cells[xc].is_empty() {
            continue;
        }
        let frame = cells[fc]
            .parse()
            .map_err(|_| bad(i + 2, "frame is not a count"))?;
        let t: f64 = cells[tc]
            .parse()
            .map_err(|_| bad(i + 2, "timestamp is not a number"))?;
        return Ok(Some((frame, t)));
    }
    Ok(None)
}

/// Write a report as pretty JSON.
pub fn write_json(out: &Path, report: &EvalReport) -> Result<()> {
    let text = serde_json::to_string_pretty(report).map_err(|source| Error::Json {
        path: out.to_path_buf(),
        source,
    })?;
    std::fs::write(out, text + "\n").map_err(|e| Error::io(out, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_failure_reads_the_stats_of_a_run() {
        let dir = std::env::temp_dir().join(format!("rlvo_first_failure_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("run.stats.csv");
        let head = "frame,timestamp,stage,keyframe,grid_cell_px,tracked,inliers,landmarks,lost,promoted,seeds_dropped,ms,failure\n";
        let ok = "3,0.300000,Tracking,0,30,100,90,80,1,0,0,1.000,\n";
        let failed = "4,0.400000,Relocalising,0,30,0,0,0,0,0,0,1.000,left_image\n";
        std::fs::write(&p, format!("{head}{ok}{failed}")).unwrap();
        assert_eq!(first_failure(&p).unwrap(), Some((4, 0.4)));
        std::fs::write(&p, format!("{head}{ok}")).unwrap();
        assert_eq!(first_failure(&p).unwrap(), None);
        // a short line and a file without the column are errors naming the file
        std::fs::write(&p, format!("{head}3,0.3\n")).unwrap();
        let e = first_failure(&p).unwrap_err().to_string();
        assert!(e.contains("run.stats.csv: line 2"), "{e}");
        std::fs::write(&p, "frame,timestamp\n1,0.1\n").unwrap();
        let e = first_failure(&p).unwrap_err().to_string();
        assert!(e.contains("no `failure` column"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
