//! The keyframe window's bundle adjustment (`Config::local_ba_iterations`):
//! the last keyframes' poses and the landmarks they observe refined
//! together at each new keyframe (`crate::local_ba`).

use heapless::Vec as HVec;

use crate::capacity::{BA_MAX_POSES, MAX_OBS};
use crate::geometry::{Se3, Vec2, Vec3};
use crate::local_ba::{bundle_adjust, BaSettings, BaStructure};

use super::feature::{Feature, Kind};
use super::state::State;

/// The landmarks of the feature list, with their observations in the
/// window's keyframes (`ids`, oldest first).
struct Window<'a> {
    features: &'a mut [Feature],
    ids: &'a [u32],
}

impl BaStructure for Window<'_> {
    fn points(&self) -> usize {
        self.features.len()
    }

    fn point(&self, i: usize) -> Vec3 {
        self.features.get(i).map(|f| f.point).unwrap_or_default()
    }

    fn set_point(&mut self, i: usize, p: Vec3) {
        if let Some(f) = self.features.get_mut(i) {
            f.point = p;
        }
    }

    fn observations(&self, i: usize, out: &mut HVec<(usize, Vec2), MAX_OBS>) {
        let Some(f) = self.features.get(i) else {
            return;
        };
        if f.kind != Kind::Landmark {
            return;
        }
        for o in f.obs.iter().take(f.n_obs as usize) {
            if let Some(slot) = self.ids.iter().position(|&id| id == o.kf) {
                let _ = out.push((slot, o.px));
            }
        }
    }
}

impl<const K: usize> State<K> {
    /// Bundle-adjust the newest keyframes (the current frame is the newest)
    /// and their landmarks; the frame's pose and the seeds anchored in a
    /// moved keyframe follow.
    pub(super) fn adjust_window(&mut self) {
        let iterations = self.cfg.local_ba_iterations as u32;
        if iterations == 0 {
            return;
        }
        let want = (self.cfg.local_ba_keyframes as usize).min(BA_MAX_POSES);
        let free = self.cfg.local_ba_free.max(1) as usize;
        // Only a full window: with fewer held keyframes (just after the
        // initialisation) the map's scale rests on one or two views and the
        // adjustment lets it wander (measured with a window of five on
        // the real KITTI 07 slice: 0.39 m ATE adjusting from two keyframes
        // on, 0.29 m waiting for the full window).
        let total = self.keyframes.len();
        if total < want || want < 2 {
            return;
        }
        // keyframes are kept in insertion order: the newest `want` are the
        // last ones, oldest first
        let first = total - want;
        let fixed = want.saturating_sub(free).max(1);
        let mut ids = [0u32; BA_MAX_POSES];
        let mut poses = [Se3::identity(); BA_MAX_POSES];
        for ((id, pose), k) in ids
            .iter_mut()
            .zip(poses.iter_mut())
            .zip(&self.keyframes[first..])
        {
            *id = k.id;
            *pose = k.pose.inverse();
        }
        let settings = BaSettings {
            iterations,
            huber_px: self.cfg.huber_px,
            cut_px: self.cfg.outlier_px,
            fixed,
        };
        let mut window = Window {
            features: &mut self.features,
            ids: &ids[..want],
        };
        let Some(_summary) = bundle_adjust(
            &self.cam,
            &mut poses[..want],
            &mut window,
            &settings,
            &mut self.pts,
        ) else {
            return;
        };
        crate::trace!(
            "frame {} window ba: {} points, cost {:.1} -> {:.1} in {} steps",
            self.frame,
            _summary.points,
            _summary.cost_before,
            _summary.cost_after,
            _summary.steps
        );
        let current = self.frame;
        for (s, pose) in poses.iter().enumerate().take(want).skip(fixed) {
            let new = pose.inverse();
            let Some(k) = self.keyframes.get_mut(first + s) else {
                continue;
            };
            let old = k.pose;
            k.pose = new;
            // seeds (and the landmarks they became) keep a copy of their
            // reference keyframe's pose
            for f in self.features.iter_mut() {
                if f.seed.t_w_ref == old {
                    f.seed.t_w_ref = new;
                }
            }
            if k.frame == current {
                self.pose = new;
            }
        }
    }
}
