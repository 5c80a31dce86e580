//! Reinforcement learning of the VO agent, folded by concept:
//!
//! - [`mod@env`]: the environment interface and the environments (VO, CartPole,
//!   the keypoint task), always built;
//! - [`learn`]: the rollout buffer and normaliser (always built), and the
//!   burn network, PPO and the training configuration (feature `train`);
//! - [`export`]: checkpoints and the exported agent blobs (feature `train`);
//! - [`session`]: one training run (envs, trainer, validation, checkpoints,
//!   [`metrics`] and their [`plot`]), feature `train`.
//!
//! Imports only go down that list (`env` <- `learn` <- `export` <-
//! `session`); [`rng`], [`plot`] and [`checkpoint_format`] (the
//! checkpoint file's framing, always built so its checks are tested without
//! burn) are leaves every layer may use.

pub mod checkpoint_format;
pub mod env;
pub mod learn;
pub mod plot;
pub mod rng;

#[cfg(feature = "train")]
pub mod export;
#[cfg(feature = "train")]
pub mod metrics;
#[cfg(feature = "train")]
pub mod session;
