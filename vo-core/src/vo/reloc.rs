//! Relocalisation against the patches stored at recent keyframes.

use crate::capacity::{MAX_FEATURES, RELOC_FEATURES, RELOC_KEYFRAMES};
use crate::depth_filter::Seed;
use crate::geometry::{Se3, Vec2, Vec3};
use crate::optimize::{optimize_pose, reprojection_error};
use crate::patch::{
    dequantise, extract_bordered, quantise, track_with_references, Bordered, BORDERED,
};
use crate::pyramid::{to_level, Level, LEVELS};

use super::feature::{Feature, Kind};
use super::state::{to_f32, State};

/// Pyramid levels of the stored relocalisation patches.
pub(super) const RELOC_LEVELS: usize = 3;

#[derive(Clone, Copy, Debug)]
pub(super) struct RelocFeature {
    pub(super) point: Vec3,
    pub(super) px: Vec2,
    pub(super) patches: [[u8; BORDERED * BORDERED]; RELOC_LEVELS],
}

#[derive(Clone, Copy, Debug)]
pub(super) struct RelocKeyframe {
    pub(super) valid: bool,
    pub(super) pose: Se3,
    pub(super) n: usize,
    pub(super) feats: [RelocFeature; RELOC_FEATURES],
}

impl RelocKeyframe {
    #[inline(always)]
    pub(super) fn empty() -> Self {
        Self {
            valid: false,
            pose: Se3::identity(),
            n: 0,
            feats: [RelocFeature {
                point: Vec3::zeros(),
                px: Vec2::zeros(),
                patches: [[0u8; BORDERED * BORDERED]; RELOC_LEVELS],
            }; RELOC_FEATURES],
        }
    }
}

impl<const K: usize> State<K> {
    pub(super) fn store_reloc(&mut self, cur: &[Level; LEVELS]) {
        let slot = self.reloc_next % RELOC_KEYFRAMES;
        self.reloc_next = (slot + 1) % RELOC_KEYFRAMES;
        let n_land = self
            .features
            .iter()
            .filter(|f| f.kind == Kind::Landmark)
            .count();
        let stride = n_land.div_ceil(RELOC_FEATURES).max(1);
        let Some(rk) = self.reloc.get_mut(slot) else {
            return;
        };
        rk.valid = false;
        rk.n = 0;
        rk.pose = self.pose;
        let mut b: Bordered = [0.0; BORDERED * BORDERED];
        for f in self
            .features
            .iter()
            .filter(|f| f.kind == Kind::Landmark)
            .step_by(stride)
        {
            if rk.n >= RELOC_FEATURES {
                break;
            }
            let mut entry = RelocFeature {
                point: f.point,
                px: f.px,
                patches: [[0u8; BORDERED * BORDERED]; RELOC_LEVELS],
            };
            let mut all = true;
            for (l, p) in entry.patches.iter_mut().enumerate() {
                let (x, y) = to_f32(&f.px);
                if !extract_bordered(&cur[l], to_level(x, l), to_level(y, l), &mut b) {
                    all = false;
                    break;
                }
                quantise(&b, p);
            }
            if all {
                rk.feats[rk.n] = entry;
                rk.n += 1;
            }
        }
        rk.valid = rk.n >= 8;
    }

    // ------------------------------------------------------ relocalisation

    /// Relocalise `cur` against the recent keyframes, newest first: their
    /// stored patches are searched from where the constant-velocity motion
    /// since the failure puts them (the camera usually kept moving), then from
    /// where the keyframe saw them (the view came back). The pose is the
    /// keyframes' map and scale: the trajectory goes on in the same world.
    pub(super) fn relocalise(&mut self, cur: &[Level; LEVELS]) -> bool {
        // frames since the last tracked one (this one included)
        let gap = self.reloc_tries as f64 + 1.0;
        let predicted = self.pose * Se3::exp(&(self.velocity.log() * gap));
        for k in 0..RELOC_KEYFRAMES {
            let slot = (self.reloc_next + 2 * RELOC_KEYFRAMES - 1 - k) % RELOC_KEYFRAMES;
            let Some(rk) = self.reloc.get(slot) else {
                continue;
            };
            if !rk.valid {
                continue;
            }
            for guess in [Some(predicted), None] {
                if self.relocalise_on(cur, slot, guess) {
                    return true;
                }
            }
        }
        false
    }

    /// One relocalisation try against the keyframe in `slot`, searching from
    /// the projections under `guess` (`T_world_cam`), or from the keyframe's
    /// own pixel positions when `None`.
    fn relocalise_on(&mut self, cur: &[Level; LEVELS], slot: usize, guess: Option<Se3>) -> bool {
        let klt = self.klt();
        let maxr = self.cfg.klt_max_residual;
        let need = self.cfg.reloc_min_inliers.max(6) as usize;
        let Some(rk) = self.reloc.get(slot) else {
            return false;
        };
        let start = guess.unwrap_or(rk.pose).inverse();
        let mut n = 0usize;
        for f in rk.feats.iter().take(rk.n) {
            let from = match guess {
                Some(_) => match self.cam.project(&start.transform(&f.point)) {
                    Some(p) if self.cam.is_in_image(&p, 0.0) => p,
                    _ => continue,
                },
                None => f.px,
            };
            let mut refs: [Option<Bordered>; LEVELS] = [None; LEVELS];
            for (l, p) in f.patches.iter().enumerate() {
                let mut b = [0.0f32; BORDERED * BORDERED];
                dequantise(p, &mut b);
                refs[l] = Some(b);
            }
            if let Some((p, r)) =
                track_with_references(&refs, cur, to_f32(&from), RELOC_LEVELS - 1, &klt)
            {
                if r <= maxr && n < MAX_FEATURES {
                    self.pts[n] = f.point;
                    self.pxs[n] = Vec2::new(p.0 as f64, p.1 as f64);
                    n += 1;
                }
            }
        }
        if n < need {
            return false;
        }
        let Some(t_c_w) = optimize_pose(
            &self.cam,
            &start,
            &self.pts[..n],
            &self.pxs[..n],
            self.cfg.huber_px,
            self.cfg.outlier_px,
            self.cfg.pose_iterations as u32,
        ) else {
            return false;
        };
        let inl = (0..n)
            .filter(|&i| {
                reprojection_error(&self.cam, &t_c_w, &self.pts[i], &self.pxs[i])
                    .is_some_and(|e| e <= self.cfg.outlier_px)
            })
            .count();
        if inl < need {
            return false;
        }
        self.features.clear();
        let dummy = Seed::new(Se3::identity(), Vec3::z(), 1.0, 1.0);
        for i in 0..n {
            let ok = reprojection_error(&self.cam, &t_c_w, &self.pts[i], &self.pxs[i])
                .is_some_and(|e| e <= self.cfg.outlier_px);
            if ok {
                let mut f = Feature::new(Kind::Landmark, self.pxs[i], dummy);
                f.point = self.pts[i];
                f.anchor(&cur[0]);
                let _ = self.features.push(f);
            }
        }
        self.pose = t_c_w.inverse();
        self.prev_pose = self.pose;
        // found along the predicted motion: the motion goes on
        if guess.is_none() {
            self.velocity = Se3::identity();
        }
        self.last_landmarks = inl as u16;
        self.reloc_tries = 0;
        true
    }
}
