//! The VO's configuration: one flat struct of plain values, so a grid search
//! can set any threshold by name.

use crate::decision::GRID_CELL_SIZES;
use crate::error::Error;
use crate::fast::Grid;

/// Which heuristic decides keyframes when the caller does not.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum KeyframeHeuristic {
    /// SVO's rule (tracked-count bounds, disparity, nearby keyframes).
    #[default]
    Svo,
    /// DSO's rule (weighted optical-flow magnitude, exposure, residual growth).
    Dso,
}

/// How the VO builds its first map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum InitMode {
    /// The two initialisation frames take their relative pose from the
    /// ground truth given with each frame (the paper's fair comparison).
    #[default]
    GroundTruth,
    /// Own two-view initialisation (homography / essential matrix + RANSAC).
    TwoView,
}

/// All settings of the VO (flat, `Copy`; see [`Config::default`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// Keyframe heuristic used without a caller decision.
    pub heuristic: KeyframeHeuristic,
    /// Initialisation mode.
    pub init: InitMode,
    /// Default feature-grid cell size (level-0 pixels, one of `GRID_CELL_SIZES`).
    pub grid_cell_px: u16,
    /// Finest grid cell any detection uses (level-0 pixels; 0: no limit,
    /// else one of `GRID_CELL_SIZES`): a finer decided or default cell is
    /// coarsened to it. Detection cost grows with the number of cells, so
    /// this caps what a learned grid head can spend on a budget-bound
    /// target without retraining it (docs/firmware.md).
    pub grid_cell_min_px: u16,
    /// FAST intensity threshold.
    pub fast_threshold: u8,
    /// Detection border (pixels).
    pub border_px: u16,
    /// Most features (landmarks and depth seeds) kept at once.
    pub max_features: u16,
    /// Coarsest pyramid level used by frame-to-frame KLT (0..=3).
    pub klt_top_level: u8,
    /// KLT iterations per level.
    pub klt_iterations: u8,
    /// KLT mean absolute residual (grey levels) above which a track is dropped.
    pub klt_max_residual: f32,
    /// Re-align tracks to their anchor patch when it lies within this many
    /// pixels of the frame-to-frame result (0: pure frame-to-frame KLT).
    pub klt_anchor_px: f32,
    /// Predict the next pose with constant velocity (else: the last pose).
    pub motion_prior: bool,
    /// Before KLT, align the frame to the previous one photometrically
    /// (sparse image alignment of patches around the landmarks, from the
    /// motion prior; [`crate::align`]) and predict the features from the
    /// aligned pose: the constant-velocity prior is tens of pixels off at
    /// 10 Hz on a car whenever the motion changes.
    pub sparse_align: bool,
    /// Coarsest pyramid level of the sparse alignment (0..=3).
    pub align_top_level: u8,
    /// Finest pyramid level of the sparse alignment (at most
    /// `align_top_level`).
    pub align_bottom_level: u8,
    /// Gauss-Newton iterations per level of the sparse alignment.
    pub align_iterations: u8,
    /// When too few landmarks are tracked, estimate the rotation alone
    /// (camera centre from the motion prior) from the landmarks and the depth
    /// seeds at their depth prior: under rotation-dominant motion the map's
    /// landmarks leave the view and new seeds cannot triangulate, yet their
    /// bearings still fix the rotation.
    pub rotation_fallback: bool,
    /// Huber threshold of the pose optimisation (pixels).
    pub huber_px: f64,
    /// Reprojection error above which a landmark is an outlier (pixels).
    pub outlier_px: f64,
    /// Gauss-Newton iterations of the pose optimisation.
    pub pose_iterations: u8,
    /// Tracking fails below this many landmark inliers.
    pub min_tracked: u16,
    /// Tracking fails when more landmarks than this are lost in one frame.
    pub max_lost: u16,
    /// Failed relocalisation tries before a reset.
    pub max_reloc_tries: u8,
    /// Inliers a relocalisation needs.
    pub reloc_min_inliers: u16,
    /// Keyframe budget of the local map (at most `MAX_KEYFRAMES`).
    pub max_keyframes: u16,
    /// Structure refinement iterations per landmark at each keyframe.
    pub structure_iterations: u8,
    /// Structure refinement only for landmarks whose keyframe rays span at
    /// least this angle (degrees).
    pub structure_min_parallax_deg: f64,
    /// Structure refinement also uses the view a landmark was created in as
    /// a seed (when its point still reprojects there within `outlier_px`):
    /// the keyframe window's last observations alone span only a few frames
    /// of baseline when keyframes come every frame or two.
    pub structure_anchor_view: bool,
    /// Windowed bundle adjustment at each keyframe: Levenberg-Marquardt
    /// iterations over the newest `local_ba_free` keyframe poses and the
    /// landmarks they observe, held by the older keyframes of a full window
    /// of `local_ba_keyframes` (0 = off; `local_ba.rs`).
    pub local_ba_iterations: u8,
    /// Keyframes in the bundle adjustment window (3 to
    /// `capacity::BA_MAX_POSES`, at most `max_keyframes`).
    pub local_ba_keyframes: u8,
    /// The newest keyframe poses of the window that are adjusted (1 to
    /// `capacity::BA_MAX_FREE`, leaving at least two held); the held ones
    /// fix the gauge and the map's scale.
    pub local_ba_free: u8,
    /// Ground-truth initialisation: a track is well conditioned when its
    /// rotation-compensated triangulation angle reaches this (degrees); the
    /// map is built as soon as `init_min_features` tracks are. Parallax, not
    /// pixel disparity: under forward motion the tracks near the focus of
    /// expansion barely move while the periphery is long triangulable.
    pub init_min_parallax_deg: f64,
    /// Ground-truth initialisation also starts once the median feature
    /// disparity reaches this (pixels), whatever the parallax: the
    /// static-camera fallback (a small value initialises on a still camera).
    pub init_min_disparity_px: f64,
    /// Own (two-view) initialisation: the model fit is tried once
    /// `init_min_features` tracks have moved this far (pixels). Only a gate
    /// against fitting views that barely differ: the fit then decides by
    /// parallax (median triangulation angle, GRIC model selection). Under
    /// forward motion the tracks that move far are the peripheral ones,
    /// which leave the view first, so a large gate (60 px) held
    /// initialisation back for 30-130 frames at 10 Hz.
    pub two_view_min_disparity_px: f64,
    /// Initialisation: features needed.
    pub init_min_features: u16,
    /// Initialisation: give up waiting for disparity after this many frames
    /// and restart from the current frame.
    pub init_max_frames: u16,
    /// Depth filter: observation noise (pixels).
    pub seed_px_noise: f64,
    /// Depth filter: converged when sigma < z_range / ratio.
    pub seed_convergence_ratio: f64,
    /// Depth filter: outliers after which a seed is dropped.
    pub seed_max_outliers: u16,
    /// Depth filter: also require sigma below this fraction of the mean
    /// inverse depth (far points need a relative accuracy too).
    pub seed_max_rel_sigma: f64,
    /// Depth filter: a seed whose track strays further than this from its
    /// epipolar line is dropped (pixels).
    pub seed_epipolar_px: f64,
    /// Depth filter: a seed KLT loses from its mean depth is tracked again
    /// from candidates along its epipolar segment (inverse depth within three
    /// deviations of its mean), the lowest KLT residual winning.
    pub seed_epipolar_search: bool,
    /// Own (two-view) initialisation: when zero flow loses most tracks in
    /// the first frame after detection, look for each lost one along the
    /// line it would move on under forward translation (away from the
    /// principal point), as the ground-truth initialisation does along the
    /// known epipolar line; the two-view fit then checks the geometry.
    pub init_forward_search: bool,
    /// Depth filter: while fewer than twice `min_tracked` landmarks are
    /// inliers, seeds are promoted at this many times the convergence
    /// bounds (`seed_convergence_ratio` divided, `seed_max_rel_sigma`
    /// multiplied; 1 = never relaxed).
    pub seed_starving_relax: f64,
    /// Own initialisation: the two-view fit tells its candidate poses apart
    /// on the points with at least this parallax (degrees; at or below the
    /// 0.05 degrees a point needs to count as triangulated: on every
    /// triangulated point). See `twoview::TwoViewConfig::ambiguity_parallax`.
    pub two_view_ambiguity_deg: f64,
    /// Direct seed triangulation ([`crate::vo`]'s `seed_triangulation`): a
    /// seed whose reference ray and current ray span at least this angle
    /// (degrees) is triangulated from the two views and made a landmark
    /// without waiting for its filter to converge (0: off, the filter
    /// alone). Under forward motion the filter converges too slowly for the
    /// landmark supply to keep up with the landmarks leaving the view.
    pub seed_triangulation_deg: f64,
    /// Direct seed triangulation: largest reprojection error (pixels) of the
    /// triangulated point in either view.
    pub seed_triangulation_px: f64,
    /// Frame is a failure when its intensity deviation is below this (blank).
    pub min_image_std: f32,
    /// SVO rule: no keyframe above this many tracked landmarks.
    pub svo_max_tracked: u16,
    /// SVO rule: no keyframe within this many frames of the last one.
    pub svo_min_frames: u16,
    /// SVO rule: keyframe below this many tracked landmarks.
    pub svo_min_tracked: u16,
    /// SVO rule: no keyframe below this median disparity to the last (pixels).
    pub svo_min_disparity_px: f64,
    /// SVO rule: a keyframe nearer than this fraction of the median depth...
    pub svo_min_dist_frac: f64,
    /// ...and with a viewing-direction change below this (degrees) vetoes.
    pub svo_min_angle_deg: f64,
    /// DSO rule: weight of the translation-only flow.
    pub dso_w_t: f64,
    /// DSO rule: weight of the full-motion flow.
    pub dso_w_rt: f64,
    /// DSO rule: weight of the exposure change `|ln a|`.
    pub dso_w_a: f64,
    /// DSO rule: keyframe when the weighted sum exceeds this.
    pub dso_threshold: f64,
    /// DSO rule: keyframe when the tracking residual grows by this factor.
    pub dso_residual_factor: f64,
    /// DSO rule: no keyframe within this many frames of the last one.
    pub dso_min_frames: u16,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            heuristic: KeyframeHeuristic::Svo,
            init: InitMode::GroundTruth,
            grid_cell_px: 30,
            grid_cell_min_px: 0,
            fast_threshold: 15,
            border_px: 8,
            max_features: 400,
            klt_top_level: 3,
            klt_iterations: 12,
            klt_max_residual: 18.0,
            klt_anchor_px: 2.0,
            motion_prior: true,
            sparse_align: false,
            align_top_level: 3,
            align_bottom_level: 1,
            align_iterations: 15,
            rotation_fallback: true,
            huber_px: 1.5,
            outlier_px: 5.0,
            pose_iterations: 10,
            min_tracked: 25,
            max_lost: 80,
            max_reloc_tries: 5,
            reloc_min_inliers: 30,
            max_keyframes: 10,
            structure_iterations: 5,
            structure_min_parallax_deg: 3.0,
            structure_anchor_view: false,
            local_ba_iterations: 5,
            local_ba_keyframes: 4,
            local_ba_free: 1,
            init_min_parallax_deg: 1.5,
            init_min_disparity_px: 25.0,
            two_view_min_disparity_px: 20.0,
            init_min_features: 60,
            init_max_frames: 60,
            seed_px_noise: 1.0,
            seed_convergence_ratio: 60.0,
            seed_max_outliers: 3,
            seed_max_rel_sigma: 0.1,
            seed_epipolar_px: 3.0,
            seed_epipolar_search: false,
            init_forward_search: true,
            seed_starving_relax: 2.0,
            two_view_ambiguity_deg: 0.5,
            seed_triangulation_deg: 0.0,
            seed_triangulation_px: 2.0,
            min_image_std: 3.0,
            svo_max_tracked: 180,
            svo_min_frames: 1,
            svo_min_tracked: 90,
            svo_min_disparity_px: 40.0,
            svo_min_dist_frac: 0.12,
            svo_min_angle_deg: 5.0,
            dso_w_t: 44.8,
            dso_w_rt: 22.4,
            dso_w_a: 2.0,
            dso_threshold: 1.0,
            dso_residual_factor: 2.0,
            dso_min_frames: 1,
        }
    }
}

