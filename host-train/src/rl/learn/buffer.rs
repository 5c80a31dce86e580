//! The masked rollout buffer: generalised advantage estimation over all
//! collected steps, training samples drawn only from valid ones.
//!
//! Invalid steps (the agent did not decide: the VO was not tracking now or
//! before) are transparent to the return: discount 1 across them, their
//! reward (zero in the VO env) credited undiscounted to the preceding valid
//! step, and never sampled for the update.

use crate::rl::env::{Action, Observation};

/// One collected step of one environment.
#[derive(Clone, Debug)]
pub struct Entry {
    /// Observation the action was taken in; `stats` already normalised.
    pub observation: Observation,
    /// Action taken (ignored by the env on invalid steps).
    pub action: Action,
    /// Log-probability of `action` under the rollout policy.
    pub log_prob: f32,
    /// Critic value of the observation.
    pub value: f32,
    /// Reward received for the step.
    pub reward: f32,
    /// The episode ended with this step.
    pub done: bool,
}

/// Steps of `n_envs` environments, stored step-major (`t * n_envs + env`).
#[derive(Clone, Debug, Default)]
pub struct RolloutBuffer {
    n_envs: usize,
    entries: Vec<Entry>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
    expert: bool,
}

impl RolloutBuffer {
    /// Empty buffer for `n_envs` environments.
    pub fn new(n_envs: usize) -> RolloutBuffer {
        RolloutBuffer {
            n_envs,
            ..RolloutBuffer::default()
        }
    }

    /// Mark every action of this rollout as taken by the envs' expert (an
    /// imitation rollout: the update clones them instead of PPO).
    pub fn set_expert(&mut self, expert: bool) {
        self.expert = expert;
    }

    /// Whether the envs' expert took every action of this rollout.
    pub fn is_expert(&self) -> bool {
        self.expert
    }

    /// Append one step of every env (`step.len() == n_envs`, env order).
    pub fn push_step(&mut self, step: Vec<Entry>) {
        debug_assert_eq!(step.len(), self.n_envs);
        self.entries.extend(step);
    }

    /// Number of stored steps per env.
    pub fn steps(&self) -> usize {
        self.entries.len().checked_div(self.n_envs).unwrap_or(0)
    }

    /// All stored entries, step-major.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// Advantages (after [`RolloutBuffer::compute_advantages`]).
    pub fn advantages(&self) -> &[f32] {
        &self.advantages
    }

    /// Value targets (after [`RolloutBuffer::compute_advantages`]).
    pub fn returns(&self) -> &[f32] {
        &self.returns
    }

    /// Indices of the valid entries: the only ones the update samples.
    pub fn valid_indices(&self) -> Vec<usize> {
        (0..self.entries.len())
            .filter(|&i| self.entries[i].observation.valid)
            .collect()
    }

    /// Masked GAE(`gamma`, `lambda`); `last_values[env]` bootstraps the
    /// step after the rollout.
    pub fn compute_advantages(&mut self, last_values: &[f32], gamma: f32, lambda: f32) {
        let n = self.n_envs;
        let steps = self.steps();
        self.advantages = vec![0.0; self.entries.len()];
        self.returns = vec![0.0; self.entries.len()];
        for env in 0..n {
            let mut next_value = last_values.get(env).copied().unwrap_or(0.0);
            let mut next_adv = 0.0f32;
            let mut pending_reward = 0.0f32;
            for t in (0..steps).rev() {
                let i = t * n + env;
                let e = &self.entries[i];
                if e.done {
                    // Steps after this one belong to the next episode.
                    next_value = 0.0;
                    next_adv = 0.0;
                    pending_reward = 0.0;
                }
                if e.observation.valid {
                    let delta = e.reward + pending_reward + gamma * next_value - e.value;
                    let adv = delta + gamma * lambda * next_adv;
                    self.advantages[i] = adv;
                    self.returns[i] = adv + e.value;
                    next_value = e.value;
                    next_adv = adv;
                    pending_reward = 0.0;
                } else {
                    pending_reward += e.reward;
                    self.advantages[i] = next_adv;
                    self.returns[i] = next_adv + e.value;
                }
            }
        }
    }

    /// Drop all entries (keeps the allocation).
    pub fn clear(&mut self) {
        self.entries.clear();
        self.advantages.clear();
        self.returns.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(valid: bool, reward: f32, value: f32, done: bool) -> Entry {
        Entry {
            observation: Observation {
                valid,
                ..Observation::default()
            },
            action: Action::default(),
            log_prob: 0.0,
            value,
            reward,
            done,
        }
    }

    #[test]
    fn all_valid_matches_textbook_gae() {
        let (g, l) = (0.9f32, 0.8f32);
        let rewards = [1.0f32, 0.5, -1.0, 2.0];
        let values = [0.3f32, -0.2, 0.7, 0.1];
        let mut buf = RolloutBuffer::new(1);
        for k in 0..4 {
            buf.push_step(vec![entry(true, rewards[k], values[k], false)]);
        }
        buf.compute_advantages(&[0.4], g, l);
        let mut adv = 0.0;
        let mut expected = [0.0f32; 4];
        for t in (0..4).rev() {
            let nv = if t == 3 { 0.4 } else { values[t + 1] };
            adv = rewards[t] + g * nv - values[t] + g * l * adv;
            expected[t] = adv;
        }
        for t in 0..4 {
            assert!((buf.advantages()[t] - expected[t]).abs() < 1e-6);
            assert!((buf.returns()[t] - expected[t] - values[t]).abs() < 1e-6);
        }
    }

    #[test]
    fn invalid_steps_are_transparent_and_done_cuts() {
        let (g, l) = (0.5f32, 1.0f32);
        // valid, invalid, invalid, valid(done), valid
        let mut buf = RolloutBuffer::new(1);
        buf.push_step(vec![entry(true, 1.0, 0.2, false)]);
        buf.push_step(vec![entry(false, 0.25, 9.0, false)]);
        buf.push_step(vec![entry(false, 0.25, 9.0, false)]);
        buf.push_step(vec![entry(true, 2.0, 0.5, true)]);
        buf.push_step(vec![entry(true, 3.0, 0.1, false)]);
        buf.compute_advantages(&[1.0], g, l);
        let a4 = 3.0 + g * 1.0 - 0.1;
        let a3 = 2.0 - 0.5; // done: no bootstrap across the episode end
                            // invalid rewards summed undiscounted, next valid value discounted once
        let a0 = (1.0 + 0.5 + g * 0.5 - 0.2) + g * l * a3;
        let adv = buf.advantages();
        assert!((adv[4] - a4).abs() < 1e-6);
        assert!((adv[3] - a3).abs() < 1e-6);
        assert!((adv[0] - a0).abs() < 1e-6, "{} vs {a0}", adv[0]);
        assert_eq!(buf.valid_indices(), vec![0, 3, 4]);
    }

    #[test]
    fn envs_are_independent() {
        let mut buf = RolloutBuffer::new(2);
        buf.push_step(vec![
            entry(true, 1.0, 0.0, false),
            entry(true, -1.0, 0.0, true),
        ]);
        buf.compute_advantages(&[0.0, 5.0], 0.9, 0.9);
        assert!((buf.advantages()[0] - 1.0).abs() < 1e-6);
        assert!((buf.advantages()[1] + 1.0).abs() < 1e-6);
    }
}
