//! Grid search over the VO's heuristic thresholds on procedural training
//! sequences: the tuned-heuristic baseline the trained agent must beat on
//! the held-out evaluation suites.
//!
//! Every combination of the parameter values is applied to a base
//! [`Config`] with [`Config::set`] and run over the same pre-rendered
//! sequences ([`crate::suite_eval::run_all`]). Scores compare lexicographically:
//! more completed sequences first, then a lower median ATE (sequences
//! without an ATE count as infinite), then fewer keyframes.

use std::cmp::Ordering;

use serde::Serialize;
use vo_core::Config;

use crate::error::{Error, Result};
use crate::eval::Stats;
use crate::runner::{DecisionPolicy, FrameSource};
use crate::suite_eval::{run_all, Item, SequenceResult, Summary};

/// The values to try for each parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamGrid {
    /// `(name, values)` in command-line order.
    pub params: Vec<(String, Vec<f64>)>,
}

impl ParamGrid {
    /// Parse `name=v1,v2,...` specs; names must be in [`Config::FIELDS`].
    pub fn parse(specs: &[String]) -> Result<Self> {
        let mut params: Vec<(String, Vec<f64>)> = Vec::new();
        for spec in specs {
            let (name, values) = spec.split_once('=').ok_or_else(|| {
                Error::InvalidArgument(format!("--param expects NAME=V1,V2,..., got `{spec}`"))
            })?;
            if !Config::FIELDS.contains(&name) {
                return Err(Error::InvalidArgument(format!(
                    "--param {name}: not a configuration field (one of {})",
                    Config::FIELDS.join(", ")
                )));
            }
            if params.iter().any(|(n, _)| n == name) {
                return Err(Error::InvalidArgument(format!(
                    "--param {name} given twice"
                )));
            }
            let values = values
                .split(',')
                .map(|v| {
                    v.trim().parse::<f64>().map_err(|_| {
                        Error::InvalidArgument(format!("--param {name}: `{v}` is not a number"))
                    })
                })
                .collect::<Result<Vec<_>>>()?;
            params.push((name.to_string(), values));
        }
        Ok(Self { params })
    }

    /// Number of combinations.
    pub fn len(&self) -> usize {
        self.params.iter().map(|(_, v)| v.len()).product()
    }

    /// True when there is nothing to try.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every combination, the last parameter varying fastest.
    pub fn combinations(&self) -> Vec<Vec<(String, f64)>> {
        let mut out: Vec<Vec<(String, f64)>> = vec![Vec::new()];
        for (name, values) in &self.params {
            out = out
                .iter()
                .flat_map(|c| {
                    values.iter().map(move |&v| {
                        let mut c = c.clone();
                        c.push((name.clone(), v));
                        c
                    })
                })
                .collect();
        }
        out
    }
}

/// The score of one configuration over the training sequences.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Score {
    /// Sequences completed without a reset.
    pub completed: usize,
    /// Median ATE over all sequences (m; infinite when a median sequence
    /// has none).
    pub median_ate_m: f64,
    /// Keyframes over all sequences.
    pub keyframes: usize,
}

impl Score {
    /// The score of `results`.
    pub fn of(results: &[SequenceResult]) -> Self {
        let ates: Vec<f64> = results
            .iter()
            .map(|r| r.ate_m.unwrap_or(f64::INFINITY))
            .collect();
        Self {
            completed: results.iter().filter(|r| r.completed).count(),
            median_ate_m: Stats::of(&ates).map_or(f64::INFINITY, |s| s.median),
            keyframes: results.iter().map(|r| r.keyframes).sum(),
        }
    }

    /// `Less` when `self` is better than `other`.
    pub fn rank(&self, other: &Self) -> Ordering {
        other
            .completed
            .cmp(&self.completed)
            .then(self.median_ate_m.total_cmp(&other.median_ate_m))
            .then(self.keyframes.cmp(&other.keyframes))
    }
}

/// One evaluated configuration.
#[derive(Clone, Debug, Serialize)]
pub struct Candidate {
    /// The overrides of the base configuration (empty: the base itself).
    pub values: Vec<(String, f64)>,
    /// Its score.
    pub score: Score,
    /// Totals over the sequences.
    pub summary: Summary,
    /// Per-sequence results.
    pub results: Vec<SequenceResult>,
}