/// What a configuration field accepts (the reason carried by
/// [`ConfigError::OutOfRange`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Allowed {
    /// A whole number in `min..=max`.
    Integer {
        /// Smallest value accepted.
        min: u32,
        /// Largest value accepted.
        max: u32,
    },
    /// One of [`GRID_CELL_SIZES`].
    GridCellSize,
    /// 0 or one of [`GRID_CELL_SIZES`].
    GridCellSizeOrZero,
    /// A finite number.
    Finite,
    /// A finite number above zero.
    Positive,
    /// A finite number of at least 1.
    AtLeastOne,
}

impl core::fmt::Display for Allowed {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Allowed::Integer { min, max } => write!(f, "a whole number in {min}..={max}"),
            Allowed::GridCellSize | Allowed::GridCellSizeOrZero => {
                if matches!(self, Allowed::GridCellSizeOrZero) {
                    f.write_str("0 or ")?;
                }
                f.write_str("one of the grid cell sizes")?;
                for (i, s) in GRID_CELL_SIZES.iter().enumerate() {
                    f.write_str(if i == 0 { " " } else { ", " })?;
                    write!(f, "{s}")?;
                }
                Ok(())
            }
            Allowed::Finite => f.write_str("a finite number"),
            Allowed::Positive => f.write_str("a finite number above 0"),
            Allowed::AtLeastOne => f.write_str("a finite number of at least 1"),
        }
    }
}

