//! Trajectory evaluation with evo's definitions (`evo_ape`, `evo_rpe`) and
//! KITTI-style drift.
//!
//! - Association ([`associate`]): evo's `nearest_time` sync. Starting from
//!   the trajectory with fewer poses, each of its stamps takes the closest
//!   stamp of the other within `max_diff` (default 10 ms; on a tie the
//!   earlier one), stamps with no such partner are dropped.
//! - Alignment ([`Alignment`]): Umeyama on the associated positions
//!   (`vo_core::umeyama`, the one implementation the RL reward uses too),
//!   applied to the estimate as evo's `--align` / `--align --correct_scale`.
//! - ATE: `|t_est - t_ref|` per pose (m); rotation ATE: the angle of
//!   `R_est^-1 R_ref` (degrees). Statistics as numpy (`std` is the
//!   population one, `median` averages the middle pair).
//! - RPE over frame deltas (evo_rpe, consecutive pairs `(0, d), (d, 2d), ...`):
//!   `E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`, translation `|t_E|` (m) and angle of
//!   `R_E` (degrees).
//! - Drift over path-length segments (KITTI devkit `evaluate_odometry`):
//!   from every `step`-th frame, for each length `L`, the first frame whose
//!   ground-truth path distance exceeds `L`; translation error `|t_E| / L`
//!   (reported in %) and rotation error `angle(R_E) / L` (reported in
//!   degrees per 100 m), averaged over all segments.
//! - Completion: associated poses / ground-truth poses.

use serde::Serialize;
use vo_core::{Se3, Sim3};

use crate::error::{Error, Result};
use crate::trajectory::Trajectory;

/// Default maximum stamp difference for association (s), as evo.
pub const DEFAULT_MAX_DIFF: f64 = 0.01;

/// KITTI odometry segment lengths (m).
pub const KITTI_LENGTHS: [f64; 8] = [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0];

/// KITTI devkit step between segment start frames.
pub const KITTI_STEP: usize = 10;

/// How the estimate is aligned to the ground truth before the errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Alignment {
    /// No alignment (both trajectories in the same frame already).
    None,
    /// Rigid Umeyama alignment (evo `--align`).
    Se3,
    /// Similarity Umeyama alignment (evo `--align --correct_scale`); the
    /// default, since monocular scale is unobservable.
    #[default]
    Sim3,
}

impl std::str::FromStr for Alignment {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "none" => Ok(Self::None),
            "se3" => Ok(Self::Se3),
            "sim3" => Ok(Self::Sim3),
            other => Err(Error::InvalidArgument(format!(
                "unknown alignment `{other}` (none, se3, sim3)"
            ))),
        }
    }
}

/// Which segment lengths the drift uses.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum DriftLengths {
    /// The KITTI lengths shorter than the ground-truth path; when none is,
    /// eight lengths `u, 2u, ..., 8u` with `u` about a tenth of the path
    /// rounded down to 1, 2 or 5 times a power of ten.
    #[default]
    Auto,
    /// These lengths (m).
    Fixed(Vec<f64>),
}

/// Evaluation settings.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalConfig {
    /// Maximum stamp difference for association (s).
    pub max_diff: f64,
    /// Alignment of the estimate.
    pub alignment: Alignment,
    /// RPE frame delta (evo `--delta`, unit frames).
    pub rpe_delta: usize,
    /// Drift segment lengths.
    pub drift_lengths: DriftLengths,
    /// Frames between drift segment starts.
    pub drift_step: usize,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            max_diff: DEFAULT_MAX_DIFF,
            alignment: Alignment::Sim3,
            rpe_delta: 1,
            drift_lengths: DriftLengths::Auto,
            drift_step: KITTI_STEP,
        }
    }
}

/// Summary statistics of an error series (numpy semantics).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Root mean square.
    pub rmse: f64,
    /// Mean.
    pub mean: f64,
    /// Median (mean of the middle pair for even counts).
    pub median: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
    /// Sum of squares.
    pub sse: f64,
    /// Number of values.
    pub count: usize,
}

impl Stats {
    /// Statistics of `errors`; `None` when empty.
    pub fn of(errors: &[f64]) -> Option<Self> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len() as f64;
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / n;
        let var = errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n;
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let m = sorted.len() / 2;
        let median = if sorted.len() % 2 == 1 {
            sorted[m]
        } else {
            0.5 * (sorted[m - 1] + sorted[m])
        };
        Some(Self {
            rmse: (sse / n).sqrt(),
            mean,
            median,
            std: var.sqrt(),
            min: sorted[0],
            max: sorted[sorted.len() - 1],
            sse,
            count: errors.len(),
        })
    }
}

