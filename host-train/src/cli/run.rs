//! `rlvo run`: the VO over a dataset, writing a TUM trajectory and per-frame
//! statistics, and evaluating against the ground truth when there is one;
//! or (`--suite`) over every sequence of a synthetic evaluation suite,
//! rendered in memory, with a results table per policy.

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use crate::agent_policy::{with_ablation, PolicyChoice};
use crate::dataset::{Format, Sequence};
use crate::error::{Error, Result};
use crate::eval::{evaluate, EvalConfig};
use crate::run_config::{
    config_and_choice, config_and_choice_on, joined, overrides, policy_label, Override,
};
use crate::runner::{causes_line, run_vo, DecisionPolicy};
use crate::suite_eval::{markdown_table, run_all, Item, SequenceResult, Summary};
use crate::synth::suites::Suite;
use crate::synth::SynthSequence;

/// Arguments of `rlvo run`.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Dataset directory (EuRoC, TUM, KITTI or TartanAir layout).
    #[arg(long, required_unless_present = "suite", conflicts_with = "suite")]
    pub dataset: Option<PathBuf>,
    /// Dataset layout (detected when omitted).
    #[arg(long)]
    pub format: Option<Format>,
    /// A synthetic evaluation suite instead of a dataset: euroc-motion,
    /// tum-motion, kitti-motion (rendered in memory; `--out` is a directory).
    #[arg(long)]
    pub suite: Option<String>,
    /// Shared data root the suites read their trajectories from.
    #[arg(long, default_value = "../shared/data")]
    pub data: PathBuf,
    /// Threads for the sequences of a suite (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Decision policy: heuristic-svo, heuristic-dso, always, never, or the
    /// path of an agent blob (f32 or int8, e.g.
    /// `models/agent_vo_int8.postcard`); with `--suite`, a
    /// comma-separated list compares them.
    #[arg(long, default_value = "heuristic-svo")]
    pub policy: String,
    /// For the agent blobs among the policies: what the agent sees and
    /// decides, as it was trained (`[vo.env.ablation]`): a comma-separated
    /// list of no-keypoints, no-privileged, no-keyframe, no-grid.
    #[arg(long)]
    pub ablation: Option<String>,
    /// TOML file of configuration overrides (`name = value`, top level or
    /// under `[config]`, as `rlvo grid-search` writes); `--set` wins.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Initialisation: gt (ground-truth relative pose) or own (two-view).
    #[arg(long, default_value = "gt")]
    pub init: String,
    /// Override configuration values, e.g. `--set min_tracked=50`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Process at most this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Cut every frame of the dataset to the window X Y W H (pixels) before
    /// any resize; the principal point moves to match (e.g. `--crop 366 0
    /// 493 370` keeps a 4:3 window of KITTI's 1226x370 frames).
    #[arg(long, num_args = 4, value_names = ["X", "Y", "W", "H"], requires = "dataset")]
    pub crop: Option<Vec<u32>>,
    /// Resize every frame of `--dataset` to W x H pixels (area average) and
    /// scale the calibration to match, as `rlvo record --resize` does (to
    /// run the VO at the firmware's resolution).
    #[arg(long, num_args = 2, value_names = ["W", "H"], requires = "dataset")]
    pub resize: Option<Vec<u32>>,
    /// Output TUM trajectory (stats go beside it as `<out>.stats.csv`); with
    /// `--suite`, the output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Exit 0 even when the VO never tracked a frame (empty trajectory);
    /// without it such a run is an error (the outputs are still written).
    #[arg(long)]
    pub allow_no_tracking: bool,
}

