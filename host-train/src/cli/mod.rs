//! The `rlvo` command line: one subcommand per module.

pub mod demo;
pub mod eval;
pub mod firmware;
pub mod grid_search;
pub mod plot;
pub mod record;
pub mod run;
pub mod study;
pub mod synth;

use clap::{Parser, Subcommand};

#[cfg(feature = "train")]
pub mod export;
#[cfg(feature = "train")]
pub mod rl_bench;
#[cfg(feature = "train")]
pub mod rl_eval;
#[cfg(feature = "train")]
pub mod train;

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
    /// Render synthetic sequences (worlds + motion) to disk.
    Synth(synth::SynthArgs),
    /// Train the agent with PPO (`--config train.toml [--resume]`).
    #[cfg(feature = "train")]
    Train(train::TrainArgs),
    /// Export a training checkpoint to an agent weight blob.
    #[cfg(feature = "train")]
    Export(export::ExportArgs),
    /// Agent vs random vs heuristic on the held-out VO clips of a config.
    #[cfg(feature = "train")]
    RlEval(rl_eval::RlEvalArgs),
    /// Rollout throughput (env-steps/s) of a VO config with its breakdown.
    #[cfg(feature = "train")]
    RlBench(rl_bench::RlBenchArgs),
    /// Run the VO over a dataset (TUM trajectory + per-frame stats CSV) or
    /// over a synthetic evaluation suite (`--suite`: results table).
    Run(run::RunArgs),
    /// Run the onboard firmware loop on the host over a replay (per-frame report).
    Firmware(firmware::FirmwareArgs),
    /// Record a dataset sequence into a compact replay file for the firmware.
    Record(record::RecordArgs),
    /// Grid search of the VO heuristic's thresholds on procedural training
    /// sequences; writes the best configuration (TOML + JSON).
    GridSearch(grid_search::GridSearchArgs),
    /// Policies (agent blobs and rules) on every held-out set with the
    /// reference's protocol; writes the study document.
    Study(study::StudyArgs),
    /// Train, export, rl-eval and rl-bench need the `train` feature (burn);
    /// without it they say how to get it.
    #[cfg(not(feature = "train"))]
    #[command(external_subcommand)]
    NeedsTrain(Vec<String>),
}

/// The subcommands that exist only with the `train` feature.
#[cfg(not(feature = "train"))]
const TRAIN_COMMANDS: [&str; 4] = ["train", "export", "rl-eval", "rl-bench"];

/// The error of a subcommand this build does not have.
#[cfg(not(feature = "train"))]
fn needs_train(args: &[String]) -> Box<dyn std::error::Error> {
    let name = args.first().map(String::as_str).unwrap_or("");
    if TRAIN_COMMANDS.contains(&name) {
        format!(
            "`rlvo {name}` needs the `train` feature (PPO on burn), which this binary was built \
             without; build with the default features, e.g. \
             `cargo run --release -p host-train --bin rlvo -- {name} ...`"
        )
        .into()
    } else {
        format!("unknown subcommand `{name}` (see `rlvo --help`)").into()
    }
}

/// Run the parsed command line.
pub fn run(cli: Cli) -> Result<(), Box<dyn std::error::Error>> {
    match cli.command {
        Command::Demo(a) => demo::run(&a)?,
        Command::Eval(a) => {
            eval::run(&a)?;
        }
        Command::Plot(a) => plot::run(&a)?,
        Command::Synth(args) => synth::run(args)?,
        #[cfg(feature = "train")]
        Command::Train(args) => train::run(args)?,
        #[cfg(feature = "train")]
        Command::Export(args) => export::run(args)?,
        #[cfg(feature = "train")]
        Command::RlEval(args) => rl_eval::run_eval(args)?,
        #[cfg(feature = "train")]
        Command::RlBench(args) => rl_bench::run(args)?,
        Command::Run(a) => run::run(&a)?,
        Command::Firmware(a) => firmware::run(&a)?,
        Command::Record(a) => record::run(&a)?,
        Command::GridSearch(a) => grid_search::run(&a)?,
        Command::Study(a) => study::run(&a)?,
        #[cfg(not(feature = "train"))]
        Command::NeedsTrain(args) => return Err(needs_train(&args)),
    }
    Ok(())
}
