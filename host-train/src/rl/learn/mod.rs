//! Learning: the masked rollout buffer and observation normalisation (always
//! built), and the burn actor-critic, its parameters in `agent-core`'s
//! layout, PPO and the training configuration (feature `train`).
//!
//! Depends on [`super::env`] only; export and checkpoints
//! ([`super::export`]) and the training run ([`super::session`]) build on it.

pub mod buffer;
pub mod normalizer;

#[cfg(feature = "train")]
pub mod actor_params;
#[cfg(feature = "train")]
pub mod grad_clip;
#[cfg(feature = "train")]
pub mod model;
#[cfg(feature = "train")]
pub mod ppo;
#[cfg(feature = "train")]
pub mod train_config;
#[cfg(feature = "train")]
pub mod weights;
