//! Synthetic episodes for the VO env: every training episode is a new random
//! world and trajectory from [`crate::synth`] (training seeds only), rendered
//! lazily frame by frame at the training resolution; validation uses fixed
//! held-out seeds (see `docs/synthetic-worlds.md` for the split).

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use vo_core::Camera;

use crate::error::{Error, Result};
use crate::rl::rng::Rng;
use crate::synth::{
    suites, tartanair_camera, SynthSequence, SynthSpec, WorldFamily, TRAIN_SEED_END,
};

/// The `[vo.synth]` section: synthetic training and validation sequences.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SynthEnvConfig {
    /// World families to draw from (`office`, `hall`, `street`, `clutter`).
    pub worlds: Vec<String>,
    /// Frames per training episode (one whole sequence).
    pub frames: usize,
    /// Scale of the 640x480 TartanAir-like camera (0.5: 320x240).
    pub scale: f64,
    /// Training seeds `[start, end)`, inside `[0, 1_000_000)`.
    pub train_seeds: [u64; 2],
    /// Number of held-out validation sequences.
    pub validation_sequences: usize,
    /// Seed of the first validation sequence (then +1 each), inside
    /// `[1_000_000, 9_000_000)`.
    pub validation_seed: u64,
    /// Frames per validation sequence.
    pub validation_frames: usize,
    /// Frame rates a training episode is rendered at, one drawn per episode
    /// (frame-rate augmentation: the same kind of trajectory at a higher
    /// rate moves less per frame, so training also sees the slow, hovering
    /// regime of real flights, where keyframes are rare). Validation keeps
    /// the generator's 20 Hz.
    pub fps: Vec<f64>,
    /// Frame rates per world family, replacing `fps` for that family (e.g.
    /// `street = [10.0]`: driving at a car camera's 10 Hz while the indoor
    /// families keep `fps`); its validation and calibration sequences use
    /// the family's first rate.
    pub world_fps: BTreeMap<String, Vec<f64>>,
    /// Pre-rendered training sequences held in memory (0: every episode
    /// renders a new sequence frame by frame as the VO consumes it). With a
    /// pool, episodes replay pool sequences (each with its own decisions)
    /// and `pool_refresh` of them are replaced by new draws before every
    /// iteration (`rl/env/prerendered.rs`).
    pub pool: usize,
    /// Pool sequences replaced before each iteration (1..=`pool`).
    pub pool_refresh: usize,
}

impl Default for SynthEnvConfig {
    fn default() -> Self {
        SynthEnvConfig {
            worlds: WorldFamily::ALL
                .iter()
                .map(|w| w.name().to_string())
                .collect(),
            frames: 100,
            scale: 0.5,
            train_seeds: [0, TRAIN_SEED_END],
            validation_sequences: 8,
            validation_seed: TRAIN_SEED_END,
            validation_frames: 100,
            fps: vec![20.0],
            world_fps: BTreeMap::new(),
            pool: 0,
            pool_refresh: 0,
        }
    }
}

/// Draws training sequences and builds the validation ones.
#[derive(Clone, Debug)]
pub struct SynthEpisodes {
    worlds: Vec<WorldFamily>,
    camera: Camera,
    config: SynthEnvConfig,
}

impl SynthEpisodes {
    /// Check `config` and resolve its world names.
    pub fn new(config: &SynthEnvConfig) -> Result<SynthEpisodes> {
        let worlds = config
            .worlds
            .iter()
            .map(|w| w.parse())
            .collect::<Result<Vec<WorldFamily>>>()?;
        let bad = |m: String| Err(Error::InvalidArgument(format!("vo.synth: {m}")));
        if worlds.is_empty() {
            return bad("`worlds` is empty".into());
        }
        let [a, b] = config.train_seeds;
        if !(a < b && b <= TRAIN_SEED_END) {
            return bad(format!(
                "train_seeds [{a}, {b}) must be a non-empty range inside [0, {TRAIN_SEED_END})"
            ));
        }
        let v0 = config.validation_seed;
        let v1 = v0.saturating_add(config.validation_sequences as u64);
        if v0 < TRAIN_SEED_END || v1 > suites::SUITE_SEED_BASE {
            return bad(format!(
                "validation seeds [{v0}, {v1}) must lie inside [{TRAIN_SEED_END}, {})",
                suites::SUITE_SEED_BASE
            ));
        }
        if config.frames < 2 || config.validation_frames < 2 {
            return bad("sequences need at least 2 frames".into());
        }
        if !(config.scale.is_finite() && config.scale > 0.0 && config.scale <= 2.0) {
            return bad(format!("scale {} must be in (0, 2]", config.scale));
        }
        if config.fps.iter().any(|f| !(f.is_finite() && *f > 0.0)) {
            return bad(format!("fps {:?}: every rate must be positive", config.fps));
        }
        for (name, rates) in &config.world_fps {
            let world: WorldFamily = name.parse()?;
            if !worlds.contains(&world) {
                return bad(format!(
                    "world_fps.{name}: `{name}` is not one of `worlds` {:?}",
                    config.worlds
                ));
            }
            if rates.is_empty() || rates.iter().any(|f| !(f.is_finite() && *f > 0.0)) {
                return bad(format!(
                    "world_fps.{name} = {rates:?}: give at least one rate, every rate positive"
                ));
            }
        }
        let camera = tartanair_camera().scaled(config.scale);
        // every env draws worlds that use any texture: bake them up front
        crate::synth::texture::bake_all();
        Ok(SynthEpisodes {
            worlds,
            camera,
            config: config.clone(),
        })
    }

