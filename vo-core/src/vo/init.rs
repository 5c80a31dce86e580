//! Building the first map: ground-truth or two-view initialisation.

use crate::capacity::MAX_FEATURES;
use crate::config::InitMode;
use crate::depth_filter::{depth_from_triangulation, Seed};
use crate::error::Error;
use crate::geometry::{Se3, Vec3};
use crate::optimize::reprojection_error;
use crate::pyramid::{Level, LEVELS};
use crate::twoview::{two_view_init, TwoViewConfig};

use super::feature::{Feature, Kind};
use super::state::{median, Keyframe, State};

/// Nearest depth (metres of the ground-truth frame) an epipolar candidate
/// stands for.
const EPIPOLAR_MIN_DEPTH: f64 = 0.5;
/// Largest step (pixels) between consecutive candidates: within the reach
/// of pyramidal KLT.
const EPIPOLAR_STEP_PX: f64 = 8.0;
/// Most candidates per track.
const EPIPOLAR_MAX: usize = 24;

/// Where a reference pixel may appear in the current frame, given the
/// motion `t_k0` from the reference frame: the projections of its ray at
/// inverse depths from `rho_lo` to `rho_hi` (for the initialisation 0, the
/// point at infinity, to `1 / EPIPOLAR_MIN_DEPTH`), evenly in inverse depth
/// (so evenly in pixels) and at most `EPIPOLAR_STEP_PX` apart; candidates
/// off the image are skipped.
pub(super) struct EpipolarCandidates<'a> {
    cam: &'a crate::camera::Camera,
    t_k0: &'a Se3,
    ray: Vec3,
    rho_lo: f64,
    rho_hi: f64,
    n: usize,
    i: usize,
}

impl<'a> EpipolarCandidates<'a> {
    fn new(cam: &'a crate::camera::Camera, t_k0: &'a Se3, px: &crate::geometry::Vec2) -> Self {
        let ray = cam.unproject(px).unwrap_or_else(Vec3::zeros);
        Self::along(cam, t_k0, ray, 0.0, 1.0 / EPIPOLAR_MIN_DEPTH)
    }

    /// The candidates of pixel `px` under the forward-translation hypothesis
    /// `t_k0` (a unit step along the optical axis) up to twice its distance
    /// from the principal point: the inverse depth at which the unit ray
    /// halves its depth.
    fn forward(cam: &'a crate::camera::Camera, t_k0: &'a Se3, px: &crate::geometry::Vec2) -> Self {
        let ray = cam.unproject(px).unwrap_or_else(Vec3::zeros);
        Self::along(cam, t_k0, ray, 0.0, 0.5 * ray.z.max(0.0))
    }

    /// The candidates of the unit `ray` (reference frame) at inverse depths
    /// `rho_lo..=rho_hi`.
    pub(super) fn along(
        cam: &'a crate::camera::Camera,
        t_k0: &'a Se3,
        ray: Vec3,
        rho_lo: f64,
        rho_hi: f64,
    ) -> Self {
        let mut c = EpipolarCandidates {
            cam,
            t_k0,
            ray,
            rho_lo,
            rho_hi,
            n: 0,
            i: 0,
        };
        if ray.norm() > 0.0 && rho_hi >= rho_lo {
            let far = c.at(rho_lo);
            let near = c.at(rho_hi);
            let len = match (far, near) {
                (Some(a), Some(b)) => (a - b).norm(),
                // the near end is behind the camera: sample densely
                _ => EPIPOLAR_STEP_PX * EPIPOLAR_MAX as f64,
            };
            if len.is_finite() {
                c.n = ((len / EPIPOLAR_STEP_PX) as usize + 2).min(EPIPOLAR_MAX);
            }
        }
        c
    }

    /// Projection of the ray at inverse depth `rho` (0: the point at
    /// infinity, rotation only).
    fn at(&self, rho: f64) -> Option<crate::geometry::Vec2> {
        let p = self.t_k0.rotation.act(&self.ray) + self.t_k0.translation * rho;
        self.cam.project(&p)
    }
}

