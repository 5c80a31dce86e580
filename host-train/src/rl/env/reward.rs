//! The VO reward (paper Eq. 4): translation error of the current position
//! after a Sim(3) alignment of a short window, a keyframe penalty and an
//! optional runtime term.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use vo_core::{umeyama, Vec3};

/// Positions kept in the window.
pub const WINDOW: usize = 5;
/// Leading window positions the alignment is fitted on.
pub const ALIGN: usize = 3;

/// Reward weights.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Weight of the accuracy term `max(-1, offset - e_tran)` (`lambda_1`).
    pub accuracy: f32,
    /// Error at which the accuracy term changes sign (0.2 in the paper).
    pub offset: f32,
    /// Penalty per agent-requested keyframe (`lambda_2`; paper 5e-3,
    /// reference code 1e-4).
    pub keyframe: f32,
    /// Penalty per 100 tracked features, a deterministic proxy of the VO's
    /// per-frame cost (0: off).
    pub runtime_per_100_features: f32,
    /// Penalty when the episode ends because the VO failed (reset after
    /// lost tracking). 0 as in the reference, which has no failure term;
    /// with the reference's gamma 0.6 the lost future reward of a failure
    /// is invisible a few steps before it, so a keyframe that keeps the map
    /// alive earns nothing without it.
    pub failure: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            accuracy: 0.01,
            offset: 0.2,
            keyframe: 5e-3,
            runtime_per_100_features: 0.0,
            failure: 0.0,
        }
    }
}

impl RewardConfig {
    /// Reward of one valid step.
    pub fn reward(&self, e_tran: Option<f64>, keyframe_requested: bool, tracked: u16) -> f32 {
        let acc = e_tran
            .map(|e| self.accuracy * (self.offset - e as f32).max(-1.0))
            .unwrap_or(0.0);
        acc - self.keyframe * f32::from(u8::from(keyframe_requested))
            - self.runtime_per_100_features * f32::from(tracked) / 100.0
    }
}

/// The last [`WINDOW`] tracked (estimated, ground-truth) positions.
#[derive(Clone, Debug, Default)]
pub struct ErrorWindow {
    est: VecDeque<Vec3>,
    gt: VecDeque<Vec3>,
}

impl ErrorWindow {
    /// Forget all positions (tracking was interrupted).
    pub fn clear(&mut self) {
        self.est.clear();
        self.gt.clear();
    }

    /// Add the current tracked position pair and return the translation
    /// error at it: Sim(3) Umeyama of the first [`ALIGN`] window positions
    /// (estimate onto ground truth), applied to the current estimate. `None`
    /// until the window is full, or when the alignment is degenerate.
    pub fn push(&mut self, est: Vec3, gt: Vec3) -> Option<f64> {
        if self.est.len() == WINDOW {
            self.est.pop_front();
            self.gt.pop_front();
        }
        self.est.push_back(est);
        self.gt.push_back(gt);
        if self.est.len() < WINDOW {
            return None;
        }
        let src: Vec<Vec3> = self.est.iter().take(ALIGN).copied().collect();
        let dst: Vec<Vec3> = self.gt.iter().take(ALIGN).copied().collect();
        let sim = umeyama(&src, &dst, true).ok()?;
        let e = (sim.transform(&est) - gt).norm();
        e.is_finite().then_some(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vo_core::{Sim3, So3};

    #[test]
    fn exact_similarity_gives_zero_error_and_drift_is_measured() {
        let truth = Sim3::new(
            2.5,
            So3::exp(&Vec3::new(0.1, -0.4, 0.2)),
            Vec3::new(1.0, 2.0, 3.0),
        );
        let mut w = ErrorWindow::default();
        let path = |k: f64| Vec3::new(k * 0.1, (k * 0.7).sin() * 0.05, k * k * 0.01);
        let mut errs = Vec::new();
        for k in 0..8 {
            let est = path(f64::from(k));
            errs.push(w.push(est, truth.transform(&est)));
        }
        assert!(errs[..4].iter().all(Option::is_none));
        for e in &errs[4..] {
            assert!(e.unwrap() < 1e-9, "{e:?}");
        }
        // The current estimate drifts by 0.3 (ground-truth units) off the aligned path.
        let est = path(8.0);
        let gt = truth.transform(&est) + Vec3::new(0.3, 0.0, 0.0);
        let e = w.push(est, gt).unwrap();
        assert!((e - 0.3).abs() < 1e-9, "{e}");
    }

    #[test]
    fn reward_terms() {
        let c = RewardConfig::default();
        assert!((c.reward(Some(0.0), false, 0) - 0.002).abs() < 1e-7);
        assert!((c.reward(Some(5.0), false, 0) + 0.01).abs() < 1e-7);
        assert!((c.reward(None, true, 0) + 5e-3).abs() < 1e-7);
        let r = RewardConfig {
            runtime_per_100_features: 0.001,
            ..c
        };
        assert!((r.reward(None, false, 150) + 0.0015).abs() < 1e-7);
    }
}
