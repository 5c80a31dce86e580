//! The demo's built-in data: a short synthetic sequence (an office or hall
//! world flown along random motion from a fixed procedural validation seed,
//! never a training one; EuRoC-sized pinhole frames) and the shipped agent
//! blobs, built into the binary so `rlvo demo` needs no file.

use vo_core::Camera;

use crate::error::Result;
use crate::synth::{SynthSequence, SynthSpec, WorldFamily, TRAIN_SEED_END};

/// Seed of the demo's world and motion: procedural validation range
/// `[TRAIN_SEED_END, SUITE_SEED_BASE)`, so the demo never shows a training
/// sequence nor an evaluation-suite one.
pub const DEMO_SEED: u64 = TRAIN_SEED_END + 17;
const _: () = assert!(DEMO_SEED < crate::synth::suites::SUITE_SEED_BASE);

/// The demo camera: EuRoC cam0's size and focal length, ideal pinhole.
pub fn demo_camera() -> Camera {
    Camera::pinhole(752, 480, 458.654, 457.296, 367.215, 248.375)
}

/// The demo world families.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum DemoWorld {
    /// Office room (TUM fr1 / EuRoC Vicon room like).
    Office,
    /// Machine hall (EuRoC MH like).
    Hall,
}

/// The demo's sequence.
pub fn demo_sequence(world: DemoWorld, frames: usize) -> Result<SynthSequence> {
    let family = match world {
        DemoWorld::Office => WorldFamily::Office,
        DemoWorld::Hall => WorldFamily::Hall,
    };
    SynthSequence::new(
        SynthSpec::new(family, DEMO_SEED)
            .with_frames(frames)
            .with_camera(demo_camera()),
    )
}

/// The shipped agent blobs (`models/`), built in so the demo needs no file.
pub const SHIPPED_AGENTS: [(&str, &[u8]); 2] = [
    (
        "agent_vo_f32",
        include_bytes!("../../models/agent_vo_f32.postcard"),
    ),
    (
        "agent_vo_int8",
        include_bytes!("../../models/agent_vo_int8.postcard"),
    ),
];
