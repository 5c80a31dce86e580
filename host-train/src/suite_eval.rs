//! The VO over many sequences at once, and the table of its results: the
//! scoreboard shared by `rlvo run --suite` and `rlvo grid-search`.
//!
//! Each sequence runs through [`run_vo`] (sequences in parallel on a rayon
//! pool) and is scored with [`crate::eval::evaluate`] (ATE after a Sim3
//! alignment over the tracked frames).

use rayon::prelude::*;
use serde::Serialize;
use vo_core::Config;

use crate::error::{Error, Result};
use crate::eval::{ate_rmse, evaluate, EvalConfig, Stats};
use crate::runner::{
    causes_line, merge_causes, run_vo, CauseCount, DecisionPolicy, FrameSource, RunOutput,
};
use crate::trajectory::Trajectory;

/// One sequence to run: frames and the ground truth to score against.
#[derive(Clone, Debug)]
pub struct Item<S> {
    /// Name in tables and file names.
    pub name: String,
    /// The frames.
    pub source: S,
    /// Ground truth (at least the frames' timestamps).
    pub ground_truth: Trajectory,
}

/// The outcome of the VO on one sequence.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SequenceResult {
    /// Sequence name.
    pub sequence: String,
    /// Frames processed.
    pub frames: usize,
    /// Frames that ended in `Tracking`.
    pub tracked: usize,
    /// Resets (frames reported `Lost`).
    pub resets: usize,
    /// Tracking failures, recovered or not.
    pub failures: usize,
    /// Failures recovered by relocalisation in the same map.
    pub recovered: usize,
    /// Failures and resets per cause.
    pub causes: Vec<CauseCount>,
    /// Keyframes inserted.
    pub keyframes: usize,
    /// No reset and at least one tracked frame ([`RunOutput::completed`]).
    pub completed: bool,
    /// ATE RMSE after Sim3 alignment (m); `None` below 3 tracked frames.
    pub ate_m: Option<f64>,
    /// Frames before the first tracking failure (all frames without one).
    pub frames_to_failure: usize,
    /// ATE RMSE (m, Sim3) over the tracked frames before the first failure,
    /// as the reference's evaluation counts a failed run; `None` below 3.
    pub ate_to_failure_m: Option<f64>,
    /// Ground-truth path length over the tracked frames (m).
    pub path_m: Option<f64>,
    /// Median VO time per frame (ms).
    pub ms_per_frame: f64,
}

impl SequenceResult {
    /// Score a run against its ground truth.
    pub fn of(name: &str, ground_truth: &Trajectory, out: &RunOutput) -> Self {
        // fewer than 3 associated poses cannot be aligned: no ATE, not an error
        let report = (out.trajectory.len() >= 3)
            .then(|| evaluate(ground_truth, &out.trajectory, &EvalConfig::default()).ok())
            .flatten();
        let ate_to_failure_m = match out.first_failure() {
            None => report.as_ref().map(|r| r.ate.rmse),
            Some(_) => out
                .trajectory_before_failure()
                .ok()
                .and_then(|b| ate_rmse(ground_truth, &b)),
        };
        Self {
            sequence: name.to_string(),
            frames: out.rows.len(),
            tracked: out.trajectory.len(),
            resets: out.resets,
            failures: out.failures,
            recovered: out.recovered,
            causes: out.causes(),
            keyframes: out.keyframes,
            completed: out.completed(),
            ate_m: report.as_ref().map(|r| r.ate.rmse),
            frames_to_failure: out.first_failure().map_or(out.rows.len(), |f| f.0),
            ate_to_failure_m,
            path_m: report.as_ref().map(|r| r.path_length),
            ms_per_frame: out.median_ms(),
        }
    }
}

