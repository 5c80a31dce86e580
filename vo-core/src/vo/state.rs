//! The VO's state without its image storage, and the per-frame stage
//! machine: initialise, track, relocalise, reset.

use heapless::Vec as HVec;

use crate::camera::Camera;
use crate::capacity::{MAX_FEATURES, MAX_KEYFRAMES, RELOC_KEYFRAMES};
use crate::config::Config;
use crate::decision::Decisions;
use crate::error::Error;
use crate::geometry::{Se3, Vec2, Vec3};
use crate::patch::KltSettings;
use crate::pyramid::{Level, LEVELS};
use crate::report::{Failure, FrameReport, Stage};
use crate::rng::Rng;

use super::feature::Feature;
use super::reloc::RelocKeyframe;

/// Squared KLT convergence step (pixels^2).
pub(super) const KLT_MIN_UPDATE_SQ: f32 = 0.03 * 0.03;
/// Seed of the two-view RANSAC generator.
pub(super) const RANSAC_SEED: u64 = 0x5EED_2D1E;

#[derive(Clone, Copy, Debug)]
pub(super) struct Keyframe {
    pub(super) id: u32,
    pub(super) frame: u32,
    pub(super) pose: Se3,
}

/// A frame tracked by [`Vo::track`] whose keyframe decision is still open.
#[derive(Clone, Copy, Debug)]
pub(super) struct Pending {
    pub(super) previous_stage: Stage,
    pub(super) timestamp: f64,
    pub(super) inliers: u16,
}

/// Everything but the image storage.
#[derive(Clone, Debug)]
pub(super) struct State<const K: usize> {
    pub(super) cfg: Config,
    pub(super) cam: Camera,
    pub(super) px_angle: f64,
    pub(super) stage: Stage,
    pub(super) frame: u32,
    pub(super) features: HVec<Feature, MAX_FEATURES>,
    pub(super) keyframes: HVec<Keyframe, MAX_KEYFRAMES>,
    pub(super) next_kf_id: u32,
    pub(super) reloc: [RelocKeyframe; RELOC_KEYFRAMES],
    pub(super) reloc_next: usize,
    pub(super) reloc_tries: u8,
    pub(super) pose: Se3,
    pub(super) prev_pose: Se3,
    pub(super) velocity: Se3,
    pub(super) frames_since_kf: u32,
    pub(super) last_landmarks: u16,
    pub(super) init_gt: Option<Se3>,
    pub(super) init_frames: u32,
    pub(super) kf_mean_intensity: f32,
    pub(super) residual: f64,
    pub(super) residual_ref: f64,
    pub(super) report: FrameReport<K>,
    /// Set between [`Vo::track`] and [`Vo::decide`] at an agent step.
    pub(super) pending: Option<Pending>,
    /// Cause of the tracking failure being relocalised from (reported again
    /// at the reset when relocalisation gives up).
    pub(super) failure: Option<Failure>,
    /// Median landmark depth at the last keyframe (map units): the depth
    /// prior of new seeds when the map has no landmark left.
    pub(super) scene_depth: f64,
    pub(super) pts: [Vec3; MAX_FEATURES],
    pub(super) pxs: [Vec2; MAX_FEATURES],
    pub(super) vals: [f64; MAX_FEATURES],
    /// Bearings of the initialisation tracks (own two-view initialisation).
    pub(super) bear_a: [Vec3; MAX_FEATURES],
    pub(super) bear_b: [Vec3; MAX_FEATURES],
    /// RANSAC's generator: seeded once, so runs are reproducible.
    pub(super) rng: Rng,
}

pub(super) fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    Some(*m)
}

pub(super) fn to_f32(p: &Vec2) -> (f32, f32) {
    (p.x as f32, p.y as f32)
}

impl<const K: usize> State<K> {
    pub(super) fn klt(&self) -> KltSettings {
        KltSettings {
            max_iterations: self.cfg.klt_iterations as u32,
            min_update_sq: KLT_MIN_UPDATE_SQ,
        }
    }

