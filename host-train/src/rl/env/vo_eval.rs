//! Evaluation of a policy on fixed VO clips: mean reward per step, ATE
//! (Sim(3)-aligned RMSE over tracked frames), keyframes, failures.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use vo_core::{umeyama, Config, Vec3};

use super::vo_env::{Episode, Frames, VoEnv, VoEnvConfig};
use super::{Action, Env, Observation};

/// Results over all clips.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// Clips evaluated.
    pub clips: usize,
    /// Clips where the VO reset (lost) before the end.
    pub failures: usize,
    /// Mean reward per step over all clips (as in training).
    pub mean_reward: f64,
    /// Mean over clips of the ATE (m-equivalent of the ground truth).
    pub mean_ate: Option<f64>,
    /// Fraction of frames tracked.
    pub tracked_fraction: f64,
    /// Keyframes inserted per 100 frames.
    pub keyframes_per_100: f64,
    /// Fraction of frames where the agent decided (valid steps).
    pub valid_fraction: f64,
}

/// Sim(3)-aligned RMSE of `est` against `gt` (`None` with fewer than 3 pairs
/// or a degenerate alignment).
pub fn ate(est: &[Vec3], gt: &[Vec3]) -> Option<f64> {
    if est.len() < 3 {
        return None;
    }
    let sim = umeyama(est, gt, true).ok()?;
    let se: f64 = est
        .iter()
        .zip(gt)
        .map(|(e, g)| (sim.transform(e) - g).norm_squared())
        .sum();
    Some((se / est.len() as f64).sqrt())
}

/// Run `policy` (`None`: heuristic) on each clip `(sequence, start, end)`.
pub fn evaluate(
    pool: &Arc<Vec<Frames>>,
    clips: &[(usize, usize, usize)],
    env_config: &VoEnvConfig,
    vo_config: Config,
    policy: &mut dyn FnMut(&Observation) -> Option<Action>,
) -> EvalSummary {
    let episodes: Vec<Episode> = clips
        .iter()
        .map(|&(seq, start, end)| Episode::Stored {
            pool: pool.clone(),
            seq,
            start,
            end,
        })
        .collect();
    evaluate_episodes(&episodes, env_config, vo_config, policy)
}

/// Run `policy` (`None`: heuristic) on each episode (dataset clips or
/// synthetic sequences).
pub fn evaluate_episodes(
    episodes: &[Episode],
    env_config: &VoEnvConfig,
    vo_config: Config,
    policy: &mut dyn FnMut(&Observation) -> Option<Action>,
) -> EvalSummary {
    let mut s = EvalSummary {
        clips: episodes.len(),
        ..EvalSummary::default()
    };
    let (mut steps, mut tracked, mut keyframes, mut valid, mut reward) =
        (0usize, 0usize, 0usize, 0usize, 0.0f64);
    let mut ates = Vec::new();
    for episode in episodes {
        let mut env = VoEnv::replaying(episode.clone(), env_config.clone(), vo_config);
        let mut obs = env.reset();
        let (mut est, mut gt) = (Vec::new(), Vec::new());
        loop {
            let action = policy(&obs);
            valid += usize::from(obs.valid);
            let step = env.step_with(action);
            steps += 1;
            reward += f64::from(step.reward);
            keyframes += usize::from(step.info.keyframe_inserted);
            if let Some((_, e, g)) = env.current() {
                tracked += 1;
                est.push(e.translation);
                gt.push(g.translation);
            }
            if step.done {
                s.failures += usize::from(step.info.failed);
                break;
            }
            obs = step.observation;
        }
        if let Some(a) = ate(&est, &gt) {
            ates.push(a);
        }
    }
    let n = steps.max(1) as f64;
    s.mean_reward = reward / n;
    s.tracked_fraction = tracked as f64 / n;
    s.keyframes_per_100 = 100.0 * keyframes as f64 / n;
    s.valid_fraction = valid as f64 / n;
    s.mean_ate = (!ates.is_empty()).then(|| ates.iter().sum::<f64>() / ates.len() as f64);
    s
}