impl Iterator for EpipolarCandidates<'_> {
    type Item = crate::geometry::Vec2;
    fn next(&mut self) -> Option<Self::Item> {
        while self.i < self.n {
            let u = self.i as f64 / (self.n - 1).max(1) as f64;
            let rho = self.rho_lo + u * (self.rho_hi - self.rho_lo);
            self.i += 1;
            if let Some(px) = self.at(rho).filter(|q| self.cam.is_in_image(q, 0.0)) {
                return Some(px);
            }
        }
        None
    }
}

impl<const K: usize> State<K> {
    pub(super) fn start_init(&mut self, cur: &[Level; LEVELS], gt: Option<&Se3>, grid_px: u16) {
        self.reset();
        self.init_gt = gt.copied().or(Some(Se3::identity()));
        let dummy = Seed::new(Se3::identity(), Vec3::z(), 1.0, 1.0);
        self.detect(cur, grid_px, |_, px| {
            Some(Feature::new(Kind::Init, px, dummy))
        });
        self.keyframes.clear();
        let _ = self.keyframes.push(Keyframe {
            id: self.next_kf_id,
            frame: self.frame,
            pose: Se3::identity(),
        });
        self.next_kf_id = self.next_kf_id.wrapping_add(1);
        for f in self.features.iter_mut() {
            f.push_obs(self.next_kf_id.wrapping_sub(1), f.px);
        }
    }