/// Run `rlvo run`.
pub fn run(args: &RunArgs) -> Result<()> {
    let set = overrides(args.config.as_deref(), &args.set)?;
    let (Some(dataset), None) = (&args.dataset, &args.suite) else {
        return run_suite(args, &set);
    };
    let mut seq = Sequence::open(dataset, args.format)?;
    if let Some(&[x, y, w, h]) = args.crop.as_deref() {
        seq = seq.cropped(x, y, w, h)?;
    }
    if let Some(&[w, h]) = args.resize.as_deref() {
        seq = seq.resized(w, h)?;
    }
    // the defaults sized for the frames (the defaults themselves from
    // 640x480 up), as the onboard loop sizes them
    let cam = seq.camera();
    let base = vo_core::Config::for_image(cam.width, cam.height);
    let (cfg, policy) = config_and_choice_on(base, &args.policy, &args.init, &set)?;
    let mut policy = with_ablation(policy, args.ablation.as_deref())?;
    println!(
        "run: {} ({:?}, {} frames, {}x{}), policy {}",
        seq.name(),
        seq.format(),
        seq.len(),
        seq.camera().width,
        seq.camera().height,
        policy.name()
    );
    let out = run_vo(&seq, cfg, &mut policy, args.max_frames, true).map_err(|e| match e {
        Error::Geometry(vo_core::Error::MissingGroundTruth) => Error::InvalidArgument(format!(
            "{}: ground-truth initialisation needs a ground-truth pose at the first frames, \
             and the sequence has none there (missing or non-overlapping ground truth); \
             give --init own for the VO's own two-view initialisation",
            dataset.display()
        )),
        // the VO refused the sequence (camera, image size, configuration)
        e @ Error::Geometry(_) => e.about(format!("{} (--dataset)", dataset.display())),
        e => e,
    })?;
    out.trajectory.write_tum(&args.out)?;
    let stats = args.out.with_extension("stats.csv");
    std::fs::write(&stats, out.stats_csv()).map_err(|e| Error::io(&stats, e))?;
    if out.trajectory.is_empty() && !args.allow_no_tracking {
        let no_gt = cfg.init == vo_core::InitMode::GroundTruth
            && (0..out.rows.len()).all(|i| seq.ground_truth(i).is_none());
        let hint = if no_gt {
            " (ground-truth initialisation, but these frames have no ground truth: \
             give --init own for the VO's own two-view initialisation)"
        } else {
            ""
        };
        return Err(Error::InvalidArgument(format!(
            "{}: the VO never tracked ({} frames processed, {} resets){hint}: {} is empty; \
             pass --allow-no-tracking to accept such a run",
            dataset.display(),
            out.rows.len(),
            out.resets,
            args.out.display()
        )));
    }
    println!(
        "frames {}, tracked {}, failures {} ({} recovered, {} resets), keyframes {}, median {:.2} ms/frame -> {}, {}",
        out.rows.len(),
        out.trajectory.len(),
        out.failures,
        out.recovered,
        out.resets,
        out.keyframes,
        out.median_ms(),
        args.out.display(),
        stats.display()
    );
    println!("causes (failures/resets): {}", causes_line(&out.causes()));
    if let PolicyChoice::Agent(a) = &policy {
        println!(
            "agent ({}): {} decisions, {:.1} us/decision",
            a.kind(),
            a.steps,
            a.mean_decide_us()
        );
    }
    if seq.has_ground_truth() && out.trajectory.len() >= 3 {
        let report = evaluate(
            &seq.ground_truth_trajectory(),
            &out.trajectory,
            &EvalConfig::default(),
        )
        .map_err(|e| {
            super::eval::about(e, || {
                format!(
                    "the trajectory of {} (--dataset, written under {}) against its ground truth",
                    dataset.display(),
                    args.out.display()
                )
            })
        })?;
        println!("{}", report.table());
        match out.first_failure() {
            None => println!("no tracking failure"),
            Some((frame, _)) => {
                let before = out.trajectory_before_failure()?;
                let ate = (before.len() >= 3)
                    .then(|| {
                        evaluate(
                            &seq.ground_truth_trajectory(),
                            &before,
                            &EvalConfig::default(),
                        )
                        .ok()
                    })
                    .flatten()
                    .map_or("-".into(), |r| format!("{:.4} m", r.ate.rmse));
                println!(
                    "first tracking failure at frame {frame}: ATE before it {ate} over {} poses",
                    before.len()
                );
            }
        }
    }
    Ok(())
}

/// One policy's results over a suite.
#[derive(Serialize)]
struct PolicyResults {
    policy: String,
    summary: Summary,
    sequences: Vec<SequenceResult>,
}

/// The JSON of `rlvo run --suite`.
#[derive(Serialize)]
struct SuiteReport<'a> {
    suite: &'a str,
    init: &'a str,
    overrides: &'a [Override],
    max_frames: Option<usize>,
    jobs: usize,
    policies: Vec<PolicyResults>,
}

/// Write `text` to `path`.
pub(crate) fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

/// Write `value` as pretty JSON to `path`.
pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let json = serde_json::to_string_pretty(value).map_err(|source| Error::Json {
        path: path.to_path_buf(),
        source,
    })?;
    write(path, &json)
}

