//! Per-iteration training metrics: CSV and JSONL logs (resumable: a resumed
//! run drops the rows of iterations it will redo) and a training-curve PNG.
//!
//! Every `metrics.jsonl` line carries the CRC-32 of the rest of its JSON
//! object (`"crc32":"xxxxxxxx"`, last key), verified when a resumed run
//! reads the history back: a changed value is an error naming the line,
//! only a torn last line (a crash mid-write) is dropped. `metrics.csv` is
//! rewritten from the verified history on resume. A resume needs the
//! history: `metrics.jsonl` missing or ending before the checkpoint's
//! iteration is an error, never a CSV cut back to its header. Logs written
//! before the checksum (no line has one) are read unverified.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::learn::ppo::IterationStats;
use super::plot::{Panel, Plot};
use crate::atomic_file::write_atomic;
use crate::error::{Error, Result};

/// CSV column names, in order.
pub const CSV_COLUMNS: &[&str] = &[
    "iteration",
    "env_steps",
    "lr",
    "imitation",
    "mean_reward",
    "valid_fraction",
    "keyframe_rate",
    "keyframe_inserted_rate",
    "grid_20",
    "grid_25",
    "grid_30",
    "grid_35",
    "grid_40",
    "episodes",
    "failures",
    "mean_episode_return",
    "mean_episode_length",
    "mean_e_tran",
    "entropy",
    "approx_kl",
    "clip_fraction",
    "value_loss",
    "policy_loss",
    "grad_norm",
    "env_steps_per_s",
    "time_env_s",
    "time_vo_cpu_s",
    "time_render_cpu_s",
    "time_network_s",
    "time_actor_cpu_s",
    "time_update_s",
    "validation_ate",
    "validation_failures",
    "time_prepare_s",
];

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// One CSV row for `s`.
pub fn csv_row(s: &IterationStats) -> String {
    let g = s.grid_histogram;
    [
        s.iteration.to_string(),
        s.env_steps.to_string(),
        s.lr.to_string(),
        u8::from(s.imitation).to_string(),
        s.mean_reward.to_string(),
        s.valid_fraction.to_string(),
        s.keyframe_rate.to_string(),
        s.keyframe_inserted_rate.to_string(),
        g[0].to_string(),
        g[1].to_string(),
        g[2].to_string(),
        g[3].to_string(),
        g[4].to_string(),
        s.episodes.to_string(),
        s.failures.to_string(),
        opt(s.mean_episode_return),
        opt(s.mean_episode_length),
        opt(s.mean_e_tran),
        s.entropy.to_string(),
        s.approx_kl.to_string(),
        s.clip_fraction.to_string(),
        s.value_loss.to_string(),
        s.policy_loss.to_string(),
        s.grad_norm.to_string(),
        s.env_steps_per_s.to_string(),
        s.time_env_s.to_string(),
        s.time_vo_cpu_s.to_string(),
        s.time_render_cpu_s.to_string(),
        s.time_network_s.to_string(),
        s.time_actor_cpu_s.to_string(),
        s.time_update_s.to_string(),
        opt(s.validation_ate),
        opt(s.validation_failures),
        s.time_prepare_s.to_string(),
    ]
    .join(",")
}

/// Key of the checksum appended to every JSONL object.
const CRC_KEY: &str = ",\"crc32\":\"";

/// The JSONL line of `s`: its JSON object with the CRC-32 of that object's
/// text appended as a last key.
pub fn jsonl_line(s: &IterationStats) -> String {
    let body = serde_json::to_string(s).unwrap_or_else(|_| "{}".into());
    let crc = agent_core::crc32(body.as_bytes());
    let open = body.strip_suffix('}').unwrap_or(&body);
    format!("{open}{CRC_KEY}{crc:08x}\"}}")
}

/// Parse a JSONL line and verify its checksum (`legacy`: lines without one
/// are accepted).
fn parse_line(line: &str, legacy: bool) -> std::result::Result<IterationStats, String> {
    match line.rfind(CRC_KEY) {
        Some(at) => {
            let tail = &line[at + CRC_KEY.len()..];
            let stored = tail
                .strip_suffix("\"}")
                .and_then(|hex| u32::from_str_radix(hex, 16).ok())
                .ok_or("unreadable checksum")?;
            let body = format!("{}}}", &line[..at]);
            if agent_core::crc32(body.as_bytes()) != stored {
                return Err("checksum mismatch: the line was changed or damaged".into());
            }
        }
        None if legacy => {}
        None => return Err("no checksum".into()),
    }
    serde_json::from_str::<IterationStats>(line).map_err(|e| e.to_string())
}

