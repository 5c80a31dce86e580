//! `rlvo study`: given policies (agent blobs and rules) on every held-out
//! evaluation set, scored with the reference's protocol, and the tables of
//! `docs/results/study.md`.
//!
//! Evaluation sets: the suites euroc-motion, tum-motion and kitti-motion
//! ([`crate::synth::suites`]), hard random sequences on seeds training and
//! validation never draw ([`hard`]), and the real KITTI 07 slice of the
//! shared data. Each sequence is rendered (or decoded) once and every policy
//! runs on the same frames, one after the other; sequences run in parallel
//! on `jobs` threads. Per run: completion, keyframes, ms/frame, Sim3 ATE up
//! to the first failure ([`protocol`]); per sequence, the ATE of every
//! policy on the prefix that all the `prefix` policies tracked.

pub mod hard;
pub mod protocol;
pub mod report;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vo_core::report::FrameReport;
use vo_core::{Config, Decisions, GRID_CELL_SIZES};

use crate::ablation::Ablation;
use crate::agent_policy::{AgentPolicy, PolicyChoice};
use crate::dataset::Sequence;
use crate::error::{Error, Result};
use crate::run_config::{config_and_choice, config_and_policy, overrides};
use crate::runner::{run_vo, BuiltinPolicy, DecisionPolicy, RenderedFrames};
use crate::suite_eval::SequenceResult;
use crate::synth::rng::{mix64, Rng};
use crate::synth::suites::Suite;
use crate::synth::{SynthSequence, SynthSpec};
use crate::trajectory::Trajectory;
use protocol::{frames_until_failure, prefix_ate, ActionUsage};

/// Name of the hard random evaluation set.
pub const HARD_SET: &str = "hard-random";
/// Name of the real KITTI 07 evaluation set.
pub const KITTI07_SET: &str = "kitti07-real";

/// A study file (`configs/study.toml`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// What to evaluate on.
    #[serde(default)]
    pub study: StudySection,
    /// The policies, in table order.
    pub policy: Vec<PolicySpec>,
}

/// The `[study]` table.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudySection {
    /// Shared data root (suite trajectories, the KITTI 07 slice).
    pub data: PathBuf,
    /// Suites to run (euroc-motion, tum-motion, kitti-motion).
    pub suites: Vec<String>,
    /// Only the first this many sequences of each suite (all when absent).
    pub sequences_per_suite: Option<usize>,
    /// Hard random sequences (seeds from [`hard::HARD_SEED_BASE`]).
    pub hard_sequences: usize,
    /// Frames per hard random sequence.
    pub hard_frames: usize,
    /// Run the real KITTI 07 slice (`<data>/kitti/sequences/07`).
    pub kitti07: bool,
    /// At most this many frames of every sequence (all when absent).
    pub max_frames: Option<usize>,
    /// Initialisation: gt (ground-truth relative pose, the reference's
    /// comparison) or own (two-view).
    pub init: String,
    /// The policy the targets are checked for (a `policy` name).
    pub agent: Option<String>,
    /// The baseline the targets compare it with (a `policy` name).
    pub reference: Option<String>,
}

impl Default for StudySection {
    fn default() -> Self {
        Self {
            data: PathBuf::from("../shared/data"),
            suites: Suite::ALL.iter().map(|s| s.name().to_string()).collect(),
            sequences_per_suite: None,
            hard_sequences: 16,
            hard_frames: 150,
            kitti07: true,
            max_frames: None,
            init: "gt".into(),
            agent: None,
            reference: None,
        }
    }
}

/// One `[[policy]]` entry.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicySpec {
    /// Column name in the tables.
    pub name: String,
    /// heuristic-svo, heuristic-dso, always, never, random, or the path of
    /// an agent blob (f32 or int8).
    pub policy: String,
    /// TOML file of VO configuration overrides (as `rlvo run --config`).
    pub config: Option<PathBuf>,
    /// Further overrides, `NAME=VALUE`.
    #[serde(default)]
    pub set: Vec<String>,
    /// Whether this policy takes part in the common prefix.
    #[serde(default = "yes")]
    pub prefix: bool,
    /// For an agent blob: what it sees and decides, as it was trained
    /// (`crate::ablation::Ablation::parse` names, e.g. `"no-keypoints"`;
    /// the full agent when absent).
    #[serde(default)]
    pub ablation: Option<String>,
}

