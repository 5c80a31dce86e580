//! Two-view initialisation from bearing correspondences alone (no ground
//! truth): robust essential and homography estimation, ORB-SLAM-style model
//! selection, decomposition with cheirality selection, and triangulation.
//!
//! Output convention: the relative pose `T_b_a` (`X_b = R X_a + t`) with a
//! unit-length translation, and points in frame `a` at that scale (the
//! baseline is 1). The VO rescales the map afterwards (median depth 1).
//!
//! Model selection: Torr's GRIC (Geometric Robust Information Criterion,
//! Torr 1998) on all correspondences. ORB-SLAM's score ratio `S_H / (S_H +
//! S_F)` relies on the 8-point F fitting planar scenes badly; the 5-point E
//! used here fits planar scenes as well as H does, which leaves that ratio at
//! its threshold. GRIC charges each model for its residuals (truncated
//! chi-square in units of the noise), its manifold dimension and its
//! parameter count, so H wins when both explain the data (planar scenes, and
//! low parallax, which then fails the parallax check) and E wins otherwise.
//!
//! Noise model: `sigma` is the angular noise of one bearing along one image
//! axis (about pixels / focal length). Both residuals are RMS of the two
//! views' errors, each of which carries the noise of both views, so the
//! squared distance to the model variety is `r^2 / 2`.

use crate::bearing::validate_pairs;
use crate::error::Error;
use crate::essential::{decompose_essential, refine_relative_pose, EssentialEstimator};
use crate::geometry::{Se3, Vec3};
use crate::homography::{decompose_homography, HomographyEstimator};
use crate::ransac::{ransac, Estimator, RansacConfig};
use crate::rng::Rng;
use crate::triangulation::{parallax, triangulate_midpoint};

/// Chi-square 95% quantile, one degree of freedom (epipolar distance).
const CHI2_1DOF: f64 = 3.841;
/// Chi-square 95% quantile, two degrees of freedom (transfer error).
const CHI2_2DOF: f64 = 5.991;
/// GRIC: dimension of one correspondence (two 2D observations).
const GRIC_DATA_DIM: f64 = 4.0;
/// GRIC: residual truncation factor (Torr's lambda3).
const GRIC_LAMBDA3: f64 = 2.0;

/// Parameters of [`two_view_init`]; all angles in radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoViewConfig {
    /// RANSAC for the essential matrix (threshold on the symmetric angular
    /// epipolar residual, radians).
    pub ransac_essential: RansacConfig,
    /// RANSAC for the homography (threshold on the symmetric angular
    /// transfer residual, radians).
    pub ransac_homography: RansacConfig,
    /// Angular noise of one bearing along one axis (radians), for GRIC.
    pub sigma: f64,
    /// Added to the homography's GRIC before comparing: positive values
    /// favour the essential matrix.
    pub homography_bias: f64,
    /// Median parallax of the triangulated points must reach this.
    pub min_parallax: f64,
    /// The ambiguity test compares the candidates on the points with at
    /// least this parallax (at or below `min_point_parallax`: on all the
    /// points that triangulate).
    pub ambiguity_parallax: f64,
    /// A point counts as triangulated only with at least this parallax.
    pub min_point_parallax: f64,
    /// Largest angle between a bearing and its triangulated point.
    pub max_reprojection: f64,
    /// Fewest triangulated points for success.
    pub min_triangulated: usize,
    /// Fewest triangulated points as a fraction of the model inliers.
    pub min_triangulated_ratio: f64,
    /// The second-best decomposition must explain fewer than this fraction
    /// of the points the best one explains.
    pub ambiguity_ratio: f64,
}

impl Default for TwoViewConfig {
    fn default() -> Self {
        Self::from_pixel_sigma(1.0, 500.0)
    }
}

impl TwoViewConfig {
    /// Defaults for a camera of focal length `focal_px` with keypoint noise
    /// `sigma_px` (pixels): thresholds follow the angular noise `sigma_px /
    /// focal_px`. Non-positive or non-finite input falls back to 1 px / 500 px.
    pub fn from_pixel_sigma(sigma_px: f64, focal_px: f64) -> Self {
        let mut sigma = sigma_px / focal_px;
        if !(sigma.is_finite() && sigma > 0.0) {
            sigma = 1.0 / 500.0;
        }
        let ransac = RansacConfig {
            threshold: libm::sqrt(2.0 * CHI2_1DOF) * sigma,
            confidence: 0.999,
            max_iterations: 500,
            min_iterations: 20,
            refine_rounds: 3,
            min_inliers: 30,
        };
        Self {
            ransac_essential: ransac,
            // a general scene gives H few inliers and RANSAC its cap: keep
            // the cap modest (ORB-SLAM uses 200 for both models)
            ransac_homography: RansacConfig {
                threshold: libm::sqrt(2.0 * CHI2_2DOF) * sigma,
                max_iterations: 200,
                ..ransac
            },
            sigma,
            homography_bias: 0.0,
            min_parallax: 1.0f64.to_radians(),
            ambiguity_parallax: 0.0,
            min_point_parallax: 0.05f64.to_radians(),
            max_reprojection: 2.0 * libm::sqrt(CHI2_2DOF) * sigma,
            min_triangulated: 30,
            min_triangulated_ratio: 0.5,
            ambiguity_ratio: 0.75,
        }
    }

