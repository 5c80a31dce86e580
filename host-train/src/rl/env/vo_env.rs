//! The VO environment: `vo_core::Vo` driven along a sequence of frames with
//! ground truth. Frames come from a pool of dataset sequences held in memory
//! (one episode = a random clip of a random sequence), or from the synthetic
//! generator (one episode = a new random world and trajectory, rendered
//! frame by frame as the VO consumes it). An episode ends at the end of the
//! clip or when the VO resets (`Stage::Lost`).
//!
//! Step semantics: the observation of frame `t` is the VO's report after
//! tracking frame `t` (`Vo::track`, before any keyframe insertion); the
//! action taken there is frame `t`'s own keyframe decision and grid size
//! (`Vo::decide`), as the VO's heuristics decide after tracking; the step
//! then tracks frame `t + 1`, where its reward is measured. Invalid steps
//! (not tracking at `t` or `t - 1`) run the VO's heuristic and earn no
//! reward.

use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use vo_core::{
    storage_bytes, Camera, Config, Decisions, ImageView, Se3, Stage, Vo, GRID_CELL_SIZES,
};

use super::prerendered::PrerenderedPool;
use super::reward::{ErrorWindow, RewardConfig};
use super::synth_source::SynthEpisodes;
use super::{Action, Env, Observation, Step, StepInfo, MAX_KEYPOINTS};
use crate::ablation::Ablation;
use crate::dataset::Sequence;
use crate::error::{Error, Result};
use crate::rl::rng::Rng;
use crate::runner::FrameSource;
use crate::synth::{FrameBuffer, SynthSequence};
use agent_core::FrameStep;
use firmware_sim::host::HostClock;

/// A sequence held in memory: greyscale frames, ground-truth poses
/// (`T_world_cam`) and timestamps, at the training resolution.
#[derive(Clone, Debug)]
pub struct Frames {
    /// Name for logs.
    pub name: String,
    /// Camera of the stored frames.
    pub camera: Camera,
    /// Row-major greyscale frames, `camera.width * camera.height` bytes each.
    pub images: Vec<Vec<u8>>,
    /// Ground-truth camera poses.
    pub poses: Vec<Se3>,
    /// Timestamps in seconds.
    pub timestamps: Vec<f64>,
}

/// 2x2 box downsampling of a `w x h` greyscale image.
pub fn half_size(image: &[u8], w: usize, h: usize) -> (Vec<u8>, usize, usize) {
    let (hw, hh) = (w / 2, h / 2);
    let mut out = vec![0u8; hw * hh];
    for y in 0..hh {
        for x in 0..hw {
            let p = |dx: usize, dy: usize| u16::from(image[(2 * y + dy) * w + 2 * x + dx]);
            out[y * hw + x] = ((p(0, 0) + p(1, 0) + p(0, 1) + p(1, 1) + 2) / 4) as u8;
        }
    }
    (out, hw, hh)
}

impl Frames {
    /// A sequence of `camera` without frames.
    pub fn empty(camera: Camera) -> Frames {
        Frames {
            name: String::new(),
            camera,
            images: Vec::new(),
            poses: Vec::new(),
            timestamps: Vec::new(),
        }
    }

    /// Load frames `range` of a dataset sequence with ground truth, at half
    /// size when `half`.
    pub fn from_sequence(
        seq: &Sequence,
        range: std::ops::Range<usize>,
        half: bool,
    ) -> Result<Frames> {
        let mut camera = *seq.camera();
        if half {
            camera = camera.scaled(0.5);
            // half_size drops an odd last row/column
            camera.width = seq.camera().width / 2;
            camera.height = seq.camera().height / 2;
        }
        let mut f = Frames {
            name: format!("{}[{}..{}]", seq.name(), range.start, range.end),
            camera,
            images: Vec::new(),
            poses: Vec::new(),
            timestamps: Vec::new(),
        };
        for i in range {
            let gt = seq.ground_truth(i).ok_or_else(|| {
                Error::InvalidArgument(format!("{}: frame {i} has no ground truth", seq.name()))
            })?;
            let img = seq.image(i)?;
            let (w, h) = (img.width as usize, img.height as usize);
            let pixels = if half {
                half_size(&img.data, w, h).0
            } else {
                img.data.clone()
            };
            f.images.push(pixels);
            f.poses.push(gt);
            f.timestamps.push(seq.timestamp(i).unwrap_or(0.0));
        }
        if f.images.len() < 2 {
            return Err(Error::InvalidArgument(format!(
                "{}: fewer than 2 frames",
                f.name
            )));
        }
        Ok(f)
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.images.len()
    }

