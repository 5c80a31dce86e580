//! The keyframe map: keyframe decisions of the heuristics, insertion,
//! structure refinement and detection of new features.

use heapless::Vec as HVec;

use crate::capacity::{MAX_FEATURES, MAX_KEYFRAMES, MAX_OBS};
use crate::config::KeyframeHeuristic;
use crate::depth_filter::Seed;
use crate::fast::{detect_grid, Grid, MAX_CELLS};
use crate::geometry::{Se3, Vec2, Vec3};
use crate::heuristic::{dso_keyframe, svo_keyframe, DsoInputs, SvoInputs};
use crate::optimize::{refine_point, reprojection_error};
use crate::pyramid::{Level, LEVELS};

use super::feature::{Feature, Kind};
use super::seed_triangulation::anchor_view;
use super::state::{median, Keyframe, State};

impl<const K: usize> State<K> {
    pub(super) fn depth_stats(&mut self) -> Option<(f64, f64)> {
        let t_c_w = self.pose.inverse();
        let mut n = 0;
        for f in self.features.iter().filter(|f| f.kind == Kind::Landmark) {
            let z = t_c_w.transform(&f.point).z;
            if z > 0.0 {
                self.vals[n] = z;
                n += 1;
            }
        }
        let v = &mut self.vals[..n];
        let med = median(v)?;
        v.sort_unstable_by(|a, b| a.total_cmp(b));
        let lo = v.get(n / 20).copied().unwrap_or(med);
        Some((med, lo.max(0.05 * med)))
    }

    pub(super) fn heuristic_keyframe(&mut self, cur: &[Level; LEVELS], tracked: u16) -> bool {
        // already counts the frame being decided (see `step`)
        let frames = self.frames_since_kf;
        match self.cfg.heuristic {
            KeyframeHeuristic::Svo => {
                let n = self.features.len();
                for (v, f) in self.vals.iter_mut().zip(self.features.iter()) {
                    *v = (f.px - f.px_ref).norm();
                }
                let disparity = median(&mut self.vals[..n]).unwrap_or(0.0);
                let depth = self.depth_stats().map(|d| d.0).unwrap_or(1.0);
                let min_dist = self.cfg.svo_min_dist_frac * depth;
                let min_angle = self.cfg.svo_min_angle_deg.to_radians();
                let axis = self.pose.rotation.act(&Vec3::z());
                let near = self.keyframes.iter().any(|k| {
                    let d = (k.pose.translation - self.pose.translation).norm();
                    let a = libm::acos(k.pose.rotation.act(&Vec3::z()).dot(&axis).clamp(-1.0, 1.0));
                    d < min_dist && a < min_angle
                });
                svo_keyframe(
                    &self.cfg,
                    &SvoInputs {
                        tracked,
                        frames_since_keyframe: frames,
                        median_disparity_px: disparity,
                        near_keyframe: near,
                    },
                )
            }
            KeyframeHeuristic::Dso => {
                let Some(last) = self.keyframes.last().copied() else {
                    return true;
                };
                let t_kf_w = last.pose.inverse();
                let t_c_kf = self.pose.inverse() * last.pose;
                let (mut ft, mut frt, mut n) = (0.0, 0.0, 0usize);
                for f in self.features.iter().filter(|f| f.kind == Kind::Landmark) {
                    let p = t_kf_w.transform(&f.point);
                    let (Some(q0), Some(qt), Some(qrt)) = (
                        self.cam.project(&p),
                        self.cam.project(&(p + t_c_kf.translation)),
                        self.cam.project(&t_c_kf.transform(&p)),
                    ) else {
                        continue;
                    };
                    ft += (qt - q0).norm_squared();
                    frt += (qrt - q0).norm_squared();
                    n += 1;
                }
                let nn = n.max(1) as f64;
                let (mean, _) = cur[LEVELS - 1].mean_std();
                let a = if self.kf_mean_intensity > 0.0 && mean > 0.0 {
                    (mean / self.kf_mean_intensity) as f64
                } else {
                    1.0
                };
                dso_keyframe(
                    &self.cfg,
                    &DsoInputs {
                        flow_t_sq: ft / nn,
                        flow_rt_sq: frt / nn,
                        exposure_ratio: a,
                        residual: self.residual,
                        residual_ref: self.residual_ref,
                        frames_since_keyframe: frames,
                        wh: (self.cam.width + self.cam.height) as f64,
                    },
                )
            }
        }
    }

    // ------------------------------------------------------------- mapping