    pub(super) fn reset(&mut self) {
        self.features.clear();
        self.keyframes.clear();
        for r in self.reloc.iter_mut() {
            r.valid = false;
            r.n = 0;
        }
        self.reloc_tries = 0;
        self.pose = Se3::identity();
        self.prev_pose = Se3::identity();
        self.velocity = Se3::identity();
        self.frames_since_kf = 0;
        self.last_landmarks = 0;
        self.init_gt = None;
        self.init_frames = 0;
        self.residual = 0.0;
        self.residual_ref = 0.0;
        self.pending = None;
        self.failure = None;
        self.scene_depth = 1.0;
    }

    /// Track one frame; at an agent step leave the keyframe decision open
    /// (`self.pending`) for [`State::decide_pending`], else finish the frame.
    pub(super) fn step(
        &mut self,
        cur: &[Level; LEVELS],
        prev: Option<&[Level; LEVELS]>,
        timestamp: f64,
        grid_px: u16,
        gt: Option<&Se3>,
    ) -> Result<(), Error> {
        let previous_stage = self.stage;
        if self.stage == Stage::Lost {
            self.stage = Stage::Initialising;
        }
        let (_, std) = cur[LEVELS - 1].mean_std();
        let good = std >= self.cfg.min_image_std;
        let mut kf_inserted = false;
        let mut result = Ok(());
        let mut failure = None;
        match (self.stage, prev) {
            (Stage::Initialising, _) | (_, None) => {
                if self.stage != Stage::Initialising {
                    self.reset();
                    self.stage = Stage::Initialising;
                }
                if !good {
                    self.features.clear();
                    self.init_gt = None;
                } else {
                    match self.initialise(cur, prev, gt, grid_px) {
                        Ok(true) => {
                            self.stage = Stage::Tracking;
                            kf_inserted = true;
                        }
                        Ok(false) => {}
                        Err(e) => result = Err(e),
                    }
                }
            }
            (Stage::Tracking, Some(prev)) => {
                let tracked = if good {
                    self.track(cur, prev)
                } else {
                    Err(Failure::BadImage)
                };
                match tracked {
                    Ok(inliers) => {
                        // The frame counts towards frames-since-keyframe
                        // until a keyframe decision resets it.
                        self.frames_since_kf = self.frames_since_kf.saturating_add(1);
                        self.pending = Some(Pending {
                            previous_stage,
                            timestamp,
                            inliers,
                        });
                        let grid = self.cfg.default_detection_cell();
                        self.fill_report(
                            previous_stage,
                            timestamp,
                            false,
                            grid,
                            Decisions::HEURISTIC,
                        );
                        return Ok(());
                    }
                    Err(cause) => {
                        self.stage = Stage::Relocalising;
                        self.reloc_tries = 0;
                        self.features.clear();
                        self.failure = Some(cause);
                        failure = Some(cause);
                    }
                }
            }
            (Stage::Relocalising, Some(_)) => {
                if good && self.relocalise(cur) {
                    self.stage = Stage::Tracking;
                } else {
                    self.reloc_tries = self.reloc_tries.saturating_add(1);
                    if self.reloc_tries >= self.cfg.max_reloc_tries {
                        failure = self.failure;
                        self.reset();
                        self.stage = Stage::Lost;
                    }
                }
            }
            (Stage::Lost, Some(_)) => {}
        }
        if kf_inserted {
            self.frames_since_kf = 0;
        } else {
            self.frames_since_kf = self.frames_since_kf.saturating_add(1);
        }
        self.fill_report(
            previous_stage,
            timestamp,
            kf_inserted,
            grid_px,
            Decisions::HEURISTIC,
        );
        self.report.failure = failure;
        self.frame = self.frame.wrapping_add(1);
        result
    }

    /// The keyframe decision of the frame [`State::step`] left open (the
    /// caller's, or the heuristic's where `dec.keyframe` is `None`), then the
    /// frame's final report.
    pub(super) fn decide_pending(&mut self, cur: &[Level; LEVELS], dec: Decisions, grid_px: u16) {
        let Some(p) = self.pending.take() else {
            return;
        };
        let kf = match dec.keyframe {
            Some(k) => k,
            None => self.heuristic_keyframe(cur, p.inliers),
        };
        if kf {
            self.insert_keyframe(cur, grid_px);
            self.frames_since_kf = 0;
        }
        self.fill_report(p.previous_stage, p.timestamp, kf, grid_px, dec);
        self.frame = self.frame.wrapping_add(1);
    }
}
