//! A pool of pre-rendered synthetic training sequences, refreshed over time.
//!
//! Rendering does not depend on the agent's decisions, so a training
//! sequence can be rendered once and replayed by several episodes (each
//! with its own decisions, so its own VO run). The pool holds `size`
//! sequences in memory; before every PPO iteration `refresh` of them (the
//! oldest, round robin) are replaced by new random draws, rendered in
//! parallel. Each sequence thus serves about `episodes per iteration x size
//! / refresh / size` episodes, and rendering costs `refresh x frames`
//! frames per iteration instead of one per env-step.
//!
//! Determinism: the sequence in slot `s` after `g` replacements is a pure
//! function of `(seed, s, g)`, and the generation of every slot at
//! iteration `i` is a pure function of `i` (`generation`). The pool only
//! changes in [`PrerenderedPool::prepare`], which the trainer calls before
//! a rollout, outside the parallel env stepping; envs draw from it with
//! their own random streams. So a run is bit-identical whatever the thread
//! schedule, and a resumed run rebuilds exactly the pool it had.

use std::sync::{Arc, Mutex, PoisonError};

use rayon::prelude::*;

use super::synth_source::SynthEpisodes;
use super::vo_env::Frames;
use crate::error::{Error, Result};
use crate::rl::rng::Rng;
use crate::synth::{FrameBuffer, SynthSequence};

/// Most bytes of frames a pool may hold (checked before rendering).
pub const MAX_POOL_BYTES: u64 = 8 << 30;

/// The pool's contents at one iteration.
#[derive(Debug, Default)]
struct PoolState {
    /// Iteration the slots are prepared for (`None`: empty).
    iteration: Option<usize>,
    /// The sequences.
    slots: Vec<Arc<Frames>>,
    /// Generation of each slot's sequence.
    generations: Vec<u64>,
}

/// Pre-rendered training sequences shared by all training envs.
#[derive(Debug)]
pub struct PrerenderedPool {
    episodes: SynthEpisodes,
    size: usize,
    refresh: usize,
    seed: u64,
    state: Mutex<PoolState>,
}

impl PrerenderedPool {
    /// A pool of `size` sequences drawn from `episodes`, `refresh` of them
    /// replaced before each iteration; `seed` picks the draws. Refuses an
    /// empty pool, a refresh outside `1..=size` and a pool whose frames
    /// would exceed [`MAX_POOL_BYTES`].
    pub fn new(
        episodes: SynthEpisodes,
        size: usize,
        refresh: usize,
        seed: u64,
    ) -> Result<PrerenderedPool> {
        let bad = |m: String| Err(Error::InvalidArgument(format!("vo.synth: {m}")));
        if size == 0 {
            return bad("`pool` must be at least 1 to pre-render".into());
        }
        if refresh == 0 || refresh > size {
            return bad(format!(
                "`pool_refresh` = {refresh} must be in 1..={size} (the pool size)"
            ));
        }
        let camera = episodes.camera();
        let bytes = (size as u64)
            .saturating_mul(episodes.frames() as u64)
            .saturating_mul(u64::from(camera.width) * u64::from(camera.height));
        if bytes > MAX_POOL_BYTES {
            return bad(format!(
                "a pool of {size} sequences x {} frames at {}x{} needs {:.1} GiB, more than the {} GiB limit",
                episodes.frames(),
                camera.width,
                camera.height,
                bytes as f64 / f64::from(1u32 << 30),
                MAX_POOL_BYTES >> 30
            ));
        }
        Ok(PrerenderedPool {
            episodes,
            size,
            refresh,
            seed,
            state: Mutex::new(PoolState::default()),
        })
    }

    /// Number of sequences held.
    pub fn size(&self) -> usize {
        self.size
    }

    /// Sequences replaced before each iteration.
    pub fn refresh(&self) -> usize {
        self.refresh
    }

    /// Generation of slot `slot` at iteration `iteration`: how many of the
    /// `iteration x refresh` replacements made so far (replacement `k` goes
    /// to slot `k mod size`) hit it.
    pub fn generation(&self, slot: usize, iteration: usize) -> u64 {
        let made = iteration as u64 * self.refresh as u64;
        let size = self.size as u64;
        (made + size - 1 - slot as u64) / size
    }

