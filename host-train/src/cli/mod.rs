//! The `rlvo` command line: one subcommand per module.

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
pub enum Command {}

/// Run the parsed command line.
pub fn run(cli: Cli) -> Result<(), Box<dyn std::error::Error>> {
    match cli.command {}
}
