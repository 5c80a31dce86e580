//! What a training run leaves on disk: resumable checkpoints of the trainer
//! ([`checkpoint`]) and the `agent-core` weight blobs exported from them
//! ([`blob`]: f32, and int8 calibrated on recorded rollouts).

pub mod blob;
pub mod checkpoint;