    /// Make the pool hold the sequences of iteration `iteration`, rendering
    /// (in parallel) only the slots whose generation changed. Returns the
    /// number of sequences rendered.
    pub fn prepare(&self, iteration: usize) -> Result<usize> {
        let mut state = self.state.lock().unwrap_or_else(PoisonError::into_inner);
        if state.iteration == Some(iteration) {
            return Ok(0);
        }
        let wanted: Vec<u64> = (0..self.size)
            .map(|s| self.generation(s, iteration))
            .collect();
        let stale: Vec<usize> = (0..self.size)
            .filter(|&s| state.generations.get(s) != Some(&wanted[s]))
            .collect();
        let rendered: Vec<Result<(usize, Frames)>> = stale
            .par_iter()
            .map(|&s| self.render_slot(s, wanted[s]).map(|f| (s, f)))
            .collect();
        if state.slots.len() != self.size {
            // first fill: placeholders, all replaced below
            let empty = Arc::new(Frames::empty(self.episodes.camera()));
            state.slots = (0..self.size).map(|_| empty.clone()).collect();
            state.generations = vec![u64::MAX; self.size];
        }
        for r in rendered {
            let (s, frames) = r?;
            state.slots[s] = Arc::new(frames);
            state.generations[s] = wanted[s];
        }
        state.iteration = Some(iteration);
        Ok(stale.len())
    }

    /// A sequence of the pool drawn with `rng` (`None` before the first
    /// [`prepare`](Self::prepare)).
    pub fn draw(&self, rng: &mut Rng) -> Option<Arc<Frames>> {
        let state = self.state.lock().unwrap_or_else(PoisonError::into_inner);
        if state.slots.is_empty() {
            return None;
        }
        state.slots.get(rng.below(state.slots.len())).cloned()
    }

    /// The sequence of slot `slot` at generation `generation`, rendered.
    fn render_slot(&self, slot: usize, generation: u64) -> Result<Frames> {
        let stream = (slot as u64) << 32 ^ generation;
        let mut rng = Rng::new(self.seed ^ 0x5EED_9001).fork(stream);
        let seq = self.episodes.draw(&mut rng)?;
        render_all(&seq, slot)
    }
}

