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

#[cfg(test)]
mod diagnose;
mod feature;
#[cfg(test)]
mod in_place_tests;
mod init;
mod keyframes;
mod reloc;
mod report;
mod seed_triangulation;
mod state;
#[cfg(test)]
mod tests;
mod track;
mod window_ba;

use crate::camera::Camera;
use crate::config::Config;
use crate::decision::{Decisions, GRID_CELL_SIZES};
use crate::error::Error;
use crate::geometry::{Se3, Vec2, Vec3};
use crate::image::ImageView;
use crate::pyramid::{
    build_pyramid, build_upper_levels, levels, pyramid_bytes, MAX_HEIGHT, MAX_WIDTH, MIN_SIDE,
};
use crate::report::{FrameReport, Stage, DEFAULT_KEYPOINTS};
use crate::rng::Rng;
use heapless::Vec as HVec;

pub use crate::capacity::{MAX_FEATURES, MAX_KEYFRAMES, MAX_OBS, RELOC_FEATURES, RELOC_KEYFRAMES};
use reloc::RelocKeyframe;
use state::{State, RANSAC_SEED};

/// Bytes of image storage the VO needs for a `width x height` camera (two
/// pyramids: current and previous frame).
pub const fn storage_bytes(width: usize, height: usize) -> usize {
    2 * pyramid_bytes(width, height)
}

/// Image storage for the largest supported image (1280x512): 1,740,800 bytes.
pub const MAX_STORAGE_BYTES: usize = storage_bytes(MAX_WIDTH, MAX_HEIGHT);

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

impl<S: AsRef<[u8]> + AsMut<[u8]>, const K: usize> Vo<S, K> {
    /// A VO for `camera` with `config`, using `storage` for its pyramids.
    pub fn new(camera: Camera, config: Config, storage: S) -> Result<Self, Error> {
        Self::check(&camera, &config, &storage)?;
        Ok(Self::fresh(camera, config, storage))
    }

    /// [`Vo::new`] written straight into `slot` (e.g. a `static` on a
    /// firmware), returning the VO there: the inputs are checked first, so
    /// the state is built in its place and never passes through the
    /// caller's stack as a returned value (about 290 KB at the default
    /// capacities, more than a microcontroller's stack).
    pub fn init_in(
        slot: &mut core::mem::MaybeUninit<Self>,
        camera: Camera,
        config: Config,
        storage: S,
    ) -> Result<&mut Self, Error> {
        Self::check(&camera, &config, &storage)?;
        Ok(slot.write(Self::fresh(camera, config, storage)))
    }

    fn check(camera: &Camera, config: &Config, storage: &S) -> Result<(), Error> {
        camera.validate()?;
        config.validate()?;
        let (w, h) = (camera.width as usize, camera.height as usize);
        if w > MAX_WIDTH || h > MAX_HEIGHT || w < MIN_SIDE || h < MIN_SIDE {
            return Err(Error::ImageSizeMismatch);
        }
        if storage.as_ref().len() < storage_bytes(w, h) {
            return Err(Error::StorageTooSmall);
        }
        Ok(())
    }

    /// The initial state of checked inputs (inlined into its callers, so
    /// [`Vo::init_in`] writes it in place).
    #[inline(always)]
    fn fresh(camera: Camera, config: Config, storage: S) -> Self {
        let px_angle = 2.0 * libm::atan(config.seed_px_noise / (2.0 * camera.fx));
        Self {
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
                reloc: [RelocKeyframe::empty(); RELOC_KEYFRAMES],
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
                failure: None,
                scene_depth: 1.0,
                pts: [Vec3::zeros(); MAX_FEATURES],
                pxs: [Vec2::zeros(); MAX_FEATURES],
                vals: [0.0; MAX_FEATURES],
                bear_a: [Vec3::zeros(); MAX_FEATURES],
                bear_b: [Vec3::zeros(); MAX_FEATURES],
                rng: Rng::new(RANSAC_SEED),
            },
        }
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
        self.track_with(Some(image), timestamp, ground_truth, grid_px)?;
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
        let grid_px = self.st.cfg.default_detection_cell();
        self.track_with(Some(image), timestamp, ground_truth, grid_px)?;
        Ok(&self.st.report)
    }

    /// Where the next frame's pixels go (`width x height` bytes, row-major):
    /// level 0 of the pyramid storage the next [`Vo::track_in_place`] uses,
    /// so a camera driver can write (DMA) a frame straight into the VO and
    /// no separate frame buffer is needed. Its contents on return are stale;
    /// writing it leaves the current frame (the other pyramid) untouched.
    pub fn next_frame_mut(&mut self) -> Result<&mut [u8], Error> {
        let (w, h) = (self.st.cam.width as usize, self.st.cam.height as usize);
        let start = (1 - self.slot) * pyramid_bytes(w, h);
        self.storage
            .as_mut()
            .get_mut(start..start + w * h)
            .ok_or(Error::StorageTooSmall)
    }

    /// [`Vo::track`] of the frame written into [`Vo::next_frame_mut`]: the
    /// same results, bit for bit, as `track` of an image of those pixels.
    pub fn track_in_place(
        &mut self,
        timestamp: f64,
        ground_truth: Option<&Se3>,
    ) -> Result<&FrameReport<K>, Error> {
        let grid_px = self.st.cfg.default_detection_cell();
        self.track_with(None, timestamp, ground_truth, grid_px)?;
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
            Ok(self.st.cfg.detection_cell(grid_px))
        } else {
            Err(Error::InvalidConfig)
        }
    }

    /// Track a frame: `image`, or (`None`) the pixels already written into
    /// [`Vo::next_frame_mut`].
    fn track_with(
        &mut self,
        image: Option<ImageView>,
        timestamp: f64,
        ground_truth: Option<&Se3>,
        grid_px: u16,
    ) -> Result<(), Error> {
        let (w, h) = (self.st.cam.width as usize, self.st.cam.height as usize);
        if image.is_some_and(|im| im.width() != w || im.height() != h) {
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
        let cur_pyramid = if cur_slot == 0 { &mut *s0 } else { &mut *s1 };
        match image {
            Some(image) => build_pyramid(&image, cur_pyramid)?,
            None => build_upper_levels(cur_pyramid, w, h)?,
        }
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
