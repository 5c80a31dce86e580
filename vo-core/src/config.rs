//! The VO's configuration: one flat struct of plain values, so a grid search
//! can set any threshold by name.

use crate::decision::GRID_CELL_SIZES;
use crate::error::Error;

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
    /// `init_min_features` tracks have moved this far (pixels); larger than
    /// with ground truth because the relative pose itself comes from these
    /// tracks. The fit then checks the parallax itself.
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
            fast_threshold: 15,
            border_px: 8,
            max_features: 400,
            klt_top_level: 3,
            klt_iterations: 12,
            klt_max_residual: 18.0,
            klt_anchor_px: 2.0,
            motion_prior: true,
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
            init_min_parallax_deg: 1.5,
            init_min_disparity_px: 25.0,
            two_view_min_disparity_px: 60.0,
            init_min_features: 60,
            init_max_frames: 60,
            seed_px_noise: 1.0,
            seed_convergence_ratio: 60.0,
            seed_max_outliers: 3,
            seed_max_rel_sigma: 0.1,
            seed_epipolar_px: 3.0,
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

impl Config {
    /// Set a numeric field by its name (for grid searches and command lines);
    /// booleans take 0 / 1, enums are set directly. Errors on an unknown name
    /// or an out-of-range value, then re-validates.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), Error> {
        fn int<T: TryFrom<i64>>(v: f64) -> Result<T, Error> {
            if !(v.is_finite() && v == libm::trunc(v)) {
                return Err(Error::InvalidConfig);
            }
            T::try_from(v as i64).map_err(|_| Error::InvalidConfig)
        }
        match name {
            "grid_cell_px" => self.grid_cell_px = int::<u16>(value)?,
            "fast_threshold" => self.fast_threshold = int::<u8>(value)?,
            "border_px" => self.border_px = int::<u16>(value)?,
            "max_features" => self.max_features = int::<u16>(value)?,
            "klt_top_level" => self.klt_top_level = int::<u8>(value)?,
            "klt_iterations" => self.klt_iterations = int::<u8>(value)?,
            "klt_max_residual" => self.klt_max_residual = value as f32,
            "klt_anchor_px" => self.klt_anchor_px = value as f32,
            "motion_prior" => self.motion_prior = value != 0.0,
            "rotation_fallback" => self.rotation_fallback = value != 0.0,
            "huber_px" => self.huber_px = value,
            "outlier_px" => self.outlier_px = value,
            "pose_iterations" => self.pose_iterations = int::<u8>(value)?,
            "min_tracked" => self.min_tracked = int::<u16>(value)?,
            "max_lost" => self.max_lost = int::<u16>(value)?,
            "max_reloc_tries" => self.max_reloc_tries = int::<u8>(value)?,
            "reloc_min_inliers" => self.reloc_min_inliers = int::<u16>(value)?,
            "max_keyframes" => self.max_keyframes = int::<u16>(value)?,
            "structure_iterations" => self.structure_iterations = int::<u8>(value)?,
            "structure_min_parallax_deg" => self.structure_min_parallax_deg = value,
            "init_min_parallax_deg" => self.init_min_parallax_deg = value,
            "init_min_disparity_px" => self.init_min_disparity_px = value,
            "two_view_min_disparity_px" => self.two_view_min_disparity_px = value,
            "init_min_features" => self.init_min_features = int::<u16>(value)?,
            "init_max_frames" => self.init_max_frames = int::<u16>(value)?,
            "seed_px_noise" => self.seed_px_noise = value,
            "seed_convergence_ratio" => self.seed_convergence_ratio = value,
            "seed_max_outliers" => self.seed_max_outliers = int::<u16>(value)?,
            "seed_max_rel_sigma" => self.seed_max_rel_sigma = value,
            "seed_epipolar_px" => self.seed_epipolar_px = value,
            "min_image_std" => self.min_image_std = value as f32,
            "svo_max_tracked" => self.svo_max_tracked = int::<u16>(value)?,
            "svo_min_frames" => self.svo_min_frames = int::<u16>(value)?,
            "svo_min_tracked" => self.svo_min_tracked = int::<u16>(value)?,
            "svo_min_disparity_px" => self.svo_min_disparity_px = value,
            "svo_min_dist_frac" => self.svo_min_dist_frac = value,
            "svo_min_angle_deg" => self.svo_min_angle_deg = value,
            "dso_w_t" => self.dso_w_t = value,
            "dso_w_rt" => self.dso_w_rt = value,
            "dso_w_a" => self.dso_w_a = value,
            "dso_threshold" => self.dso_threshold = value,
            "dso_residual_factor" => self.dso_residual_factor = value,
            "dso_min_frames" => self.dso_min_frames = int::<u16>(value)?,
            _ => return Err(Error::InvalidConfig),
        }
        self.validate()
    }

    /// Names of the numeric fields [`Config::set`] accepts.
    pub const FIELDS: &'static [&'static str] = &[
        "grid_cell_px",
        "fast_threshold",
        "border_px",
        "max_features",
        "klt_top_level",
        "klt_iterations",
        "klt_max_residual",
        "motion_prior",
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
        "init_min_parallax_deg",
        "init_min_disparity_px",
        "two_view_min_disparity_px",
        "init_min_features",
        "init_max_frames",
        "seed_px_noise",
        "seed_convergence_ratio",
        "seed_max_outliers",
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
    /// Check that every value is usable.
    pub fn validate(&self) -> Result<(), Error> {
        let ok = GRID_CELL_SIZES.contains(&self.grid_cell_px)
            && self.klt_top_level <= 3
            && self.klt_iterations > 0
            && self.max_features >= 8
            && self.max_features as usize <= crate::capacity::MAX_FEATURES
            && self.max_keyframes >= 2
            && self.max_keyframes as usize <= crate::capacity::MAX_KEYFRAMES
            && self.huber_px > 0.0
            && self.outlier_px > 0.0
            && self.seed_px_noise > 0.0
            && self.seed_convergence_ratio > 0.0
            && self.init_min_features >= 8
            && [
                self.huber_px,
                self.outlier_px,
                self.init_min_parallax_deg,
                self.init_min_disparity_px,
                self.two_view_min_disparity_px,
                self.structure_min_parallax_deg,
                self.seed_px_noise,
                self.seed_convergence_ratio,
                self.seed_max_rel_sigma,
                self.seed_epipolar_px,
                self.svo_min_disparity_px,
                self.svo_min_dist_frac,
                self.svo_min_angle_deg,
                self.dso_w_t,
                self.dso_w_rt,
                self.dso_w_a,
                self.dso_threshold,
                self.dso_residual_factor,
            ]
            .iter()
            .all(|v| v.is_finite())
            && self.klt_max_residual.is_finite()
            && self.klt_anchor_px.is_finite()
            && self.min_image_std.is_finite();
        if ok {
            Ok(())
        } else {
            Err(Error::InvalidConfig)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_by_name_validates() {
        let mut c = Config::default();
        c.set("min_tracked", 55.0).unwrap();
        assert_eq!(c.min_tracked, 55);
        c.set("huber_px", 2.5).unwrap();
        assert_eq!(c.huber_px, 2.5);
        assert!(c.set("min_tracked", -1.0).is_err());
        assert!(c.set("min_tracked", 1.5).is_err());
        assert!(c.set("grid_cell_px", 21.0).is_err());
        assert!(c.set("no_such_field", 1.0).is_err());
        for f in Config::FIELDS {
            let mut d = Config::default();
            assert!(
                d.set(f, 0.0).is_ok() || d.set(f, 30.0).is_ok() || d.set(f, 3.0).is_ok(),
                "{f}"
            );
        }
    }
}