/// Every frame of `seq`, with its ground truth.
fn render_all(seq: &SynthSequence, slot: usize) -> Result<Frames> {
    let mut buf = FrameBuffer::default();
    let mut f = Frames::empty(*seq.camera());
    let spec = seq.spec();
    f.name = format!(
        "pool[{slot}] {} seed {} at {} Hz",
        spec.world.name(),
        spec.seed,
        spec.fps
    );
    for i in 0..seq.len() {
        seq.render(i, &mut buf)?;
        f.images.push(buf.image().to_vec());
        f.poses.push(buf.pose());
        f.timestamps.push(buf.timestamp());
    }
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::env::synth_source::SynthEnvConfig;

    fn episodes(frames: usize) -> SynthEpisodes {
        SynthEpisodes::new(&SynthEnvConfig {
            worlds: vec!["office".into(), "street".into()],
            frames,
            scale: 0.25,
            ..SynthEnvConfig::default()
        })
        .unwrap()
    }

    #[test]
    fn generations_follow_the_round_robin_replacements() {
        let pool = PrerenderedPool::new(episodes(3), 4, 3, 1).unwrap();
        let gens = |i| (0..4).map(|s| pool.generation(s, i)).collect::<Vec<_>>();
        assert_eq!(gens(0), [0, 0, 0, 0]);
        assert_eq!(gens(1), [1, 1, 1, 0]); // replacements 0, 1, 2
        assert_eq!(gens(2), [2, 2, 1, 1]); // 3 -> slot 3, 4 -> 0, 5 -> 1
        assert_eq!(gens(3), [3, 2, 2, 2]);
    }

    #[test]
    fn the_pool_at_an_iteration_does_not_depend_on_its_history() {
        let a = PrerenderedPool::new(episodes(3), 3, 1, 7).unwrap();
        let b = PrerenderedPool::new(episodes(3), 3, 1, 7).unwrap();
        assert_eq!(a.prepare(0).unwrap(), 3, "first fill renders every slot");
        assert_eq!(a.prepare(1).unwrap(), 1, "one slot replaced");
        assert_eq!(a.prepare(1).unwrap(), 0, "already prepared");
        assert_eq!(a.prepare(2).unwrap(), 1);
        // a resumed run goes straight to iteration 2
        assert_eq!(b.prepare(2).unwrap(), 3);
        let names = |p: &PrerenderedPool| {
            let st = p.state.lock().unwrap();
            st.slots
                .iter()
                .map(|f| (f.name.clone(), f.images.clone()))
                .collect::<Vec<_>>()
        };
        assert_eq!(names(&a), names(&b));
        // and a draw with the same stream picks the same sequence
        let (da, db) = (a.draw(&mut Rng::new(5)), b.draw(&mut Rng::new(5)));
        assert_eq!(da.unwrap().images, db.unwrap().images);
        // another seed, other sequences
        let c = PrerenderedPool::new(episodes(3), 3, 1, 8).unwrap();
        c.prepare(2).unwrap();
        assert_ne!(names(&a), names(&c));
    }

    /// A trainer of 3 envs over a pool of 2 sequences, one replaced per
    /// iteration.
    #[cfg(feature = "train")]
    fn pool_trainer() -> (
        Arc<PrerenderedPool>,
        crate::rl::learn::ppo::Trainer<crate::rl::env::vo_env::VoEnv>,
    ) {
        use crate::rl::env::vo_env::{Source, VoEnv, VoEnvConfig};
        use crate::rl::learn::ppo::{PpoConfig, Trainer};
        use burn::tensor::Device;
        let pool = Arc::new(PrerenderedPool::new(episodes(12), 2, 1, 4).unwrap());
        let envs: Vec<VoEnv> = (0..3)
            .map(|i| {
                VoEnv::from_source(
                    Source::Prerendered(pool.clone()),
                    VoEnvConfig::default(),
                    vo_core::Config::default(),
                    i,
                )
            })
            .collect();
        let config = PpoConfig {
            n_envs: 3,
            n_steps: 10,
            epochs: 1,
            minibatch_size: 16,
            iterations: 4,
            seed: 9,
            ..PpoConfig::default()
        };
        let trainer = Trainer::new(config, envs, Device::flex().autodiff());
        (pool, trainer)
    }

    /// Two trainers over pool envs (a refresh every iteration) collect the
    /// same rollouts: the pool changes only between rollouts.
    #[cfg(feature = "train")]
    #[test]
    fn training_over_a_pool_is_deterministic_and_refreshes_between_iterations() {
        let run = || {
            let (pool, mut trainer) = pool_trainer();
            let first = pool.state.lock().unwrap().generations.clone();
            let stats: Vec<_> = (0..2).map(|_| trainer.iterate()).collect();
            let last = pool.state.lock().unwrap().generations.clone();
            let key = |s: &crate::rl::learn::ppo::IterationStats| {
                (
                    s.mean_reward,
                    s.valid_fraction,
                    s.episodes,
                    s.failures,
                    s.entropy,
                )
            };
            (first, last, stats.iter().map(key).collect::<Vec<_>>())
        };
        let (a, b) = (run(), run());
        assert!(a.0.is_empty(), "nothing rendered before the first rollout");
        assert_eq!(a.1, [1, 0], "one replacement before iteration 1");
        assert_eq!(a.2, b.2);
        assert!(a.2.iter().all(|k| k.0.is_finite()));
    }

    /// A resumed trainer fills its pool once, for the iteration it resumes
    /// at: not for iteration 0 first (a whole pool rendered for nothing and
    /// held beside the right one).
    #[cfg(feature = "train")]
    #[test]
    fn a_resumed_trainer_renders_its_pool_once_for_the_resumed_iteration() {
        let (_, mut first) = pool_trainer();
        for _ in 0..3 {
            first.iterate();
        }
        let state = first.state().unwrap();
        let (pool, mut resumed) = pool_trainer();
        resumed.restore(state).unwrap();
        assert!(pool.state.lock().unwrap().slots.is_empty());
        let stats = resumed.iterate();
        let st = pool.state.lock().unwrap();
        assert_eq!(st.iteration, Some(3));
        assert_eq!(st.generations, [2, 1], "the pool of iteration 3");
        assert!(stats.mean_reward.is_finite());
    }

    #[test]
    fn bad_pool_settings_are_refused_before_rendering() {
        let e = PrerenderedPool::new(episodes(3), 4, 5, 0).unwrap_err();
        assert!(e.to_string().contains("pool_refresh"), "{e}");
        assert!(PrerenderedPool::new(episodes(3), 0, 0, 0).is_err());
        let e = PrerenderedPool::new(episodes(100_000), 100_000, 1, 0).unwrap_err();
        assert!(e.to_string().contains("GiB"), "{e}");
    }
}
