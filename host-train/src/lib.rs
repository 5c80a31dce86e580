//! `host-train`: everything of rlvo that runs on a host with std.
//!
//! Datasets and trajectory files ([`dataset`], [`trajectory`]), evaluation
//! ([`eval`]), and the `rlvo` CLI's commands ([`cli`]).
#![forbid(unsafe_code)]

pub mod cli;
