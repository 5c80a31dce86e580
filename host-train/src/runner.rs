//! Running the VO over a sequence of frames: the one loop shared by
//! `rlvo run`, `rlvo demo` and evaluations. Decision making is a small trait
//! so heuristics, fixed policies and (later) the agent plug in the same way.

use agent_core::FrameStep;
use firmware_sim::host::HostClock;
use vo_core::report::FrameReport;
use vo_core::{storage_bytes, Camera, Config, Decisions, Failure, ImageView, Se3, Stage, Vo};

use crate::error::{Error, Result};
use crate::trajectory::Trajectory;

/// Who takes the per-frame decisions.
pub trait DecisionPolicy {
    /// Decisions for the frame just tracked, given its report from
    /// [`Vo::track`] (called at agent steps only: the VO tracks, and
    /// tracked at the previous frame).
    fn decide(&mut self, tracked: &FrameReport) -> Decisions;
    /// Short name for logs.
    fn name(&self) -> String;
}

/// The built-in policies of `rlvo run --policy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuiltinPolicy {
    /// The VO's own heuristic (which one: `Config::heuristic`).
    Heuristic,
    /// A keyframe at every tracked frame.
    Always,
    /// No keyframe after initialisation.
    Never,
}

impl DecisionPolicy for BuiltinPolicy {
    fn decide(&mut self, _tracked: &FrameReport) -> Decisions {
        match self {
            BuiltinPolicy::Heuristic => Decisions::HEURISTIC,
            BuiltinPolicy::Always => Decisions {
                keyframe: Some(true),
                grid_cell_px: None,
            },
            BuiltinPolicy::Never => Decisions {
                keyframe: Some(false),
                grid_cell_px: None,
            },
        }
    }
    fn name(&self) -> String {
        format!("{self:?}").to_lowercase()
    }
}

/// One frame's row of the per-frame statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameRow {
    /// Frame index in the sequence.
    pub frame: usize,
    /// Timestamp (s).
    pub timestamp: f64,
    /// Stage after the frame.
    pub stage: Stage,
    /// Keyframe inserted.
    pub keyframe: bool,
    /// Grid cell size used (px).
    pub grid_cell_px: u16,
    /// Features tracked.
    pub tracked: u16,
    /// Landmark inliers of the pose optimisation.
    pub inliers: u16,
    /// Landmarks in the map after the frame.
    pub landmarks: u16,
    /// Landmarks of the previous frame lost at this frame.
    pub lost: u16,
    /// Depth seeds promoted to landmarks.
    pub promoted: u16,
    /// Depth seeds dropped as inconsistent.
    pub seeds_dropped: u16,
    /// VO processing time (ms, excluding image decoding).
    pub ms: f64,
    /// Why tracking failed at this frame (see [`FrameReport::failure`]).
    pub failure: Option<Failure>,
}

/// Result of a run.
#[derive(Clone, Debug, Default)]
pub struct RunOutput {
    /// Poses of the frames that ended in `Tracking`.
    pub trajectory: Trajectory,
    /// One row per processed frame.
    pub rows: Vec<FrameRow>,
    /// Resets (frames reported `Lost`).
    pub resets: usize,
    /// Tracking failures (frames where tracking was lost), recovered or not.
    pub failures: usize,
    /// Failures recovered by relocalisation in the same map (no reset).
    pub recovered: usize,
    /// Keyframes inserted.
    pub keyframes: usize,
}

/// How often one cause stopped tracking.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct CauseCount {
    /// The cause.
    pub cause: &'static str,
    /// Tracking failures with this cause.
    pub failures: usize,
    /// Resets (relocalisation gave up) with this cause.
    pub resets: usize,
}

/// One zeroed count per failure cause, in [`Failure::ALL`] order (the
/// order of every cause table).
fn cause_table() -> Vec<CauseCount> {
    Failure::ALL
        .iter()
        .map(|f| CauseCount {
            cause: f.name(),
            failures: 0,
            resets: 0,
        })
        .collect()
}

/// The causes that occur in `rows`, in check order.
pub fn cause_counts<'a>(rows: impl IntoIterator<Item = &'a FrameRow>) -> Vec<CauseCount> {
    let mut c = cause_table();
    for r in rows {
        let Some(f) = r.failure else { continue };
        if let Some(i) = Failure::ALL.iter().position(|&a| a == f) {
            if r.stage == Stage::Lost {
                c[i].resets += 1;
            } else {
                c[i].failures += 1;
            }
        }
    }
    c.retain(|c| c.failures + c.resets > 0);
    c
}