    /// True without frames.
    pub fn is_empty(&self) -> bool {
        self.images.is_empty()
    }
}

impl FrameSource for Frames {
    fn camera(&self) -> vo_core::Camera {
        self.camera
    }
    fn len(&self) -> usize {
        self.images.len()
    }
    fn frame(&self, i: usize) -> Result<(Vec<u8>, f64, Option<vo_core::Se3>)> {
        let missing = || Error::InvalidArgument(format!("{}: no frame {i}", self.name));
        let image = self.images.get(i).ok_or_else(missing)?.clone();
        let t = self.timestamps.get(i).copied().unwrap_or(0.0);
        Ok((image, t, self.poses.get(i).copied()))
    }
}

/// Settings of the VO env.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VoEnvConfig {
    /// Frames per training episode (a random clip; the whole sequence when
    /// it is shorter).
    pub clip_frames: usize,
    /// Reward weights.
    pub reward: RewardConfig,
    /// Frames ahead the privileged ground-truth motion looks (1: to the
    /// next frame, the reference; more: the motion over the next `h`
    /// frames, so the critic sees a fast stretch coming before it starts,
    /// clamped at the episode end).
    pub privileged_horizon: usize,
    /// What the agent sees and decides (`[vo.env.ablation]`; all of it by
    /// default).
    pub ablation: Ablation,
}

impl Default for VoEnvConfig {
    fn default() -> Self {
        VoEnvConfig {
            clip_frames: 100,
            reward: RewardConfig::default(),
            privileged_horizon: 1,
            ablation: Ablation::FULL,
        }
    }
}

/// Observation of a VO report (raw stats; the trainer normalises).
pub fn observe(report: &vo_core::FrameReport, privileged: [f32; 7]) -> Observation {
    Observation {
        stats: report.map_stats,
        keypoints: report
            .keypoints
            .iter()
            .take(MAX_KEYPOINTS)
            .map(|k| [k.inv_depth, k.u, k.v])
            .collect(),
        privileged,
        valid: report.is_agent_step(),
    }
}

/// Where an env's episodes come from.
#[derive(Clone, Debug)]
pub enum Source {
    /// Random clips of sequences held in memory.
    Pool(Arc<Vec<Frames>>),
    /// A new random synthetic sequence per episode.
    Synth(Arc<SynthEpisodes>),
    /// A sequence of a pool of pre-rendered synthetic sequences per episode
    /// (refreshed between iterations, see [`PrerenderedPool`]).
    Prerendered(Arc<PrerenderedPool>),
}

/// The frames of the current episode.
enum Clip {
    /// Sequence `seq` of the pool.
    Stored(usize),
    /// A synthetic sequence, rendered on demand.
    Rendered(Arc<SynthSequence>),
    /// A pre-rendered sequence.
    Pooled(Arc<Frames>),
}

/// One fixed episode to replay (evaluation).
#[derive(Clone, Debug)]
pub enum Episode {
    /// Frames `start..end` of sequence `seq` of the pool.
    Stored {
        /// The pool.
        pool: Arc<Vec<Frames>>,
        /// Sequence index.
        seq: usize,
        /// First frame.
        start: usize,
        /// One past the last frame.
        end: usize,
    },
    /// A whole synthetic sequence.
    Rendered(Arc<SynthSequence>),
}

/// One VO environment over a source of sequences.
pub struct VoEnv {
    source: Source,
    config: VoEnvConfig,
    vo_config: Config,
    vo: Option<Vo<Vec<u8>>>,
    /// Drives the VO frame by frame, as the runner and the firmware do.
    driver: FrameStep<HostClock>,
    rng: Rng,
    clip: Clip,
    frame: FrameBuffer,
    t: usize,
    end: usize,
    window: ErrorWindow,
    e_tran: Option<f64>,
    valid: bool,
    /// Fixed episode instead of random ones (evaluation).
    fixed: Option<Episode>,
}

