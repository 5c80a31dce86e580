//! The VO pipeline: a semi-direct monocular keyframe VO in the SVO family.
//!
//! Per frame: build the pyramid; predict the pose (constant velocity); track
//! every feature from the previous frame with pyramidal KLT (coarse to fine);
//! optimise the pose on the landmarks with a Huber cost and drop outliers;
//! check tracking quality; update the depth seeds and promote converged ones
//! to landmarks; decide on a keyframe (caller or heuristic); at keyframes
//! refine the landmarks' structure over the keyframe window, store
//! relocalisation patches and detect new features in empty grid cells.
//!
//! All state is in fixed-capacity buffers; the two image pyramids live in a
//! caller-provided byte storage `S` (a `Vec<u8>` on a host, a static array on
//! firmware) so a host never builds megabytes on its stack.

use heapless::Vec as HVec;

use crate::camera::Camera;
use crate::config::{Config, InitMode, KeyframeHeuristic};
use crate::decision::{Decisions, GRID_CELL_SIZES};
use crate::depth_filter::{depth_from_triangulation, Seed, SeedUpdate};
use crate::error::Error;
use crate::fast::{detect_grid, Grid, MAX_CELLS};
use crate::geometry::{Se3, Vec2, Vec3};
use crate::heuristic::{dso_keyframe, svo_keyframe, DsoInputs, SvoInputs};
use crate::image::ImageView;
use crate::optimize::{optimize_pose, refine_point, reprojection_error};
use crate::patch::{
    dequantise, extract_bordered, quantise, track_pyramidal, track_with_references, Bordered,
    KltSettings, BORDERED,
};
use crate::pyramid::{
    build_pyramid, levels, pyramid_bytes, to_level, Level, LEVELS, MAX_HEIGHT, MAX_WIDTH, MIN_SIDE,
};
use crate::report::{FrameReport, Keypoint, Stage, DEFAULT_KEYPOINTS, MAP_STATS, MAX_INV_DEPTH};
use crate::rng::Rng;
use crate::twoview::{two_view_init, TwoViewConfig};

/// Capacity of tracked features (landmarks plus depth seeds).
pub const MAX_FEATURES: usize = 400;
/// Capacity of the local keyframe map.
pub const MAX_KEYFRAMES: usize = 16;
/// Keyframe observations kept per landmark (the refinement window).
pub const MAX_OBS: usize = 4;
/// Recent keyframes kept for relocalisation.
pub const RELOC_KEYFRAMES: usize = 3;
/// Landmarks stored per relocalisation keyframe.
pub const RELOC_FEATURES: usize = 80;
/// Pyramid levels of the stored relocalisation patches.
const RELOC_LEVELS: usize = 3;
/// Squared KLT convergence step (pixels^2).
const KLT_MIN_UPDATE_SQ: f32 = 0.03 * 0.03;
/// Seed of the two-view RANSAC generator.
const RANSAC_SEED: u64 = 0x5EED_2D1E;

/// Bytes of image storage the VO needs for a `width x height` camera (two
/// pyramids: current and previous frame).
pub const fn storage_bytes(width: usize, height: usize) -> usize {
    2 * pyramid_bytes(width, height)
}

/// Image storage for the largest supported image (1280x512): 1,740,800 bytes.
pub const MAX_STORAGE_BYTES: usize = storage_bytes(MAX_WIDTH, MAX_HEIGHT);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Tracked during initialisation, not yet triangulated.
    Init,
    /// A depth seed (no converged depth yet).
    Seed,
    /// A landmark with a world position.
    Landmark,
}

#[derive(Clone, Copy, Debug, Default)]
struct Obs {
    kf: u32,
    px: Vec2,
}

#[derive(Clone, Copy, Debug)]
struct Feature {
    kind: Kind,
    /// Position in the last processed frame (level-0 pixels).
    px: Vec2,
    /// Position at the last keyframe (or at creation): disparity reference.
    px_ref: Vec2,
    /// Position in the frame before the last processed one (for re-tracking
    /// an outlier from the optimised pose).
    px_prev: Vec2,
    /// World position of a landmark.
    point: Vec3,
    seed: Seed,
    obs: [Obs; MAX_OBS],
    n_obs: u8,
    /// Level-0 reference patch (from the frame the feature was anchored in):
    /// frame-to-frame tracks are re-aligned to it so they do not drift.
    patch: [u8; BORDERED * BORDERED],
    has_patch: bool,
}

