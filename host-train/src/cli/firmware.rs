//! `rlvo firmware`: run the onboard loop (`firmware_sim`) on the host over a
//! replay, with the per-frame report (VO / agent time, stage, decision),
//! totals and static memory, as the Cortex-M7 image prints them.

use std::path::PathBuf;

use clap::Args;
use firmware_sim::firmware::{write_frame_line, write_totals_line};
use firmware_sim::host::{random_policy_blob, run_host, synthetic_wall_replay};

use crate::error::{Error, Result};

/// Most frames `--synthetic` renders (320x240 each, held in memory: about
/// 77 MB and a few minutes of host loop at the limit).
pub const MAX_SYNTHETIC_FRAMES: u32 = 1000;

/// Arguments of `rlvo firmware`.
#[derive(Args, Debug)]
pub struct FirmwareArgs {
    /// Replay file (from `rlvo record`).
    #[arg(long, conflicts_with = "synthetic")]
    pub replay: Option<PathBuf>,
    /// Use the built-in synthetic wall replay of N frames at 320x240 instead
    /// (at most 1000).
    #[arg(long, value_name = "N")]
    pub synthetic: Option<u32>,
    /// Agent weight blob (f32 or int8, from its header; e.g.
    /// `models/agent_vo_int8.postcard`).
    #[arg(long, conflicts_with = "random_policy")]
    pub blob: Option<PathBuf>,
    /// Use an untrained, randomly initialised policy with this seed instead.
    #[arg(long, value_name = "SEED")]
    pub random_policy: Option<u64>,
    /// Write the telemetry stream (COBS-framed postcard) here.
    #[arg(long)]
    pub telemetry: Option<PathBuf>,
    /// Write the replay and blob used to DIR/seq.replay and DIR/policy.blob
    /// (to run the same inputs on the QEMU firmware).
    #[arg(long, value_name = "DIR")]
    pub save_inputs: Option<PathBuf>,
    /// Override VO configuration values, e.g. `--set max_features=120`
    /// (the QEMU image takes the same `NAME=VALUE` words after its
    /// telemetry path).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
}

fn write(path: &std::path::Path, bytes: &[u8]) -> Result<()> {
    crate::atomic_file::write_atomic(path, bytes)
}

fn replay_error(path: impl Into<PathBuf>) -> impl FnOnce(firmware_sim::Error) -> Error {
    let path = path.into();
    move |source| Error::Replay { path, source }
}

/// A host-loop error, blamed on the input it comes from: the blob for a
/// rejected blob, the replay for everything else.
fn run_error(replay: PathBuf, blob: PathBuf) -> impl FnOnce(firmware_sim::Error) -> Error {
    move |source| match source {
        firmware_sim::Error::Blob(source) => Error::Blob { path: blob, source },
        source => Error::Replay {
            path: replay,
            source,
        },
    }
}

/// Run the host loop and print its report.
pub fn run(args: &FirmwareArgs) -> Result<()> {
    let replay = match (&args.replay, args.synthetic) {
        (Some(p), _) => std::fs::read(p).map_err(|e| Error::io(p, e))?,
        (None, Some(n)) if n > MAX_SYNTHETIC_FRAMES => {
            return Err(Error::Limit {
                what: "--synthetic".into(),
                value: n.into(),
                limit: MAX_SYNTHETIC_FRAMES.into(),
            })
        }
        (None, Some(n)) => synthetic_wall_replay(320, 240, n).map_err(replay_error("synthetic"))?,
        (None, None) => {
            return Err(Error::InvalidArgument(
                "give --replay FILE or --synthetic N".into(),
            ))
        }
    };
    let blob = match (&args.blob, args.random_policy) {
        (Some(p), _) => std::fs::read(p).map_err(|e| Error::io(p, e))?,
        (None, Some(seed)) => random_policy_blob(seed).map_err(replay_error("random policy"))?,
        (None, None) => {
            return Err(Error::InvalidArgument(
                "give --blob FILE or --random-policy SEED".into(),
            ))
        }
    };
    if let Some(dir) = &args.save_inputs {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        write(&dir.join("seq.replay"), &replay)?;
        write(&dir.join("policy.blob"), &blob)?;
    }
    let source = args.replay.clone().unwrap_or_else(|| "synthetic".into());
    let blob_source = args.blob.clone().unwrap_or_else(|| "random policy".into());
    let kind = match firmware_sim::firmware::blob_quantisation(&blob) {
        Ok(agent_core::Quantisation::Int8) => "int8",
        Ok(agent_core::Quantisation::F32) => "f32",
        Err(_) => "invalid",
    };
    // the defaults sized for the replay's frames, as on the Cortex-M7 image
    let mut config = firmware_sim::host::replay_config(&replay)
        .map_err(run_error(source.clone(), blob_source.clone()))?;
    for kv in &args.set {
        crate::run_config::Override::from_flag(kv)?.apply(&mut config)?;
    }
    let run = run_host(&replay, &blob, config).map_err(run_error(source, blob_source))?;
    let cam = run.header.camera;
    println!(
        "replay: {}x{}, {} frames; blob {} bytes ({kind})",
        cam.width,
        cam.height,
        run.header.frame_count,
        blob.len()
    );
    // times in nanoseconds: 1000 ticks a microsecond
    let mut line = String::new();
    for f in &run.frames {
        line.clear();
        let _ = write_frame_line(&mut line, f, 1000);
        println!("{line}");
    }
    line.clear();
    let _ = write_totals_line(&mut line, &run.totals, 1000);
    println!("{line}");
    let m = run.memory;
    println!(
        "memory: state {} B, VO storage {} B, model {} B, frame buffer {} B; total {} B",
        m.state,
        m.storage,
        m.model,
        m.frame_buf,
        m.total()
    );
    if let Some(p) = &args.telemetry {
        write(p, &run.telemetry)?;
    }
    Ok(())
}