fn yes() -> bool {
    true
}

impl StudyConfig {
    /// Read and check a study file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let cfg: StudyConfig = toml::from_str(&text)
            .map_err(|e| Error::InvalidArgument(format!("{}: {}", path.display(), e.message())))?;
        cfg.check()
            .map_err(|m| Error::InvalidArgument(format!("{}: {m}", path.display())))?;
        Ok(cfg)
    }

    fn check(&self) -> std::result::Result<(), String> {
        if self.policy.is_empty() {
            return Err("no [[policy]]".into());
        }
        for (i, p) in self.policy.iter().enumerate() {
            if self.policy[..i].iter().any(|q| q.name == p.name) {
                return Err(format!("policy name `{}` given twice", p.name));
            }
        }
        if !self.policy.iter().any(|p| p.prefix) {
            return Err("no policy takes part in the common prefix".into());
        }
        for p in &self.policy {
            if let Some(a) = &p.ablation {
                Ablation::parse(a).map_err(|e| format!("policy `{}`: {e}", p.name))?;
            }
        }
        for (what, name) in [
            ("agent", &self.study.agent),
            ("reference", &self.study.reference),
        ] {
            if let Some(n) = name {
                if !self.policy.iter().any(|p| &p.name == n) {
                    return Err(format!("study.{what} `{n}` is not a policy name"));
                }
            }
        }
        for s in &self.study.suites {
            Suite::from_name(s).map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

/// Who decides, before it is given a sequence.
#[derive(Clone, Debug)]
enum Decider {
    Builtin(BuiltinPolicy),
    Agent(AgentPolicy),
    /// Uniform over each head at agent steps, seeded per sequence.
    Random,
}

/// A policy ready to run: its VO configuration and decider.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The entry it came from.
    pub spec: PolicySpec,
    /// The entry's `ablation`, parsed (`None`: not an ablation).
    pub ablation: Option<Ablation>,
    config: Config,
    decider: Decider,
}

/// Resolve every policy entry (blobs decoded, overrides applied) before any
/// sequence is rendered.
pub fn prepare(cfg: &StudyConfig) -> Result<Vec<Prepared>> {
    cfg.policy
        .iter()
        .map(|p| {
            let set = overrides(p.config.as_deref(), &p.set)?;
            let what = |e: Error| Error::InvalidArgument(format!("policy `{}`: {e}", p.name));
            let ablation = p
                .ablation
                .as_deref()
                .map(Ablation::parse)
                .transpose()
                .map_err(|e| what(Error::InvalidArgument(e)))?;
            let (config, decider) = if p.policy == "random" {
                let (c, _) =
                    config_and_policy("heuristic-svo", &cfg.study.init, &set).map_err(what)?;
                (c, Decider::Random)
            } else {
                match config_and_choice(&p.policy, &cfg.study.init, &set).map_err(what)? {
                    (c, PolicyChoice::Agent(a)) => (
                        c,
                        Decider::Agent(a.with_ablation(ablation.unwrap_or_default())),
                    ),
                    (c, PolicyChoice::Builtin(b)) => (c, Decider::Builtin(b)),
                }
            };
            if ablation.is_some() && !matches!(decider, Decider::Agent(_)) {
                return Err(what(Error::InvalidArgument(
                    "`ablation` applies to agent blobs only".into(),
                )));
            }
            Ok(Prepared {
                spec: p.clone(),
                ablation,
                config,
                decider,
            })
        })
        .collect()
}

/// A decider on one sequence, recording its agent steps and network time.
struct Recording {
    decider: Decider,
    rng: Rng,
    agent_steps: Vec<f64>,
    decide_ns: u64,
}

impl DecisionPolicy for Recording {
    fn decide(&mut self, r: &FrameReport) -> Decisions {
        let agent_step = r.is_agent_step();
        if agent_step {
            self.agent_steps.push(r.timestamp);
        }
        let t0 = Instant::now();
        let d = match &mut self.decider {
            Decider::Builtin(p) => p.decide(r),
            Decider::Agent(a) => a.decide(r),
            Decider::Random if agent_step => {
                let keyframe = self.rng.below(2);
                let grid = self.rng.below(GRID_CELL_SIZES.len());
                agent_core::Action { keyframe, grid }.decisions(&GRID_CELL_SIZES)
            }
            Decider::Random => Decisions::HEURISTIC,
        };
        if agent_step {
            self.decide_ns += u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
        }
        d
    }
    fn name(&self) -> String {
        "recording".into()
    }
}

/// One policy on one sequence.
#[derive(Clone, Debug, Serialize)]
pub struct PolicyRun {
    /// Totals of the run (`ate_m` over every tracked pose, resets included).
    pub result: SequenceResult,
    /// Frames before the first failure (all when completed).
    pub frames_until_failure: usize,
    /// Sim3 ATE (m) up to the first failure.
    pub ate_to_failure_m: Option<f64>,
    /// Sim3 ATE (m) on the sequence's common prefix.
    pub prefix_ate_m: Option<f64>,
    /// Decisions at agent steps.
    pub usage: ActionUsage,
    /// Mean policy time per agent step (µs).
    pub decide_us: f64,
    /// The estimate (for other prefixes).
    #[serde(skip)]
    pub estimate: Trajectory,
}

/// Every policy on one sequence.
#[derive(Clone, Debug, Serialize)]
pub struct SequenceRecord {
    /// Sequence name.
    pub name: String,
    /// Frames evaluated.
    pub frames: usize,
    /// Frames of the prefix all `prefix` policies tracked before failing.
    pub common_prefix_frames: usize,
    /// One run per policy, in policy order.
    pub runs: Vec<PolicyRun>,
    /// Ground truth of the evaluated frames.
    #[serde(skip)]
    pub ground_truth: Trajectory,
}

impl SequenceRecord {
    /// ATE of policies `a` and `b` on the prefix both tracked (`None` when
    /// either has fewer than 3 poses there).
    pub fn pair_prefix_ate(&self, a: usize, b: usize) -> Option<(f64, f64)> {
        let n = self.runs[a]
            .frames_until_failure
            .min(self.runs[b].frames_until_failure);
        let gt = &self.ground_truth;
        let ea = prefix_ate(gt, &self.runs[a].estimate, &gt.stamps, n)?;
        let eb = prefix_ate(gt, &self.runs[b].estimate, &gt.stamps, n)?;
        Some((ea, eb))
    }
}

/// One evaluation set's results (or why it was skipped).
#[derive(Clone, Debug, Serialize)]
pub struct SetResult {
    /// Set name (a suite name, [`HARD_SET`], [`KITTI07_SET`]).
    pub name: String,
    /// What it is, for the doc.
    pub description: String,
    /// Its sequences.
    pub sequences: Vec<SequenceRecord>,
    /// Why it did not run.
    pub skipped: Option<String>,
}

/// The whole study.
#[derive(Clone, Debug, Serialize)]
pub struct StudyResult {
    /// Policy names, in order.
    pub policies: Vec<String>,
    /// Whether each takes part in the common prefix.
    pub prefix: Vec<bool>,
    /// Whether each is a learned agent (a blob).
    pub learned: Vec<bool>,
    /// The ablation each runs with (`None`: the full agent, or a rule).
    pub ablations: Vec<Option<Ablation>>,
    /// Index of the agent the targets are checked for.
    pub agent: Option<usize>,
    /// Index of the baseline of the targets.
    pub reference: Option<usize>,
    /// Initialisation.
    pub init: String,
    /// The sets, in order.
    pub sets: Vec<SetResult>,
    /// The seeds of the hard random sequences.
    pub hard_seeds: Vec<u64>,
}

impl StudyResult {
    /// The sets that ran (a set is skipped when its data is absent).
    pub fn sets_run(&self) -> impl Iterator<Item = &SetResult> {
        self.sets.iter().filter(|x| x.skipped.is_none())
    }

    /// Every sequence of the sets that ran.
    pub fn sequences_run(&self) -> impl Iterator<Item = &SequenceRecord> {
        self.sets_run().flat_map(|x| &x.sequences)
    }
}

enum Source {
    Synth(Box<SynthSpec>),
    Dataset(PathBuf),
}

struct Job {
    set: usize,
    name: String,
    source: Source,
}

fn add(sets: &mut Vec<SetResult>, name: &str, description: String) -> usize {
    sets.push(SetResult {
        name: name.to_string(),
        description,
        sequences: Vec::new(),
        skipped: None,
    });
    sets.len() - 1
}

/// The sets and their sequences (nothing rendered yet).
fn plan(s: &StudySection) -> Result<(Vec<SetResult>, Vec<Job>, Vec<u64>)> {
    let mut sets = Vec::new();
    let mut jobs = Vec::new();
    let have_trajectories = s.data.join("trajectories").is_dir();
    for name in &s.suites {
        let suite = Suite::from_name(name)?;
        let k = add(&mut sets, suite.name(), suite_description(suite));
        if !have_trajectories {
            sets[k].skipped = Some(format!(
                "skipped: {} not found (the suites fly the shared data's trajectories)",
                s.data.join("trajectories").display()
            ));
            continue;
        }
        let specs = suite.specs(&s.data)?;
        let n = s.sequences_per_suite.unwrap_or(specs.len());
        for (name, spec) in specs.into_iter().take(n) {
            jobs.push(Job {
                set: k,
                name,
                source: Source::Synth(Box::new(spec)),
            });
        }
    }
    let specs = hard::hard_specs(s.hard_sequences, s.hard_frames)?;
    let seeds: Vec<u64> = specs.iter().map(|(_, sp)| sp.seed).collect();
    if s.hard_sequences > 0 {
        let k = add(
            &mut sets,
            HARD_SET,
            format!(
                "{} procedural sequences (office, hall, street, clutter in turn), random \
                 training-style motion at 20 Hz, random photometrics, 640x480, {} frames, seeds \
                 {}..={} (never drawn by training or validation)",
                s.hard_sequences,
                s.hard_frames,
                seeds.first().copied().unwrap_or(0),
                seeds.last().copied().unwrap_or(0)
            ),
        );
        for (name, spec) in specs {
            jobs.push(Job {
                set: k,
                name,
                source: Source::Synth(Box::new(spec)),
            });
        }
    }
    if s.kitti07 {
        let dir = s.data.join("kitti/sequences/07");
        let k = add(
            &mut sets,
            KITTI07_SET,
            "real KITTI odometry 07, frames 0-159 (1226x370, 10 Hz, ~90 m)".into(),
        );
        if dir.is_dir() {
            jobs.push(Job {
                set: k,
                name: "kitti-07".into(),
                source: Source::Dataset(dir),
            });
        } else {
            sets[k].skipped = Some(format!("skipped: {} not found", dir.display()));
        }
    }
    Ok((sets, jobs, seeds))
}

fn suite_description(s: Suite) -> String {
    match s {
        Suite::EurocMotion => "11 EuRoC ground-truth paths through hall/office worlds, 752x480 radtan, 20 Hz, 300 frames",
        Suite::TumMotion => "TUM fr1 xyz and rpy through an office world, 640x480, 30 Hz, 300 frames",
        Suite::KittiMotion => "KITTI 00-10 ground-truth paths through street worlds, 1226x370, 10 Hz, 200 frames",
    }
    .to_string()
}

/// A seed from a name (FNV-1a, then mixed).
fn name_seed(name: &str) -> u64 {
    let h = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    });
    mix64(h)
}