/// `rlvo run --suite NAME`: every sequence of the suite, for each policy.
fn run_suite(args: &RunArgs, set: &[Override]) -> Result<()> {
    let name = args
        .suite
        .as_deref()
        .ok_or_else(|| Error::InvalidArgument("give --dataset or --suite".into()))?;
    let suite = Suite::from_name(name)?;
    let policies: Vec<&str> = args.policy.split(',').map(str::trim).collect();
    // check every choice before rendering anything
    let choices = policies
        .iter()
        .map(|p| {
            let (cfg, choice) = config_and_choice(p, &args.init, set)?;
            Ok((cfg, with_ablation(choice, args.ablation.as_deref())?))
        })
        .collect::<Result<Vec<_>>>()?;
    let items = suite
        .specs(&args.data)?
        .into_iter()
        .map(|(name, spec)| {
            let source = SynthSequence::new(spec)?;
            Ok(Item {
                name,
                ground_truth: source.ground_truth()?,
                source,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let jobs = args.jobs.unwrap_or_else(rayon::current_num_threads).max(1);
    let gt_dir = args.out.join("ground_truth");
    std::fs::create_dir_all(&gt_dir).map_err(|e| Error::io(&gt_dir, e))?;
    for it in &items {
        it.ground_truth
            .write_tum(gt_dir.join(format!("{}.tum", it.name)))?;
    }
    println!(
        "run: suite {} ({} sequences, {} threads), init {}, policies {}",
        suite.name(),
        items.len(),
        jobs,
        args.init,
        policies.join(", ")
    );
    let mut report = SuiteReport {
        suite: suite.name(),
        init: &args.init,
        overrides: set,
        max_frames: args.max_frames,
        jobs,
        policies: Vec::new(),
    };
    for (name, (cfg, policy)) in policies.iter().zip(&choices) {
        let name = policy_label(name);
        let runs = run_all(&items, *cfg, policy, args.max_frames, Some(jobs), true)?;
        let dir = args.out.join(&name);
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        for (r, out) in &runs {
            out.trajectory
                .write_tum(dir.join(format!("{}.tum", r.sequence)))?;
            write(
                &dir.join(format!("{}.stats.csv", r.sequence)),
                &out.stats_csv(),
            )?;
        }
        let sequences: Vec<SequenceResult> = runs.into_iter().map(|(r, _)| r).collect();
        let summary = Summary::of(&sequences);
        println!(
            "\npolicy {name}\n{}{}",
            markdown_table(&sequences),
            summary.line()
        );
        report.policies.push(PolicyResults {
            policy: name,
            summary,
            sequences,
        });
    }
    let md = suite_markdown(&report);
    if report.policies.len() > 1 {
        println!("\n{}", comparison_table(&report.policies));
    }
    write_json(&args.out.join("suite.json"), &report)?;
    write(&args.out.join("suite.md"), &md)?;
    println!(
        "wrote {}/{{suite.json, suite.md, <policy>/<sequence>.tum, <policy>/<sequence>.stats.csv, ground_truth/}}",
        args.out.display()
    );
    Ok(())
}

fn comparison_table(policies: &[PolicyResults]) -> String {
    let mut s = String::from(
        "| policy | completed | median ATE Sim3 (m) | median ATE to 1st failure (m) | tracked | failures | recovered | resets | keyframes | ms/frame (median) |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in policies {
        let m = &p.summary;
        s += &format!(
            "| {} | {}/{} | {} | {} | {}/{} | {} | {} | {} | {} | {} |\n",
            p.policy,
            m.completed,
            m.sequences,
            m.median_ate_m.map_or("-".into(), |v| format!("{v:.4}")),
            m.median_ate_to_failure_m
                .map_or("-".into(), |v| format!("{v:.4}")),
            m.tracked,
            m.frames,
            m.failures,
            m.recovered,
            m.resets,
            m.keyframes,
            m.median_ms_per_frame
                .map_or("-".into(), |v| format!("{v:.2}"))
        );
    }
    s
}

fn suite_markdown(r: &SuiteReport) -> String {
    let mut s = format!(
        "# rlvo run --suite {} (init {}{})\n\n",
        r.suite,
        r.init,
        if r.overrides.is_empty() {
            String::new()
        } else {
            format!(", overrides {}", joined(r.overrides))
        }
    );
    if r.policies.len() > 1 {
        s += &comparison_table(&r.policies);
        s += "\n";
    }
    for p in &r.policies {
        s += &format!(
            "## {}\n\n{}\n{}\n\n",
            p.policy,
            markdown_table(&p.sequences),
            p.summary.line()
        );
    }
    s
}