impl VoEnv {
    /// A training env sampling clips from `pool`.
    pub fn new(pool: Arc<Vec<Frames>>, config: VoEnvConfig, vo_config: Config, seed: u64) -> VoEnv {
        VoEnv::from_source(Source::Pool(pool), config, vo_config, seed)
    }

    /// A training env drawing a new synthetic sequence every episode.
    pub fn synthetic(
        episodes: Arc<SynthEpisodes>,
        config: VoEnvConfig,
        vo_config: Config,
        seed: u64,
    ) -> VoEnv {
        VoEnv::from_source(Source::Synth(episodes), config, vo_config, seed)
    }

    /// A training env over `source`.
    pub fn from_source(source: Source, config: VoEnvConfig, vo_config: Config, seed: u64) -> VoEnv {
        VoEnv {
            source,
            config,
            vo_config,
            vo: None,
            rng: Rng::new(seed),
            clip: Clip::Stored(0),
            frame: FrameBuffer::default(),
            t: 0,
            end: 0,
            window: ErrorWindow::default(),
            e_tran: None,
            valid: false,
            fixed: None,
            driver: FrameStep::new(HostClock::default()),
        }
    }

    /// An env that replays `episode` at every reset (evaluation).
    pub fn replaying(episode: Episode, config: VoEnvConfig, vo_config: Config) -> VoEnv {
        let source = match &episode {
            Episode::Stored { pool, .. } => Source::Pool(pool.clone()),
            Episode::Rendered(_) => Source::Pool(Arc::new(Vec::new())),
        };
        let mut env = VoEnv::from_source(source, config, vo_config, 0);
        env.fixed = Some(episode);
        env
    }

    /// Always replay frames `start..end` of sequence `seq` of the pool
    /// (evaluation; no effect on a synthetic env).
    pub fn with_fixed_clip(mut self, seq: usize, start: usize, end: usize) -> VoEnv {
        if let Source::Pool(pool) = &self.source {
            self.fixed = Some(Episode::Stored {
                pool: pool.clone(),
                seq,
                start,
                end,
            });
        }
        self
    }

    /// Camera of the current episode (`None` before the first reset).
    pub fn camera(&self) -> Option<Camera> {
        self.vo.as_ref().map(|vo| *vo.camera())
    }

    /// Ground-truth pose of frame `t` of the current episode.
    fn gt_pose(&self, t: usize) -> Option<Se3> {
        match (&self.clip, &self.source) {
            (Clip::Stored(seq), Source::Pool(pool)) => pool.get(*seq)?.poses.get(t).copied(),
            (Clip::Rendered(seq), _) => seq.poses().get(t).copied(),
            (Clip::Pooled(f), _) => f.poses.get(t).copied(),
            _ => None,
        }
    }

    /// Current frame index and estimated pose (when tracking).
    pub fn current(&self) -> Option<(usize, Se3, Se3)> {
        let vo = self.vo.as_ref()?;
        let gt = self.gt_pose(self.t)?;
        (vo.stage() == Stage::Tracking).then(|| (self.t, vo.report().pose, gt))
    }

    /// Privileged critic inputs at the current frame: e_tran, then the
    /// ground-truth translation and rotation vector from this frame to the
    /// one `privileged_horizon` frames ahead (the last of the episode when
    /// that is nearer; zeros at the last frame).
    pub fn privileged(&self) -> [f32; 7] {
        let mut p = [0.0f32; 7];
        p[0] = self.e_tran.unwrap_or(0.0) as f32;
        let ahead =
            (self.t + self.config.privileged_horizon.max(1)).min(self.end.saturating_sub(1));
        if ahead > self.t {
            if let (Some(a), Some(b)) = (self.gt_pose(self.t), self.gt_pose(ahead)) {
                let rel = a.inverse() * b;
                let r = rel.rotation.log();
                for k in 0..3 {
                    p[1 + k] = rel.translation[k] as f32;
                    p[4 + k] = r[k] as f32;
                }
            }
        }
        p
    }