impl Feature {
    fn new(kind: Kind, px: Vec2, seed: Seed) -> Self {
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
    fn anchor(&mut self, level0: &Level) {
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
    fn track(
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

    fn push_obs(&mut self, kf: u32, px: Vec2) {
        if self.n_obs as usize >= MAX_OBS {
            self.obs.copy_within(1.., 0);
            self.n_obs = (MAX_OBS - 1) as u8;
        }
        if let Some(o) = self.obs.get_mut(self.n_obs as usize) {
            *o = Obs { kf, px };
            self.n_obs += 1;
        }
    }

    fn remove_obs(&mut self, kf: u32) {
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

#[derive(Clone, Copy, Debug)]
struct Keyframe {
    id: u32,
    frame: u32,
    pose: Se3,
}

#[derive(Clone, Copy, Debug)]
struct RelocFeature {
    point: Vec3,
    px: Vec2,
    patches: [[u8; BORDERED * BORDERED]; RELOC_LEVELS],
}

#[derive(Clone, Debug)]
struct RelocKeyframe {
    valid: bool,
    pose: Se3,
    n: usize,
    feats: [RelocFeature; RELOC_FEATURES],
}

impl RelocKeyframe {
    fn empty() -> Self {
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

/// A frame tracked by [`Vo::track`] whose keyframe decision is still open.
#[derive(Clone, Copy, Debug)]
struct Pending {
    previous_stage: Stage,
    timestamp: f64,
    inliers: u16,
}

/// Everything but the image storage.
#[derive(Clone, Debug)]
struct State<const K: usize> {
    cfg: Config,
    cam: Camera,
    px_angle: f64,
    stage: Stage,
    frame: u32,
    features: HVec<Feature, MAX_FEATURES>,
    keyframes: HVec<Keyframe, MAX_KEYFRAMES>,
    next_kf_id: u32,
    reloc: [RelocKeyframe; RELOC_KEYFRAMES],
    reloc_next: usize,
    reloc_tries: u8,
    pose: Se3,
    prev_pose: Se3,
    velocity: Se3,
    frames_since_kf: u32,
    last_landmarks: u16,
    init_gt: Option<Se3>,
    init_frames: u32,
    kf_mean_intensity: f32,
    residual: f64,
    residual_ref: f64,
    report: FrameReport<K>,
    /// Set between [`Vo::track`] and [`Vo::decide`] at an agent step.
    pending: Option<Pending>,
    pts: [Vec3; MAX_FEATURES],
    pxs: [Vec2; MAX_FEATURES],
    vals: [f64; MAX_FEATURES],
    /// Bearings of the initialisation tracks (own two-view initialisation).
    bear_a: [Vec3; MAX_FEATURES],
    bear_b: [Vec3; MAX_FEATURES],
    /// RANSAC's generator: seeded once, so runs are reproducible.
    rng: Rng,
}

/// The monocular VO. `S` is the image storage (at least
/// [`storage_bytes`]`(width, height)` bytes); `K` the keypoint capacity of
/// the report.
#[derive(Clone, Debug)]
pub struct Vo<S, const K: usize = DEFAULT_KEYPOINTS> {
    storage: S,
    slot: usize,
    has_prev: bool,
    st: State<K>,
}

/// Size in bytes of the VO's state without its image storage, for the default
/// keypoint capacity (see `docs/vo.md` for the measured figure).
pub const STATE_BYTES: usize = core::mem::size_of::<Vo<[u8; 0], DEFAULT_KEYPOINTS>>();

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    Some(*m)
}

/// Pixel distance of `px` from the epipolar line of `seed` in the view
/// `t_c_w`: the line through the projections of the seed's ray at its
/// nearest plausible depth and at infinity.
fn epipolar_distance(cam: &Camera, t_c_w: &Se3, seed: &Seed, px: &Vec2) -> Option<f64> {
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

fn to_f32(p: &Vec2) -> (f32, f32) {
    (p.x as f32, p.y as f32)
}

impl<S: AsRef<[u8]> + AsMut<[u8]>, const K: usize> Vo<S, K> {
    /// A VO for `camera` with `config`, using `storage` for its pyramids.
    pub fn new(camera: Camera, config: Config, storage: S) -> Result<Self, Error> {
        camera.validate()?;
        config.validate()?;
        let (w, h) = (camera.width as usize, camera.height as usize);
        if w > MAX_WIDTH || h > MAX_HEIGHT || w < MIN_SIDE || h < MIN_SIDE {
            return Err(Error::ImageSizeMismatch);
        }
        if storage.as_ref().len() < storage_bytes(w, h) {
            return Err(Error::StorageTooSmall);
        }
        let px_angle = 2.0 * libm::atan(config.seed_px_noise / (2.0 * camera.fx));
        Ok(Self {
            storage,
            slot: 0,
            has_prev: false,
            st: State {
                cfg: config,
                cam: camera,
                px_angle,
                stage: Stage::Initialising,
                frame: 0,
                features: HVec::new(),
                keyframes: HVec::new(),
                next_kf_id: 0,
                reloc: core::array::from_fn(|_| RelocKeyframe::empty()),
                reloc_next: 0,
                reloc_tries: 0,
                pose: Se3::identity(),
                prev_pose: Se3::identity(),
                velocity: Se3::identity(),
                frames_since_kf: 0,
                last_landmarks: 0,
                init_gt: None,
                init_frames: 0,
                kf_mean_intensity: 0.0,
                residual: 0.0,
                residual_ref: 0.0,
                report: FrameReport::default(),
                pending: None,
                pts: [Vec3::zeros(); MAX_FEATURES],
                pxs: [Vec2::zeros(); MAX_FEATURES],
                vals: [0.0; MAX_FEATURES],
                bear_a: [Vec3::zeros(); MAX_FEATURES],
                bear_b: [Vec3::zeros(); MAX_FEATURES],
                rng: Rng::new(RANSAC_SEED),
            },
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.st.cfg
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.st.cam
    }

    /// The report of the last processed frame.
    pub fn report(&self) -> &FrameReport<K> {
        &self.st.report
    }

    /// The current stage.
    pub fn stage(&self) -> Stage {
        self.st.stage
    }

    /// Bytes of state plus image storage this VO occupies.
    pub fn state_bytes(&self) -> usize {
        core::mem::size_of::<Self>() + self.storage.as_ref().len()
    }

    /// Drop the map and start initialising again with the next frame (the
    /// frame counter keeps running).
    pub fn reset(&mut self) {
        // a frame left undecided still counts as a frame
        if self.st.pending.is_some() {
            self.st.frame = self.st.frame.wrapping_add(1);
        }
        self.st.reset();
        self.st.stage = Stage::Initialising;
    }

    /// Process one frame: [`Vo::track`] then [`Vo::decide`] with
    /// `decisions`. `decisions` fields that are `None` fall back to the
    /// heuristics (the grid size also applies to the detection of an
    /// initialisation at this frame); `ground_truth` (`T_world_cam`) is
    /// needed by ground-truth initialisation while initialising and ignored
    /// otherwise.
    pub fn process(
        &mut self,
        image: ImageView,
        timestamp: f64,
        decisions: Decisions,
        ground_truth: Option<&Se3>,
    ) -> Result<&FrameReport<K>, Error> {
        let (w, h) = (self.st.cam.width as usize, self.st.cam.height as usize);
        if image.width() != w || image.height() != h {
            return Err(Error::ImageSizeMismatch);
        }
        let grid_px = self.grid_px(&decisions)?;
        self.track_with(image, timestamp, ground_truth, grid_px)?;
        self.decide(decisions)
    }

    /// First half of a frame: build its pyramid, track it and estimate its
    /// pose, but leave the keyframe decision open when this is an agent step
    /// ([`FrameReport::is_agent_step`]; [`Vo::awaiting_decision`] is then
    /// true). The returned report describes the tracked frame before any
    /// keyframe insertion (`keyframe_inserted` false, `map_stats[1]` counts
    /// this frame): what a decision maker should see. Any other frame
    /// (initialising, relocalising, lost) is complete on return.
    ///
    /// Why two halves: with [`Vo::process`] a caller decides from the
    /// previous frame's report, one frame late; the heuristics decide after
    /// tracking. A decision still open when the next `track` comes is taken
    /// by the heuristic first, so the map never skips a decision.
    pub fn track(
        &mut self,
        image: ImageView,
        timestamp: f64,
        ground_truth: Option<&Se3>,
    ) -> Result<&FrameReport<K>, Error> {
        let grid_px = self.st.cfg.grid_cell_px;
        self.track_with(image, timestamp, ground_truth, grid_px)?;
        Ok(&self.st.report)
    }

    /// Second half of a frame: apply `decisions` (a `None` field lets the
    /// heuristic decide) to the frame [`Vo::track`] left open, inserting a
    /// keyframe (detecting with the decided grid size) if so decided, and
    /// return the frame's final report. Without an open decision this
    /// changes nothing and returns the current report. An invalid grid size
    /// is an error and leaves the decision open.
    pub fn decide(&mut self, decisions: Decisions) -> Result<&FrameReport<K>, Error> {
        let grid_px = self.grid_px(&decisions)?;
        if self.st.pending.is_some() {
            let (w, h) = (self.st.cam.width as usize, self.st.cam.height as usize);
            let half = pyramid_bytes(w, h);
            let start = self.slot * half;
            let buf = self
                .storage
                .as_ref()
                .get(start..start + half)
                .ok_or(Error::StorageTooSmall)?;
            let cur = levels(buf, w, h).ok_or(Error::InvalidImage)?;
            self.st.decide_pending(&cur, decisions, grid_px);
        }
        Ok(&self.st.report)
    }

    /// Whether the last [`Vo::track`] left a keyframe decision open.
    pub fn awaiting_decision(&self) -> bool {
        self.st.pending.is_some()
    }

    fn grid_px(&self, decisions: &Decisions) -> Result<u16, Error> {
        let grid_px = decisions.grid_cell_px.unwrap_or(self.st.cfg.grid_cell_px);
        if GRID_CELL_SIZES.contains(&grid_px) {
            Ok(grid_px)
        } else {
            Err(Error::InvalidConfig)
        }
    }

    fn track_with(
        &mut self,
        image: ImageView,
        timestamp: f64,
        ground_truth: Option<&Se3>,
        grid_px: u16,
    ) -> Result<(), Error> {
        let (w, h) = (self.st.cam.width as usize, self.st.cam.height as usize);
        if image.width() != w || image.height() != h {
            return Err(Error::ImageSizeMismatch);
        }
        if let Some(gt) = ground_truth {
            if !gt.is_finite() {
                return Err(Error::NonFinite);
            }
        }
        // a decision left open by the caller: the heuristic takes it
        self.decide(Decisions::HEURISTIC)?;
        let half = pyramid_bytes(w, h);
        let buf = self.storage.as_mut();
        let buf = buf.get_mut(..2 * half).ok_or(Error::StorageTooSmall)?;
        let (s0, s1) = buf.split_at_mut(half);
        let cur_slot = 1 - self.slot;
        build_pyramid(&image, if cur_slot == 0 { &mut *s0 } else { &mut *s1 })?;
        let (cur_buf, prev_buf) = if cur_slot == 0 {
            (&*s0, &*s1)
        } else {
            (&*s1, &*s0)
        };
        let cur = levels(cur_buf, w, h).ok_or(Error::InvalidImage)?;
        let prev = if self.has_prev {
            levels(prev_buf, w, h)
        } else {
            None
        };
        let res = self
            .st
            .step(&cur, prev.as_ref(), timestamp, grid_px, ground_truth);
        self.slot = cur_slot;
        self.has_prev = true;
        res
    }
}

impl<const K: usize> State<K> {
    fn klt(&self) -> KltSettings {
        KltSettings {
            max_iterations: self.cfg.klt_iterations as u32,
            min_update_sq: KLT_MIN_UPDATE_SQ,
        }
    }

    fn reset(&mut self) {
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
    }

    /// Track one frame; at an agent step leave the keyframe decision open
    /// (`self.pending`) for [`State::decide_pending`], else finish the frame.
    fn step(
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
                match if good { self.track(cur, prev) } else { None } {
                    Some(inliers) => {
                        // The frame counts towards frames-since-keyframe
                        // until a keyframe decision resets it.
                        self.frames_since_kf = self.frames_since_kf.saturating_add(1);
                        self.pending = Some(Pending {
                            previous_stage,
                            timestamp,
                            inliers,
                        });
                        let grid = self.cfg.grid_cell_px;
                        self.fill_report(
                            previous_stage,
                            timestamp,
                            false,
                            grid,
                            Decisions::HEURISTIC,
                        );
                        return Ok(());
                    }
                    None => {
                        self.stage = Stage::Relocalising;
                        self.reloc_tries = 0;
                        self.features.clear();
                    }
                }
            }
            (Stage::Relocalising, Some(_)) => {
                if good && self.relocalise(cur) {
                    self.stage = Stage::Tracking;
                } else {
                    self.reloc_tries = self.reloc_tries.saturating_add(1);
                    if self.reloc_tries >= self.cfg.max_reloc_tries {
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
        self.frame = self.frame.wrapping_add(1);
        result
    }

    /// The keyframe decision of the frame [`State::step`] left open (the
    /// caller's, or the heuristic's where `dec.keyframe` is `None`), then the
    /// frame's final report.
    fn decide_pending(&mut self, cur: &[Level; LEVELS], dec: Decisions, grid_px: u16) {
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

    // ---------------------------------------------------------------- init

    fn start_init(&mut self, cur: &[Level; LEVELS], gt: Option<&Se3>, grid_px: u16) {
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

    fn initialise(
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
        self.features.retain_mut(|f| {
            let pred = f.px;
            f.track(prev, cur, pred, top, &klt, maxr, anchor).is_some()
        });
        self.init_frames += 1;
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
        let disparity = median(&mut self.vals[..n]).unwrap_or(0.0);
        let needed = if own {
            self.cfg.two_view_min_disparity_px
        } else {
            self.cfg.init_min_disparity_px
        };
        if disparity < needed {
            return Ok(false);
        }
        let mut ok = [false; MAX_FEATURES];
        let (t_0k, n_ok) = if own {
            match self.two_view(n, &mut ok) {
                Some(r) => r,
                None => return Ok(false),
            }
        } else {
            let (Some(gt0), Some(gt)) = (self.init_gt, gt) else {
                return Ok(false);
            };
            match self.triangulate_with(&(gt0.inverse() * *gt), n, &mut ok) {
                Some(r) => r,
                None => return Ok(false),
            }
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
    fn triangulate_with(
        &mut self,
        t_0k: &Se3,
        n: usize,
        ok: &mut [bool; MAX_FEATURES],
    ) -> Option<(Se3, usize)> {
        if !(t_0k.translation.norm() > 1e-9) {
            return None;
        }
        let t_k0 = t_0k.inverse();
        let mut n_ok = 0usize;
        for (i, f) in self.features.iter().enumerate().take(n) {
            let (Some(f0), Some(fk)) = (self.cam.unproject(&f.px_ref), self.cam.unproject(&f.px))
            else {
                continue;
            };
            let Some(d) = depth_from_triangulation(t_0k, &f0, &fk) else {
                continue;
            };
            let p0 = f0 * d;
            let parallax = f0.dot(&t_0k.rotation.act(&fk)).clamp(-1.0, 1.0);
            let err = reprojection_error(&self.cam, &t_k0, &p0, &f.px).unwrap_or(f64::MAX);
            // the error bound scales with the metric baseline: keep it in pixels
            if err < 2.0 && libm::acos(parallax) > 0.2f64.to_radians() {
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
        Some((*t_0k, n_ok))
    }

    /// Own initialisation: essential matrix or homography (GRIC) with RANSAC
    /// on the initialisation tracks, then triangulation; the same outputs as
    /// [`Self::triangulate_with`]. `None` while the views do not suffice
    /// (too little parallax, ambiguous) — the caller waits for more frames.
    fn two_view(&mut self, n: usize, ok: &mut [bool; MAX_FEATURES]) -> Option<(Se3, usize)> {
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
        let cfg = TwoViewConfig::from_pixel_sigma(self.cfg.seed_px_noise, self.cam.fx);
        let mut mask = [false; MAX_FEATURES];
        let r = two_view_init(
            self.bear_a.get(..m)?,
            self.bear_b.get(..m)?,
            &cfg,
            &mut self.rng,
            mask.get_mut(..m)?,
            self.pts.get_mut(..m)?,
        )
        .ok()?;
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

    /// Track the frame; `None` on failure, else whether a keyframe was inserted.
    /// Track the features into `cur`, optimise the pose, update the depth
    /// filters; the landmark inliers, or `None` when tracking failed.
    fn track(&mut self, cur: &[Level; LEVELS], prev: &[Level; LEVELS]) -> Option<u16> {
        let pred = if self.cfg.motion_prior {
            self.pose * self.velocity
        } else {
            self.pose
        };
        let t_c_w_pred = pred.inverse();
        self.report.inliers = 0;
        self.report.lost = 0;
        self.report.promoted = 0;
        self.report.seeds_dropped = 0;
        let klt = self.klt();
        let top = self.cfg.klt_top_level as usize;
        let maxr = self.cfg.klt_max_residual;
        let anchor = self.cfg.klt_anchor_px;
        let cam = self.cam;
        let mut res_sum = 0.0f64;
        let mut res_n = 0usize;
        self.features.retain_mut(|f| {
            let p3 = match f.kind {
                Kind::Landmark => f.point,
                Kind::Seed => f.seed.point_world(),
                Kind::Init => return false,
            };
            let pred_px = cam.project(&t_c_w_pred.transform(&p3)).unwrap_or(f.px);
            if !cam.is_in_image(&pred_px, -20.0) {
                return false;
            }
            f.px_prev = f.px;
            match f.track(prev, cur, pred_px, top, &klt, maxr, anchor) {
                Some(r) => {
                    res_sum += r as f64;
                    res_n += 1;
                    true
                }
                None => false,
            }
        });
        self.residual = if res_n > 0 {
            res_sum / res_n as f64
        } else {
            0.0
        };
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
        if n < (self.cfg.min_tracked as usize).max(6) {
            return None;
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
        let mut t_c_w = self.optimise_gathered(n, &t_c_w_pred)?;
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
        self.features.retain(|f| {
            f.kind != Kind::Landmark
                || reprojection_error(&cam, &t_c_w, &f.point, &f.px).is_some_and(|e| e <= outlier)
        });
        let inliers = self
            .features
            .iter()
            .filter(|f| f.kind == Kind::Landmark)
            .count() as u16;
        let lost = self.last_landmarks.saturating_sub(inliers);
        self.report.inliers = inliers;
        self.report.lost = lost;
        if inliers < self.cfg.min_tracked || lost > self.cfg.max_lost {
            return None;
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
        let (mut promoted, mut dropped) = (0u16, 0u16);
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
            }
            true
        });
        self.report.promoted = promoted;
        self.report.seeds_dropped = dropped;
        let landmarks = self
            .features
            .iter()
            .filter(|f| f.kind == Kind::Landmark)
            .count() as u16;
        self.last_landmarks = landmarks;
        Some(inliers)
    }

    /// Copy the landmarks' world points and pixels into the scratch arrays;
    /// returns how many.
    fn gather_landmarks(&mut self) -> usize {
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
    fn optimise_gathered(&self, n: usize, start: &Se3) -> Option<Se3> {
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

    fn depth_stats(&mut self) -> Option<(f64, f64)> {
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

    fn heuristic_keyframe(&mut self, cur: &[Level; LEVELS], tracked: u16) -> bool {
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

    fn insert_keyframe(&mut self, cur: &[Level; LEVELS], grid_px: u16) {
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
        self.finish_keyframe(cur, grid_px);
    }

    /// Structure-only refinement of every landmark over its keyframe window.
    fn refine_structure(&mut self) {
        let iters = self.cfg.structure_iterations as u32;
        if iters == 0 {
            return;
        }
        let cam = self.cam;
        let t_c_w = self.pose.inverse();
        let outlier = self.cfg.outlier_px;
        let min_parallax = self.cfg.structure_min_parallax_deg.to_radians();
        for f in self
            .features
            .iter_mut()
            .filter(|f| f.kind == Kind::Landmark)
        {
            let mut obs: HVec<(Se3, Vec2), MAX_OBS> = HVec::new();
            for o in f.obs.iter().take(f.n_obs as usize) {
                if let Some(k) = self.keyframes.iter().find(|k| k.id == o.kf) {
                    let _ = obs.push((k.pose.inverse(), o.px));
                }
            }
            if obs.len() < 2 {
                continue;
            }
            // with little parallax the depth is unobservable: GN would slide
            // the point along its ray, so leave it to the depth filter
            let mut min_cos = 1.0f64;
            let rays: HVec<Vec3, MAX_OBS> = obs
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
    fn finish_keyframe(&mut self, cur: &[Level; LEVELS], grid_px: u16) {
        for f in self.features.iter_mut() {
            f.px_ref = f.px;
        }
        self.store_reloc(cur);
        let (depth, depth_min) = self.depth_stats().unwrap_or((1.0, 0.2));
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
    fn detect(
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

    fn store_reloc(&mut self, cur: &[Level; LEVELS]) {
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

    fn relocalise(&mut self, cur: &[Level; LEVELS]) -> bool {
        let klt = self.klt();
        let maxr = self.cfg.klt_max_residual;
        let need = self.cfg.reloc_min_inliers.max(6) as usize;
        for k in 0..RELOC_KEYFRAMES {
            let slot = (self.reloc_next + 2 * RELOC_KEYFRAMES - 1 - k) % RELOC_KEYFRAMES;
            let Some(rk) = self.reloc.get(slot) else {
                continue;
            };
            if !rk.valid {
                continue;
            }
            let mut n = 0usize;
            for f in rk.feats.iter().take(rk.n) {
                let mut refs: [Option<Bordered>; LEVELS] = [None; LEVELS];
                for (l, p) in f.patches.iter().enumerate() {
                    let mut b = [0.0f32; BORDERED * BORDERED];
                    dequantise(p, &mut b);
                    refs[l] = Some(b);
                }
                if let Some((p, r)) =
                    track_with_references(&refs, cur, to_f32(&f.px), RELOC_LEVELS - 1, &klt)
                {
                    if r <= maxr && n < MAX_FEATURES {
                        self.pts[n] = f.point;
                        self.pxs[n] = Vec2::new(p.0 as f64, p.1 as f64);
                        n += 1;
                    }
                }
            }
            if n < need {
                continue;
            }
            let Some(t_c_w) = optimize_pose(
                &self.cam,
                &rk.pose.inverse(),
                &self.pts[..n],
                &self.pxs[..n],
                self.cfg.huber_px,
                self.cfg.outlier_px,
                self.cfg.pose_iterations as u32,
            ) else {
                continue;
            };
            let inl = (0..n)
                .filter(|&i| {
                    reprojection_error(&self.cam, &t_c_w, &self.pts[i], &self.pxs[i])
                        .is_some_and(|e| e <= self.cfg.outlier_px)
                })
                .count();
            if inl < need {
                continue;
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
            self.velocity = Se3::identity();
            self.last_landmarks = inl as u16;
            self.reloc_tries = 0;
            return true;
        }
        false
    }

    // -------------------------------------------------------------- report

    fn fill_report(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::So3;
    use crate::testscene;
    use crate::umeyama;

    type TestVo = Vo<std::vec::Vec<u8>>;

    fn new_vo(mut cfg: Config) -> std::boxed::Box<TestVo> {
        // debugging aid: VO_CFG="name=value,..." overrides the configuration
        if let Ok(s) = std::env::var("VO_CFG") {
            for kv in s.split(',') {
                if let Some((k, v)) = kv.split_once('=') {
                    if let Ok(x) = v.parse() {
                        let _ = cfg.set(k, x);
                    }
                }
            }
        }
        let cam = testscene::camera();
        std::boxed::Box::new(Vo::new(cam, cfg, std::vec![0u8; storage_bytes(376, 240)]).unwrap())
    }

    struct Run {
        est: std::vec::Vec<Vec3>,
        truth: std::vec::Vec<Vec3>,
        resets: usize,
        keyframes: usize,
        poses: std::vec::Vec<Se3>,
    }

    fn run(vo: &mut TestVo, frames: usize, speed: f64, dec: Decisions) -> Run {
        let mut r = Run {
            est: std::vec::Vec::new(),
            truth: std::vec::Vec::new(),
            resets: 0,
            keyframes: 0,
            poses: std::vec::Vec::new(),
        };
        for k in 0..frames {
            let (gt, img) = room_frame(k, speed);
            let view = ImageView::new(&img, 376, 240).unwrap();
            let d = if vo.stage() == Stage::Tracking {
                dec
            } else {
                Decisions::HEURISTIC
            };
            let rep = vo.process(view, k as f64 * 0.05, d, Some(&gt)).unwrap();
            r.resets += (rep.stage == Stage::Lost) as usize;
            r.keyframes += rep.keyframe_inserted as usize;
            if rep.stage == Stage::Tracking {
                r.est.push(rep.pose.translation);
                r.truth.push(gt.translation);
                r.poses.push(rep.pose);
            }
        }
        r
    }

    fn ate(r: &Run) -> f64 {
        let s = umeyama(&r.est, &r.truth, true).unwrap();
        let se: f64 = r
            .est
            .iter()
            .zip(&r.truth)
            .map(|(e, t)| (s.transform(e) - t).norm_squared())
            .sum();
        libm::sqrt(se / r.est.len() as f64)
    }

    /// The default configuration with the finest grid (the test camera is
    /// half the EuRoC size).
    fn fine_grid() -> Config {
        Config {
            grid_cell_px: 20,
            ..Config::default()
        }
    }

    /// Ground truth and image of frame `k` of the test room at `speed`.
    fn room_frame(k: usize, speed: f64) -> (Se3, std::vec::Vec<u8>) {
        let gt = testscene::pose(k, speed);
        let img = testscene::render(&testscene::camera(), &gt);
        (gt, img)
    }

    #[test]
    fn track_then_decide_equals_process_and_decides_on_the_tracked_frame() {
        let cfg = fine_grid();
        let (mut a, mut b, mut c) = (new_vo(cfg), new_vo(cfg), new_vo(cfg));
        let mut open = 0;
        for k in 0..80 {
            let (gt, img) = room_frame(k, 0.08);
            let view = ImageView::new(&img, 376, 240).unwrap();
            let t = k as f64 * 0.05;
            let ra = a
                .process(view, t, Decisions::HEURISTIC, Some(&gt))
                .unwrap()
                .clone();
            // the two halves with the heuristic deciding: the same frame
            let rb = b.track(view, t, Some(&gt)).unwrap().clone();
            assert_eq!(b.awaiting_decision(), rb.is_agent_step(), "frame {k}");
            if b.awaiting_decision() {
                open += 1;
                // what a decision maker sees: the tracked frame, no keyframe yet
                assert!(!rb.keyframe_inserted);
                assert_eq!(rb.pose, ra.pose);
                // frames since the keyframe already count this frame
                if !ra.keyframe_inserted {
                    assert_eq!(rb.map_stats[1], ra.map_stats[1]);
                }
                // a bad grid size is refused and the decision stays open
                let bad = Decisions {
                    keyframe: Some(true),
                    grid_cell_px: Some(21),
                };
                assert_eq!(b.decide(bad).err(), Some(Error::InvalidConfig));
                assert!(b.awaiting_decision());
            }
            let rb = b.decide(Decisions::HEURISTIC).unwrap().clone();
            assert_eq!(rb, ra, "frame {k}");
            assert!(!b.awaiting_decision());
            // deciding again changes nothing
            assert_eq!(b.decide(Decisions::HEURISTIC).unwrap(), &ra);
            // never deciding: the next track lets the heuristic decide first
            let rc = c.track(view, t, Some(&gt)).unwrap();
            assert_eq!(rc.pose, ra.pose, "frame {k}");
        }
        assert!(open > 50, "only {open} agent steps");
    }

    #[test]
    fn reset_with_an_open_decision_keeps_the_frame_counter_running() {
        let mut vo = new_vo(fine_grid());
        let mut open_at = None;
        for k in 0..30 {
            let (gt, img) = room_frame(k, 0.08);
            let view = ImageView::new(&img, 376, 240).unwrap();
            let r = vo.track(view, k as f64 * 0.05, Some(&gt)).unwrap();
            assert_eq!(r.frame_index as usize, k);
            if open_at.is_some() {
                // the frame after the reset: initialising, next index
                assert_eq!(r.stage, Stage::Initialising);
                assert!(!vo.awaiting_decision());
                return;
            }
            if vo.awaiting_decision() {
                open_at = Some(k);
                vo.reset();
                assert!(!vo.awaiting_decision());
            }
        }
        panic!("never reached an agent step");
    }

    #[test]
    fn a_decision_applies_to_the_frame_just_tracked() {
        let cfg = fine_grid();
        let mut vo = new_vo(cfg);
        let mut decided = 0;
        for k in 0..40 {
            let (gt, img) = room_frame(k, 0.08);
            let view = ImageView::new(&img, 376, 240).unwrap();
            let r = vo.track(view, k as f64 * 0.05, Some(&gt)).unwrap();
            if !r.is_agent_step() {
                continue;
            }
            let (kfs, frame) = (r.keyframes_in_map, r.frame_index);
            let r = vo
                .decide(Decisions {
                    keyframe: Some(true),
                    grid_cell_px: Some(40),
                })
                .unwrap();
            assert!(r.keyframe_inserted && r.decided_by_caller);
            assert_eq!(r.frame_index, frame);
            assert_eq!(r.grid_cell_px, 40);
            assert_eq!(r.map_stats[1], 0.0);
            assert!(r.keyframes_in_map >= kfs.min(cfg.max_keyframes - 1));
            decided += 1;
        }
        assert!(decided > 20);
    }

    #[test]
    fn tracks_synthetic_room_with_gt_init() {
        // the test camera is half the EuRoC size: use the finest grid
        let cfg = Config {
            grid_cell_px: 20,
            ..Config::default()
        };
        let mut vo = new_vo(cfg);
        // 120 frames: the camera ends ~1 m before the back wall
        let r = run(&mut vo, 120, 0.08, Decisions::HEURISTIC);
        assert_eq!(r.resets, 0);
        assert!(r.est.len() >= 105, "tracked {}", r.est.len());
        let e = ate(&r);
        std::eprintln!(
            "synthetic room: tracked {} ATE {e:.4} m keyframes {}",
            r.est.len(),
            r.keyframes
        );
        assert!(e < 0.03, "ATE {e}");
        assert!(r.keyframes >= 3);
        let rep = vo.report();
        assert!(rep.is_agent_step());
        assert!(rep.map_stats[0] >= 40.0);
        assert!(!rep.keypoints.is_empty());
        assert!(rep
            .keypoints
            .iter()
            .all(|k| (0.0..1.0).contains(&k.u) && (0.0..1.0).contains(&k.v)));
        assert!(rep
            .keypoints
            .iter()
            .any(|k| k.inv_depth > 0.0 && k.inv_depth <= MAX_INV_DEPTH));
    }

    #[test]
    fn tracks_synthetic_room_with_own_init() {
        let cfg = Config {
            grid_cell_px: 20,
            init: InitMode::TwoView,
            ..Config::default()
        };
        let mut vo = new_vo(cfg);
        // no ground truth at all: the two-view initialisation must not need
        // it (it waits for ~1 degree of median parallax: ~30 frames here)
        let cam = testscene::camera();
        let (mut est, mut truth) = (std::vec::Vec::new(), std::vec::Vec::new());
        let mut resets = 0;
        for k in 0..120 {
            let gt = testscene::pose(k, 0.08);
            let img = testscene::render(&cam, &gt);
            let view = ImageView::new(&img, 376, 240).unwrap();
            let rep = vo
                .process(view, k as f64 * 0.05, Decisions::HEURISTIC, None)
                .unwrap();
            resets += (rep.stage == Stage::Lost) as usize;
            if rep.stage == Stage::Tracking {
                est.push(rep.pose.translation);
                truth.push(gt.translation);
            }
        }
        assert_eq!(resets, 0);
        assert!(est.len() >= 80, "tracked {}", est.len());
        let e = ate(&Run {
            est,
            truth,
            resets,
            keyframes: 0,
            poses: std::vec::Vec::new(),
        });
        std::eprintln!("synthetic room, own init: ATE {e:.4} m");
        assert!(e < 0.03, "ATE {e}");
    }

    #[test]
    fn deterministic_bit_identical() {
        let mut a = new_vo(Config::default());
        let mut b = new_vo(Config::default());
        let ra = run(&mut a, 25, 0.08, Decisions::HEURISTIC);
        let rb = run(&mut b, 25, 0.08, Decisions::HEURISTIC);
        assert!(!ra.poses.is_empty());
        assert_eq!(ra.poses, rb.poses);
    }

    #[test]
    fn blank_frames_fail_relocalise_then_reset() {
        let cam = testscene::camera();
        let mut vo = new_vo(Config::default());
        let _ = run(&mut vo, 20, 0.08, Decisions::HEURISTIC);
        assert_eq!(vo.stage(), Stage::Tracking);
        let blank = std::vec![255u8; 376 * 240];
        let view = ImageView::new(&blank, 376, 240).unwrap();
        let mut stages = std::vec::Vec::new();
        for k in 0..7 {
            let gt = testscene::pose(20 + k, 0.08);
            stages.push(
                vo.process(view, 0.0, Decisions::HEURISTIC, Some(&gt))
                    .unwrap()
                    .stage,
            );
        }
        assert_eq!(stages[0], Stage::Relocalising);
        assert!(stages.contains(&Stage::Lost), "{stages:?}");
        // a good frame close to the last keyframe relocalises
        let mut vo = new_vo(Config::default());
        let _ = run(&mut vo, 20, 0.08, Decisions::HEURISTIC);
        let view = ImageView::new(&blank, 376, 240).unwrap();
        assert_eq!(
            vo.process(view, 0.0, Decisions::HEURISTIC, None)
                .unwrap()
                .stage,
            Stage::Relocalising
        );
        let gt = testscene::pose(19, 0.08);
        let img = testscene::render(&cam, &gt);
        let rep = vo
            .process(
                ImageView::new(&img, 376, 240).unwrap(),
                0.0,
                Decisions::HEURISTIC,
                None,
            )
            .unwrap();
        assert_eq!(rep.stage, Stage::Tracking);
        assert_eq!(rep.previous_stage, Stage::Relocalising);
    }

    #[test]
    fn jump_and_noise_frames_do_not_panic() {
        let cam = testscene::camera();
        let mut vo = new_vo(Config::default());
        let _ = run(&mut vo, 15, 0.08, Decisions::HEURISTIC);
        let far = Se3::new(
            So3::exp(&Vec3::new(0.0, 1.5, 0.0)),
            Vec3::new(2.0, 0.0, 4.0),
        );
        let img = testscene::render(&cam, &far);
        let rep = vo
            .process(
                ImageView::new(&img, 376, 240).unwrap(),
                0.0,
                Decisions::HEURISTIC,
                Some(&far),
            )
            .unwrap();
        assert_ne!(rep.stage, Stage::Tracking);
        let mut s = 1u32;
        let noise: std::vec::Vec<u8> = (0..376 * 240)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                s as u8
            })
            .collect();
        for _ in 0..8 {
            vo.process(
                ImageView::new(&noise, 376, 240).unwrap(),
                0.0,
                Decisions::HEURISTIC,
                Some(&far),
            )
            .unwrap();
        }
        // wrong sizes and bad decisions are errors, not panics
        let small = [0u8; 200 * 100];
        assert_eq!(
            vo.process(
                ImageView::new(&small, 200, 100).unwrap(),
                0.0,
                Decisions::HEURISTIC,
                None
            )
            .unwrap_err(),
            Error::ImageSizeMismatch
        );
        let bad = Decisions {
            keyframe: None,
            grid_cell_px: Some(21),
        };
        assert_eq!(
            vo.process(ImageView::new(&noise, 376, 240).unwrap(), 0.0, bad, None)
                .unwrap_err(),
            Error::InvalidConfig
        );
    }

    #[test]
    fn gt_init_needs_ground_truth() {
        let mut vo = new_vo(Config::default());
        let img = testscene::render(&testscene::camera(), &Se3::identity());
        let e = vo.process(
            ImageView::new(&img, 376, 240).unwrap(),
            0.0,
            Decisions::HEURISTIC,
            None,
        );
        assert_eq!(e.unwrap_err(), Error::MissingGroundTruth);
    }

    #[test]
    fn keyframe_decisions_change_the_map() {
        let mut every = new_vo(Config::default());
        let re = run(
            &mut every,
            30,
            0.08,
            Decisions {
                keyframe: Some(true),
                grid_cell_px: Some(20),
            },
        );
        let mut never = new_vo(Config::default());
        let rn = run(
            &mut never,
            30,
            0.08,
            Decisions {
                keyframe: Some(false),
                grid_cell_px: None,
            },
        );
        assert!(re.keyframes > 20, "{}", re.keyframes);
        assert_eq!(rn.keyframes, 1);
        assert!(every.report().decided_by_caller);
        assert_eq!(every.report().grid_cell_px, 20);
        assert!(
            every.report().keyframes_in_map as usize <= Config::default().max_keyframes as usize
        );
        // never inserting keyframes starves the map of new landmarks
        assert!(
            never.stage() != Stage::Tracking
                || never.report().map_stats[0] < every.report().map_stats[0]
        );
    }

    #[test]
    fn map_stats_layout() {
        let mut vo = new_vo(Config::default());
        let _ = run(&mut vo, 12, 0.08, Decisions::HEURISTIC);
        let r = vo.report();
        assert_eq!(r.stage, Stage::Tracking);
        // quaternions of the three relative poses are unit
        for at in [2usize, 10, 17] {
            let q = &r.map_stats[at + 3..at + 7];
            let n: f32 = q.iter().map(|v| v * v).sum();
            assert!((n - 1.0).abs() < 1e-4, "{at} {q:?}");
        }
        assert!(r.map_stats[9] >= r.map_stats[1]);
        assert!(STATE_BYTES > 0 && vo.state_bytes() > STATE_BYTES);
        std::eprintln!(
            "state bytes: {STATE_BYTES} without images; storage for 752x480 {}, max {MAX_STORAGE_BYTES}",
            storage_bytes(752, 480)
        );
    }

    #[test]
    fn reset_restarts_initialisation() {
        let mut vo = new_vo(Config::default());
        let _ = run(&mut vo, 12, 0.08, Decisions::HEURISTIC);
        vo.reset();
        assert_eq!(vo.stage(), Stage::Initialising);
        let r = run(&mut vo, 12, 0.08, Decisions::HEURISTIC);
        assert!(!r.est.is_empty());
    }
}

/// Diagnostics, not a check: per-frame tracking state against ground truth on
/// the synthetic room (reprojection of the landmarks under the estimated and
/// the true pose, pose error split into rotation / translation axes, radius
/// of the landmarks around the principal point). Run with
/// `FRAMES=110 SPEED=0.08 VO_CFG=name=value,.. cargo test -p vo-core --lib
/// diagnose_long_run -- --ignored --nocapture`.
#[cfg(test)]
mod diagnose {
    use super::*;
    use crate::testscene;

    #[test]
    #[ignore]
    fn diagnose_long_run() {
        let cam = testscene::camera();
        let mut cfg = Config {
            grid_cell_px: 20,
            ..Config::default()
        };
        if let Ok(s) = std::env::var("VO_CFG") {
            for kv in s.split(',') {
                if let Some((k, v)) = kv.split_once('=') {
                    if let Ok(x) = v.parse() {
                        let _ = cfg.set(k, x);
                    }
                }
            }
        }
        let frames: usize = std::env::var("FRAMES")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(110);
        let speed: f64 = std::env::var("SPEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0.08);
        let mut vo: std::boxed::Box<Vo<std::vec::Vec<u8>>> = std::boxed::Box::new(
            Vo::new(cam, cfg, std::vec![0u8; storage_bytes(376, 240)]).unwrap(),
        );
        let mut gts: std::vec::Vec<Se3> = std::vec::Vec::new();
        let mut scale: Option<f64> = None;
        let mut world: Option<usize> = None;
        for k in 0..frames {
            let gt = testscene::pose(k, speed);
            let img = testscene::render(&cam, &gt);
            let view = ImageView::new(&img, 376, 240).unwrap();
            let rep = vo
                .process(view, k as f64 * 0.05, Decisions::HEURISTIC, Some(&gt))
                .unwrap()
                .clone();
            gts.push(gt);
            if vo.st.stage != Stage::Tracking {
                scale = None;
                world = None;
            } else if world.is_none() {
                // the map's world frame is the first keyframe of this
                // initialisation; later keyframes drop out of the window
                world = vo.st.keyframes.first().map(|k| k.frame as usize);
            }
            if vo.st.stage == Stage::Tracking {
                if let Some(f0) = world {
                    let g0 = gts[f0];
                    let rel = g0.inverse() * gt;
                    let sc = vo.st.pose.translation.norm() / rel.translation.norm().max(1e-9);
                    if scale.is_none() {
                        scale = Some(sc);
                    }
                    let s = scale.unwrap();
                    let t_cw = Se3::new(rel.rotation, rel.translation * s).inverse();
                    let (mut ei, mut ep) = (std::vec::Vec::new(), std::vec::Vec::new());
                    let (mut eig, mut epv) = (std::vec::Vec::new(), std::vec::Vec::new());
                    for f in vo.st.features.iter().filter(|f| f.kind == Kind::Landmark) {
                        let e = reprojection_error(&cam, &t_cw, &f.point, &f.px).unwrap_or(99.0);
                        let ev = reprojection_error(&cam, &vo.st.pose.inverse(), &f.point, &f.px)
                            .unwrap_or(99.0);
                        if f.seed.updates > 0 {
                            ep.push(e);
                            epv.push(ev);
                        } else {
                            ei.push(ev);
                            eig.push(e);
                        }
                    }
                    ei.sort_by(|a, b| a.total_cmp(b));
                    ep.sort_by(|a, b| a.total_cmp(b));
                    eig.sort_by(|a, b| a.total_cmp(b));
                    epv.sort_by(|a, b| a.total_cmp(b));
                    let m = |v: &std::vec::Vec<f64>| v.get(v.len() / 2).copied().unwrap_or(-1.0);
                    let perr =
                        (vo.st.pose.inverse() * Se3::new(rel.rotation, rel.translation * s)).log();
                    let ge = t_cw.inverse();
                    if k == 52 {
                        let q = vo.st.pose.rotation.quaternion_xyzw();
                        std::eprintln!(
                            "    est q {:?} norm {}",
                            q,
                            q.iter().map(|v| v * v).sum::<f64>()
                        );
                        let v = Vec3::new(0.3, -0.2, 1.0);
                        std::eprintln!(
                            "    act {:?} matrix {:?}",
                            vo.st.pose.rotation.act(&v).as_slice(),
                            (vo.st.pose.rotation.matrix() * v).as_slice()
                        );
                        for f in vo
                            .st
                            .features
                            .iter()
                            .filter(|f| f.kind == Kind::Landmark)
                            .take(8)
                        {
                            let a = cam.project(&t_cw.transform(&f.point));
                            let b = cam.project(&vo.st.pose.inverse().transform(&f.point));
                            std::eprintln!(
                                "    lm px {:?} gt-proj {:?} est-proj {:?} point {:?}",
                                f.px.as_slice(),
                                a.map(|v| (v.x, v.y)),
                                b.map(|v| (v.x, v.y)),
                                f.point.as_slice()
                            );
                        }
                    }
                    std::eprintln!(
                        "   est t {:?} r {:?}\n   gt  t {:?} r {:?}",
                        vo.st.pose.translation.as_slice(),
                        vo.st.pose.rotation.log().as_slice(),
                        ge.translation.as_slice(),
                        ge.rotation.log().as_slice()
                    );
                    std::eprintln!(
                        "   init-lm under gt {:.2}  promoted-lm under est {:.2}",
                        m(&eig),
                        m(&epv)
                    );
                    std::eprintln!("   gt: scale now {:.3} init-lm {} med {:.2} promoted-lm {} med {:.2} pose err t {:.4} r {:.4}",
                        sc / s, ei.len(), m(&ei), ep.len(), m(&ep),
                        Vec3::new(perr[0], perr[1], perr[2]).norm(), Vec3::new(perr[3], perr[4], perr[5]).norm());
                    let spread: std::vec::Vec<f64> = vo
                        .st
                        .features
                        .iter()
                        .filter(|f| f.kind == Kind::Landmark)
                        .map(|f| (f.px - Vec2::new(cam.cx, cam.cy)).norm())
                        .collect();
                    let mut sp = spread.clone();
                    sp.sort_by(|a, b| a.total_cmp(b));
                    std::eprintln!("   rot err xyz {:.4} {:.4} {:.4} trans {:.4} {:.4} {:.4} lm radius med {:.0}", perr[3], perr[4], perr[5], perr[0], perr[1], perr[2], sp.get(sp.len()/2).copied().unwrap_or(0.0));
                }
            }
            std::eprintln!(
                "k {k} stage {:?} tracked {} inl {} lost {} kf {} lm {} prom {} drop {}",
                rep.stage,
                rep.tracked,
                rep.inliers,
                rep.lost,
                rep.keyframe_inserted,
                rep.map_stats[0],
                rep.promoted,
                rep.seeds_dropped
            );
        }
    }
}
