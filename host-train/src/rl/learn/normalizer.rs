//! Running mean/variance normalisation of the 24 fixed observation values
//! (the reference normalises only these). Updated from valid observations
//! during rollouts, frozen at export time, stored in checkpoints and blobs.

use serde::{Deserialize, Serialize};
use vo_core::report::MAP_STATS;

/// Added to the variance before the square root.
pub const NORM_EPSILON: f64 = 1e-8;

/// Normalised values are clipped to `[-NORM_CLIP, NORM_CLIP]`.
pub const NORM_CLIP: f32 = 10.0;

/// Running statistics (parallel-variance merge, as Stable-Baselines3's
/// `RunningMeanStd`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningNorm {
    /// Per-value running mean.
    pub mean: [f64; MAP_STATS],
    /// Per-value running (population) variance.
    pub var: [f64; MAP_STATS],
    /// Number of samples merged so far (starts at a tiny positive value).
    pub count: f64,
}

impl Default for RunningNorm {
    fn default() -> Self {
        RunningNorm {
            mean: [0.0; MAP_STATS],
            var: [1.0; MAP_STATS],
            count: 1e-4,
        }
    }
}

impl RunningNorm {
    /// Merge a batch of raw observations into the statistics.
    pub fn update(&mut self, batch: &[[f32; MAP_STATS]]) {
        if batch.is_empty() {
            return;
        }
        let n = batch.len() as f64;
        for i in 0..MAP_STATS {
            let bmean = batch.iter().map(|x| f64::from(x[i])).sum::<f64>() / n;
            let bvar = batch
                .iter()
                .map(|x| {
                    let d = f64::from(x[i]) - bmean;
                    d * d
                })
                .sum::<f64>()
                / n;
            let delta = bmean - self.mean[i];
            let total = self.count + n;
            let m2 = self.var[i] * self.count + bvar * n + delta * delta * self.count * n / total;
            self.mean[i] += delta * n / total;
            self.var[i] = m2 / total;
        }
        self.count += n;
    }

    /// Per-value `(mean, var)` in f32: the frozen form the agent blob
    /// stores.
    pub fn mean_var_f32(&self) -> ([f32; MAP_STATS], [f32; MAP_STATS]) {
        let mut mean = [0.0f32; MAP_STATS];
        let mut var = [0.0f32; MAP_STATS];
        for i in 0..MAP_STATS {
            mean[i] = self.mean[i] as f32;
            var[i] = self.var[i].max(0.0) as f32;
        }
        (mean, var)
    }

    /// Normalise one raw observation exactly as `agent-core` does with the
    /// exported f32 statistics: `clamp((x - mean) / sqrt(var + eps))`, a
    /// non-finite value giving 0.
    pub fn normalize(&self, x: &[f32; MAP_STATS]) -> [f32; MAP_STATS] {
        let (mean, var) = self.mean_var_f32();
        let finite = |v: f32| if v.is_finite() { v } else { 0.0 };
        let mut out = [0.0f32; MAP_STATS];
        for i in 0..MAP_STATS {
            let n = (finite(x[i]) - mean[i]) / (var[i] + NORM_EPSILON as f32).sqrt();
            out[i] = finite(n).clamp(-NORM_CLIP, NORM_CLIP);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batched_updates_match_direct_statistics() {
        let mut norm = RunningNorm::default();
        let data: Vec<[f32; MAP_STATS]> = (0..300)
            .map(|k| {
                let mut x = [0.0f32; MAP_STATS];
                for (i, v) in x.iter_mut().enumerate() {
                    *v = (k as f32 * 0.37 + i as f32).sin() * (i as f32 + 1.0) + i as f32;
                }
                x
            })
            .collect();
        for chunk in data.chunks(37) {
            norm.update(chunk);
        }
        for i in 0..MAP_STATS {
            let m = data.iter().map(|x| f64::from(x[i])).sum::<f64>() / 300.0;
            let v = data
                .iter()
                .map(|x| (f64::from(x[i]) - m).powi(2))
                .sum::<f64>()
                / 300.0;
            assert!((norm.mean[i] - m).abs() < 1e-4, "mean {i}");
            assert!((norm.var[i] - v).abs() < 1e-3 * (1.0 + v), "var {i}");
        }
        let z = norm.normalize(&data[5]);
        assert!(z.iter().all(|v| v.abs() <= NORM_CLIP));
    }
}