    /// The camera every sequence is rendered with.
    pub fn camera(&self) -> Camera {
        self.camera
    }

    /// Frames per training sequence.
    pub fn frames(&self) -> usize {
        self.config.frames
    }

    /// A new random training sequence (world and seed drawn from `rng`).
    pub fn draw(&self, rng: &mut Rng) -> Result<SynthSequence> {
        let [a, b] = self.config.train_seeds;
        let seed = a + rng.below((b - a) as usize) as u64;
        let world = self.worlds[rng.below(self.worlds.len())];
        let mut spec =
            SynthSpec::training(world, seed, self.config.frames)?.with_camera(self.camera);
        // one rate draws nothing, so a single-rate config keeps the
        // episode stream it had before rates could be drawn
        let rates = self
            .config
            .world_fps
            .get(world.name())
            .unwrap_or(&self.config.fps);
        match rates.as_slice() {
            [] => {}
            [fps] => spec.fps = *fps,
            rates => spec.fps = rates[rng.below(rates.len())],
        }
        SynthSequence::new(spec)
    }

    /// `n` fixed sequences of the training range (worlds in turn, the first
    /// seeds of the range, 20 Hz): what an int8 export calibrates on.
    pub fn calibration(&self, n: usize) -> Result<Vec<Arc<SynthSequence>>> {
        let [first, _] = self.config.train_seeds;
        self.in_turn(n, first, self.config.frames, SynthSpec::training)
    }

    /// The held-out validation sequences (worlds in turn).
    pub fn validation(&self) -> Result<Vec<Arc<SynthSequence>>> {
        self.in_turn(
            self.config.validation_sequences,
            self.config.validation_seed,
            self.config.validation_frames,
            SynthSpec::validation,
        )
    }

    /// `n` sequences of `frames` frames, worlds in turn, seeds from `first`.
    fn in_turn(
        &self,
        n: usize,
        first: u64,
        frames: usize,
        spec: fn(WorldFamily, u64, usize) -> Result<SynthSpec>,
    ) -> Result<Vec<Arc<SynthSequence>>> {
        (0..n)
            .map(|k| {
                let world = self.worlds[k % self.worlds.len()];
                let mut spec = spec(world, first + k as u64, frames)?.with_camera(self.camera);
                // a family with its own rates is held out at its first one
                if let Some(&fps) = self
                    .config
                    .world_fps
                    .get(world.name())
                    .and_then(|r| r.first())
                {
                    spec.fps = fps;
                }
                SynthSequence::new(spec).map(Arc::new)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_stay_in_the_training_range_and_validation_is_held_out() {
        let config = SynthEnvConfig {
            frames: 5,
            validation_sequences: 3,
            validation_frames: 4,
            ..SynthEnvConfig::default()
        };
        let ep = SynthEpisodes::new(&config).unwrap();
        assert_eq!((ep.camera().width, ep.camera().height), (320, 240));
        let mut rng = Rng::new(3);
        let a = ep.draw(&mut rng).unwrap();
        let b = ep.draw(&mut rng).unwrap();
        assert!(a.spec().seed < TRAIN_SEED_END && b.spec().seed < TRAIN_SEED_END);
        assert_ne!(a.spec().seed, b.spec().seed, "a new sequence per episode");
        assert_eq!(a.len(), 5);
        let val = ep.validation().unwrap();
        assert_eq!(val.len(), 3);
        assert!(val
            .iter()
            .all(|s| s.spec().seed >= TRAIN_SEED_END && s.len() == 4));
        let bad = SynthEnvConfig {
            train_seeds: [0, TRAIN_SEED_END + 1],
            ..config.clone()
        };
        assert!(SynthEpisodes::new(&bad).is_err());
        let bad = SynthEnvConfig {
            fps: vec![20.0, 0.0],
            ..config.clone()
        };
        assert!(SynthEpisodes::new(&bad).is_err());
        let bad = SynthEnvConfig {
            world_fps: [("hall".to_string(), vec![10.0])].into(),
            worlds: vec!["street".into()],
            ..config.clone()
        };
        let e = SynthEpisodes::new(&bad).unwrap_err().to_string();
        assert!(e.contains("world_fps.hall"), "{e}");
        let bad = SynthEnvConfig {
            validation_seed: 10,
            ..config.clone()
        };
        assert!(SynthEpisodes::new(&bad).is_err());
    }

    #[test]
    fn world_fps_sets_the_rate_of_its_family_only() {
        let config = SynthEnvConfig {
            worlds: vec!["street".into(), "office".into()],
            frames: 3,
            fps: vec![20.0, 30.0],
            world_fps: [("street".to_string(), vec![10.0])].into(),
            ..SynthEnvConfig::default()
        };
        let ep = SynthEpisodes::new(&config).unwrap();
        let mut rng = Rng::new(11);
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..40 {
            let spec = ep.draw(&mut rng).unwrap().spec().clone();
            seen.insert((spec.world.name(), spec.fps as u32));
        }
        let want = [("office", 20), ("office", 30), ("street", 10)];
        assert_eq!(seen.into_iter().collect::<Vec<_>>(), want);
    }
}