impl Candidate {
    /// The overrides as `name=value` (what `--set` takes).
    pub fn label(&self) -> String {
        if self.values.is_empty() {
            return "(base)".into();
        }
        self.values
            .iter()
            .map(|(n, v)| format!("{n}={v}"))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The overrides as a TOML `[config]` table (`rlvo run --config`).
    pub fn toml(&self, header: &str) -> String {
        let mut s = String::new();
        for line in header.lines() {
            s += &format!("# {line}\n");
        }
        s += "[config]\n";
        for (n, v) in &self.values {
            s += &format!("{n} = {v:?}\n");
        }
        s
    }
}

/// The outcome of a search.
#[derive(Clone, Debug, Serialize)]
pub struct SearchResult {
    /// Every valid combination (and the base first-tried), best first.
    pub ranked: Vec<Candidate>,
    /// Combinations the configuration rejected (`Config::set` / validate).
    pub rejected: Vec<String>,
}

/// Run every combination of `grid` on `base` (plus `base` itself, as the
/// reference) over `items` with `policy`.
pub fn search<S, P>(
    items: &[Item<S>],
    base: Config,
    policy: &P,
    grid: &ParamGrid,
    jobs: Option<usize>,
    mut on_candidate: impl FnMut(&Candidate),
) -> Result<SearchResult>
where
    S: FrameSource + Sync,
    P: DecisionPolicy + Clone + Send + Sync,
{
    let mut rejected = Vec::new();
    let mut configs = vec![(Vec::new(), base)];
    for combo in grid.combinations() {
        let mut cfg = base;
        match combo.iter().try_for_each(|(n, v)| cfg.set(n, *v)) {
            Ok(()) if cfg == base => {} // the base is already in
            Ok(()) => configs.push((combo, cfg)),
            Err(_) => rejected.push(
                combo
                    .iter()
                    .map(|(n, v)| format!("{n}={v}"))
                    .collect::<Vec<_>>()
                    .join(" "),
            ),
        }
    }
    let mut ranked = Vec::with_capacity(configs.len());
    for (values, cfg) in configs {
        let results: Vec<SequenceResult> = run_all(items, cfg, policy, None, jobs, false)?
            .into_iter()
            .map(|(r, _)| r)
            .collect();
        let c = Candidate {
            values,
            score: Score::of(&results),
            summary: Summary::of(&results),
            results,
        };
        on_candidate(&c);
        ranked.push(c);
    }
    // stable: among equal scores the earlier (base, then grid order) wins
    ranked.sort_by(|a, b| a.score.rank(&b.score));
    Ok(SearchResult { ranked, rejected })
}

/// The ranking as a markdown table.
pub fn markdown_table(ranked: &[Candidate]) -> String {
    let mut s = String::from(
        "| rank | overrides | completed | median ATE Sim3 (m) | tracked | resets | keyframes |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for (i, c) in ranked.iter().enumerate() {
        s += &format!(
            "| {} | {} | {}/{} | {} | {}/{} | {} | {} |\n",
            i + 1,
            c.label(),
            c.score.completed,
            c.results.len(),
            if c.score.median_ate_m.is_finite() {
                format!("{:.4}", c.score.median_ate_m)
            } else {
                "-".into()
            },
            c.summary.tracked,
            c.summary.frames,
            c.summary.resets,
            c.score.keyframes
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(completed: bool, ate: Option<f64>, keyframes: usize) -> SequenceResult {
        SequenceResult {
            sequence: "s".into(),
            frames: 10,
            tracked: 8,
            resets: (!completed) as usize,
            failures: (!completed) as usize,
            recovered: 0,
            causes: Vec::new(),
            keyframes,
            completed,
            ate_m: ate,
            frames_to_failure: 10,
            ate_to_failure_m: ate,
            path_m: ate.map(|_| 1.0),
            ms_per_frame: 1.0,
        }
    }

    #[test]
    fn grid_parses_and_enumerates_every_combination() {
        let g = ParamGrid::parse(&[
            "svo_min_tracked=60,90".into(),
            "svo_min_disparity_px=20, 40,60".into(),
        ])
        .unwrap();
        assert_eq!(g.len(), 6);
        let c = g.combinations();
        assert_eq!(c.len(), 6);
        assert_eq!(
            c[1],
            vec![
                ("svo_min_tracked".to_string(), 60.0),
                ("svo_min_disparity_px".to_string(), 40.0)
            ]
        );
        let distinct: std::collections::HashSet<String> =
            c.iter().map(|v| format!("{v:?}")).collect();
        assert_eq!(distinct.len(), 6);
        for bad in ["nope=1", "svo_min_tracked", "svo_min_tracked=a", "init=1"] {
            assert!(ParamGrid::parse(&[bad.into()]).is_err(), "{bad}");
        }
        assert!(ParamGrid::parse(&["min_tracked=1".into(), "min_tracked=2".into()]).is_err());
    }

    #[test]
    fn scores_rank_completion_then_ate_then_keyframes() {
        let a = Score::of(&[result(true, Some(0.5), 10), result(false, Some(0.01), 1)]);
        let b = Score::of(&[result(true, Some(0.1), 10), result(true, Some(0.2), 50)]);
        assert_eq!(b.rank(&a), Ordering::Less, "more completed wins");
        let c = Score::of(&[result(true, Some(0.1), 10), result(true, Some(0.1), 20)]);
        assert_eq!(c.rank(&b), Ordering::Less, "then lower median ATE");
        let d = Score::of(&[result(true, Some(0.1), 5), result(true, Some(0.1), 20)]);
        assert_eq!(d.rank(&c), Ordering::Less, "then fewer keyframes");
        let e = Score::of(&[result(true, None, 1), result(true, None, 1)]);
        assert_eq!(c.rank(&e), Ordering::Less, "no ATE is worst");
    }

    #[test]
    fn best_config_toml_reads_back_as_overrides() {
        let c = Candidate {
            values: vec![
                ("svo_min_tracked".into(), 60.0),
                ("svo_min_disparity_px".into(), 22.5),
            ],
            score: Score::of(&[]),
            summary: Summary::of(&[]),
            results: vec![],
        };
        let dir = std::env::temp_dir().join(format!("rlvo-grid-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("best.toml");
        std::fs::write(&path, c.toml("best of 2\nscore x")).unwrap();
        let set = crate::run_config::read_overrides(&path).unwrap();
        let (cfg, _) = crate::run_config::config_and_policy("heuristic-svo", "gt", &set).unwrap();
        assert_eq!(cfg.svo_min_tracked, 60);
        assert_eq!(cfg.svo_min_disparity_px, 22.5);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