    /// The observation of `report` with what the ablation removes taken
    /// out (keypoints for the actor, privileged values for the critic).
    fn observe(&self, report: &vo_core::FrameReport) -> Observation {
        let ablation = self.config.ablation;
        let privileged = if ablation.privileged {
            self.privileged()
        } else {
            [0.0; 7]
        };
        let mut obs = observe(report, privileged);
        if !ablation.keypoints {
            obs.keypoints.clear();
        }
        obs
    }

    /// Track frame `self.t` (its keyframe decision stays open at an agent
    /// step, for the next `step`); returns (report clone, vo seconds, frame
    /// fetch/render seconds).
    fn track(&mut self) -> (Option<vo_core::FrameReport>, f32) {
        let t_render = Instant::now();
        let stored = match (&self.clip, &self.source) {
            (Clip::Stored(seq), Source::Pool(pool)) => pool.get(*seq),
            (Clip::Pooled(f), _) => Some(&**f),
            _ => None,
        };
        let (view, gt, ts) = match (&self.clip, stored) {
            (Clip::Stored(_) | Clip::Pooled(_), Some(f)) => {
                let (w, h) = (f.camera.width as usize, f.camera.height as usize);
                let (Some(img), Some(&gt), Some(&ts)) = (
                    f.images.get(self.t),
                    f.poses.get(self.t),
                    f.timestamps.get(self.t),
                ) else {
                    return (None, 0.0);
                };
                (ImageView::new(img, w, h).ok(), gt, ts)
            }
            (Clip::Rendered(seq), _) => {
                if seq.render(self.t, &mut self.frame).is_err() {
                    return (None, 0.0);
                }
                (
                    self.frame.view().ok(),
                    self.frame.pose(),
                    self.frame.timestamp(),
                )
            }
            _ => return (None, 0.0),
        };
        let render_s = t_render.elapsed().as_secs_f32();
        let report = match (self.vo.as_mut(), view) {
            (Some(vo), Some(view)) => match self.driver.track(vo, view, ts, Some(&gt)) {
                Ok(_) => Some(vo.report().clone()),
                Err(_) => None,
            },
            _ => None,
        };
        (report, render_s)
    }

    /// Pick the next episode: `(clip, start, end, camera)`.
    fn next_episode(&mut self) -> Option<(Clip, usize, usize, Camera)> {
        if let Some(ep) = &self.fixed {
            return Some(match ep {
                Episode::Stored {
                    pool,
                    seq,
                    start,
                    end,
                } => (Clip::Stored(*seq), *start, *end, pool.get(*seq)?.camera),
                Episode::Rendered(seq) => {
                    (Clip::Rendered(seq.clone()), 0, seq.len(), *seq.camera())
                }
            });
        }
        match &self.source {
            Source::Pool(pool) => {
                if pool.is_empty() {
                    return None;
                }
                let seq = self.rng.below(pool.len());
                let n = pool[seq].len();
                let len = self.config.clip_frames.clamp(2, n.max(2));
                let start = self.rng.below(n.saturating_sub(len) + 1);
                Some((
                    Clip::Stored(seq),
                    start,
                    (start + len).min(n),
                    pool[seq].camera,
                ))
            }
            Source::Synth(episodes) => {
                let seq = episodes.draw(&mut self.rng).ok()?;
                let (n, camera) = (seq.len(), *seq.camera());
                Some((Clip::Rendered(Arc::new(seq)), 0, n, camera))
            }
            Source::Prerendered(pool) => {
                let frames = pool.draw(&mut self.rng)?;
                let (n, camera) = (frames.len(), frames.camera);
                (n >= 2).then_some((Clip::Pooled(frames), 0, n, camera))
            }
        }
    }
}