/// Index pairs `(reference, estimate)` of associated poses, in reference order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Association {
    /// Indices into the reference (ground truth).
    pub reference: Vec<usize>,
    /// Indices into the estimate.
    pub estimate: Vec<usize>,
}

impl Association {
    /// Number of associated pairs.
    pub fn len(&self) -> usize {
        self.reference.len()
    }

    /// True when nothing was associated.
    pub fn is_empty(&self) -> bool {
        self.reference.is_empty()
    }
}

/// evo's `matching_time_indices` for sorted `stamps_2`: for each of
/// `stamps_1` the closest of `stamps_2` within `max_diff`.
fn matching_time_indices(
    stamps_1: &[f64],
    stamps_2: &[f64],
    max_diff: f64,
) -> (Vec<usize>, Vec<usize>) {
    let (mut m1, mut m2) = (Vec::new(), Vec::new());
    let (Some(&first), Some(&last)) = (stamps_2.first(), stamps_2.last()) else {
        return (m1, m2);
    };
    if stamps_2.windows(2).any(|w| {
        !matches!(
            w[1].partial_cmp(&w[0]),
            Some(std::cmp::Ordering::Greater | std::cmp::Ordering::Equal)
        )
    }) {
        // evo falls back to a linear search (first minimum) when unsorted
        for (i1, &s1) in stamps_1.iter().enumerate() {
            let best = stamps_2.iter().map(|s2| (s2 - s1).abs()).enumerate().fold(
                None,
                |acc: Option<(usize, f64)>, (i, d)| match acc {
                    Some((_, bd)) if d >= bd || d.is_nan() => acc,
                    _ => Some((i, d)),
                },
            );
            if let Some((i2, d)) = best {
                if d <= max_diff {
                    m1.push(i1);
                    m2.push(i2);
                }
            }
        }
        return (m1, m2);
    }
    for (i1, &s1) in stamps_1.iter().enumerate() {
        if s1 < first - max_diff || s1 > last + max_diff {
            continue;
        }
        // numpy searchsorted(side="right"): first index with stamps_2[i] > s1
        let i2 = stamps_2
            .partition_point(|&s| s <= s1)
            .min(stamps_2.len() - 1);
        let diff_ub = stamps_2[i2] - s1;
        let diff_lb = if i2 > 0 {
            s1 - stamps_2[i2 - 1]
        } else {
            f64::INFINITY
        };
        let best = if diff_ub <= max_diff && diff_ub < diff_lb {
            i2
        } else if diff_lb <= max_diff && diff_lb <= diff_ub {
            i2 - 1
        } else {
            continue;
        };
        m1.push(i1);
        m2.push(best);
    }
    (m1, m2)
}

/// Associate `estimate` with `reference` by timestamp, exactly as evo's
/// `associate_trajectories` (nearest time, no offset).
pub fn associate(reference: &Trajectory, estimate: &Trajectory, max_diff: f64) -> Association {
    if estimate.len() > reference.len() {
        let (r, e) = matching_time_indices(&reference.stamps, &estimate.stamps, max_diff);
        Association {
            reference: r,
            estimate: e,
        }
    } else {
        let (e, r) = matching_time_indices(&estimate.stamps, &reference.stamps, max_diff);
        Association {
            reference: r,
            estimate: e,
        }
    }
}

/// The Umeyama alignment mapping the estimate's positions onto the
/// reference's (identity for [`Alignment::None`]).
pub fn alignment_transform(
    reference: &[Se3],
    estimate: &[Se3],
    alignment: Alignment,
) -> Result<Sim3> {
    if alignment == Alignment::None {
        return Ok(Sim3::identity());
    }
    let dst: Vec<_> = reference.iter().map(|p| p.translation).collect();
    let src: Vec<_> = estimate.iter().map(|p| p.translation).collect();
    Ok(vo_core::umeyama(&src, &dst, alignment == Alignment::Sim3)?)
}

/// The alignment as reported.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AlignmentReport {
    /// Which alignment.
    pub kind: Alignment,
    /// Scale (1 unless Sim3).
    pub scale: f64,
    /// Rotation quaternion `[x, y, z, w]`.
    pub rotation_xyzw: [f64; 4],
    /// Translation (m).
    pub translation: [f64; 3],
}

