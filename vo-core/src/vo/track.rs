//! Tracking a frame: KLT of every feature, motion-only pose optimisation,
//! the depth filters.

use crate::align::{align_sparse, AlignSettings, MIN_PATCHES};
use crate::camera::Camera;
use crate::depth_filter::{Seed, SeedUpdate};
use crate::geometry::{Se3, Vec2, Vec3};
use crate::optimize::{optimize_pose, optimize_rotation, reprojection_error};
use crate::pyramid::{Level, LEVELS};
use crate::report::Failure;

use super::feature::Kind;
use super::init::EpipolarCandidates;
use super::seed_triangulation::triangulate_seed;
use super::state::State;

/// Pixel distance of `px` from the epipolar line of `seed` in the view
/// `t_c_w`: the line through the projections of the seed's ray at its
/// nearest plausible depth and at infinity.
pub(super) fn epipolar_distance(cam: &Camera, t_c_w: &Se3, seed: &Seed, px: &Vec2) -> Option<f64> {
    let t_c_r = *t_c_w * seed.t_w_ref;
    let dir = t_c_r.rotation.act(&seed.bearing);
    let far = cam.project(&(dir * 1e4 + t_c_r.translation))?;
    let near_depth = 1.0 / (seed.mu + 3.0 * libm::sqrt(seed.sigma2)).max(1e-6);
    let mut near = t_c_r.transform(&(seed.bearing * near_depth));
    if near.z < 1e-3 {
        // the near end is behind the camera: walk it forward along the ray
        let s = (1e-3 - near.z) / dir.z.max(1e-9);
        near += dir * s;
    }
    let near = cam.project(&near).unwrap_or(far);
    let d = far - near;
    let len = d.norm();
    if len < 1e-6 {
        return Some((px - far).norm());
    }
    Some(((px - near).x * d.y - (px - near).y * d.x).abs() / len)
}