impl Env for VoEnv {
    fn reset(&mut self) -> Observation {
        let Some((clip, start, end, camera)) = self.next_episode() else {
            return Observation::default();
        };
        self.clip = clip;
        self.t = start;
        self.end = end;
        self.window.clear();
        self.e_tran = None;
        let needs_new = self.vo.as_ref().is_none_or(|vo| *vo.camera() != camera);
        if needs_new {
            let storage = vec![0u8; storage_bytes(camera.width as usize, camera.height as usize)];
            self.vo = Vo::new(camera, self.vo_config, storage).ok();
        } else if let Some(vo) = self.vo.as_mut() {
            vo.reset();
        }
        let (report, _) = self.track();
        self.valid = false;
        match report {
            Some(r) => self.observe(&r),
            None => Observation::default(),
        }
    }
    fn step(&mut self, action: Action) -> Step {
        self.step_with(Some(action))
    }
    fn uses_keyframe_head(&self) -> bool {
        self.config.ablation.keyframe_action
    }
    fn uses_grid_head(&self) -> bool {
        self.config.ablation.grid_action
    }
    fn begin_iteration(&mut self, iteration: usize) {
        if let Source::Prerendered(pool) = &self.source {
            // the first env renders what changed; the others find it ready
            if let Err(e) = pool.prepare(iteration) {
                eprintln!(
                    "warning: pre-rendering the training pool for iteration {iteration}: {e}; \
                     keeping the previous sequences"
                );
            }
        }
    }
    fn step_expert(&mut self) -> Option<(Step, Action)> {
        let step = self.step_with(None);
        // What the heuristic did at this frame: its keyframe decision (at a
        // valid step the VO tracks, so an inserted keyframe is its choice)
        // and the cell size it detected with.
        let grid = GRID_CELL_SIZES
            .iter()
            .position(|&c| c == self.vo_config.grid_cell_px)
            .unwrap_or(0);
        let action = Action {
            keyframe: usize::from(step.info.keyframe_inserted),
            grid,
        };
        Some((step, action))
    }
}

impl VoEnv {
    /// Advance one step: decide on the frame the observation showed (the
    /// VO tracked it and left its keyframe decision open at a valid step),
    /// then track the next frame. `None` lets the VO's heuristic decide even
    /// at a valid step (the baseline in evaluation; its reward charges the
    /// keyframes the heuristic inserted, so it compares with an agent's).
    pub fn step_with(&mut self, action: Option<Action>) -> Step {
        let decided = self.valid;
        let decisions = match action {
            Some(a) if decided => self
                .config
                .ablation
                .decisions(a.decisions(&GRID_CELL_SIZES)),
            _ => Decisions::HEURISTIC,
        };
        let finished = match self.vo.as_mut() {
            Some(vo) => self.driver.finish(vo, decisions).ok(),
            None => None,
        };
        // the VO time of the frame this step finished (tracking + decision)
        let vo_s = finished.map_or(0.0, |(_, ticks)| ticks.vo as f32 * 1e-9);
        let inserted = finished.map(|(r, _)| r.keyframe_inserted);
        self.t += 1;
        let (report, render_s) = match inserted {
            Some(_) => self.track(),
            None => (None, 0.0),
        };
        let inserted = inserted.unwrap_or(false);
        let Some(report) = report else {
            // The VO rejected the frame: end the episode as a failure.
            self.valid = false;
            return Step {
                observation: Observation::default(),
                reward: -self.config.reward.failure,
                done: true,
                info: StepInfo {
                    keyframe_inserted: inserted,
                    failed: true,
                    vo_s,
                    render_s,
                    ..StepInfo::default()
                },
            };
        };
        self.e_tran = None;
        let gt = self.gt_pose(self.t);
        if let (Stage::Tracking, Some(gt)) = (report.stage, gt) {
            self.e_tran = self.window.push(report.pose.translation, gt.translation);
        } else {
            self.window.clear();
        }
        let failed = report.stage == Stage::Lost;
        // the keyframes the agent asked for, or the rule's where the rule
        // decided (no agent, or an agent without the keyframe action)
        let keyframe_charged = match action {
            Some(a) if self.config.ablation.keyframe_action => a.keyframe == 1,
            _ => inserted,
        };
        let mut reward = if decided {
            self.config
                .reward
                .reward(self.e_tran, keyframe_charged, report.tracked)
        } else {
            0.0
        };
        if failed {
            // Credited to the last valid step by the masked buffer when
            // this step itself is invalid (relocalisation ran out).
            reward -= self.config.reward.failure;
        }
        let done = failed || self.t + 1 >= self.end;
        let observation = self.observe(&report);
        self.valid = observation.valid;
        Step {
            observation,
            reward,
            done,
            info: StepInfo {
                keyframe_inserted: inserted,
                e_tran: self.e_tran.map(|e| e as f32),
                failed,
                vo_s,
                render_s,
            },
        }
    }
}