/// Every policy on one sequence.
fn evaluate_job(
    job: &Job,
    policies: &[Prepared],
    max_frames: Option<usize>,
    bar: &indicatif::ProgressBar,
) -> Result<SequenceRecord> {
    let frames = match &job.source {
        Source::Synth(spec) => {
            RenderedFrames::new(&SynthSequence::new((**spec).clone())?, max_frames)?
        }
        Source::Dataset(dir) => RenderedFrames::new(&Sequence::open(dir, None)?, max_frames)?,
    };
    let ground_truth = frames.ground_truth()?;
    let mut runs = Vec::with_capacity(policies.len());
    for prepared in policies {
        let mut rec = Recording {
            decider: prepared.decider.clone(),
            // seeded by names: the same sequence and policy draw the same
            // actions whatever else the study runs
            rng: Rng::derive(name_seed(&job.name), name_seed(&prepared.spec.name)),
            agent_steps: Vec::new(),
            decide_ns: 0,
        };
        // name the sequence and policy when the VO refuses them
        let out = run_vo(&frames, prepared.config, &mut rec, None, false).map_err(|e| match e {
            e @ Error::Geometry(_) => e.about(format!(
                "sequence {} (policy {})",
                job.name, prepared.spec.name
            )),
            e => e,
        })?;
        let until = frames_until_failure(&out.rows);
        let usage = ActionUsage::of(&out.rows, &rec.agent_steps);
        runs.push(PolicyRun {
            result: SequenceResult::of(&job.name, &ground_truth, &out),
            frames_until_failure: until,
            ate_to_failure_m: prefix_ate(
                &ground_truth,
                &out.trajectory,
                &ground_truth.stamps,
                until,
            ),
            prefix_ate_m: None,
            usage,
            decide_us: if rec.agent_steps.is_empty() {
                0.0
            } else {
                rec.decide_ns as f64 / 1e3 / rec.agent_steps.len() as f64
            },
            estimate: out.trajectory,
        });
        bar.inc(1);
    }
    let common = policies
        .iter()
        .zip(&runs)
        .filter(|(p, _)| p.spec.prefix)
        .map(|(_, r)| r.frames_until_failure)
        .min()
        .unwrap_or(0);
    for r in &mut runs {
        r.prefix_ate_m = prefix_ate(&ground_truth, &r.estimate, &ground_truth.stamps, common);
    }
    Ok(SequenceRecord {
        name: job.name.clone(),
        frames: ground_truth.len(),
        common_prefix_frames: common,
        runs,
        ground_truth,
    })
}