/// Drift over path-length segments.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Drift {
    /// Segment lengths used (m).
    pub lengths: Vec<f64>,
    /// Frames between segment starts.
    pub step: usize,
    /// Number of segments evaluated.
    pub segments: usize,
    /// Mean translation error over segment length (%).
    pub translation_percent: f64,
    /// Mean rotation error over segment length (degrees per 100 m).
    pub rotation_deg_per_100m: f64,
    /// Per length: `(length, segments, translation %, rotation deg/100 m)`.
    pub per_length: Vec<(f64, usize, f64, f64)>,
}

/// The full result of one evaluation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalReport {
    /// Ground-truth poses.
    pub ground_truth_poses: usize,
    /// Estimated poses.
    pub estimated_poses: usize,
    /// Associated pairs.
    pub associated: usize,
    /// `associated / ground_truth_poses`.
    pub completion: f64,
    /// Maximum stamp difference used (s).
    pub max_diff: f64,
    /// Ground-truth path length over the associated poses (m).
    pub path_length: f64,
    /// The alignment applied to the estimate.
    pub alignment: AlignmentReport,
    /// Translation ATE (m).
    pub ate: Stats,
    /// Rotation ATE (degrees).
    pub ate_rotation_deg: Stats,
    /// RPE frame delta.
    pub rpe_delta: usize,
    /// Translation RPE over `rpe_delta` frames (m); `None` with too few poses.
    pub rpe_translation: Option<Stats>,
    /// Rotation RPE over `rpe_delta` frames (degrees).
    pub rpe_rotation_deg: Option<Stats>,
    /// Drift over path-length segments; `None` when no segment fits.
    pub drift: Option<Drift>,
}

/// Associated and aligned pose pairs, ready for the metrics.
#[derive(Clone, Debug)]
pub struct AlignedPair {
    /// Stamps of the associated reference poses.
    pub stamps: Vec<f64>,
    /// Reference poses.
    pub reference: Vec<Se3>,
    /// Estimated poses after alignment.
    pub estimate: Vec<Se3>,
    /// The alignment applied.
    pub transform: Sim3,
}

/// Positions whose RMS distance from their centroid is at most this times
/// `max(1, |centroid|)` do not determine an alignment: all the same point up
/// to rounding, where Umeyama would return an arbitrary rotation and a scale
/// of rounding noise.
pub const MIN_ALIGNMENT_SPREAD: f64 = 1e-9;