/// Totals over a set of sequences.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Sequences run.
    pub sequences: usize,
    /// Sequences completed without a reset.
    pub completed: usize,
    /// Sequences with an ATE.
    pub evaluated: usize,
    /// Median of the per-sequence ATEs (m), over the evaluated sequences.
    pub median_ate_m: Option<f64>,
    /// Frames processed, in all.
    pub frames: usize,
    /// Tracked frames, in all.
    pub tracked: usize,
    /// Resets, in all.
    pub resets: usize,
    /// Tracking failures, in all.
    pub failures: usize,
    /// Failures recovered by relocalisation, in all.
    pub recovered: usize,
    /// Failures and resets per cause, in all.
    pub causes: Vec<CauseCount>,
    /// Median over the sequences of the ATE before the first failure (m).
    pub median_ate_to_failure_m: Option<f64>,
    /// Keyframes, in all.
    pub keyframes: usize,
    /// Median of the per-sequence median ms/frame.
    pub median_ms_per_frame: Option<f64>,
}

impl Summary {
    /// Summarise `results`.
    pub fn of(results: &[SequenceResult]) -> Self {
        let ates: Vec<f64> = results.iter().filter_map(|r| r.ate_m).collect();
        let ms: Vec<f64> = results.iter().map(|r| r.ms_per_frame).collect();
        Self {
            sequences: results.len(),
            completed: results.iter().filter(|r| r.completed).count(),
            evaluated: ates.len(),
            median_ate_m: Stats::of(&ates).map(|s| s.median),
            frames: results.iter().map(|r| r.frames).sum(),
            tracked: results.iter().map(|r| r.tracked).sum(),
            resets: results.iter().map(|r| r.resets).sum(),
            failures: results.iter().map(|r| r.failures).sum(),
            recovered: results.iter().map(|r| r.recovered).sum(),
            causes: merge_causes(results.iter().map(|r| r.causes.as_slice())),
            median_ate_to_failure_m: Stats::of(
                &results
                    .iter()
                    .filter_map(|r| r.ate_to_failure_m)
                    .collect::<Vec<_>>(),
            )
            .map(|s| s.median),
            keyframes: results.iter().map(|r| r.keyframes).sum(),
            median_ms_per_frame: Stats::of(&ms).map(|s| s.median),
        }
    }

    /// One line for logs and under tables.
    pub fn line(&self) -> String {
        format!(
            "completed {}/{}, median ATE {} ({} evaluated), median ATE to 1st failure {}, tracked {}/{} frames, {} failures ({} recovered, {} resets), {} keyframes, {} ms/frame\ncauses (failures/resets): {}",
            self.completed,
            self.sequences,
            opt_m(self.median_ate_m),
            self.evaluated,
            opt_m(self.median_ate_to_failure_m),
            self.tracked,
            self.frames,
            self.failures,
            self.recovered,
            self.resets,
            self.keyframes,
            self.median_ms_per_frame
                .map_or("-".into(), |v| format!("{v:.2}")),
            causes_line(&self.causes)
        )
    }
}

fn opt_m(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.4} m"))
}

/// The per-sequence results as a markdown table.
pub fn markdown_table(results: &[SequenceResult]) -> String {
    let mut s = String::from(
        "| sequence | completed | tracked | failures | recovered | resets | keyframes | ATE Sim3 (m) | frames to 1st failure | ATE to 1st failure (m) | ms/frame | causes (failures/resets) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in results {
        s += &format!(
            "| {} | {} | {}/{} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} |\n",
            r.sequence,
            if r.completed { "yes" } else { "no" },
            r.tracked,
            r.frames,
            r.failures,
            r.recovered,
            r.resets,
            r.keyframes,
            r.ate_m.map_or("-".into(), |v| format!("{v:.4}")),
            r.frames_to_failure,
            r.ate_to_failure_m.map_or("-".into(), |v| format!("{v:.4}")),
            r.ms_per_frame,
            causes_line(&r.causes)
        );
    }
    s
}

