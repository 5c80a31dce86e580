//! `rlvo export`: a training checkpoint -> an `agent-core` weight blob.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use crate::rl::export::export_checkpoint;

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
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Weight storage.
    #[arg(long, value_enum, default_value = "f32")]
    pub quant: Quant,
    /// Output blob.
    #[arg(long)]
    pub out: PathBuf,
}

/// Run `rlvo export`.
pub fn run(args: ExportArgs) -> Result<(), Box<dyn std::error::Error>> {
    let report = export_checkpoint(&args.checkpoint, args.quant == Quant::Int8, &args.out)?;
    println!("{report}");
    Ok(())
}