/// Why [`Config::set`] or [`Config::validate`] refused a configuration:
/// which field, the value, and what the field accepts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConfigError {
    /// [`Config::set`] was given a name that is not in [`Config::FIELDS`]
    /// (the caller holds the name).
    UnknownName,
    /// A field holds (or was given) a value it does not accept.
    OutOfRange {
        /// The field's name (as in [`Config::FIELDS`]).
        field: &'static str,
        /// The value given (or held, from [`Config::validate`]).
        value: f64,
        /// What the field accepts.
        allowed: Allowed,
    },
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ConfigError::UnknownName => f.write_str("unknown configuration name"),
            ConfigError::OutOfRange {
                field,
                value,
                allowed,
            } => {
                // exponent form where plain digits would run long
                let a = libm::fabs(*value);
                if a >= 1e16 || (a != 0.0 && a < 1e-6) {
                    write!(f, "{field} = {value:e}: must be {allowed}")
                } else {
                    write!(f, "{field} = {value}: must be {allowed}")
                }
            }
        }
    }
}

impl core::error::Error for ConfigError {}

impl From<ConfigError> for Error {
    fn from(_: ConfigError) -> Self {
        Error::InvalidConfig
    }
}

/// `value` as an integer field of type `T` (whole, within `T`'s range).
fn int<T: TryFrom<i64> + Into<u32> + Bounded>(
    field: &'static str,
    v: f64,
) -> Result<T, ConfigError> {
    let err = ConfigError::OutOfRange {
        field,
        value: v,
        allowed: Allowed::Integer {
            min: 0,
            max: T::MAX.into(),
        },
    };
    if !(v.is_finite() && v == libm::trunc(v)) {
        return Err(err);
    }
    T::try_from(v as i64).map_err(|_| err)
}