/// [`Error::DegenerateAlignment`] when the positions of `poses` (`what`:
/// which trajectory) are all one point ([`MIN_ALIGNMENT_SPREAD`]).
pub fn check_alignment_spread(poses: &[Se3], what: &str) -> Result<()> {
    let n = poses.len().max(1) as f64;
    let centroid = poses
        .iter()
        .fold(vo_core::Vec3::zeros(), |a, p| a + p.translation)
        / n;
    let rms = (poses
        .iter()
        .map(|p| (p.translation - centroid).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt();
    if rms > MIN_ALIGNMENT_SPREAD * centroid.norm().max(1.0) {
        return Ok(());
    }
    Err(Error::DegenerateAlignment(format!(
        "the {} associated {what} positions are all the same point (spread {rms:.3e} m): \
         no rotation or scale can be fitted; use --align none to compare without alignment",
        poses.len()
    )))
}

/// Associate and align (the first two steps of [`evaluate`]; also used by
/// the plot). An alignment from positions that are all one point is an
/// [`Error::DegenerateAlignment`], never a scale and ATE that look valid.
pub fn associate_and_align(
    gt: &Trajectory,
    est: &Trajectory,
    max_diff: f64,
    alignment: Alignment,
) -> Result<AlignedPair> {
    if !(max_diff.is_finite() && max_diff >= 0.0) {
        return Err(Error::InvalidArgument(format!("max_diff {max_diff}")));
    }
    let assoc = associate(gt, est, max_diff);
    let needed = if alignment == Alignment::None { 1 } else { 3 };
    if assoc.len() < needed {
        return Err(Error::TooFewAssociations {
            found: assoc.len(),
            needed,
        });
    }
    let reference: Vec<Se3> = assoc.reference.iter().map(|&i| gt.poses[i]).collect();
    let raw: Vec<Se3> = assoc.estimate.iter().map(|&i| est.poses[i]).collect();
    if alignment != Alignment::None {
        check_alignment_spread(&raw, "estimated")?;
        check_alignment_spread(&reference, "ground-truth")?;
    }
    let transform = alignment_transform(&reference, &raw, alignment)?;
    let estimate = raw.iter().map(|p| transform.transform_pose(p)).collect();
    let stamps = assoc.reference.iter().map(|&i| gt.stamps[i]).collect();
    Ok(AlignedPair {
        stamps,
        reference,
        estimate,
        transform,
    })
}

/// Relative error pose `(Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`.
fn relative_error(q_i: &Se3, q_j: &Se3, p_i: &Se3, p_j: &Se3) -> Se3 {
    let q_rel = q_i.inverse() * *q_j;
    let p_rel = p_i.inverse() * *p_j;
    q_rel.inverse() * p_rel
}

/// Evaluate `est` against the ground truth `gt`.
pub fn evaluate(gt: &Trajectory, est: &Trajectory, config: &EvalConfig) -> Result<EvalReport> {
    if config.rpe_delta == 0 || config.drift_step == 0 {
        return Err(Error::InvalidArgument(
            "rpe delta and drift step must be >= 1".into(),
        ));
    }
    let pair = associate_and_align(gt, est, config.max_diff, config.alignment)?;
    let (q, p) = (&pair.reference, &pair.estimate);
    let ate: Vec<f64> = q
        .iter()
        .zip(p)
        .map(|(q, p)| (p.translation - q.translation).norm())
        .collect();
    let ate_rot: Vec<f64> = q
        .iter()
        .zip(p)
        .map(|(q, p)| (p.rotation.inverse() * q.rotation).angle().to_degrees())
        .collect();
    let (mut rpe_t, mut rpe_r) = (Vec::new(), Vec::new());
    let d = config.rpe_delta;
    let mut i = 0;
    while i + d < q.len() {
        let e = relative_error(&q[i], &q[i + d], &p[i], &p[i + d]);
        rpe_t.push(e.translation.norm());
        rpe_r.push(e.rotation.angle().to_degrees());
        i += d;
    }
    let gt_assoc = Trajectory {
        stamps: pair.stamps.clone(),
        poses: q.clone(),
    };
    let path_length = gt_assoc.path_length();
    let lengths = match &config.drift_lengths {
        DriftLengths::Fixed(v) => v.clone(),
        DriftLengths::Auto => auto_lengths(path_length),
    };
    if lengths.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
        return Err(Error::InvalidArgument(
            "drift lengths must be positive".into(),
        ));
    }
    let drift = kitti_drift(q, p, &lengths, config.drift_step);
    let t = &pair.transform;
    let tr = t.translation;
    // the estimate of a valid association is non-empty (checked above)
    let stats = |v: &[f64]| {
        Stats::of(v).ok_or(Error::TooFewAssociations {
            found: 0,
            needed: 1,
        })
    };
    Ok(EvalReport {
        ground_truth_poses: gt.len(),
        estimated_poses: est.len(),
        associated: q.len(),
        completion: if gt.is_empty() {
            0.0
        } else {
            q.len() as f64 / gt.len() as f64
        },
        max_diff: config.max_diff,
        path_length,
        alignment: AlignmentReport {
            kind: config.alignment,
            scale: t.scale,
            rotation_xyzw: t.rotation.quaternion_xyzw(),
            translation: [tr.x, tr.y, tr.z],
        },
        ate: stats(&ate)?,
        ate_rotation_deg: stats(&ate_rot)?,
        rpe_delta: d,
        rpe_translation: Stats::of(&rpe_t),
        rpe_rotation_deg: Stats::of(&rpe_r),
        drift,
    })
}

/// Sim3-aligned ATE RMSE (m) of `estimate` against `ground_truth` with the
/// default evaluation; `None` below 3 poses or when it cannot be evaluated
/// (the score of a run, where no ATE is not an error). One definition for
/// every "ATE up to the first failure" figure.
pub fn ate_rmse(ground_truth: &Trajectory, estimate: &Trajectory) -> Option<f64> {
    if estimate.len() < 3 {
        return None;
    }
    evaluate(ground_truth, estimate, &EvalConfig::default())
        .ok()
        .map(|r| r.ate.rmse)
}

/// The [`DriftLengths::Auto`] choice for a path of `path_length` metres.
pub fn auto_lengths(path_length: f64) -> Vec<f64> {
    let fits: Vec<f64> = KITTI_LENGTHS
        .iter()
        .copied()
        .filter(|&l| l < path_length)
        .collect();
    if !fits.is_empty() {
        return fits;
    }
    let tenth = path_length / 10.0;
    if !(tenth.is_finite() && tenth > 0.0) {
        return Vec::new();
    }
    let p10 = 10f64.powf(tenth.log10().floor());
    let unit = [5.0, 2.0, 1.0]
        .iter()
        .map(|m| m * p10)
        .find(|&u| u <= tenth)
        .unwrap_or(p10);
    (1..=8).map(|k| unit * k as f64).collect()
}

/// KITTI devkit drift over the aligned pairs.
fn kitti_drift(gt: &[Se3], est: &[Se3], lengths: &[f64], step: usize) -> Option<Drift> {
    let mut dist = Vec::with_capacity(gt.len());
    let mut acc = 0.0;
    for (i, g) in gt.iter().enumerate() {
        if i > 0 {
            acc += (g.translation - gt[i - 1].translation).norm();
        }
        dist.push(acc);
    }
    let mut per_length: Vec<(f64, usize, f64, f64)> =
        lengths.iter().map(|&l| (l, 0, 0.0, 0.0)).collect();
    let (mut n, mut t_sum, mut r_sum) = (0usize, 0.0, 0.0);
    for first in (0..gt.len()).step_by(step) {
        for entry in per_length.iter_mut() {
            let len = entry.0;
            // first frame whose distance exceeds the start's by `len`
            // (distances never decrease, so a binary search finds it)
            let last = dist.partition_point(|&d| d <= dist[first] + len);
            if last >= gt.len() {
                continue;
            }
            // devkit: error = (P_rel)^-1 Q_rel; same norms as evo's E up to inversion
            let e = relative_error(&gt[first], &gt[last], &est[first], &est[last]);
            let t_err = e.translation.norm() / len;
            let r_err = e.rotation.angle() / len;
            entry.1 += 1;
            entry.2 += t_err;
            entry.3 += r_err;
            n += 1;
            t_sum += t_err;
            r_sum += r_err;
        }
    }
    if n == 0 {
        return None;
    }
    let to_report =
        |t: f64, r: f64, k: usize| (100.0 * t / k as f64, (r / k as f64).to_degrees() * 100.0);
    let (translation_percent, rotation_deg_per_100m) = to_report(t_sum, r_sum, n);
    Some(Drift {
        lengths: lengths.to_vec(),
        step,
        segments: n,
        translation_percent,
        rotation_deg_per_100m,
        per_length: per_length
            .into_iter()
            .filter(|e| e.1 > 0)
            .map(|(l, k, t, r)| {
                let (t, r) = to_report(t, r, k);
                (l, k, t, r)
            })
            .collect(),
    })
}

impl EvalReport {
    /// The report as pretty JSON.
    pub fn to_json(&self) -> String {
        // a struct of numbers and strings always serialises
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// A plain-text table of the report.
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let a = &self.alignment;
        let _ = writeln!(
            s,
            "poses: ground truth {}, estimate {}, associated {} (completion {:.1} %, max diff {} s)",
            self.ground_truth_poses,
            self.estimated_poses,
            self.associated,
            100.0 * self.completion,
            self.max_diff
        );
        let _ = writeln!(
            s,
            "alignment: {:?} (scale {:.6}), ground-truth path {:.3} m",
            a.kind, a.scale, self.path_length
        );
        let _ = writeln!(
            s,
            "{:<24} {:>10} {:>10} {:>10} {:>10} {:>10} {:>6}",
            "metric", "rmse", "mean", "median", "std", "max", "n"
        );
        let mut row = |name: &str, st: Option<&Stats>| {
            if let Some(st) = st {
                let _ = writeln!(
                    s,
                    "{:<24} {:>10.5} {:>10.5} {:>10.5} {:>10.5} {:>10.5} {:>6}",
                    name, st.rmse, st.mean, st.median, st.std, st.max, st.count
                );
            } else {
                let _ = writeln!(s, "{name:<24} {:>10}", "-");
            }
        };
        row("ATE trans (m)", Some(&self.ate));
        row("ATE rot (deg)", Some(&self.ate_rotation_deg));
        row(
            &format!("RPE trans d={} (m)", self.rpe_delta),
            self.rpe_translation.as_ref(),
        );
        row(
            &format!("RPE rot d={} (deg)", self.rpe_delta),
            self.rpe_rotation_deg.as_ref(),
        );
        match &self.drift {
            Some(d) => {
                let lengths: Vec<String> = d.lengths.iter().map(|l| format!("{l}")).collect();
                let _ = writeln!(
                    s,
                    "drift over {} segments of [{}] m: translation {:.3} %, rotation {:.4} deg/100 m",
                    d.segments,
                    lengths.join(", "),
                    d.translation_percent,
                    d.rotation_deg_per_100m
                );
            }
            None => {
                let _ = writeln!(s, "drift: no segment fits the trajectory");
            }
        }
        s
    }
}

#[cfg(test)]
mod tests;
