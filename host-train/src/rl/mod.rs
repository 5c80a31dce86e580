//! Reinforcement learning of the VO agent: the environment interface, the
//! masked rollout buffer and observation normalisation (always built), and
//! the burn network and PPO trainer (feature `train`).

pub mod buffer;
pub mod cartpole;
pub mod env;
pub mod keypoint_task;
pub mod normalizer;
pub mod plot;
pub mod reward;
pub mod rng;
pub mod synth_source;
pub mod vo_env;
pub mod vo_eval;

#[cfg(feature = "train")]
pub mod actor_params;
#[cfg(feature = "train")]
pub mod checkpoint;
#[cfg(feature = "train")]
pub mod export;
#[cfg(feature = "train")]
pub mod grad_clip;
#[cfg(feature = "train")]
pub mod metrics;
#[cfg(feature = "train")]
pub mod model;
#[cfg(feature = "train")]
pub mod ppo;
#[cfg(feature = "train")]
pub mod session;
#[cfg(feature = "train")]
pub mod train_config;
#[cfg(feature = "train")]
pub mod weights;
