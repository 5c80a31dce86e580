//! The study's hard random sequences: procedural worlds with training-like
//! random motion and random photometrics, on seeds that neither training nor
//! validation can ever draw.
//!
//! Seed ranges ([`crate::synth`]): training `[0, 1_000_000)`, procedural
//! validation `[1_000_000, 9_000_000)`, the named suites `9_000_000 + k`
//! (k < 1,000). The study's sequences use `HARD_SEED_BASE + k` with
//! `HARD_SEED_BASE = 9_500_000`: inside the evaluation range, past every
//! suite seed, so [`SynthSpec::training`] and [`SynthSpec::validation`]
//! refuse them (test `hard_seeds_are_outside_training_and_validation`).

use crate::error::{Error, Result};
use crate::synth::rng::Rng;
use crate::synth::suites::SUITE_SEED_BASE;
use crate::synth::{tartanair_camera, Photometric, SynthSpec, WorldFamily, TRAIN_SEED_END};

/// First seed of the study's hard random sequences.
pub const HARD_SEED_BASE: u64 = 9_500_000;
/// Most hard sequences a study may ask for (keeps the range bounded).
pub const HARD_MAX: usize = 10_000;
/// Suite seeds are `SUITE_SEED_BASE + k` with `k` below this.
pub const SUITE_SEED_SPAN: u64 = 1_000;

const _: () = assert!(TRAIN_SEED_END <= SUITE_SEED_BASE);
const _: () = assert!(HARD_SEED_BASE >= SUITE_SEED_BASE + SUITE_SEED_SPAN);

/// The world of hard sequence `k`: the four families in turn.
pub fn hard_world(k: usize) -> WorldFamily {
    WorldFamily::ALL[k % WorldFamily::ALL.len()]
}

/// The seed of hard sequence `k`.
pub fn hard_seed(k: usize) -> u64 {
    HARD_SEED_BASE + k as u64
}

/// Whether `seed` lies in a range training or validation draws from.
pub fn is_training_or_validation_seed(seed: u64) -> bool {
    seed < SUITE_SEED_BASE
}

/// The named specs of the first `n` hard sequences, `frames` frames each:
/// random motion at 20 Hz in the family's style, random photometrics drawn
/// exactly as a training episode draws them (clean to hard), the 640x480
/// TartanAir-like camera.
pub fn hard_specs(n: usize, frames: usize) -> Result<Vec<(String, SynthSpec)>> {
    if n > HARD_MAX {
        return Err(Error::InvalidArgument(format!(
            "hard_sequences {n}: at most {HARD_MAX}"
        )));
    }
    if frames < 10 {
        return Err(Error::InvalidArgument(format!(
            "hard_frames {frames}: at least 10"
        )));
    }
    (0..n)
        .map(|k| {
            let (world, seed) = (hard_world(k), hard_seed(k));
            if is_training_or_validation_seed(seed) {
                return Err(Error::InvalidArgument(format!(
                    "hard seed {seed} lies in the training/validation range"
                )));
            }
            // the stream tag training uses for its photometrics
            let mut rng = Rng::derive(seed, 0x9407);
            let spec = SynthSpec {
                photometric: Photometric::random(&mut rng),
                frames,
                camera: tartanair_camera(),
                ..SynthSpec::new(world, seed)
            };
            Ok((format!("hard-{world}-{seed}"), spec))
        })
        .collect()
}