    pub(super) fn insert_keyframe(&mut self, cur: &[Level; LEVELS], grid_px: u16) {
        let budget = (self.cfg.max_keyframes as usize).clamp(2, MAX_KEYFRAMES);
        while self.keyframes.len() >= budget {
            // drop the keyframe furthest from the camera
            let here = self.pose.translation;
            let mut worst = 0usize;
            let mut worst_d = -1.0;
            for (i, k) in self.keyframes.iter().enumerate() {
                let d = (k.pose.translation - here).norm();
                if d > worst_d {
                    worst_d = d;
                    worst = i;
                }
            }
            let id = self.keyframes.remove(worst).id;
            for f in self.features.iter_mut() {
                f.remove_obs(id);
            }
        }
        let id = self.next_kf_id;
        self.next_kf_id = self.next_kf_id.wrapping_add(1);
        let _ = self.keyframes.push(Keyframe {
            id,
            frame: self.frame,
            pose: self.pose,
        });
        for f in self.features.iter_mut() {
            if f.kind == Kind::Landmark {
                f.push_obs(id, f.px);
            }
        }
        self.refine_structure();
        self.adjust_window();
        self.finish_keyframe(cur, grid_px);
    }

    /// Structure-only refinement of every landmark over its keyframe window.
    pub(super) fn refine_structure(&mut self) {
        let iters = self.cfg.structure_iterations as u32;
        if iters == 0 {
            return;
        }
        let cam = self.cam;
        let t_c_w = self.pose.inverse();
        let outlier = self.cfg.outlier_px;
        let min_parallax = self.cfg.structure_min_parallax_deg.to_radians();
        let anchor = self.cfg.structure_anchor_view;
        for f in self
            .features
            .iter_mut()
            .filter(|f| f.kind == Kind::Landmark)
        {
            let mut obs: HVec<(Se3, Vec2), { MAX_OBS + 1 }> = HVec::new();
            let mut has_anchor = false;
            for o in f.obs.iter().take(f.n_obs as usize) {
                if let Some(k) = self.keyframes.iter().find(|k| k.id == o.kf) {
                    has_anchor |= k.pose == f.seed.t_w_ref;
                    let _ = obs.push((k.pose.inverse(), o.px));
                }
            }
            if anchor && !has_anchor {
                if let Some(v) = anchor_view(&cam, &f.seed, &f.point, outlier) {
                    let _ = obs.push(v);
                }
            }
            if obs.len() < 2 {
                continue;
            }
            // with little parallax the depth is unobservable: GN would slide
            // the point along its ray, so leave it to the depth filter
            let mut min_cos = 1.0f64;
            let rays: HVec<Vec3, { MAX_OBS + 1 }> = obs
                .iter()
                .map(|(t, _)| (f.point - t.inverse().translation).normalize())
                .collect();
            for a in rays.iter() {
                for b in rays.iter() {
                    min_cos = min_cos.min(a.dot(b));
                }
            }
            if !(min_cos < libm::cos(min_parallax)) {
                continue;
            }
            if let Some(p) = refine_point(&cam, &obs, &f.point, iters) {
                if reprojection_error(&cam, &t_c_w, &p, &f.px).is_some_and(|e| e <= outlier) {
                    f.point = p;
                }
            }
        }
    }

    /// Keyframe bookkeeping shared by initialisation and tracking: disparity
    /// references, relocalisation patches, new seeds.
    pub(super) fn finish_keyframe(&mut self, cur: &[Level; LEVELS], grid_px: u16) {
        for f in self.features.iter_mut() {
            f.px_ref = f.px;
        }
        self.store_reloc(cur);
        let (depth, depth_min) = self
            .depth_stats()
            .unwrap_or((self.scene_depth, 0.2 * self.scene_depth));
        self.scene_depth = depth;
        let pose = self.pose;
        let cam = self.cam;
        let kf = self.keyframes.last().map(|k| k.id).unwrap_or(0);
        self.detect(cur, grid_px, |_, px| {
            let b = cam.unproject(&px)?;
            let mut f = Feature::new(Kind::Seed, px, Seed::new(pose, b, depth, depth_min));
            f.push_obs(kf, px);
            Some(f)
        });
        self.kf_mean_intensity = cur[LEVELS - 1].mean_std().0;
        self.residual_ref = 0.0;
    }

    /// Detect new features in the grid cells that hold none.
    pub(super) fn detect(
        &mut self,
        cur: &[Level; LEVELS],
        grid_px: u16,
        mut make: impl FnMut(usize, Vec2) -> Option<Feature>,
    ) {
        let (w, h) = (self.cam.width as usize, self.cam.height as usize);
        let Some(grid) = Grid::new(w, h, grid_px as usize) else {
            return;
        };
        let mut occupied = [false; MAX_CELLS];
        for f in self.features.iter() {
            if let Some(c) = grid.cell_of(f.px.x, f.px.y) {
                if let Some(o) = occupied.get_mut(c) {
                    *o = true;
                }
            }
        }
        let cap = (self.cfg.max_features as usize).min(MAX_FEATURES);
        let features = &mut self.features;
        let mut i = 0usize;
        detect_grid(
            &cur[0],
            &grid,
            &occupied,
            self.cfg.border_px as usize,
            self.cfg.fast_threshold,
            |c| {
                if features.len() >= cap {
                    return false;
                }
                if let Some(mut f) = make(i, Vec2::new(c.x as f64, c.y as f64)) {
                    f.anchor(&cur[0]);
                    let _ = features.push(f);
                    i += 1;
                }
                true
            },
        );
    }
}
