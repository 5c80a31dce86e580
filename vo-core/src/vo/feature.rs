//! A tracked feature (initialisation track, depth seed or landmark) and its
//! frame-to-frame tracking against a reference patch.

use crate::capacity::MAX_OBS;
use crate::depth_filter::Seed;
use crate::geometry::{Vec2, Vec3};
use crate::patch::{
    dequantise, extract_bordered, quantise, track_pyramidal, Bordered, KltSettings, BORDERED,
};
use crate::pyramid::{Level, LEVELS};

use super::state::to_f32;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kind {
    /// Tracked during initialisation, not yet triangulated.
    Init,
    /// A depth seed (no converged depth yet).
    Seed,
    /// A landmark with a world position.
    Landmark,
}

#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Obs {
    pub(super) kf: u32,
    pub(super) px: Vec2,
}

#[derive(Clone, Copy, Debug)]
pub(super) struct Feature {
    pub(super) kind: Kind,
    /// Position in the last processed frame (level-0 pixels).
    pub(super) px: Vec2,
    /// Position at the last keyframe (or at creation): disparity reference.
    pub(super) px_ref: Vec2,
    /// Position in the frame before the last processed one (for re-tracking
    /// an outlier from the optimised pose).
    pub(super) px_prev: Vec2,
    /// World position of a landmark.
    pub(super) point: Vec3,
    pub(super) seed: Seed,
    pub(super) obs: [Obs; MAX_OBS],
    pub(super) n_obs: u8,
    /// Level-0 reference patch (from the frame the feature was anchored in):
    /// frame-to-frame tracks are re-aligned to it so they do not drift.
    pub(super) patch: [u8; BORDERED * BORDERED],
    pub(super) has_patch: bool,
}

impl Feature {
    pub(super) fn new(kind: Kind, px: Vec2, seed: Seed) -> Self {
        Self {
            kind,
            px,
            px_ref: px,
            px_prev: px,
            point: Vec3::zeros(),
            seed,
            obs: [Obs::default(); MAX_OBS],
            n_obs: 0,
            patch: [0; BORDERED * BORDERED],
            has_patch: false,
        }
    }

    /// Anchor the reference patch at the current position in `level0`.
    pub(super) fn anchor(&mut self, level0: &Level) {
        let mut b: Bordered = [0.0; BORDERED * BORDERED];
        let (x, y) = to_f32(&self.px);
        self.has_patch = extract_bordered(level0, x, y, &mut b);
        if self.has_patch {
            quantise(&b, &mut self.patch);
        }
    }

    /// Track from `prev` into `cur` (KLT from `pred`), then re-align to the
    /// reference patch; re-anchor when the reference no longer matches.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn track(
        &mut self,
        prev: &[Level; LEVELS],
        cur: &[Level; LEVELS],
        pred: Vec2,
        top: usize,
        klt: &KltSettings,
        max_residual: f32,
        anchor_px: f32,
    ) -> Option<f32> {
        let (p, r) = track_pyramidal(prev, cur, to_f32(&self.px), to_f32(&pred), top, klt)?;
        if r > max_residual {
            return None;
        }
        let mut residual = r;
        let mut pos = p;
        let mut anchored = false;
        if self.has_patch && anchor_px > 0.0 {
            let mut b: Bordered = [0.0; BORDERED * BORDERED];
            dequantise(&self.patch, &mut b);
            let mut q = p;
            if let Some(rr) = crate::patch::align(&b, &cur[0], &mut q, klt) {
                let d2 = (q.0 - p.0) * (q.0 - p.0) + (q.1 - p.1) * (q.1 - p.1);
                if rr <= max_residual && d2 < anchor_px * anchor_px {
                    pos = q;
                    residual = rr;
                    anchored = true;
                }
            }
        }
        self.px = Vec2::new(pos.0 as f64, pos.1 as f64);
        if !anchored {
            self.anchor(&cur[0]);
        }
        Some(residual)
    }

    /// [`Feature::track`] from each of `candidates` (e.g. the points of an
    /// epipolar segment when the plain prediction lost the feature): the
    /// track with the lowest residual, or `None` (`self` is left as it was).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn track_best_of(
        &mut self,
        prev: &[Level; LEVELS],
        cur: &[Level; LEVELS],
        candidates: impl Iterator<Item = Vec2>,
        top: usize,
        klt: &KltSettings,
        max_residual: f32,
        anchor_px: f32,
    ) -> Option<f32> {
        let mut best: Option<(f32, Feature)> = None;
        for cand in candidates {
            let mut g = *self;
            if let Some(r) = g.track(prev, cur, cand, top, klt, max_residual, anchor_px) {
                if best.as_ref().is_none_or(|b| r < b.0) {
                    best = Some((r, g));
                }
            }
        }
        let (r, g) = best?;
        *self = g;
        Some(r)
    }

    pub(super) fn push_obs(&mut self, kf: u32, px: Vec2) {
        if self.n_obs as usize >= MAX_OBS {
            self.obs.copy_within(1.., 0);
            self.n_obs = (MAX_OBS - 1) as u8;
        }
        if let Some(o) = self.obs.get_mut(self.n_obs as usize) {
            *o = Obs { kf, px };
            self.n_obs += 1;
        }
    }

    pub(super) fn remove_obs(&mut self, kf: u32) {
        let n = self.n_obs as usize;
        let mut w = 0;
        for r in 0..n.min(MAX_OBS) {
            if self.obs[r].kf != kf {
                self.obs[w] = self.obs[r];
                w += 1;
            }
        }
        self.n_obs = w as u8;
    }
}
