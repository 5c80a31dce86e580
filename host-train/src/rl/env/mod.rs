//! The environment interface PPO trains against, and the agent observation.
//!
//! Every environment speaks the agent's observation format (24 fixed values,
//! a variable set of keypoint triples, 7 privileged critic values) and the
//! agent's two-headed action, so the same network and trainer serve CartPole,
//! the mock env and the VO env.
//!
//! The environments: [`vo_env`] (the VO over dataset or synthetic frames,
//! with its [`reward`] and [`synth_source`] of random worlds), [`cartpole`]
//! and [`keypoint_task`] (small tasks that check the trainer learns), and
//! [`vo_eval`] (greedy episodes scored by ATE). Nothing here depends on the
//! learner: the network and PPO live in [`super::learn`].

pub mod cartpole;
pub mod keypoint_task;
pub mod prerendered;
pub mod reward;
pub mod synth_source;
pub mod vo_env;
pub mod vo_eval;

use vo_core::report::{DEFAULT_KEYPOINTS, MAP_STATS};

/// Number of privileged critic-only inputs (e_tran, GT translation to the
/// next frame, GT rotation vector to the next frame).
pub const PRIVILEGED: usize = 7;

/// Most keypoints an observation may carry (the reference's 180).
pub const MAX_KEYPOINTS: usize = DEFAULT_KEYPOINTS;

/// The action heads' sizes (keyframe no / yes; one grid option per
/// `vo_core::GRID_CELL_SIZES`), as the exported network has them.
pub use agent_core::dims::{N_GRID, N_KEYFRAME};

const _: () = assert!(N_GRID == vo_core::GRID_CELL_SIZES.len());

/// What the agent (actor) and the privileged critic see at one step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observation {
    /// The fixed values, not normalised (the trainer normalises them).
    pub stats: [f32; MAP_STATS],
    /// Keypoint triples `(inverse depth or 0, u / width, v / height)`, at
    /// most [`MAX_KEYPOINTS`]; the count defines the padding.
    pub keypoints: Vec<[f32; 3]>,
    /// Critic-only values (zero where an env has none).
    pub privileged: [f32; PRIVILEGED],
    /// Whether the agent decides at this step (the VO tracked now and at the
    /// previous step); invalid steps are never trained on.
    pub valid: bool,
}

impl Observation {
    /// The actor's part in `agent-core`'s format (what the exported network
    /// reads; keypoints beyond its capacity are dropped).
    pub fn to_agent(&self) -> agent_core::Observation {
        let mut a = agent_core::Observation::new(self.stats);
        for k in &self.keypoints {
            if !a.push(k[0], k[1], k[2]) {
                break;
            }
        }
        a
    }
}

/// The agent's decision: one index per head (`agent-core`'s, so training
/// and the exported network map head indices to VO decisions the same way,
/// through [`Action::decisions`]).
pub use agent_core::Action;

/// Result of one environment step.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// Observation after the step (the terminal one when `done`).
    pub observation: Observation,
    /// Reward for the action just taken.
    pub reward: f32,
    /// The episode ended with this step; the trainer calls `reset` next.
    pub done: bool,
    /// Env-specific diagnostics for the metrics.
    pub info: StepInfo,
}

/// Per-step diagnostics the trainer aggregates into its metrics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// A keyframe was inserted at the frame this step's decision applied
    /// to (VO envs: the frame the step's observation showed).
    pub keyframe_inserted: bool,
    /// Translation error of the reward window (VO envs), if computed.
    pub e_tran: Option<f32>,
    /// The episode ended because the env failed (VO lost), not by running
    /// out of data.
    pub failed: bool,
    /// Seconds in the VO of the frame this step finished, tracking and
    /// decision (0 when not measured).
    pub vo_s: f32,
    /// Seconds this step spent producing the image (rendering or loading).
    pub render_s: f32,
}

/// An episodic environment with the agent's observation and action spaces.
pub trait Env: Send {
    /// Start a new episode and return its first observation.
    fn reset(&mut self) -> Observation;
    /// Apply `action` and advance one step.
    fn step(&mut self, action: Action) -> Step;
    /// Whether the grid head has any effect in this env; when false the
    /// trainer leaves that head out of the loss (its log-probability and
    /// entropy), so CartPole trains a single 2-way head.
    fn uses_grid_head(&self) -> bool {
        true
    }
    /// Whether the keyframe head has any effect (false where the VO's rule
    /// inserts keyframes whatever the agent outputs: that head leaves the
    /// loss).
    fn uses_keyframe_head(&self) -> bool {
        true
    }
    /// Advance one step with the env's own expert deciding (the VO's
    /// heuristic) and return the step with the action that expert took, for
    /// imitation warm-up; `None` when the env has no expert.
    fn step_expert(&mut self) -> Option<(Step, Action)> {
        None
    }
    /// Called by the trainer before the rollout of iteration `iteration`,
    /// env by env, outside the parallel stepping: an env whose episodes
    /// come from a shared pool refreshes it here (deterministically).
    fn begin_iteration(&mut self, _iteration: usize) {}
}