/// Merge per-sequence cause counts.
pub fn merge_causes<'a>(counts: impl IntoIterator<Item = &'a [CauseCount]>) -> Vec<CauseCount> {
    let mut all = cause_table();
    for cs in counts {
        for c in cs {
            if let Some(a) = all.iter_mut().find(|a| a.cause == c.cause) {
                a.failures += c.failures;
                a.resets += c.resets;
            }
        }
    }
    all.retain(|c| c.failures + c.resets > 0);
    all
}

/// One line of cause counts: `cause failures/resets, ...` (or `none`).
pub fn causes_line(counts: &[CauseCount]) -> String {
    if counts.is_empty() {
        return "none".into();
    }
    counts
        .iter()
        .map(|c| format!("{} {}/{}", c.cause, c.failures, c.resets))
        .collect::<Vec<_>>()
        .join(", ")
}

impl RunOutput {
    /// Median VO time per frame (ms).
    pub fn median_ms(&self) -> f64 {
        let mut v: Vec<f64> = self.rows.iter().map(|r| r.ms).collect();
        if v.is_empty() {
            return 0.0;
        }
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    }

    /// Whether the run completed (tracking never reset).
    pub fn completed(&self) -> bool {
        self.resets == 0 && !self.trajectory.is_empty()
    }

    /// Failure causes of this run (failures and resets per cause).
    pub fn causes(&self) -> Vec<CauseCount> {
        cause_counts(&self.rows)
    }

    /// The first frame where tracking failed (index and timestamp), if any.
    pub fn first_failure(&self) -> Option<(usize, f64)> {
        self.rows
            .iter()
            .find(|r| r.failure.is_some())
            .map(|r| (r.frame, r.timestamp))
    }

    /// The trajectory up to (excluding) the first tracking failure.
    pub fn trajectory_before_failure(&self) -> Result<Trajectory> {
        let Some((_, t)) = self.first_failure() else {
            return Ok(self.trajectory.clone());
        };
        let n = self.trajectory.stamps.partition_point(|&s| s < t);
        Trajectory::new(
            self.trajectory.stamps[..n].to_vec(),
            self.trajectory.poses[..n].to_vec(),
        )
    }

    /// The per-frame statistics as CSV.
    pub fn stats_csv(&self) -> String {
        let mut s =
            String::from("frame,timestamp,stage,keyframe,grid_cell_px,tracked,inliers,landmarks,lost,promoted,seeds_dropped,ms,failure\n");
        for r in &self.rows {
            s += &format!(
                "{},{:.6},{:?},{},{},{},{},{},{},{},{},{:.3},{}\n",
                r.frame,
                r.timestamp,
                r.stage,
                r.keyframe as u8,
                r.grid_cell_px,
                r.tracked,
                r.inliers,
                r.landmarks,
                r.lost,
                r.promoted,
                r.seeds_dropped,
                r.ms,
                r.failure.map_or("", Failure::name)
            );
        }
        s
    }
}

/// A frame source: `frame(i)` gives the image, timestamp and ground truth.
pub trait FrameSource {
    /// The camera.
    fn camera(&self) -> Camera;
    /// Number of frames.
    fn len(&self) -> usize;
    /// Whether there are no frames.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Frame `i`: greyscale pixels (`width * height`), timestamp, ground truth.
    fn frame(&self, i: usize) -> Result<(Vec<u8>, f64, Option<Se3>)>;
}

impl FrameSource for crate::dataset::Sequence {
    fn camera(&self) -> Camera {
        *crate::dataset::Sequence::camera(self)
    }
    fn len(&self) -> usize {
        crate::dataset::Sequence::len(self)
    }
    fn frame(&self, i: usize) -> Result<(Vec<u8>, f64, Option<Se3>)> {
        let img = self.image(i)?;
        let t = self.timestamp(i).unwrap_or(i as f64);
        Ok((img.data, t, self.ground_truth(i)))
    }
}

/// Renders each frame on demand (a fresh buffer per call: the render costs
/// far more than the allocation).
impl FrameSource for crate::synth::SynthSequence {
    fn camera(&self) -> Camera {
        *crate::synth::SynthSequence::camera(self)
    }
    fn len(&self) -> usize {
        crate::synth::SynthSequence::len(self)
    }
    fn frame(&self, i: usize) -> Result<(Vec<u8>, f64, Option<Se3>)> {
        let mut buf = crate::synth::FrameBuffer::default();
        self.render(i, &mut buf)?;
        Ok((buf.image().to_vec(), buf.timestamp(), Some(buf.pose())))
    }
}