    pub(super) fn initialise(
        &mut self,
        cur: &[Level; LEVELS],
        prev: Option<&[Level; LEVELS]>,
        gt: Option<&Se3>,
        grid_px: u16,
    ) -> Result<bool, Error> {
        let own = self.cfg.init == InitMode::TwoView;
        if !own && gt.is_none() {
            return Err(Error::MissingGroundTruth);
        }
        let Some(prev) = prev else {
            self.start_init(cur, gt, grid_px);
            return Ok(false);
        };
        if self.features.is_empty() || (!own && self.init_gt.is_none()) {
            self.start_init(cur, gt, grid_px);
            return Ok(false);
        }
        let klt = self.klt();
        let top = self.cfg.klt_top_level as usize;
        let maxr = self.cfg.klt_max_residual;
        let anchor = self.cfg.klt_anchor_px;
        let cam = self.cam;
        // With ground truth the motion from the first frame is known and only
        // the depth is not: when zero flow loses the initialisation in the
        // first frame after detection (forward driving at 10 Hz moves the
        // periphery tens of pixels), the lost tracks are looked for along
        // their epipolar lines. Only then, so slow motion keeps the tracks
        // plain KLT gives it.
        // Own initialisation has no motion: the hypothesis is forward
        // translation (the epipolar lines run out from the principal point;
        // its length only scales the inverse depths sampled).
        let t_k0 = match (own, self.init_gt, gt) {
            (false, Some(gt0), Some(gt)) => Some(gt.inverse() * gt0),
            (true, _, _) if self.cfg.init_forward_search => Some(Se3::new(
                crate::geometry::So3::identity(),
                Vec3::new(0.0, 0.0, -1.0),
            )),
            _ => None,
        };
        let mut alive = [false; MAX_FEATURES];
        let mut first = [false; MAX_FEATURES];
        let mut n_alive = 0usize;
        for ((f, a), fi) in self.features.iter_mut().zip(&mut alive).zip(&mut first) {
            *fi = f.px == f.px_prev;
            // constant image flow: under forward motion the periphery moves
            // tens of pixels a frame, beyond KLT's reach from where it was
            let pred = f.px + (f.px - f.px_prev);
            let pred = if cam.is_in_image(&pred, 0.0) {
                pred
            } else {
                f.px
            };
            f.px_prev = f.px;
            *a = f.track(prev, cur, pred, top, &klt, maxr, anchor).is_some();
            n_alive += usize::from(*a);
        }
        if let Some(t_k0) = t_k0.filter(|_| n_alive < self.cfg.init_min_features as usize) {
            for ((f, a), _) in self
                .features
                .iter_mut()
                .zip(&mut alive)
                .zip(&first)
                .filter(|((_, a), fi)| !**a && **fi)
            {
                // a failed track is unchanged: try it from each candidate
                let cands = if own {
                    EpipolarCandidates::forward(&cam, &t_k0, &f.px)
                } else {
                    EpipolarCandidates::new(&cam, &t_k0, &f.px)
                };
                *a = f
                    .track_best_of(prev, cur, cands, top, &klt, maxr, anchor)
                    .is_some();
            }
        }
        let mut i = 0usize;
        self.features.retain(|_| {
            let keep = alive.get(i).copied().unwrap_or(false);
            i += 1;
            keep
        });
        self.init_frames += 1;
        crate::trace!("frame {} init tracks {}", self.frame, self.features.len());
        if self.features.len() < self.cfg.init_min_features as usize
            || self.init_frames > self.cfg.init_max_frames as u32
        {
            self.start_init(cur, gt, grid_px);
            return Ok(false);
        }
        let n = self.features.len();
        for (v, f) in self.vals.iter_mut().zip(self.features.iter()) {
            *v = (f.px - f.px_ref).norm();
        }
        let min_features = self.cfg.init_min_features as usize;
        let mut ok = [false; MAX_FEATURES];
        let (t_0k, n_ok) = if own {
            // enough tracks that moved far enough for a model fit (the
            // periphery of forward motion gets there long before the median)
            let need = self.cfg.two_view_min_disparity_px;
            // ... or, in the last frames before the tracks fall below the
            // minimum and the initialisation restarts, the fit regardless
            // (under slow forward motion the periphery leaves the view
            // before 60 tracks have moved 20 px; the fit's own checks
            // refuse a view pair without parallax)
            let last_try = n < min_features + min_features / 4;
            if self.vals[..n].iter().filter(|&&d| d >= need).count() < min_features && !last_try {
                return Ok(false);
            }
            match self.two_view(n, &mut ok) {
                Some(r) => r,
                None => return Ok(false),
            }
        } else {
            let disparity = median(&mut self.vals[..n]).unwrap_or(0.0);
            let (Some(gt0), Some(gt)) = (self.init_gt, gt) else {
                return Ok(false);
            };
            let min_parallax = self.cfg.init_min_parallax_deg.to_radians();
            let Some((t, n_ok, n_wide)) =
                self.triangulate_with(&(gt0.inverse() * *gt), n, &mut ok, min_parallax)
            else {
                return Ok(false);
            };
            crate::trace!(
                "frame {} init: tracks {} ok {} wide {} disparity {:.1} baseline {:.3}",
                self.frame,
                n,
                n_ok,
                n_wide,
                disparity,
                (gt0.inverse() * *gt).translation.norm()
            );
            if n_wide < min_features && disparity < self.cfg.init_min_disparity_px {
                return Ok(false);
            }
            (t, n_ok)
        };
        if n_ok < self.cfg.init_min_features as usize {
            return Ok(false);
        }
        let Some(med) = median(&mut self.vals[..n_ok]) else {
            return Ok(false);
        };
        if !(med > 0.0) {
            return Ok(false);
        }
        let s = 1.0 / med;
        let t_0k = Se3::new(t_0k.rotation, t_0k.translation * s);
        let kf0 = self.keyframes.first().map(|k| k.id).unwrap_or(0);
        let kf1 = self.next_kf_id;
        self.next_kf_id = self.next_kf_id.wrapping_add(1);
        let mut w = 0usize;
        for i in 0..n {
            if !ok[i] {
                continue;
            }
            let Some(mut f) = self.features.get(i).copied() else {
                continue;
            };
            f.kind = Kind::Landmark;
            f.point = self.pts[i] * s;
            f.n_obs = 0;
            f.push_obs(kf0, f.px_ref);
            f.push_obs(kf1, f.px);
            f.px_ref = f.px;
            if let Some(slot) = self.features.get_mut(w) {
                *slot = f;
            }
            w += 1;
        }
        self.features.truncate(w);
        let _ = self.keyframes.push(Keyframe {
            id: kf1,
            frame: self.frame,
            pose: t_0k,
        });
        self.pose = t_0k;
        self.prev_pose = t_0k;
        self.velocity = Se3::exp(&(t_0k.log() / self.init_frames.max(1) as f64));
        self.last_landmarks = w as u16;
        self.finish_keyframe(cur, grid_px);
        self.init_gt = None;
        Ok(true)
    }