/// The largest value of an unsigned field type.
trait Bounded: Sized {
    const MAX: Self;
}
impl Bounded for u8 {
    const MAX: Self = u8::MAX;
}
impl Bounded for u16 {
    const MAX: Self = u16::MAX;
}

/// `Ok` when `ok`, else `field`'s value `value` is out of `allowed`.
fn check(ok: bool, field: &'static str, value: f64, allowed: Allowed) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            field,
            value,
            allowed,
        })
    }
}

/// The image size the defaults are sized for (the training resolution;
/// EuRoC's 752x480 and KITTI's 1226x370 hold more pixels).
pub const REFERENCE_IMAGE: (u32, u32) = (640, 480);

impl Config {
    /// The defaults sized for a `width x height` image: the same as
    /// [`Config::default`] for images of at least [`REFERENCE_IMAGE`]'s area;
    /// on smaller images the feature grid, the counts and the disparity
    /// thresholds shrink with it.
    ///
    /// Why: the defaults ask for counts of features (60 to initialise, 90
    /// tracked before the SVO rule inserts a keyframe, ...) that a
    /// 30-pixel grid supplies at 640x480 (352 cells) but not at 320x240 (88
    /// cells): there the VO never initialises, and every frame re-detects
    /// and re-tracks initialisation features. The grid takes the allowed
    /// cell size nearest the linearly scaled one, the counts scale with the
    /// number of cells that grid has against the reference's, and pixel
    /// disparities scale linearly. Other settings (patch sizes, pixel
    /// errors, angles) do not depend on the resolution and stay.
    pub fn for_image(width: u32, height: u32) -> Self {
        let d = Self::default();
        let (rw, rh) = REFERENCE_IMAGE;
        let area = f64::from(width) * f64::from(height);
        let reference = f64::from(rw) * f64::from(rh);
        if !(area > 0.0) || area >= reference {
            return d;
        }
        let s = libm::sqrt(area / reference);
        let target = f64::from(d.grid_cell_px) * s;
        let mut grid = GRID_CELL_SIZES[0];
        for g in GRID_CELL_SIZES {
            if libm::fabs(f64::from(g) - target) < libm::fabs(f64::from(grid) - target) {
                grid = g;
            }
        }
        // the cells the detection grid has (`Grid`: partial cells count)
        let cells = |w: u32, h: u32, g: u16| {
            Grid::new(w as usize, h as usize, g.into()).map_or(1.0, |g| (g.cols * g.rows) as f64)
        };
        let c = (cells(width, height, grid) / cells(rw, rh, d.grid_cell_px)).min(1.0);
        let count = |v: u16, min: u16| (libm::round(f64::from(v) * c) as u16).max(min);
        Self {
            grid_cell_px: grid,
            max_features: count(d.max_features, 8),
            min_tracked: count(d.min_tracked, 8),
            max_lost: count(d.max_lost, 8),
            reloc_min_inliers: count(d.reloc_min_inliers, 8),
            init_min_features: count(d.init_min_features, 8),
            svo_min_tracked: count(d.svo_min_tracked, 8),
            svo_max_tracked: count(d.svo_max_tracked, 8),
            init_min_disparity_px: d.init_min_disparity_px * s,
            two_view_min_disparity_px: d.two_view_min_disparity_px * s,
            svo_min_disparity_px: d.svo_min_disparity_px * s,
            ..d
        }
    }