    fn validate(&self) -> Result<(), Error> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let ok = pos(self.sigma)
            && self.homography_bias.is_finite()
            && self.min_parallax.is_finite()
            && self.ambiguity_parallax.is_finite()
            && self.min_point_parallax.is_finite()
            && pos(self.max_reprojection)
            && (0.0..=1.0).contains(&self.min_triangulated_ratio)
            && (0.0..=1.0).contains(&self.ambiguity_ratio);
        if ok {
            Ok(())
        } else {
            Err(Error::InvalidConfig)
        }
    }
}

/// Which model the initialisation used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TwoViewModel {
    /// General scene: essential matrix.
    Essential,
    /// Planar (or low-parallax) scene: homography.
    Homography,
}

/// A successful two-view initialisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoViewResult {
    /// Relative pose `T_b_a`, translation of unit length.
    pub pose_b_a: Se3,
    /// The model the pose came from.
    pub model: TwoViewModel,
    /// Inliers of the chosen model (before triangulation checks).
    pub num_model_inliers: usize,
    /// Correspondences flagged in the mask: inliers that triangulated.
    pub num_triangulated: usize,
    /// Median parallax of the triangulated points (radians).
    pub median_parallax: f64,
    /// GRIC of the homography (lower is better; infinite when none fitted).
    pub gric_homography: f64,
    /// GRIC of the essential matrix.
    pub gric_essential: f64,
}

/// Torr's GRIC of a model with residuals `residual(i)` (RMS-of-two-views
/// form, radians) over `n` pairs: manifold dimension `d`, `k` parameters.
fn gric(n: usize, d: f64, k: f64, sigma: f64, residual: impl Fn(usize) -> f64) -> f64 {
    let inv = 1.0 / (2.0 * sigma * sigma);
    let cap = GRIC_LAMBDA3 * (GRIC_DATA_DIM - d);
    let nf = n as f64;
    let mut g = 0.0;
    for i in 0..n {
        let r = residual(i);
        let e2 = r * r * inv;
        g += if e2 < cap { e2 } else { cap }; // NaN -> cap
    }
    g + libm::log(GRIC_DATA_DIM) * d * nf + libm::log(GRIC_DATA_DIM * nf) * k
}

/// Points of the flagged pairs that triangulate well under `pose`: with at
/// least `cfg.min_point_parallax`, and of those with at least `wide` (one
/// triangulation per pair for both counts).
fn count_good(
    pose: &Se3,
    a: &[Vec3],
    b: &[Vec3],
    mask: &[bool],
    wide: f64,
    cfg: &TwoViewConfig,
) -> (usize, usize) {
    let (mut good, mut n_wide) = (0usize, 0usize);
    for ((fa, fb), _) in a.iter().zip(b.iter()).zip(mask.iter()).filter(|(_, &m)| m) {
        if let Some(t) = triangulate_midpoint(pose, fa, fb) {
            if t.is_good(cfg.min_point_parallax, cfg.max_reprojection) {
                good += 1;
                n_wide += usize::from(t.is_good(wide, cfg.max_reprojection));
            }
        }
    }
    (good, n_wide)
}

