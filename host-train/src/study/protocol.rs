//! The reference's evaluation protocol on one run: Sim3 ATE up to the first
//! failure, ATE on a prefix common to several methods, and how often each
//! action was taken.
//!
//! A failure is a reset (a frame reported `Lost`): the reference counts a
//! sequence as completed only if tracking never reset, and scores a method
//! on its trajectory up to that point, so a method is never credited with
//! poses re-initialised from the ground truth after it lost the map.

use serde::Serialize;
use vo_core::{Stage, GRID_CELL_SIZES};

use crate::eval::ate_rmse;
use crate::runner::FrameRow;
use crate::trajectory::Trajectory;

/// Frames processed before the first failure (all of them when none).
pub fn frames_until_failure(rows: &[FrameRow]) -> usize {
    rows.iter()
        .position(|r| r.stage == Stage::Lost)
        .unwrap_or(rows.len())
}

/// The poses of `estimate` from the first `frames` frames of a sequence
/// whose frame timestamps are `stamps`.
pub fn prefix(estimate: &Trajectory, stamps: &[f64], frames: usize) -> Trajectory {
    let end = stamps.get(frames).copied().unwrap_or(f64::INFINITY);
    let n = estimate.stamps.partition_point(|&t| t < end);
    Trajectory {
        stamps: estimate.stamps[..n].to_vec(),
        poses: estimate.poses[..n].to_vec(),
    }
}

/// ATE of `estimate` on the first `frames` frames.
pub fn prefix_ate(
    ground_truth: &Trajectory,
    estimate: &Trajectory,
    stamps: &[f64],
    frames: usize,
) -> Option<f64> {
    ate_rmse(ground_truth, &prefix(estimate, stamps, frames))
}

/// The decisions at the agent steps of a run (tracking now and before: the
/// steps an agent decides; a rule's decisions there are counted the same
/// way, from what the VO did).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ActionUsage {
    /// Agent steps.
    pub steps: usize,
    /// Steps that inserted a keyframe.
    pub keyframe_yes: usize,
    /// Steps with each cell of [`GRID_CELL_SIZES`].
    pub cells: [usize; GRID_CELL_SIZES.len()],
    /// Steps with a cell outside [`GRID_CELL_SIZES`] (a configured default).
    pub other_cell: usize,
}

impl ActionUsage {
    /// Count the rows whose timestamps are in `agent_steps` (both ascending).
    pub fn of(rows: &[FrameRow], agent_steps: &[f64]) -> Self {
        let mut u = Self::default();
        let mut i = 0;
        for &t in agent_steps {
            while i < rows.len() && rows[i].timestamp < t {
                i += 1;
            }
            let Some(r) = rows.get(i).filter(|r| r.timestamp == t) else {
                continue;
            };
            u.steps += 1;
            u.keyframe_yes += r.keyframe as usize;
            match GRID_CELL_SIZES.iter().position(|&c| c == r.grid_cell_px) {
                Some(k) => u.cells[k] += 1,
                None => u.other_cell += 1,
            }
        }
        u
    }

    /// Add `other`'s counts.
    pub fn add(&mut self, other: &Self) {
        self.steps += other.steps;
        self.keyframe_yes += other.keyframe_yes;
        for (a, b) in self.cells.iter_mut().zip(other.cells) {
            *a += b;
        }
        self.other_cell += other.other_cell;
    }
}