/// Run the study: every policy of `cfg` on every sequence, sequences in
/// parallel on `jobs` threads, with a progress bar when `progress`.
pub fn run(cfg: &StudyConfig, jobs: usize, progress: bool) -> Result<StudyResult> {
    let policies = prepare(cfg)?;
    let (mut sets, plan_jobs, hard_seeds) = plan(&cfg.study)?;
    let total = (plan_jobs.len() * policies.len()) as u64;
    let bar = if progress {
        let b = indicatif::ProgressBar::new(total);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
        ) {
            b.set_style(style);
        }
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| Error::InvalidArgument(format!("thread pool: {e}")))?;
    let max_frames = cfg.study.max_frames;
    let records = pool.install(|| {
        plan_jobs
            .par_iter()
            .map(|j| evaluate_job(j, &policies, max_frames, &bar))
            .collect::<Result<Vec<_>>>()
    })?;
    bar.finish_and_clear();
    for (job, rec) in plan_jobs.iter().zip(records) {
        sets[job.set].sequences.push(rec);
    }
    let index = |n: &Option<String>| {
        n.as_ref()
            .and_then(|n| cfg.policy.iter().position(|p| &p.name == n))
    };
    Ok(StudyResult {
        policies: cfg.policy.iter().map(|p| p.name.clone()).collect(),
        prefix: cfg.policy.iter().map(|p| p.prefix).collect(),
        learned: policies
            .iter()
            .map(|p| matches!(p.decider, Decider::Agent(_)))
            .collect(),
        ablations: policies.iter().map(|p| p.ablation).collect(),
        agent: index(&cfg.study.agent),
        reference: index(&cfg.study.reference),
        init: cfg.study.init.clone(),
        sets,
        hard_seeds,
    })
}