    /// The cell a detection asked for `requested` pixels uses: no finer
    /// than [`Config::grid_cell_min_px`].
    pub fn detection_cell(&self, requested: u16) -> u16 {
        requested.max(self.grid_cell_min_px)
    }

    /// The cell a detection uses when no decision chose one: the configured
    /// [`Config::grid_cell_px`], no finer than [`Config::grid_cell_min_px`].
    pub fn default_detection_cell(&self) -> u16 {
        self.detection_cell(self.grid_cell_px)
    }

    /// Set a numeric field by its name (for grid searches and command lines);
    /// booleans take 0 / 1, enums are set directly. Errors on an unknown name
    /// or an out-of-range value (naming the field, the value given and what
    /// it accepts), then re-validates; a refused value leaves the
    /// configuration as it was.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ConfigError> {
        let mut next = *self;
        next.assign(name, value)?;
        // the value given, not the one stored (an f32 field holds 1e300 as inf)
        next.validate().map_err(|e| match e {
            ConfigError::OutOfRange { field, allowed, .. } if field == name => {
                ConfigError::OutOfRange {
                    field,
                    value,
                    allowed,
                }
            }
            e => e,
        })?;
        *self = next;
        Ok(())
    }

    /// Store `value` in the field `name` (whole numbers within the field's
    /// type for integer fields), unvalidated.
    fn assign(&mut self, name: &str, value: f64) -> Result<(), ConfigError> {
        match name {
            "grid_cell_px" => self.grid_cell_px = int::<u16>("grid_cell_px", value)?,
            "grid_cell_min_px" => self.grid_cell_min_px = int::<u16>("grid_cell_min_px", value)?,
            "fast_threshold" => self.fast_threshold = int::<u8>("fast_threshold", value)?,
            "border_px" => self.border_px = int::<u16>("border_px", value)?,
            "max_features" => self.max_features = int::<u16>("max_features", value)?,
            "klt_top_level" => self.klt_top_level = int::<u8>("klt_top_level", value)?,
            "klt_iterations" => self.klt_iterations = int::<u8>("klt_iterations", value)?,
            "klt_max_residual" => self.klt_max_residual = value as f32,
            "klt_anchor_px" => self.klt_anchor_px = value as f32,
            "motion_prior" => self.motion_prior = value != 0.0,
            "sparse_align" => self.sparse_align = value != 0.0,
            "align_top_level" => self.align_top_level = int::<u8>("align_top_level", value)?,
            "align_bottom_level" => {
                self.align_bottom_level = int::<u8>("align_bottom_level", value)?
            }
            "align_iterations" => self.align_iterations = int::<u8>("align_iterations", value)?,
            "rotation_fallback" => self.rotation_fallback = value != 0.0,
            "huber_px" => self.huber_px = value,
            "outlier_px" => self.outlier_px = value,
            "pose_iterations" => self.pose_iterations = int::<u8>("pose_iterations", value)?,
            "min_tracked" => self.min_tracked = int::<u16>("min_tracked", value)?,
            "max_lost" => self.max_lost = int::<u16>("max_lost", value)?,
            "max_reloc_tries" => self.max_reloc_tries = int::<u8>("max_reloc_tries", value)?,
            "reloc_min_inliers" => self.reloc_min_inliers = int::<u16>("reloc_min_inliers", value)?,
            "max_keyframes" => self.max_keyframes = int::<u16>("max_keyframes", value)?,
            "structure_iterations" => {
                self.structure_iterations = int::<u8>("structure_iterations", value)?
            }
            "structure_min_parallax_deg" => self.structure_min_parallax_deg = value,
            "structure_anchor_view" => self.structure_anchor_view = value != 0.0,
            "local_ba_iterations" => {
                self.local_ba_iterations = int::<u8>("local_ba_iterations", value)?
            }
            "local_ba_keyframes" => {
                self.local_ba_keyframes = int::<u8>("local_ba_keyframes", value)?
            }
            "local_ba_free" => self.local_ba_free = int::<u8>("local_ba_free", value)?,
            "init_min_parallax_deg" => self.init_min_parallax_deg = value,
            "init_min_disparity_px" => self.init_min_disparity_px = value,
            "two_view_min_disparity_px" => self.two_view_min_disparity_px = value,
            "init_min_features" => self.init_min_features = int::<u16>("init_min_features", value)?,
            "init_max_frames" => self.init_max_frames = int::<u16>("init_max_frames", value)?,
            "seed_px_noise" => self.seed_px_noise = value,
            "seed_convergence_ratio" => self.seed_convergence_ratio = value,
            "seed_max_outliers" => self.seed_max_outliers = int::<u16>("seed_max_outliers", value)?,
            "seed_max_rel_sigma" => self.seed_max_rel_sigma = value,
            "seed_epipolar_px" => self.seed_epipolar_px = value,
            "seed_epipolar_search" => self.seed_epipolar_search = value != 0.0,
            "init_forward_search" => self.init_forward_search = value != 0.0,
            "seed_starving_relax" => self.seed_starving_relax = value,
            "two_view_ambiguity_deg" => self.two_view_ambiguity_deg = value,
            "seed_triangulation_deg" => self.seed_triangulation_deg = value,
            "seed_triangulation_px" => self.seed_triangulation_px = value,
            "min_image_std" => self.min_image_std = value as f32,
            "svo_max_tracked" => self.svo_max_tracked = int::<u16>("svo_max_tracked", value)?,
            "svo_min_frames" => self.svo_min_frames = int::<u16>("svo_min_frames", value)?,
            "svo_min_tracked" => self.svo_min_tracked = int::<u16>("svo_min_tracked", value)?,
            "svo_min_disparity_px" => self.svo_min_disparity_px = value,
            "svo_min_dist_frac" => self.svo_min_dist_frac = value,
            "svo_min_angle_deg" => self.svo_min_angle_deg = value,
            "dso_w_t" => self.dso_w_t = value,
            "dso_w_rt" => self.dso_w_rt = value,
            "dso_w_a" => self.dso_w_a = value,
            "dso_threshold" => self.dso_threshold = value,
            "dso_residual_factor" => self.dso_residual_factor = value,
            "dso_min_frames" => self.dso_min_frames = int::<u16>("dso_min_frames", value)?,
            _ => return Err(ConfigError::UnknownName),
        }
        Ok(())
    }

    /// Names of the numeric fields [`Config::set`] accepts.
    pub const FIELDS: &'static [&'static str] = &[
        "grid_cell_px",
        "grid_cell_min_px",
        "fast_threshold",
        "border_px",
        "max_features",
        "klt_top_level",
        "klt_iterations",
        "klt_max_residual",
        "motion_prior",
        "sparse_align",
        "align_top_level",
        "align_bottom_level",
        "align_iterations",
        "rotation_fallback",
        "huber_px",
        "outlier_px",
        "pose_iterations",
        "min_tracked",
        "max_lost",
        "max_reloc_tries",
        "reloc_min_inliers",
        "max_keyframes",
        "structure_iterations",
        "structure_anchor_view",
        "local_ba_iterations",
        "local_ba_keyframes",
        "local_ba_free",
        "init_min_parallax_deg",
        "init_min_disparity_px",
        "two_view_min_disparity_px",
        "init_min_features",
        "init_max_frames",
        "seed_px_noise",
        "seed_convergence_ratio",
        "seed_max_outliers",
        "seed_epipolar_search",
        "init_forward_search",
        "seed_starving_relax",
        "two_view_ambiguity_deg",
        "seed_triangulation_deg",
        "seed_triangulation_px",
        "min_image_std",
        "svo_max_tracked",
        "svo_min_frames",
        "svo_min_tracked",
        "svo_min_disparity_px",
        "svo_min_dist_frac",
        "svo_min_angle_deg",
        "dso_w_t",
        "dso_w_rt",
        "dso_w_a",
        "dso_threshold",
        "dso_residual_factor",
        "dso_min_frames",
    ];
    /// Check that every value is usable; the error names the first field
    /// that is not, its value and what it accepts.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use crate::capacity::{MAX_FEATURES, MAX_KEYFRAMES};
        check(
            GRID_CELL_SIZES.contains(&self.grid_cell_px),
            "grid_cell_px",
            self.grid_cell_px.into(),
            Allowed::GridCellSize,
        )?;
        check(
            self.grid_cell_min_px == 0 || GRID_CELL_SIZES.contains(&self.grid_cell_min_px),
            "grid_cell_min_px",
            self.grid_cell_min_px.into(),
            Allowed::GridCellSizeOrZero,
        )?;
        let int = |ok: bool, field, value: u16, min: u32, max: u32| {
            check(ok, field, value.into(), Allowed::Integer { min, max })
        };
        int(
            self.klt_top_level <= 3,
            "klt_top_level",
            self.klt_top_level.into(),
            0,
            3,
        )?;
        int(
            self.align_top_level <= 3,
            "align_top_level",
            self.align_top_level.into(),
            0,
            3,
        )?;
        int(
            self.align_bottom_level <= self.align_top_level,
            "align_bottom_level",
            self.align_bottom_level.into(),
            0,
            self.align_top_level.into(),
        )?;
        int(
            self.align_iterations > 0,
            "align_iterations",
            self.align_iterations.into(),
            1,
            u8::MAX.into(),
        )?;
        int(
            self.klt_iterations > 0,
            "klt_iterations",
            self.klt_iterations.into(),
            1,
            u8::MAX.into(),
        )?;
        int(
            self.max_features >= 8 && self.max_features as usize <= MAX_FEATURES,
            "max_features",
            self.max_features,
            8,
            MAX_FEATURES as u32,
        )?;
        // a window longer than the keyframe budget would never be full
        int(
            self.local_ba_keyframes >= 3
                && self.local_ba_keyframes as usize <= crate::capacity::BA_MAX_POSES
                && self.local_ba_keyframes as u16 <= self.max_keyframes,
            "local_ba_keyframes",
            self.local_ba_keyframes.into(),
            3,
            (crate::capacity::BA_MAX_POSES as u32).min(self.max_keyframes.into()),
        )?;
        int(
            self.local_ba_free >= 1
                && (self.local_ba_free as usize) <= crate::capacity::BA_MAX_FREE
                && self.local_ba_free + 2 <= self.local_ba_keyframes,
            "local_ba_free",
            self.local_ba_free.into(),
            1,
            (crate::capacity::BA_MAX_FREE as u32)
                .min((self.local_ba_keyframes as u32).saturating_sub(2)),
        )?;
        int(
            self.max_keyframes >= 2 && self.max_keyframes as usize <= MAX_KEYFRAMES,
            "max_keyframes",
            self.max_keyframes,
            2,
            MAX_KEYFRAMES as u32,
        )?;
        for (field, v) in [
            ("huber_px", self.huber_px),
            ("outlier_px", self.outlier_px),
            ("seed_px_noise", self.seed_px_noise),
            ("seed_convergence_ratio", self.seed_convergence_ratio),
            ("seed_triangulation_px", self.seed_triangulation_px),
        ] {
            check(v > 0.0 && v.is_finite(), field, v, Allowed::Positive)?;
        }
        check(
            self.seed_starving_relax >= 1.0 && self.seed_starving_relax.is_finite(),
            "seed_starving_relax",
            self.seed_starving_relax,
            Allowed::AtLeastOne,
        )?;
        int(
            self.init_min_features >= 8,
            "init_min_features",
            self.init_min_features,
            8,
            u16::MAX.into(),
        )?;
        for (field, v) in [
            ("init_min_parallax_deg", self.init_min_parallax_deg),
            ("init_min_disparity_px", self.init_min_disparity_px),
            ("two_view_min_disparity_px", self.two_view_min_disparity_px),
            ("two_view_ambiguity_deg", self.two_view_ambiguity_deg),
            (
                "structure_min_parallax_deg",
                self.structure_min_parallax_deg,
            ),
            ("seed_max_rel_sigma", self.seed_max_rel_sigma),
            ("seed_epipolar_px", self.seed_epipolar_px),
            ("seed_triangulation_deg", self.seed_triangulation_deg),
            ("svo_min_disparity_px", self.svo_min_disparity_px),
            ("svo_min_dist_frac", self.svo_min_dist_frac),
            ("svo_min_angle_deg", self.svo_min_angle_deg),
            ("dso_w_t", self.dso_w_t),
            ("dso_w_rt", self.dso_w_rt),
            ("dso_w_a", self.dso_w_a),
            ("dso_threshold", self.dso_threshold),
            ("dso_residual_factor", self.dso_residual_factor),
            ("klt_max_residual", self.klt_max_residual.into()),
            ("klt_anchor_px", self.klt_anchor_px.into()),
            ("min_image_std", self.min_image_std.into()),
        ] {
            check(v.is_finite(), field, v, Allowed::Finite)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
