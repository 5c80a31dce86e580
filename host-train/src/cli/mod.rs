//! The `rlvo` command line: one subcommand per module.

pub mod demo;
pub mod eval;
pub mod firmware;
pub mod plot;
pub mod record;

use clap::{Parser, Subcommand};

/// rlvo: reinforcement-learning-steered monocular visual odometry.
#[derive(Parser, Debug)]
#[command(name = "rlvo", version, about)]
pub struct Cli {
    /// The subcommand to run.
    #[command(subcommand)]
    pub command: Command,
}

/// All subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the default demo (nothing to download).
    Demo(demo::DemoArgs),
    /// Evaluate an estimated trajectory against ground truth (ATE, RPE, drift).
    Eval(eval::EvalArgs),
    /// Plot an estimated trajectory against ground truth (top-down PNG).
    Plot(plot::PlotArgs),
    /// Run the onboard firmware loop on the host over a replay (per-frame report).
    Firmware(firmware::FirmwareArgs),
    /// Record a dataset sequence into a compact replay file for the firmware.
    Record(record::RecordArgs),
}

/// Run the parsed command line.
pub fn run(cli: Cli) -> Result<(), Box<dyn std::error::Error>> {
    match cli.command {
        Command::Demo(a) => demo::run(&a)?,
        Command::Eval(a) => {
            eval::run(&a)?;
        }
        Command::Plot(a) => plot::run(&a)?,
        Command::Firmware(a) => firmware::run(&a)?,
        Command::Record(a) => record::run(&a)?,
    }
    Ok(())
}