impl<const K: usize> State<K> {
    /// Track the features into `cur`, optimise the pose, update the depth
    /// filters; the landmark inliers, or why tracking failed.
    pub(super) fn track(
        &mut self,
        cur: &[Level; LEVELS],
        prev: &[Level; LEVELS],
    ) -> Result<u16, Failure> {
        let pred = if self.cfg.motion_prior {
            self.pose * self.velocity
        } else {
            self.pose
        };
        let mut t_c_w_pred = pred.inverse();
        if self.cfg.sparse_align {
            if let Some(t) = self.align_to_prev(cur, prev, &t_c_w_pred) {
                t_c_w_pred = t;
            }
        }
        self.report.inliers = 0;
        self.report.lost = 0;
        self.report.promoted = 0;
        self.report.seeds_dropped = 0;
        let klt = self.klt();
        let top = self.cfg.klt_top_level as usize;
        let maxr = self.cfg.klt_max_residual;
        let anchor = self.cfg.klt_anchor_px;
        let cam = self.cam;
        let seed_search = self.cfg.seed_epipolar_search;
        let mut res_sum = 0.0f64;
        let mut res_n = 0usize;
        // landmarks before the frame, and why the lost ones were lost: the
        // failure cause when too few remain
        let (mut map_landmarks, mut left_image, mut klt_lost) = (0usize, 0usize, 0usize);
        #[cfg(feature = "trace")]
        let (mut seed_left, mut seed_klt) = (0usize, 0usize);
        self.features.retain_mut(|f| {
            let p3 = match f.kind {
                Kind::Landmark => f.point,
                Kind::Seed => f.seed.point_world(),
                Kind::Init => return false,
            };
            let landmark = f.kind == Kind::Landmark;
            map_landmarks += landmark as usize;
            let pred_px = cam.project(&t_c_w_pred.transform(&p3)).unwrap_or(f.px);
            if !cam.is_in_image(&pred_px, -20.0) {
                left_image += landmark as usize;
                #[cfg(feature = "trace")]
                {
                    seed_left += !landmark as usize;
                }
                return false;
            }
            f.px_prev = f.px;
            match f.track(prev, cur, pred_px, top, &klt, maxr, anchor) {
                Some(r) => {
                    res_sum += r as f64;
                    res_n += 1;
                    true
                }
                None if !landmark && seed_search => {
                    // KLT from the seed's mean depth missed it: look along
                    // its epipolar segment (the fresh seeds of the last
                    // keyframe sit at the scene's median depth, tens of
                    // pixels off under forward motion)
                    let t_cr = t_c_w_pred * f.seed.t_w_ref;
                    let sd = 3.0 * libm::sqrt(f.seed.sigma2);
                    let (lo, hi) = (
                        (f.seed.mu - sd).max(0.0),
                        (f.seed.mu + sd).min(f.seed.z_range),
                    );
                    let cands = EpipolarCandidates::along(&cam, &t_cr, f.seed.bearing, lo, hi);
                    match f.track_best_of(prev, cur, cands, top, &klt, maxr, anchor) {
                        Some(r) => {
                            res_sum += r as f64;
                            res_n += 1;
                            true
                        }
                        None => {
                            #[cfg(feature = "trace")]
                            {
                                seed_klt += 1;
                            }
                            false
                        }
                    }
                }
                None => {
                    klt_lost += landmark as usize;
                    #[cfg(feature = "trace")]
                    {
                        seed_klt += !landmark as usize;
                    }
                    false
                }
            }
        });
        self.residual = if res_n > 0 {
            res_sum / res_n as f64
        } else {
            0.0
        };
        crate::trace!(
            "frame {} lm: map {} left {} klt {}; seeds left {} klt {}",
            self.frame,
            map_landmarks,
            left_image,
            klt_lost,
            seed_left,
            seed_klt
        );
        crate::trace!(
            "frame {} klt kept {} landmarks {} residual {:.2}",
            self.frame,
            self.features.len(),
            self.features
                .iter()
                .filter(|f| f.kind == Kind::Landmark)
                .count(),
            self.residual
        );
        // motion-only pose optimisation on the landmarks
        let n = self.gather_landmarks();
        let min_tracked = (self.cfg.min_tracked as usize).max(6);
        if n < min_tracked {
            let cause = if map_landmarks < min_tracked {
                Failure::MapStarved
            } else if left_image >= klt_lost {
                Failure::LeftImage
            } else {
                Failure::TooFewTracked
            };
            return self.track_rotation(&t_c_w_pred, min_tracked).ok_or(cause);
        }
        #[cfg(feature = "trace")]
        {
            let mut e: std::vec::Vec<f64> = (0..n)
                .map(|i| {
                    reprojection_error(&cam, &t_c_w_pred, &self.pts[i], &self.pxs[i])
                        .unwrap_or(-1.0)
                })
                .collect();
            e.sort_by(|a, b| a.total_cmp(b));
            crate::trace!(
                "  pred errors median {:.2} p10 {:.2} p90 {:.2}",
                e[n / 2],
                e[n / 10],
                e[9 * n / 10]
            );
        }
        let mut t_c_w = self
            .optimise_gathered(n, &t_c_w_pred)
            .ok_or(Failure::PoseDiverged)?;
        let outlier = self.cfg.outlier_px;
        // Second chance for the outliers: a poor prediction sends KLT into the
        // wrong minimum on repetitive texture, so track them again from their
        // projection under the optimised pose, then re-optimise once.
        let mut retracked = 0usize;
        for f in self
            .features
            .iter_mut()
            .filter(|f| f.kind == Kind::Landmark)
        {
            if reprojection_error(&cam, &t_c_w, &f.point, &f.px).is_some_and(|e| e <= outlier) {
                continue;
            }
            let Some(pp) = cam.project(&t_c_w.transform(&f.point)) else {
                continue;
            };
            let (px, patch, has_patch) = (f.px, f.patch, f.has_patch);
            f.px = f.px_prev;
            let ok = f.track(prev, cur, pp, top, &klt, maxr, anchor).is_some()
                && reprojection_error(&cam, &t_c_w, &f.point, &f.px).is_some_and(|e| e <= outlier);
            if ok {
                retracked += 1;
            } else {
                f.px = px;
                f.patch = patch;
                f.has_patch = has_patch;
            }
        }
        if retracked > 0 {
            let m = self.gather_landmarks();
            if let Some(t) = self.optimise_gathered(m, &t_c_w) {
                t_c_w = t;
            }
        }
        crate::trace!("  re-tracked {} outliers", retracked);
        #[cfg(feature = "trace")]
        {
            let mut e: std::vec::Vec<f64> = self
                .features
                .iter()
                .filter(|f| f.kind == Kind::Landmark)
                .map(|f| reprojection_error(&cam, &t_c_w, &f.point, &f.px).unwrap_or(99.0))
                .collect();
            e.sort_by(|a, b| a.total_cmp(b));
            let m = e.len();
            crate::trace!(
                "  final errors n {} median {:.2} p90 {:.2} outliers {}",
                m,
                e.get(m / 2).copied().unwrap_or(0.0),
                e.get(9 * m / 10).copied().unwrap_or(0.0),
                e.iter().filter(|v| **v > outlier).count()
            );
        }
        self.features.retain(|f| {
            f.kind != Kind::Landmark
                || reprojection_error(&cam, &t_c_w, &f.point, &f.px).is_some_and(|e| e <= outlier)
        });
        let inliers = self
            .features
            .iter()
            .filter(|f| f.kind == Kind::Landmark)
            .count() as u16;
        // landmarks that left the field of view are not lost: under forward
        // motion at 10 Hz a whole margin of them leaves at every frame
        let lost = self
            .last_landmarks
            .saturating_sub(inliers)
            .saturating_sub(left_image.min(u16::MAX as usize) as u16);
        self.report.inliers = inliers;
        self.report.lost = lost;
        if inliers < self.cfg.min_tracked {
            return Err(Failure::TooFewInliers);
        }
        if lost > self.cfg.max_lost {
            return Err(Failure::TooManyLost);
        }
        self.prev_pose = self.pose;
        self.pose = t_c_w.inverse();
        self.velocity = self.prev_pose.inverse() * self.pose;
        if self.residual_ref <= 0.0 {
            self.residual_ref = self.residual;
        }
        // depth filter
        let pose = self.pose;
        let px_angle = self.px_angle;
        let ratio = self.cfg.seed_convergence_ratio;
        let max_out = self.cfg.seed_max_outliers;
        let rel = self.cfg.seed_max_rel_sigma;
        let epi = self.cfg.seed_epipolar_px;
        // A map running short of landmarks (fewer than twice the tracking
        // minimum) takes its most advanced seeds early, at `seed_starving_relax`
        // times the convergence bounds: waiting for the strict bounds lets it
        // starve within a few frames, a reset that loses the map.
        let relax = if inliers < self.cfg.min_tracked.saturating_mul(2) {
            self.cfg.seed_starving_relax
        } else {
            1.0
        };
        let (ratio, rel) = (ratio / relax, rel * relax);
        let (mut promoted, mut dropped) = (0u16, 0u16);
        let tri_angle = self.cfg.seed_triangulation_deg.to_radians();
        let tri_px = self.cfg.seed_triangulation_px;
        #[cfg(feature = "trace")]
        let (mut epi_dropped, mut triangulated) = (0usize, 0usize);
        self.features.retain_mut(|f| {
            if f.kind != Kind::Seed {
                return true;
            }
            let Some(b) = cam.unproject(&f.px) else {
                return false;
            };
            // a track that left the seed's epipolar line locked onto another
            // texture point: its depth would be garbage
            if epipolar_distance(&cam, &t_c_w, &f.seed, &f.px).is_none_or(|d| d > epi) {
                dropped += 1;
                #[cfg(feature = "trace")]
                {
                    epi_dropped += 1;
                }
                return false;
            }
            if f.seed.update(&pose, &b, px_angle) == SeedUpdate::Outlier
                && f.seed.outliers > max_out
            {
                dropped += 1;
                return false;
            }
            if f.seed.converged(ratio) && libm::sqrt(f.seed.sigma2) < rel * f.seed.mu {
                f.kind = Kind::Landmark;
                f.point = f.seed.point_world();
                promoted += 1;
            } else if tri_angle > 0.0 {
                // enough parallax already: triangulate instead of waiting
                // for the filter (see `seed_triangulation`)
                if let Some(p) = triangulate_seed(&cam, &f.seed, &t_c_w, &f.px, tri_angle, tri_px) {
                    f.kind = Kind::Landmark;
                    f.point = p;
                    promoted += 1;
                    #[cfg(feature = "trace")]
                    {
                        triangulated += 1;
                    }
                }
            }
            true
        });
        self.report.promoted = promoted;
        self.report.seeds_dropped = dropped;
        crate::trace!(
            "  seeds promoted {} (triangulated {}) dropped {} (epipolar {})",
            promoted,
            triangulated,
            dropped,
            epi_dropped
        );
        let landmarks = self
            .features
            .iter()
            .filter(|f| f.kind == Kind::Landmark)
            .count() as u16;
        self.last_landmarks = landmarks;
        Ok(inliers)
    }

