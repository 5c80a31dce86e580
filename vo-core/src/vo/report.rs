//! Filling the frame report the decision makers and telemetry read.

use crate::decision::Decisions;
use crate::geometry::Se3;
use crate::report::{Keypoint, Stage, MAP_STATS, MAX_INV_DEPTH};

use super::feature::Kind;
use super::state::State;

impl<const K: usize> State<K> {
    pub(super) fn fill_report(
        &mut self,
        previous_stage: Stage,
        timestamp: f64,
        kf_inserted: bool,
        grid_px: u16,
        dec: Decisions,
    ) {
        let tracking = self.stage == Stage::Tracking;
        let r = &mut self.report;
        if !tracking && self.stage != Stage::Relocalising {
            r.inliers = 0;
            r.lost = 0;
        }
        r.failure = None;
        r.frame_index = self.frame;
        r.timestamp = timestamp;
        r.stage = self.stage;
        r.previous_stage = previous_stage;
        r.pose = self.pose;
        r.map_stats = [0.0; MAP_STATS];
        r.map_stats[1] = self.frames_since_kf as f32;
        r.keypoints.clear();
        r.keyframe_inserted = kf_inserted;
        r.grid_cell_px = grid_px;
        r.decided_by_caller = dec.keyframe.is_some();
        r.keyframes_in_map = self.keyframes.len() as u16;
        r.tracked = if tracking {
            self.features.len() as u16
        } else {
            0
        };
        if !tracking {
            return;
        }
        let put = |stats: &mut [f32; MAP_STATS], at: usize, t: Option<Se3>| {
            let v = t.map(|t| t.to_array7()).unwrap_or([-1.0; 7]);
            for (k, x) in v.iter().enumerate() {
                stats[at + k] = *x as f32;
            }
        };
        let landmarks = self
            .features
            .iter()
            .filter(|f| f.kind == Kind::Landmark)
            .count();
        r.map_stats[0] = landmarks as f32;
        let inv_pose = self.pose.inverse();
        put(
            &mut r.map_stats,
            2,
            self.keyframes.last().map(|k| k.pose.inverse() * self.pose),
        );
        if let Some(oldest) = self.keyframes.first() {
            r.map_stats[9] = self.frame.saturating_sub(oldest.frame) as f32;
        }
        put(
            &mut r.map_stats,
            10,
            self.keyframes.first().map(|k| k.pose.inverse() * self.pose),
        );
        put(
            &mut r.map_stats,
            17,
            Some(self.prev_pose.inverse() * self.pose),
        );
        let (w, h) = (self.cam.width as f32, self.cam.height as f32);
        for pass in [Kind::Landmark, Kind::Seed] {
            for f in self.features.iter().filter(|f| f.kind == pass) {
                let inv_depth = if pass == Kind::Landmark {
                    let z = inv_pose.transform(&f.point).z;
                    if z > 0.0 {
                        ((1.0 / z) as f32).min(MAX_INV_DEPTH)
                    } else {
                        0.0
                    }
                } else {
                    0.0
                };
                let kp = Keypoint {
                    inv_depth,
                    u: (f.px.x as f32 / w).clamp(0.0, 0.999_999),
                    v: (f.px.y as f32 / h).clamp(0.0, 0.999_999),
                };
                if r.keypoints.push(kp).is_err() {
                    return;
                }
            }
        }
    }
}
