//! What the agent observes: the 24 raw map statistics and up to `K`
//! keypoints, plus the running-statistics normaliser stored in the blob.

use heapless::Vec;
use serde::{Deserialize, Serialize};
use vo_core::{FrameReport, Keypoint, MAP_STATS};

use crate::dims::{DEFAULT_KEYPOINTS, N_STATS};

/// One agent observation. The map statistics are raw (the model normalises
/// them with its [`Normaliser`]); keypoints are `(inv_depth or 0, u / W,
/// v / H)` as [`vo_core::Keypoint`]. Padding is by count: only the first
/// `keypoints.len()` slots exist, a keypoint whose values are all zero is
/// still a keypoint. Non-finite values are read as 0 by every forward path.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observation<const K: usize = DEFAULT_KEYPOINTS> {
    /// The 24 raw map statistics (layout: [`vo_core::FrameReport::map_stats`]).
    pub stats: [f32; MAP_STATS],
    /// Tracked keypoints, at most `K`.
    pub keypoints: Vec<Keypoint, K>,
}

impl<const K: usize> Observation<K> {
    /// An observation with the given statistics and no keypoint.
    pub fn new(stats: [f32; MAP_STATS]) -> Self {
        Observation {
            stats,
            keypoints: Vec::new(),
        }
    }

    /// The observation of a VO frame report. A report with a larger keypoint
    /// capacity is cut to the first `K` keypoints.
    pub fn from_report<const R: usize>(report: &FrameReport<R>) -> Self {
        let mut obs = Observation::new(report.map_stats);
        for kp in report.keypoints.iter().take(K) {
            // Cannot fail: at most K are taken.
            let _ = obs.keypoints.push(*kp);
        }
        obs
    }

    /// Appends a keypoint; returns false (and drops it) when full.
    pub fn push(&mut self, inv_depth: f32, u: f32, v: f32) -> bool {
        self.keypoints.push(Keypoint { inv_depth, u, v }).is_ok()
    }
}

/// Maps NaN and infinities to 0: forward paths never see non-finite input.
#[inline]
pub(crate) fn finite_or_zero(x: f32) -> f32 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

/// Observation normaliser, as Stable-Baselines3's `VecNormalize`:
/// `clamp((x - mean) / sqrt(var + eps), -clip, clip)` per statistic, with the
/// running mean and (population) variance frozen at export. Defaults of SB3:
/// `eps = 1e-8`, `clip = 10`. A non-finite raw value normalises to 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normaliser {
    /// Running mean per statistic.
    pub mean: [f32; N_STATS],
    /// Running variance per statistic (>= 0).
    pub var: [f32; N_STATS],
    /// Added to the variance before the square root (> 0).
    pub eps: f32,
    /// Normalised values are clamped to `[-clip, clip]` (> 0).
    pub clip: f32,
}

impl Normaliser {
    /// The identity-like normaliser (mean 0, variance 1, SB3 defaults).
    pub const IDENTITY: Normaliser = Normaliser {
        mean: [0.0; N_STATS],
        var: [1.0; N_STATS],
        eps: 1e-8,
        clip: 10.0,
    };

    /// Normalises the raw statistics.
    pub fn apply(&self, raw: &[f32; N_STATS]) -> [f32; N_STATS] {
        let mut out = [0.0f32; N_STATS];
        for (((o, &x), &m), &v) in out.iter_mut().zip(raw).zip(&self.mean).zip(&self.var) {
            let x = finite_or_zero(x);
            let n = (x - m) / libm::sqrtf(v + self.eps);
            *o = finite_or_zero(n).clamp(-self.clip, self.clip);
        }
        out
    }

    /// Checks the values a blob may not carry.
    pub(crate) fn validate(&self) -> Result<(), crate::Error> {
        let all = self
            .mean
            .iter()
            .chain(&self.var)
            .chain([&self.eps, &self.clip]);
        if all.clone().any(|x| !x.is_finite()) {
            return Err(crate::Error::NonFinite);
        }
        if self.var.iter().any(|&v| v < 0.0) || self.eps <= 0.0 || self.clip <= 0.0 {
            return Err(crate::Error::InvalidValue);
        }
        Ok(())
    }
}

impl Default for Normaliser {
    fn default() -> Self {
        Normaliser::IDENTITY
    }
}