/// Run the VO with `config` and a copy of `policy` over every item (at
/// most `max_frames` each), sequences in parallel on `jobs` threads (rayon's
/// global pool when `None`). Results are in item order.
pub fn run_all<S, P>(
    items: &[Item<S>],
    config: Config,
    policy: &P,
    max_frames: Option<usize>,
    jobs: Option<usize>,
    progress: bool,
) -> Result<Vec<(SequenceResult, RunOutput)>>
where
    S: FrameSource + Sync,
    P: DecisionPolicy + Clone + Send + Sync,
{
    let bar = if progress {
        indicatif::ProgressBar::new(items.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let work = || {
        items
            .par_iter()
            .map(|it| {
                let mut p = policy.clone();
                // name the sequence when the VO refuses it
                let out =
                    run_vo(&it.source, config, &mut p, max_frames, false).map_err(|e| match e {
                        e @ Error::Geometry(_) => e.about(format!("sequence {}", it.name)),
                        e => e,
                    })?;
                bar.inc(1);
                Ok((SequenceResult::of(&it.name, &it.ground_truth, &out), out))
            })
            .collect::<Result<Vec<_>>>()
    };
    let res = match jobs {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| Error::InvalidArgument(format!("thread pool: {e}")))?
            .install(work),
        None => work(),
    };
    bar.finish_and_clear();
    res
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runner::{BuiltinPolicy, RenderedFrames};
    use crate::synth::{SynthSequence, SynthSpec, WorldFamily};
    use vo_core::Camera;

    fn item(seed: u64, frames: usize) -> Item<RenderedFrames> {
        let spec = SynthSpec::new(WorldFamily::Office, seed)
            .with_frames(frames)
            .with_camera(Camera::pinhole(320, 240, 160.0, 160.0, 160.0, 120.0));
        let seq = SynthSequence::new(spec).unwrap();
        let source = RenderedFrames::new(&seq, None).unwrap();
        Item {
            name: format!("office-{seed}"),
            ground_truth: source.ground_truth().unwrap(),
            source,
        }
    }

    #[test]
    fn results_and_summary_agree_with_the_runs() {
        let items = vec![item(1_000_001, 40), item(1_000_002, 40)];
        let out = run_all(
            &items,
            Config::default(),
            &BuiltinPolicy::Heuristic,
            Some(30),
            Some(2),
            false,
        )
        .unwrap();
        assert_eq!(out.len(), 2);
        for ((r, run), it) in out.iter().zip(&items) {
            assert_eq!(r.sequence, it.name);
            assert_eq!(r.frames, 30);
            assert_eq!(r.tracked, run.trajectory.len());
            assert_eq!(r.completed, run.completed());
            assert_eq!(r.ate_m.is_some(), r.tracked >= 3);
            if let Some(a) = r.ate_m {
                assert!(a.is_finite() && a >= 0.0);
            }
        }
        // the same frames and config give the same poses (deterministic VO)
        let again = run_all(
            &items[..1],
            Config::default(),
            &BuiltinPolicy::Heuristic,
            Some(30),
            Some(1),
            false,
        )
        .unwrap();
        assert_eq!(again[0].1.trajectory.poses, out[0].1.trajectory.poses);
        let results: Vec<SequenceResult> = out.into_iter().map(|(r, _)| r).collect();
        let s = Summary::of(&results);
        assert_eq!(s.sequences, 2);
        assert_eq!(s.frames, 60);
        assert_eq!(s.completed, results.iter().filter(|r| r.completed).count());
        assert_eq!(s.tracked, results[0].tracked + results[1].tracked);
        let table = markdown_table(&results);
        assert_eq!(table.lines().count(), 4);
        assert!(table.contains("| office-1000001 |"), "{table}");
    }

    #[test]
    fn summary_of_nothing_has_no_medians() {
        let s = Summary::of(&[]);
        assert_eq!(
            (s.sequences, s.median_ate_m, s.median_ms_per_frame),
            (0, None, None)
        );
        assert!(s.line().contains("median ATE -"));
    }
}
