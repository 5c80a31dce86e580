//! A small synthetic task that needs the whole agent input path: the
//! keyframe target depends only on the keypoint set (through the attention
//! encoder), the grid target only on a fixed value (through the normaliser),
//! and a fraction of steps is invalid (through the masked buffer).
//!
//! Each step shows 1..=60 keypoints scattered around a random horizontal
//! centre `c`; the right keyframe choice is `c > 0.5`. `stats[0]` is uniform
//! in `[0, 50)` and the right grid index is `floor(stats[0] / 10)`. Reward:
//! 0.5 per right head at valid steps, 0 at invalid steps (the action is
//! ignored there). A random policy earns 0.35 per valid step, a perfect one
//! 1.0.

use super::{Action, Env, Observation, Step, StepInfo};
use crate::rl::rng::Rng;

/// Steps per episode.
pub const EPISODE_STEPS: usize = 16;

/// The keypoint task environment.
#[derive(Clone, Debug)]
pub struct KeypointTask {
    rng: Rng,
    steps: usize,
    invalid_probability: f64,
    current: Observation,
    centre: f32,
}

impl KeypointTask {
    /// A new env; `seed` fixes its observations.
    pub fn new(seed: u64) -> KeypointTask {
        KeypointTask {
            rng: Rng::new(seed),
            steps: 0,
            invalid_probability: 0.2,
            current: Observation::default(),
            centre: 0.0,
        }
    }

    /// The right action for the current observation.
    pub fn target(&self) -> Action {
        Action {
            keyframe: usize::from(self.centre > 0.5),
            grid: ((self.current.stats[0] / 10.0) as usize).min(4),
        }
    }

    fn draw(&mut self) -> Observation {
        let mut o = Observation::default();
        self.centre = self.rng.uniform() as f32;
        let n = 1 + self.rng.below(60);
        for _ in 0..n {
            let u = (self.centre + 0.05 * self.rng.normal() as f32).clamp(0.0, 0.999);
            let v = self.rng.uniform() as f32;
            let inv_depth = if self.rng.below(4) == 0 {
                0.0
            } else {
                self.rng.range(0.1, 5.0) as f32
            };
            o.keypoints.push([inv_depth, u, v]);
        }
        o.stats[0] = self.rng.range(0.0, 50.0) as f32;
        o.stats[1] = self.steps as f32;
        o.valid = self.rng.uniform() >= self.invalid_probability;
        self.current = o.clone();
        o
    }
}

impl Env for KeypointTask {
    fn reset(&mut self) -> Observation {
        self.steps = 0;
        self.draw()
    }

    fn step(&mut self, action: Action) -> Step {
        let was_valid = self.current.valid;
        let reward = if was_valid {
            let t = self.target();
            0.5 * f32::from(u8::from(action.keyframe == t.keyframe))
                + 0.5 * f32::from(u8::from(action.grid == t.grid))
        } else {
            0.0
        };
        self.steps += 1;
        let done = self.steps >= EPISODE_STEPS;
        Step {
            observation: self.draw(),
            reward,
            done,
            info: StepInfo {
                keyframe_inserted: was_valid && action.keyframe == 1,
                ..StepInfo::default()
            },
        }
    }
}
