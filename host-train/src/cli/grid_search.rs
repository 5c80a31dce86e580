//! `rlvo grid-search`: tune the VO's heuristic thresholds on procedural
//! training sequences (seeds below `TRAIN_SEED_END` only, enforced) and
//! write the best configuration, the baseline the agent must beat on the
//! held-out suites (`rlvo run --suite ... --config best.toml`).

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;

use super::run::{write, write_json};
use crate::error::{Error, Result};
use crate::grid_search::{markdown_table, search, ParamGrid, SearchResult};
use crate::runner::{DecisionPolicy, RenderedFrames};
use crate::suite_eval::Item;
use crate::synth::{SynthSequence, SynthSpec, WorldFamily};

/// The grid searched when no `--param` is given.
pub const DEFAULT_GRID: [&str; 2] = ["svo_min_tracked=60,90,120", "svo_min_disparity_px=20,40,60"];

/// Arguments of `rlvo grid-search`.
#[derive(Args, Debug, Clone)]
pub struct GridSearchArgs {
    /// World families of the training sequences (comma-separated: office,
    /// hall, street, clutter).
    #[arg(long, default_value = "office,hall")]
    pub worlds: String,
    /// Training seeds per world: `A-B` (inclusive) or `A,B,...`; all must be
    /// below 1,000,000 (the training range).
    #[arg(long, default_value = "0-1")]
    pub seeds: String,
    /// Frames per sequence (20 Hz random motion, 640x480, training photometrics).
    #[arg(long, default_value_t = 100)]
    pub frames: usize,
    /// A parameter and its values, `NAME=V1,V2,...` (repeat; the grid is
    /// their product). Default: `svo_min_tracked=60,90,120`,
    /// `svo_min_disparity_px=20,40,60`.
    #[arg(long = "param", value_name = "NAME=V1,V2")]
    pub params: Vec<String>,
    /// Decision policy whose thresholds are searched: heuristic-svo or heuristic-dso.
    #[arg(long, default_value = "heuristic-svo")]
    pub policy: String,
    /// Initialisation: gt or own.
    #[arg(long, default_value = "gt")]
    pub init: String,
    /// TOML file of base configuration overrides.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Base configuration overrides, `NAME=VALUE`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Threads for the sequences (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output directory: best.toml, best.json, grid.json, grid.md.
    #[arg(long)]
    pub out: PathBuf,
}

/// Parse `A-B` or `A,B,...`.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>> {
    let bad = || Error::InvalidArgument(format!("--seeds: `{s}` is not A-B or A,B,..."));
    if let Some((a, b)) = s.split_once('-') {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if a > b || b - a >= 10_000 {
            return Err(bad());
        }
        return Ok((a..=b).collect());
    }
    s.split(',')
        .map(|v| v.trim().parse().map_err(|_| bad()))
        .collect()
}

/// The training sequences, rendered once (they are replayed per combination).
pub fn training_items(
    worlds: &[WorldFamily],
    seeds: &[u64],
    frames: usize,
) -> Result<Vec<Item<RenderedFrames>>> {
    let specs = worlds
        .iter()
        .flat_map(|&w| seeds.iter().map(move |&s| (w, s)))
        .map(|(w, s)| Ok((format!("{w}-{s}"), SynthSpec::training(w, s, frames)?)))
        .collect::<Result<Vec<_>>>()?;
    use rayon::prelude::*;
    specs
        .into_par_iter()
        .map(|(name, spec)| {
            let source = RenderedFrames::new(&SynthSequence::new(spec)?, None)?;
            Ok(Item {
                name,
                ground_truth: source.ground_truth()?,
                source,
            })
        })
        .collect()
}

#[derive(Serialize)]
struct GridReport<'a> {
    policy: &'a str,
    init: &'a str,
    base_overrides: &'a [crate::run_config::Override],
    sequences: Vec<&'a str>,
    frames: usize,
    grid: &'a [String],
    #[serde(flatten)]
    result: &'a SearchResult,
}

/// Run `rlvo grid-search`.
pub fn run(args: &GridSearchArgs) -> Result<()> {
    let set = crate::run_config::overrides(args.config.as_deref(), &args.set)?;
    let (base, policy) = crate::run_config::config_and_policy(&args.policy, &args.init, &set)?;
    let params: Vec<String> = if args.params.is_empty() {
        DEFAULT_GRID.iter().map(|s| s.to_string()).collect()
    } else {
        args.params.clone()
    };
    let grid = ParamGrid::parse(&params)?;
    let worlds = args
        .worlds
        .split(',')
        .map(|w| w.trim().parse::<WorldFamily>())
        .collect::<Result<Vec<_>>>()?;
    let seeds = parse_seeds(&args.seeds)?;
    if args.frames < 10 {
        return Err(Error::InvalidArgument(format!(
            "--frames {}: at least 10",
            args.frames
        )));
    }
    let items = training_items(&worlds, &seeds, args.frames)?;
    println!(
        "grid-search: {} combinations (+ base) of {} over {} training sequences x {} frames, policy {}",
        grid.len(),
        params.join(" "),
        items.len(),
        args.frames,
        policy.name()
    );
    let bar = indicatif::ProgressBar::new(grid.len() as u64 + 1);
    let result = search(&items, base, &policy, &grid, args.jobs, |c| {
        bar.println(format!(
            "{:50} completed {}/{}, median ATE {:.4} m, keyframes {}",
            c.label(),
            c.score.completed,
            c.results.len(),
            c.score.median_ate_m,
            c.score.keyframes
        ));
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    let best = result
        .ranked
        .first()
        .ok_or_else(|| Error::InvalidArgument("nothing was evaluated".into()))?;
    std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let names: Vec<&str> = items.iter().map(|i| i.name.as_str()).collect();
    let header = format!(
        "rlvo grid-search best of {} configurations (policy {}, init {}, base overrides [{}])\n\
         training sequences: {} x {} frames\n\
         score: completed {}/{}, median ATE {:.4} m, keyframes {}\n\
         use: rlvo run --suite euroc-motion --config best.toml --out DIR",
        result.ranked.len(),
        args.policy,
        args.init,
        crate::run_config::joined(&set),
        names.join(" "),
        args.frames,
        best.score.completed,
        best.results.len(),
        best.score.median_ate_m,
        best.score.keyframes
    );
    let mut toml = best.toml(&header);
    // the base overrides belong to the configuration too (grid values win)
    for o in &set {
        if !best.values.iter().any(|(n, _)| *n == o.name) {
            toml += &format!("{} = {}\n", o.name, o.value);
        }
    }
    write(&args.out.join("best.toml"), &toml)?;
    write_json(&args.out.join("best.json"), best)?;
    let report = GridReport {
        policy: &args.policy,
        init: &args.init,
        base_overrides: &set,
        sequences: names,
        frames: args.frames,
        grid: &params,
        result: &result,
    };
    write_json(&args.out.join("grid.json"), &report)?;
    let md = markdown_table(&result.ranked);
    write(&args.out.join("grid.md"), &md)?;
    println!("{md}");
    if !result.rejected.is_empty() {
        println!(
            "rejected by the configuration: {}",
            result.rejected.join("; ")
        );
    }
    println!(
        "best: {} -> {}/{{best.toml, best.json, grid.json, grid.md}}",
        best.label(),
        args.out.display()
    );
    Ok(())
}
