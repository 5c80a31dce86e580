//! `rlvo study`: the policies of a study file on every held-out set, written
//! to one markdown document (`docs/results/study.md` by default), atomically
//! ([`crate::atomic_file`]).

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use crate::atomic_file::write_atomic;
use crate::error::{Error, Result};
use crate::study::report::{markdown, Provenance};
use crate::study::{run as run_study, StudyConfig};

/// Arguments of `rlvo study`.
#[derive(Args, Debug, Clone)]
pub struct StudyArgs {
    /// The study file: sets to run and `[[policy]]` entries.
    #[arg(long, default_value = "configs/study.toml")]
    pub config: PathBuf,
    /// Output markdown (written to a temporary file, then renamed).
    #[arg(long, default_value = "docs/results/study.md")]
    pub out: PathBuf,
    /// Optional JSON of every run (same atomic write).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Threads for the sequences.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The commit of the working tree (`+changes` when it has uncommitted
/// edits), or "unknown" outside a git checkout.
fn commit() -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "--short=9", "HEAD"]) {
        Some(c) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("`{c}` (+ uncommitted changes)")
            } else {
                format!("`{c}`")
            }
        }
        None => "unknown".into(),
    }
}

/// "N-core x86_64 host (model)" from /proc/cpuinfo where there is one.
fn host() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    format!("{cores}-core {} host ({model})", std::env::consts::ARCH)
}

/// Today's UTC date, `YYYY-MM-DD HH:MM UTC`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // civil from days (Howard Hinnant's algorithm)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        rem / 3_600,
        rem % 3_600 / 60
    )
}

/// Run `rlvo study`.
pub fn run(args: &StudyArgs) -> Result<()> {
    let cfg = StudyConfig::load(&args.config)?;
    // the tree as it was when the measurement started
    let commit = commit();
    let t0 = Instant::now();
    println!(
        "study: {} policies ({}), {} thread(s)",
        cfg.policy.len(),
        cfg.policy
            .iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        args.jobs
    );
    let result = run_study(&cfg, args.jobs, !args.quiet)?;
    for set in &result.sets {
        match &set.skipped {
            Some(why) => println!("{}: {why}", set.name),
            None => println!("{}: {} sequences", set.name, set.sequences.len()),
        }
    }
    let prov = Provenance {
        command: format!(
            "rlvo study --config {} --jobs {}",
            args.config.display(),
            args.jobs
        ),
        commit,
        host: host(),
        date: utc_now(),
        wall_s: t0.elapsed().as_secs_f64(),
    };
    let md = markdown(&result, &prov);
    write_atomic(&args.out, md.as_bytes())?;
    if let Some(path) = &args.json {
        let json = serde_json::to_string_pretty(&result).map_err(|source| Error::Json {
            path: path.clone(),
            source,
        })?;
        write_atomic(path, json.as_bytes())?;
    }
    println!("wrote {}", args.out.display());
    Ok(())
}
