//! What the VO reports after each frame: the boundary to agent-core, the RL
//! environment and the telemetry. One plain struct, no behaviour.

use heapless::Vec;
use serde::{Deserialize, Serialize};

use crate::geometry::Se3;

/// Number of fixed map statistics in [`FrameReport::map_stats`].
pub const MAP_STATS: usize = 24;

/// Default keypoint capacity of a report (the reference uses 180).
pub const DEFAULT_KEYPOINTS: usize = 180;

/// Inverse depths reported to the agent are clamped to this value.
pub const MAX_INV_DEPTH: f32 = 20.0;

/// Processing stage of the VO after a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stage {
    /// Waiting for / building the initial two-view map.
    #[default]
    Initialising,
    /// Tracking the map normally.
    Tracking,
    /// Tracking was lost; trying to relocalise against recent keyframes.
    Relocalising,
    /// Relocalisation failed too often: the map was reset at this frame (the
    /// next frame starts initialising again). Ends an RL episode.
    Lost,
}

/// Why tracking failed at a frame: the check that stopped it, in the order
/// the VO runs them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Failure {
    /// The frame was blank or saturated (image deviation below `min_image_std`).
    BadImage,
    /// The map held fewer than `min_tracked` landmarks before the frame: the
    /// depth filters did not supply landmarks fast enough (map starvation).
    MapStarved,
    /// Fewer than `min_tracked` landmarks tracked, most of the lost ones
    /// because their prediction left the image.
    LeftImage,
    /// Fewer than `min_tracked` landmarks tracked, most of the lost ones
    /// because KLT did not converge on them.
    TooFewTracked,
    /// The motion-only pose optimisation diverged or was degenerate.
    PoseDiverged,
    /// Fewer than `min_tracked` inliers after the pose optimisation.
    TooFewInliers,
    /// More than `max_lost` landmarks lost against the previous frame.
    TooManyLost,
}

impl Failure {
    /// Every cause, in check order.
    pub const ALL: [Failure; 7] = [
        Failure::BadImage,
        Failure::MapStarved,
        Failure::LeftImage,
        Failure::TooFewTracked,
        Failure::PoseDiverged,
        Failure::TooFewInliers,
        Failure::TooManyLost,
    ];

    /// Short snake-case name (statistics files, tables).
    pub fn name(self) -> &'static str {
        match self {
            Failure::BadImage => "bad_image",
            Failure::MapStarved => "map_starved",
            Failure::LeftImage => "left_image",
            Failure::TooFewTracked => "too_few_tracked",
            Failure::PoseDiverged => "pose_diverged",
            Failure::TooFewInliers => "too_few_inliers",
            Failure::TooManyLost => "too_many_lost",
        }
    }
}

/// A tracked keypoint as the agent sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Keypoint {
    /// `min(1 / depth, MAX_INV_DEPTH)` in the map's units, or 0 without a
    /// converged depth estimate.
    pub inv_depth: f32,
    /// Horizontal position divided by the image width, in `[0, 1)`.
    pub u: f32,
    /// Vertical position divided by the image height, in `[0, 1)`.
    pub v: f32,
}

/// Everything the VO exposes after processing one frame.
///
/// `map_stats` layout (the reference's 24 values): 0 tracked landmarks; 1
/// frames since last keyframe; 2-8 pose of the current frame relative to the
/// last keyframe (t xyz, q xyzw; -1 when there is none); 9 frames since the
/// oldest keyframe in the map; 10-16 relative pose to the oldest keyframe;
/// 17-23 relative pose previous frame -> current frame. When the VO is not
/// tracking, everything but index 1 is zero.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameReport<const K: usize = DEFAULT_KEYPOINTS> {
    /// Index of the frame since the VO was created (not reset by a reset).
    pub frame_index: u32,
    /// Timestamp of the frame in seconds, as given by the caller.
    pub timestamp: f64,
    /// Stage after this frame.
    pub stage: Stage,
    /// Stage after the previous frame (a step is agent-valid when both are
    /// [`Stage::Tracking`]).
    pub previous_stage: Stage,
    /// Estimated camera pose `T_world_cam` (meaningful when tracking).
    pub pose: Se3,
    /// The 24 map statistics (layout above).
    pub map_stats: [f32; MAP_STATS],
    /// Tracked keypoints with depth information, at most `K`.
    pub keypoints: Vec<Keypoint, K>,
    /// Number of features tracked in this frame (may exceed `K`).
    pub tracked: u16,
    /// Whether a keyframe was inserted at this frame.
    pub keyframe_inserted: bool,
    /// Grid cell size used for detection at this frame (level-0 pixels).
    pub grid_cell_px: u16,
    /// Whether the caller's keyframe decision was applied at this frame (an
    /// agent step); false where the heuristic decided or the frame had no
    /// keyframe decision (initialising, relocalising, lost).
    pub decided_by_caller: bool,
    /// Keyframes in the local map after this frame.
    pub keyframes_in_map: u16,
    /// Landmark inliers of the pose optimisation at this frame (0 when it
    /// did not run).
    pub inliers: u16,
    /// Landmarks of the previous frame lost at this frame.
    pub lost: u16,
    /// Depth seeds promoted to landmarks at this frame.
    pub promoted: u16,
    /// Depth seeds dropped as inconsistent at this frame.
    pub seeds_dropped: u16,
    /// Why tracking failed: set at the frame tracking was lost (stage
    /// [`Stage::Relocalising`] after [`Stage::Tracking`]) and again at the
    /// reset frame ([`Stage::Lost`]) with the cause relocalisation could not
    /// recover from; `None` on every other frame.
    pub failure: Option<Failure>,
}

impl<const K: usize> FrameReport<K> {
    /// True when the agent decides at this step (tracking now and before).
    pub fn is_agent_step(&self) -> bool {
        self.stage == Stage::Tracking && self.previous_stage == Stage::Tracking
    }
}