    /// The rotation-only fallback (`Config::rotation_fallback`) of a frame
    /// with too few landmarks: the rotation about the predicted camera centre
    /// from the tracked landmarks and seeds (at their depth prior). Landmark
    /// outliers are dropped; the seeds are not updated (no baseline to
    /// triangulate on). The inliers, or `None` when they do not suffice.
    fn track_rotation(&mut self, t_c_w_pred: &Se3, min_tracked: usize) -> Option<u16> {
        if !self.cfg.rotation_fallback {
            return None;
        }
        // only where rotation dominates: the predicted translation must move
        // the scene less than the predicted rotation does (or hardly at all);
        // otherwise this would be dead reckoning on the motion prior
        let shift = self.velocity.translation.norm() / self.scene_depth.max(1e-6);
        let turn = self.velocity.rotation.log().norm();
        if !(shift <= (0.5 * turn).max(2.0 * self.px_angle)) {
            return None;
        }
        let mut n = 0usize;
        for f in self.features.iter() {
            let p = match f.kind {
                Kind::Landmark => f.point,
                Kind::Seed => f.seed.point_world(),
                Kind::Init => continue,
            };
            if let (Some(a), Some(b)) = (self.pts.get_mut(n), self.pxs.get_mut(n)) {
                *a = p;
                *b = f.px;
                n += 1;
            }
        }
        if n < min_tracked {
            return None;
        }
        let cam = self.cam;
        let outlier = self.cfg.outlier_px;
        let t_c_w = optimize_rotation(
            &cam,
            t_c_w_pred,
            self.pts.get(..n)?,
            self.pxs.get(..n)?,
            self.cfg.huber_px,
            outlier,
            self.cfg.pose_iterations as u32,
        )?;
        let fits = |f: &super::feature::Feature| {
            let p = if f.kind == Kind::Landmark {
                f.point
            } else {
                f.seed.point_world()
            };
            reprojection_error(&cam, &t_c_w, &p, &f.px).is_some_and(|e| e <= outlier)
        };
        let inliers = self.features.iter().filter(|f| fits(f)).count();
        crate::trace!(
            "frame {} rotation-only: {} of {} fit",
            self.frame,
            inliers,
            n
        );
        if inliers < min_tracked {
            return None;
        }
        self.features
            .retain(|f| f.kind != Kind::Landmark || fits(f));
        let inliers = inliers.min(u16::MAX as usize) as u16;
        self.report.inliers = inliers;
        self.prev_pose = self.pose;
        self.pose = t_c_w.inverse();
        self.velocity = self.prev_pose.inverse() * self.pose;
        self.last_landmarks = self
            .features
            .iter()
            .filter(|f| f.kind == Kind::Landmark)
            .count() as u16;
        Some(inliers)
    }