    /// Triangulate the initialisation tracks with the relative pose `t_0k`
    /// (first frame -> current, from ground truth): points in the first
    /// frame into `pts`, their depths into `vals`, `ok` marks the good ones.
    /// Returns the pose, the good points and how many of them reach
    /// `min_parallax` (radians) of triangulation angle.
    pub(super) fn triangulate_with(
        &mut self,
        t_0k: &Se3,
        n: usize,
        ok: &mut [bool; MAX_FEATURES],
        min_parallax: f64,
    ) -> Option<(Se3, usize, usize)> {
        if !(t_0k.translation.norm() > 1e-9) {
            return None;
        }
        let t_k0 = t_0k.inverse();
        let mut n_ok = 0usize;
        let mut n_wide = 0usize;
        for (i, f) in self.features.iter().enumerate().take(n) {
            let (Some(f0), Some(fk)) = (self.cam.unproject(&f.px_ref), self.cam.unproject(&f.px))
            else {
                continue;
            };
            let Some(d) = depth_from_triangulation(t_0k, &f0, &fk) else {
                continue;
            };
            let p0 = f0 * d;
            let parallax = libm::acos(f0.dot(&t_0k.rotation.act(&fk)).clamp(-1.0, 1.0));
            let err = reprojection_error(&self.cam, &t_k0, &p0, &f.px).unwrap_or(f64::MAX);
            // the error bound scales with the metric baseline: keep it in pixels
            if err < 2.0 && parallax > 0.2f64.to_radians() {
                n_wide += (parallax >= min_parallax) as usize;
                if let (Some(p), Some(v), Some(o)) =
                    (self.pts.get_mut(i), self.vals.get_mut(n_ok), ok.get_mut(i))
                {
                    *p = p0;
                    *v = p0.z;
                    *o = true;
                    n_ok += 1;
                }
            }
        }
        Some((*t_0k, n_ok, n_wide))
    }

    /// Own initialisation: essential matrix or homography (GRIC) with RANSAC
    /// on the initialisation tracks, then triangulation; the same outputs as
    /// [`Self::triangulate_with`]. `None` while the views do not suffice
    /// (too little parallax, ambiguous) — the caller waits for more frames.
    pub(super) fn two_view(
        &mut self,
        n: usize,
        ok: &mut [bool; MAX_FEATURES],
    ) -> Option<(Se3, usize)> {
        let mut m = 0usize;
        for f in self.features.iter().take(n) {
            let (Some(a), Some(b)) = (self.cam.unproject(&f.px_ref), self.cam.unproject(&f.px))
            else {
                return None;
            };
            let (Some(sa), Some(sb)) = (self.bear_a.get_mut(m), self.bear_b.get_mut(m)) else {
                return None;
            };
            *sa = a;
            *sb = b;
            m += 1;
        }
        let mut cfg = TwoViewConfig::from_pixel_sigma(self.cfg.seed_px_noise, self.cam.fx);
        cfg.ambiguity_parallax = self.cfg.two_view_ambiguity_deg.to_radians();
        let mut mask = [false; MAX_FEATURES];
        let r = two_view_init(
            self.bear_a.get(..m)?,
            self.bear_b.get(..m)?,
            &cfg,
            &mut self.rng,
            mask.get_mut(..m)?,
            self.pts.get_mut(..m)?,
        );
        crate::trace!(
            "frame {} two-view on {}: {:?}",
            self.frame,
            m,
            r.as_ref().err()
        );
        let r = r.ok()?;
        let mut n_ok = 0usize;
        for i in 0..m {
            let (Some(&inl), Some(p)) = (mask.get(i), self.pts.get(i)) else {
                continue;
            };
            if inl && p.z > 0.0 {
                if let (Some(v), Some(o)) = (self.vals.get_mut(n_ok), ok.get_mut(i)) {
                    *v = p.z;
                    *o = true;
                    n_ok += 1;
                }
            }
        }
        crate::trace!(
            "frame {} two-view {:?}: {} of {} triangulated",
            self.frame,
            r.model,
            n_ok,
            m
        );
        Some((r.pose_b_a.inverse(), n_ok))
    }

    // ------------------------------------------------------------ tracking
}