/// Median of the parallax angles of the flagged pairs under `pose`, by
/// bisection on the angle (no buffer needed); 0 when none is flagged.
pub fn median_parallax(pose: &Se3, a: &[Vec3], b: &[Vec3], mask: &[bool]) -> f64 {
    let count = mask.iter().filter(|&&m| m).count();
    if count == 0 {
        return 0.0;
    }
    let k = count.div_ceil(2); // the lower median is the k-th smallest
    let below = |v: f64| {
        a.iter()
            .zip(b.iter())
            .zip(mask.iter())
            .filter(|(_, &m)| m)
            .filter(|((fa, fb), _)| parallax(pose, fa, fb) <= v)
            .count()
    };
    let (mut lo, mut hi) = (0.0, core::f64::consts::PI);
    for _ in 0..48 {
        let mid = 0.5 * (lo + hi);
        if below(mid) >= k {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// Most candidate poses of a model: the eight decompositions of a
/// homography (an essential matrix has four).
const MAX_CANDIDATES: usize = 8;

/// Fewest wide points (`TwoViewConfig::ambiguity_parallax`) the ambiguity
/// test compares the candidate poses on.
const AMBIGUITY_MIN_WIDE: usize = 10;

/// Pick the candidate that triangulates the most flagged pairs in front of
/// both cameras; errors when it is not clearly better than the runner-up.
fn select_pose(
    cands: &[Se3],
    a: &[Vec3],
    b: &[Vec3],
    mask: &[bool],
    cfg: &TwoViewConfig,
) -> Result<Se3, Error> {
    // (good, wide) per candidate
    let mut counts = [(0usize, 0usize); MAX_CANDIDATES];
    for (c, n) in cands.iter().zip(counts.iter_mut()) {
        *n = count_good(c, a, b, mask, cfg.ambiguity_parallax, cfg);
    }
    let n = cands.len().min(counts.len());
    let mut best = (0usize, None::<usize>);
    let mut second = 0usize;
    for (i, &(good, _)) in counts.iter().enumerate().take(n) {
        if good > best.0 {
            second = best.0;
            best = (good, Some(i));
        } else if good > second {
            second = good;
        }
    }
    // Points with little parallax lie in front of the cameras under the
    // sign-flipped translation too (a point near infinity is in front of
    // any translation): under forward motion, where most points sit near
    // the focus of expansion, they make every solution look ambiguous.
    // With `ambiguity_parallax` above the points' minimum, only the points
    // that can tell the candidates apart are compared.
    if let (true, Some(bi)) = (cfg.ambiguity_parallax > cfg.min_point_parallax, best.1) {
        let b_wide = counts[bi].1;
        let s_wide = (0..n)
            .filter(|&i| i != bi)
            .map(|i| counts[i].1)
            .max()
            .unwrap_or(0);
        // too few wide points to tell anything apart: the plain comparison
        // stands; wide support for the runner-up only: ambiguous
        if b_wide + s_wide >= AMBIGUITY_MIN_WIDE {
            second = if b_wide == 0 {
                best.0
            } else {
                (s_wide as f64 * best.0 as f64 / b_wide as f64) as usize
            };
        }
    }
    let best = (best.0, best.1.and_then(|i| cands.get(i).copied()));
    let pose = best.1.ok_or(Error::TooFewTriangulated)?;
    // pure rotation leaves every candidate ill-determined: report parallax
    // before ambiguity, since that is the cause
    if median_parallax(&pose, a, b, mask) < cfg.min_parallax {
        return Err(Error::InsufficientParallax);
    }
    if second as f64 >= cfg.ambiguity_ratio * best.0 as f64 {
        return Err(Error::AmbiguousPose);
    }
    Ok(pose)
}

/// Initialise from two views: estimate `T_b_a` and triangulate.
///
/// `bearings_a[i] <-> bearings_b[i]` are bearing vectors (any non-zero
/// length; normalised image coordinates as `(x, y, 1)`). On success
/// `inliers[i]` is true for pairs that are inliers of the chosen model and
/// triangulate in front of both cameras with enough parallax and small
/// reprojection error; `points[i]` then holds the point in frame `a` (unit
/// baseline), and zero elsewhere. Both buffers must have the input length.
/// Deterministic for a given `rng` state.
///
/// Errors: lengths differ ([`Error::LengthMismatch`]); fewer than 8 pairs
/// ([`Error::NotEnoughPoints`]); NaN/inf input ([`Error::NonFinite`]); zero
/// bearings or no model at all ([`Error::Degenerate`]); too few inliers
/// ([`Error::TooFewInliers`]); pure rotation or short baseline
/// ([`Error::InsufficientParallax`]); too few points triangulate
/// ([`Error::TooFewTriangulated`]); two decompositions explain the data
/// alike ([`Error::AmbiguousPose`]); bad config ([`Error::InvalidConfig`]).
pub fn two_view_init(
    bearings_a: &[Vec3],
    bearings_b: &[Vec3],
    config: &TwoViewConfig,
    rng: &mut Rng,
    inliers: &mut [bool],
    points: &mut [Vec3],
) -> Result<TwoViewResult, Error> {
    config.validate()?;
    validate_pairs(bearings_a, bearings_b)?;
    let n = bearings_a.len();
    if inliers.len() != n || points.len() != n {
        return Err(Error::LengthMismatch);
    }
    if n < 8 {
        return Err(Error::NotEnoughPoints);
    }
    for (m, p) in inliers.iter_mut().zip(points.iter_mut()) {
        *m = false;
        *p = Vec3::zeros();
    }
    let (a, b) = (bearings_a, bearings_b);
    let h_est = HomographyEstimator::new(a, b)?;
    let e_est = EssentialEstimator::new(a, b)?;
    // both models in turn share the mask buffer: only the model is kept
    let h_fit = ransac(&h_est, &config.ransac_homography, rng, inliers).ok();
    let e_fit = ransac(&e_est, &config.ransac_essential, rng, inliers).ok();
    // a homography has a 2D manifold and 8 parameters, an essential matrix
    // a 3D manifold (a point per pair) and 5 parameters
    let g_h = h_fit.map_or(f64::INFINITY, |r| {
        gric(n, 2.0, 8.0, config.sigma, |i| h_est.residual(&r.model, i))
    });
    let g_e = e_fit.map_or(f64::INFINITY, |r| {
        gric(n, 3.0, 5.0, config.sigma, |i| e_est.residual(&r.model, i))
    });
    let use_h = g_h + config.homography_bias < g_e || e_fit.is_none();
    let (model, pose, num_model_inliers) = match (h_fit, e_fit) {
        (Some(h), _) if use_h => {
            let cnt = mark(
                &h_est,
                &h.model,
                config.ransac_homography.threshold,
                inliers,
            );
            let planar = decompose_homography(&h.model)?;
            let cands: [Se3; 8] = core::array::from_fn(|i| planar[i].pose_b_a);
            let pose = select_pose(&cands, a, b, inliers, config)?;
            (TwoViewModel::Homography, pose, cnt)
        }
        (_, Some(e)) => {
            let cnt = mark(&e_est, &e.model, config.ransac_essential.threshold, inliers);
            let cands = decompose_essential(&e.model)?;
            let pose = select_pose(&cands, a, b, inliers, config)?;
            (TwoViewModel::Essential, pose, cnt)
        }
        _ => return Err(Error::TooFewInliers),
    };
    // drop the inliers that do not triangulate, then polish the essential
    // pose on the rest and triangulate again: in the flat directions of the
    // epipolar cost a single wrong-side point moves the optimum noticeably.
    // (For planar scenes the homography's plane constraint is stronger than
    // the epipolar one: that pose is kept.)
    let mut num_triangulated = triangulate_inliers(&pose, a, b, inliers, points, config);
    let mut pose = pose;
    if model == TwoViewModel::Essential {
        for _ in 0..2 {
            if let Some(p) = refine_relative_pose(&pose, a, b, Some(inliers), 10) {
                pose = p;
            }
            num_triangulated = triangulate_inliers(&pose, a, b, inliers, points, config);
        }
    }
    let need = config
        .min_triangulated
        .max(libm::ceil(config.min_triangulated_ratio * num_model_inliers as f64) as usize);
    if num_triangulated < need {
        return Err(Error::TooFewTriangulated);
    }
    Ok(TwoViewResult {
        pose_b_a: pose,
        model,
        num_model_inliers,
        num_triangulated,
        median_parallax: median_parallax(&pose, a, b, inliers),
        gric_homography: g_h,
        gric_essential: g_e,
    })
}

/// Triangulate the flagged pairs under `pose` into `points`; unflag (and
/// zero) those that fail the checks. Returns how many remain.
fn triangulate_inliers(
    pose: &Se3,
    a: &[Vec3],
    b: &[Vec3],
    inliers: &mut [bool],
    points: &mut [Vec3],
    cfg: &TwoViewConfig,
) -> usize {
    let mut count = 0usize;
    for (i, (m, p)) in inliers.iter_mut().zip(points.iter_mut()).enumerate() {
        *p = Vec3::zeros();
        if !*m {
            continue;
        }
        let good = match (a.get(i), b.get(i)) {
            (Some(fa), Some(fb)) => triangulate_midpoint(pose, fa, fb)
                .filter(|t| t.is_good(cfg.min_point_parallax, cfg.max_reprojection)),
            _ => None,
        };
        match good {
            Some(t) => {
                *p = t.point_a;
                count += 1;
            }
            None => *m = false,
        }
    }
    count
}

/// Write the inlier mask of `model` (residual below `th`); the count.
fn mark<E: Estimator>(est: &E, model: &E::Model, th: f64, mask: &mut [bool]) -> usize {
    let mut n = 0;
    for (i, m) in mask.iter_mut().enumerate() {
        *m = est.residual(model, i) < th;
        n += usize::from(*m);
    }
    n
}

#[cfg(test)]
mod tests;