/// The metrics files of one run directory.
pub struct MetricsLog {
    csv: PathBuf,
    jsonl: PathBuf,
    png: PathBuf,
    history: Vec<IterationStats>,
}

impl MetricsLog {
    /// Open the logs in `dir` (`metrics.csv`, `metrics.jsonl`, `curve.png`).
    /// Rows of iterations `>= keep_below` (work a resumed run redoes) are
    /// dropped; a fresh run passes 0. A resumed run (`keep_below > 0`) needs
    /// the verified rows of iterations `0..keep_below`.
    pub fn open(dir: &Path, keep_below: usize) -> Result<MetricsLog> {
        fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let mut log = MetricsLog {
            csv: dir.join("metrics.csv"),
            jsonl: dir.join("metrics.jsonl"),
            png: dir.join("curve.png"),
            history: Vec::new(),
        };
        if keep_below > 0 {
            let text = fs::read_to_string(&log.jsonl).map_err(|e| Error::io(&log.jsonl, e))?;
            let lines = text.lines().count();
            let legacy = !text.contains(CRC_KEY);
            for (n, line) in text.lines().enumerate() {
                if line.trim().is_empty() {
                    continue;
                }
                match parse_line(line, legacy) {
                    Ok(s) if s.iteration < keep_below => log.history.push(s),
                    Ok(_) => {}
                    // A line torn by a crash can only be the last one: skip it.
                    Err(_) if n + 1 == lines && !text.ends_with('\n') => {}
                    Err(e) => {
                        return Err(Error::Malformed {
                            path: log.jsonl.clone(),
                            line: n + 1,
                            msg: format!("metrics line: {e}"),
                        })
                    }
                }
            }
            let contiguous = log.history.len() == keep_below
                && log
                    .history
                    .iter()
                    .enumerate()
                    .all(|(i, s)| s.iteration == i);
            if !contiguous {
                return Err(Error::Malformed {
                    path: log.jsonl.clone(),
                    line: 0,
                    msg: format!(
                        "the checkpoint is at iteration {keep_below}, but the metrics hold \
                         iterations {:?}: the history is incomplete (restore the file, or \
                         start over with --overwrite)",
                        log.history.iter().map(|s| s.iteration).collect::<Vec<_>>()
                    ),
                });
            }
        }
        log.rewrite()?;
        Ok(log)
    }

    fn rewrite(&self) -> Result<()> {
        let mut csv = CSV_COLUMNS.join(",");
        csv.push('\n');
        let mut jsonl = String::new();
        for s in &self.history {
            csv.push_str(&csv_row(s));
            csv.push('\n');
            jsonl.push_str(&jsonl_line(s));
            jsonl.push('\n');
        }
        write_atomic(&self.csv, csv.as_bytes())?;
        write_atomic(&self.jsonl, jsonl.as_bytes())
    }

    fn append(path: &Path, line: &str) -> Result<()> {
        let mut f = fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        writeln!(f, "{line}").map_err(|e| Error::io(path, e))
    }

    /// Record one iteration (appends to both logs, redraws the curve).
    pub fn record(&mut self, s: &IterationStats) -> Result<()> {
        Self::append(&self.csv, &csv_row(s))?;
        Self::append(&self.jsonl, &jsonl_line(s))?;
        self.history.push(s.clone());
        self.plot()
    }

    /// All recorded iterations.
    pub fn history(&self) -> &[IterationStats] {
        &self.history
    }

    /// Draw `curve.png` from the history.
    pub fn plot(&self) -> Result<()> {
        let series = |f: &dyn Fn(&IterationStats) -> Option<f64>| -> Vec<(f64, f64)> {
            self.history
                .iter()
                .filter_map(|s| f(s).map(|y| (s.env_steps as f64, y)))
                .collect()
        };
        let plot = Plot {
            panels: vec![
                Panel::new("MEAN REWARD", series(&|s| Some(f64::from(s.mean_reward)))),
                Panel::new(
                    "EPISODE RETURN",
                    series(&|s| s.mean_episode_return.map(f64::from)),
                ),
                Panel::new(
                    "VALID FRACTION",
                    series(&|s| Some(f64::from(s.valid_fraction))),
                ),
                Panel::new(
                    "KEYFRAME RATE",
                    series(&|s| Some(f64::from(s.keyframe_rate))),
                ),
                Panel::new("ENTROPY", series(&|s| Some(f64::from(s.entropy)))),
                Panel::new("VALIDATION ATE", series(&|s| s.validation_ate)),
            ],
            x_label: "ENV STEPS",
        };
        let png = plot.render_png().map_err(|msg| Error::Plot {
            path: self.png.clone(),
            msg,
        })?;
        write_atomic(&self.png, &png)
    }
}