    /// Sparse image alignment (`Config::sparse_align`) of `cur` to `prev`
    /// from the prediction `t_c_w_pred`: the landmarks at their pixels in
    /// `prev` (each put on its pixel's ray at its depth there, so the patch
    /// and the point agree), aligned over the configured levels. The aligned
    /// `T_cam_world`, or `None` (the prediction stands) when too few
    /// landmarks or the alignment fails.
    fn align_to_prev(
        &mut self,
        cur: &[Level; LEVELS],
        prev: &[Level; LEVELS],
        t_c_w_pred: &Se3,
    ) -> Option<Se3> {
        let t_prev_w = self.pose.inverse();
        let cam = self.cam;
        let mut n = 0usize;
        for f in self.features.iter().filter(|f| f.kind == Kind::Landmark) {
            let z = t_prev_w.transform(&f.point).z;
            let Some(b) = cam.unproject_normalized(&f.px) else {
                continue;
            };
            if !(z > 1e-3) {
                continue;
            }
            if let (Some(p), Some(q)) = (self.pts.get_mut(n), self.pxs.get_mut(n)) {
                *p = Vec3::new(b.x * z, b.y * z, z);
                *q = f.px;
                n += 1;
            }
        }
        if n < MIN_PATCHES {
            return None;
        }
        let s = AlignSettings {
            top_level: self.cfg.align_top_level as usize,
            bottom_level: self.cfg.align_bottom_level as usize,
            max_iterations: self.cfg.align_iterations as u32,
        };
        let start = *t_c_w_pred * self.pose;
        let a = align_sparse(
            &cam,
            prev,
            cur,
            self.pts.get(..n)?,
            self.pxs.get(..n)?,
            &start,
            &s,
        );
        crate::trace!(
            "frame {} align: {:?} patches, residual {:?}, moved {:.3}",
            self.frame,
            a.map(|a| a.patches),
            a.map(|a| a.residual),
            a.map_or(0.0, |a| (a.t_cur_ref * start.inverse()).log().norm())
        );
        Some(a?.t_cur_ref * t_prev_w)
    }

    /// Copy the landmarks' world points and pixels into the scratch arrays;
    /// returns how many.
    pub(super) fn gather_landmarks(&mut self) -> usize {
        let mut n = 0usize;
        for f in self.features.iter().filter(|f| f.kind == Kind::Landmark) {
            if let (Some(p), Some(q)) = (self.pts.get_mut(n), self.pxs.get_mut(n)) {
                *p = f.point;
                *q = f.px;
                n += 1;
            }
        }
        n
    }

    /// Motion-only pose optimisation from `start` on the first `n` gathered
    /// landmarks.
    pub(super) fn optimise_gathered(&self, n: usize, start: &Se3) -> Option<Se3> {
        optimize_pose(
            &self.cam,
            start,
            self.pts.get(..n)?,
            self.pxs.get(..n)?,
            self.cfg.huber_px,
            self.cfg.outlier_px,
            self.cfg.pose_iterations as u32,
        )
    }
}
