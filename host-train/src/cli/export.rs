//! `rlvo export`: a training checkpoint -> an `agent-core` weight blob.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use crate::rl::export::blob::{export_checkpoint, export_int8_from_blob};

/// Weight storage of the exported blob.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Quant {
    /// Plain f32 weights (bit-exact reference path).
    F32,
    /// int8 weights calibrated on recorded rollouts.
    Int8,
}

/// Arguments of `rlvo export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Checkpoint written by `rlvo train`.
    #[arg(long, required_unless_present = "blob", conflicts_with = "blob")]
    pub checkpoint: Option<PathBuf>,
    /// An f32 agent blob to derive an int8 blob from (with `--quant int8`).
    #[arg(long)]
    pub blob: Option<PathBuf>,
    /// VO training config whose training frames calibrate a `--blob` (the
    /// checkpoint's own config is used with `--checkpoint`).
    #[arg(long, default_value = "models/agent_vo.toml")]
    pub config: PathBuf,
    /// Weight storage.
    #[arg(long, value_enum, default_value = "f32")]
    pub quant: Quant,
    /// Output blob.
    #[arg(long)]
    pub out: PathBuf,
}

/// Run `rlvo export`.
pub fn run(args: ExportArgs) -> Result<(), Box<dyn std::error::Error>> {
    let report = match (&args.checkpoint, &args.blob) {
        (Some(ckpt), _) => export_checkpoint(ckpt, args.quant == Quant::Int8, &args.out)?,
        (None, Some(blob)) if args.quant == Quant::Int8 => {
            export_int8_from_blob(blob, &args.config, &args.out)?
        }
        (None, Some(_)) => return Err("--blob derives int8 blobs: pass --quant int8".into()),
        (None, None) => return Err("pass --checkpoint or --blob".into()),
    };
    println!("{report}");
    Ok(())
}
