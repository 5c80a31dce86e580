//! CartPole-v1 (Barto, Sutton & Anderson; Gym's constants and Euler
//! integration): the sanity benchmark that proves the PPO implementation.
//!
//! The 4 state values go into the first fixed observation slots; there are no
//! keypoints (the encoder outputs zeros) and only the keyframe head is used
//! (0 = push left, 1 = push right). With `invalid_probability > 0` some steps
//! are "invalid" like a VO that is not tracking: the env then pushes in a
//! random direction itself and the agent's action is ignored, which exercises
//! the masked rollout buffer.

use super::{Action, Env, Observation, Step, StepInfo};
use crate::rl::rng::Rng;

const GRAVITY: f64 = 9.8;
const MASS_CART: f64 = 1.0;
const MASS_POLE: f64 = 0.1;
const HALF_LENGTH: f64 = 0.5;
const FORCE: f64 = 10.0;
const TAU: f64 = 0.02;
const X_LIMIT: f64 = 2.4;
const THETA_LIMIT: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;

/// Episodes are truncated after this many steps (CartPole-v1).
pub const MAX_EPISODE_STEPS: usize = 500;

/// The cart-pole environment.
#[derive(Clone, Debug)]
pub struct CartPole {
    state: [f64; 4],
    steps: usize,
    rng: Rng,
    invalid_probability: f64,
    next_valid: bool,
}

impl CartPole {
    /// A new env; `seed` fixes its initial states.
    pub fn new(seed: u64) -> CartPole {
        CartPole {
            state: [0.0; 4],
            steps: 0,
            rng: Rng::new(seed),
            invalid_probability: 0.0,
            next_valid: true,
        }
    }

    /// Make a fraction of the steps invalid (agent action ignored).
    pub fn with_invalid_probability(mut self, p: f64) -> CartPole {
        self.invalid_probability = p.clamp(0.0, 1.0);
        self
    }

    fn observe(&mut self) -> Observation {
        let mut obs = Observation::default();
        for (o, s) in obs.stats.iter_mut().zip(self.state.iter()) {
            *o = *s as f32;
        }
        obs.valid = self.next_valid;
        obs
    }
}

impl Env for CartPole {
    fn reset(&mut self) -> Observation {
        for s in self.state.iter_mut() {
            *s = self.rng.range(-0.05, 0.05);
        }
        self.steps = 0;
        self.next_valid = true;
        self.observe()
    }

    fn step(&mut self, action: Action) -> Step {
        let push_right = if self.next_valid {
            action.keyframe == 1
        } else {
            self.rng.below(2) == 1
        };
        let force = if push_right { FORCE } else { -FORCE };
        let [x, x_dot, theta, theta_dot] = self.state;
        let (sin, cos) = theta.sin_cos();
        let total_mass = MASS_CART + MASS_POLE;
        let pole_ml = MASS_POLE * HALF_LENGTH;
        let temp = (force + pole_ml * theta_dot * theta_dot * sin) / total_mass;
        let theta_acc = (GRAVITY * sin - cos * temp)
            / (HALF_LENGTH * (4.0 / 3.0 - MASS_POLE * cos * cos / total_mass));
        let x_acc = temp - pole_ml * theta_acc * cos / total_mass;
        self.state = [
            x + TAU * x_dot,
            x_dot + TAU * x_acc,
            theta + TAU * theta_dot,
            theta_dot + TAU * theta_acc,
        ];
        self.steps += 1;
        let fallen = self.state[0].abs() > X_LIMIT || self.state[2].abs() > THETA_LIMIT;
        let done = fallen || self.steps >= MAX_EPISODE_STEPS;
        self.next_valid = self.rng.uniform() >= self.invalid_probability;
        Step {
            observation: self.observe(),
            reward: 1.0,
            done,
            info: StepInfo {
                failed: fallen,
                ..StepInfo::default()
            },
        }
    }

    fn uses_grid_head(&self) -> bool {
        false
    }

    /// The balancing rule (push towards where the pole is falling) as the
    /// expert an imitation warm-up clones.
    fn step_expert(&mut self) -> Option<(Step, Action)> {
        let [_, _, theta, theta_dot] = self.state;
        let action = Action {
            keyframe: usize::from(theta + 0.5 * theta_dot > 0.0),
            grid: 0,
        };
        Some((self.step(action), action))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_policy_falls_quickly_and_balancing_rule_survives() {
        let mut rng = Rng::new(3);
        let mut random_len = 0usize;
        let mut rule_len = 0usize;
        for ep in 0..20 {
            let mut env = CartPole::new(ep);
            env.reset();
            loop {
                random_len += 1;
                let a = Action {
                    keyframe: rng.below(2),
                    grid: 0,
                };
                if env.step(a).done {
                    break;
                }
            }
            let mut env = CartPole::new(ep);
            let mut obs = env.reset();
            loop {
                rule_len += 1;
                let push_right = obs.stats[2] + 0.5 * obs.stats[3] > 0.0;
                let s = env.step(Action {
                    keyframe: usize::from(push_right),
                    grid: 0,
                });
                obs = s.observation;
                if s.done {
                    break;
                }
            }
        }
        assert!(random_len / 20 < 50, "random {}", random_len / 20);
        assert!(rule_len / 20 > 150, "rule {}", rule_len / 20);
    }
}