/// Frames rendered once and kept in memory, for runs that replay the same
/// frames many times (grid searches, policy comparisons).
#[derive(Clone, Debug)]
pub struct RenderedFrames {
    camera: Camera,
    frames: Vec<(Vec<u8>, f64, Se3)>,
}

impl RenderedFrames {
    /// Render the first `max_frames` frames of `source` (all when `None`).
    pub fn new(source: &dyn FrameSource, max_frames: Option<usize>) -> Result<Self> {
        let n = max_frames.unwrap_or(usize::MAX).min(source.len());
        let frames = (0..n)
            .map(|i| {
                let (img, t, gt) = source.frame(i)?;
                let gt = gt.ok_or_else(|| {
                    Error::InvalidArgument(format!("frame {i} has no ground truth"))
                })?;
                Ok((img, t, gt))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            camera: source.camera(),
            frames,
        })
    }

    /// The ground-truth trajectory of the kept frames.
    pub fn ground_truth(&self) -> Result<Trajectory> {
        Trajectory::new(
            self.frames.iter().map(|f| f.1).collect(),
            self.frames.iter().map(|f| f.2).collect(),
        )
    }
}

impl FrameSource for RenderedFrames {
    fn camera(&self) -> Camera {
        self.camera
    }
    fn len(&self) -> usize {
        self.frames.len()
    }
    fn frame(&self, i: usize) -> Result<(Vec<u8>, f64, Option<Se3>)> {
        stored_frame(&self.frames, i)
    }
}

/// Frame `i` of frames held in memory (the in-memory frame sources).
pub(crate) fn stored_frame<G: Copy + Into<Option<Se3>>>(
    frames: &[(Vec<u8>, f64, G)],
    i: usize,
) -> Result<(Vec<u8>, f64, Option<Se3>)> {
    let (img, t, gt) = frames.get(i).ok_or(Error::FrameOutOfRange {
        index: i,
        len: frames.len(),
    })?;
    Ok((img.clone(), *t, (*gt).into()))
}

/// A boxed VO for `camera` with its image storage.
pub fn new_vo(camera: Camera, config: Config) -> Result<Box<Vo<Vec<u8>>>> {
    let storage = vec![0u8; storage_bytes(camera.width as usize, camera.height as usize)];
    Ok(Box::new(Vo::new(camera, config, storage)?))
}

/// Run the VO over `frames` (at most `max_frames`), with `policy` deciding.
/// `use_gt` passes the ground truth to the VO (needed by ground-truth init).
pub fn run_vo(
    frames: &dyn FrameSource,
    config: Config,
    policy: &mut dyn DecisionPolicy,
    max_frames: Option<usize>,
    progress: bool,
) -> Result<RunOutput> {
    let camera = frames.camera();
    let mut vo = new_vo(camera, config)?;
    let n = max_frames.unwrap_or(usize::MAX).min(frames.len());
    let bar = if progress {
        indicatif::ProgressBar::new(n as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut out = RunOutput::default();
    let (mut stamps, mut poses) = (Vec::new(), Vec::new());
    let mut driver = FrameStep::new(HostClock::default());
    for i in 0..n {
        let (pixels, t, gt) = frames.frame(i)?;
        let view = ImageView::new(&pixels, camera.width as usize, camera.height as usize)
            .map_err(Error::from)?;
        // Track, let the policy decide on the tracked frame, finish it; the
        // time is the VO's (both halves), not the policy's.
        let (r, ticks) = driver.step(&mut *vo, view, t, gt.as_ref(), |r| policy.decide(r))?;
        let ms = ticks.vo as f64 / 1e6;
        out.rows.push(FrameRow {
            frame: i,
            timestamp: t,
            stage: r.stage,
            keyframe: r.keyframe_inserted,
            grid_cell_px: r.grid_cell_px,
            tracked: r.tracked,
            inliers: r.inliers,
            landmarks: r.map_stats[0] as u16,
            lost: r.lost,
            promoted: r.promoted,
            seeds_dropped: r.seeds_dropped,
            ms,
            failure: r.failure,
        });
        out.resets += (r.stage == Stage::Lost) as usize;
        out.failures += (r.failure.is_some() && r.stage != Stage::Lost) as usize;
        out.recovered +=
            (r.stage == Stage::Tracking && r.previous_stage == Stage::Relocalising) as usize;
        out.keyframes += r.keyframe_inserted as usize;
        if r.stage == Stage::Tracking && stamps.last().is_none_or(|&l| t > l) {
            stamps.push(t);
            poses.push(r.pose);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    out.trajectory = Trajectory::new(stamps, poses)?;
    Ok(out)
}
