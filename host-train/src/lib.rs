//! `host-train`: everything of rlvo that runs on a host with std.
//!
//! Datasets and trajectory files ([`dataset`], [`trajectory`]), evaluation
//! ([`eval`]), synthetic worlds and sequences ([`synth`]), the VO runner
//! ([`runner`]) and its many-sequence scoreboard ([`suite_eval`]), the
//! heuristic grid search ([`grid_search`]), the study of policies on the
//! held-out sets ([`study`]), reinforcement learning of the
//! agent ([`rl`]) and its [`ablation`]s, and the `rlvo` CLI's commands
//! ([`cli`]).
#![forbid(unsafe_code)]

pub mod ablation;
pub mod agent_policy;
pub mod atomic_file;
pub mod cli;
pub mod dataset;
pub mod demo;
pub mod error;
pub mod eval;
pub mod grid_search;
pub mod perturb;
pub mod plot;
pub mod replay_frames;
pub mod rl;
pub mod run_config;
pub mod runner;
pub mod study;
pub mod suite_eval;
pub mod synth;
#[cfg(test)]
mod testutil;
mod textfile;
pub mod trajectory;

pub use error::{Error, Result};
pub use trajectory::{Trajectory, TrajectoryFormat};
