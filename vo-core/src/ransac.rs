//! Generic, allocation-free RANSAC over an [`Estimator`].
//!
//! The estimator owns (borrows) its correspondences and knows how to fit
//! candidate models from a minimal sample, how far a correspondence is from a
//! model, and how to refit a model on an inlier set. [`ransac`] draws minimal
//! samples from a caller-owned [`Rng`], scores hypotheses with the truncated
//! quadratic MSAC cost (more accurate than plain inlier counting at the same
//! price), adapts the number of iterations to the best inlier ratio seen, and
//! finally refits on the inliers. The inlier mask goes into a caller buffer.

use crate::error::Error;
use crate::rng::Rng;

/// Most candidate models one minimal sample may produce (the 5-point
/// essential solver has up to 10 real solutions).
pub const MAX_MODELS: usize = 10;
/// Largest minimal sample any estimator may ask for.
pub const MAX_SAMPLE_SIZE: usize = 8;
/// Attempts at drawing a sample the estimator accepts before an iteration is
/// counted as failed (guards against degenerate data looping forever).
const SAMPLE_ATTEMPTS: usize = 16;

/// Fixed-capacity set of candidate models from one minimal sample.
pub type Models<M> = heapless::Vec<M, MAX_MODELS>;

/// A model family that RANSAC can estimate from correspondences.
pub trait Estimator {
    /// The model (essential matrix, homography, pose, ...).
    type Model: Copy;
    /// Size of a minimal sample (at most [`MAX_SAMPLE_SIZE`]).
    const SAMPLE_SIZE: usize;
    /// Number of correspondences.
    fn len(&self) -> usize;
    /// True when there are no correspondences.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Fit every candidate model of the minimal sample `sample`
    /// (`SAMPLE_SIZE` distinct indices) into `out` (cleared by the caller).
    /// Degenerate samples simply produce no model.
    fn fit_minimal(&self, sample: &[usize], out: &mut Models<Self::Model>);
    /// Residual of correspondence `i` under `model`, in the unit of the
    /// RANSAC threshold; non-finite or out-of-range gives `f64::INFINITY`.
    fn residual(&self, model: &Self::Model, i: usize) -> f64;
    /// Refit on the correspondences flagged in `inliers` (same length as the
    /// data), starting from `model`. `None` when the refit is degenerate;
    /// RANSAC then keeps `model`.
    fn refine(&self, model: &Self::Model, inliers: &[bool]) -> Option<Self::Model>;
}

/// The correspondences `(a[i], b[i])` of a minimal sample as fixed arrays
/// (the first `S` indices; unused slots stay zero); `None` when an index is
/// out of range. The shared gathering step of the pairwise estimators'
/// [`Estimator::fit_minimal`].
pub fn sample_pairs<const S: usize, T: Copy + Default>(
    sample: &[usize],
    a: &[T],
    b: &[T],
) -> Option<([T; S], [T; S])> {
    let mut sa = [T::default(); S];
    let mut sb = [T::default(); S];
    for (k, &i) in sample.iter().take(S).enumerate() {
        sa[k] = *a.get(i)?;
        sb[k] = *b.get(i)?;
    }
    Some((sa, sb))
}

/// `f(a[i], b[i])`, or `f64::INFINITY` when `i` is out of range: the shared
/// [`Estimator::residual`] of the pairwise estimators.
#[inline]
pub fn pair_residual<T>(a: &[T], b: &[T], i: usize, f: impl FnOnce(&T, &T) -> f64) -> f64 {
    match (a.get(i), b.get(i)) {
        (Some(x), Some(y)) => f(x, y),
        _ => f64::INFINITY,
    }
}

/// RANSAC parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacConfig {
    /// Inlier threshold on [`Estimator::residual`].
    pub threshold: f64,
    /// Probability of drawing at least one outlier-free sample (0..1).
    pub confidence: f64,
    /// Hard cap on iterations (one iteration = one minimal sample).
    pub max_iterations: u32,
    /// Iterations always run, whatever the adaptive count says.
    pub min_iterations: u32,
    /// Refit-and-rescore rounds on the final inlier set.
    pub refine_rounds: u32,
    /// Fewest inliers for a result to be returned at all.
    pub min_inliers: usize,
}

impl Default for RansacConfig {
    fn default() -> Self {
        Self {
            threshold: 1e-3,
            confidence: 0.999,
            max_iterations: 1000,
            min_iterations: 10,
            refine_rounds: 2,
            min_inliers: 8,
        }
    }
}

impl RansacConfig {
    fn validate(&self) -> Result<(), Error> {
        let ok = self.threshold.is_finite()
            && self.threshold > 0.0
            && self.confidence > 0.0
            && self.confidence < 1.0
            && self.max_iterations >= 1
            && self.min_iterations <= self.max_iterations;
        if ok {
            Ok(())
        } else {
            Err(Error::InvalidConfig)
        }
    }
}

/// The outcome of a RANSAC run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacResult<M> {
    /// Best model after the final refit.
    pub model: M,
    /// Number of inliers of `model` (the `true` entries of the mask).
    pub num_inliers: usize,
    /// Minimal samples drawn.
    pub iterations: u32,
    /// MSAC cost of `model`: sum of `min(r^2, threshold^2)`.
    pub cost: f64,
}

/// Iterations needed to draw one clean sample of size `s` with probability
/// `confidence` when a fraction `inlier_ratio` of the data are inliers.
pub fn adaptive_iterations(inlier_ratio: f64, s: usize, confidence: f64, max: u32) -> u32 {
    let w = inlier_ratio.clamp(0.0, 1.0);
    let ws = libm::pow(w, s as f64);
    if ws >= 1.0 - 1e-12 {
        return 1;
    }
    if ws <= 1e-300 {
        return max;
    }
    let n = libm::log(1.0 - confidence) / libm::log(1.0 - ws);
    if !n.is_finite() || n >= f64::from(max) {
        max
    } else {
        (libm::ceil(n) as u32).clamp(1, max)
    }
}

/// MSAC cost and inlier count of `model`; writes the mask when given.
fn score<E: Estimator>(
    est: &E,
    model: &E::Model,
    th2: f64,
    mut mask: Option<&mut [bool]>,
) -> (f64, usize) {
    let mut cost = 0.0;
    let mut count = 0;
    for i in 0..est.len() {
        let r = est.residual(model, i);
        let r2 = r * r;
        let inlier = r2 < th2; // NaN compares false: outlier
        if inlier {
            cost += r2;
            count += 1;
        } else {
            cost += th2;
        }
        if let Some(m) = mask.as_deref_mut() {
            if let Some(slot) = m.get_mut(i) {
                *slot = inlier;
            }
        }
    }
    (cost, count)
}

/// Draw `s` distinct indices of `0..n` into `out[..s]`.
fn draw_sample(rng: &mut Rng, n: usize, s: usize, out: &mut [usize; MAX_SAMPLE_SIZE]) {
    let mut k = 0;
    while k < s {
        let c = rng.index(n);
        if !out[..k].contains(&c) {
            out[k] = c;
            k += 1;
        }
    }
}

/// Robustly estimate a model of `est` with RANSAC (MSAC scoring).
///
/// `inliers` must have `est.len()` entries; on success it flags the inliers
/// of the returned model. Deterministic for a given `rng` state.
///
/// Errors: mask length differs ([`Error::LengthMismatch`]), fewer
/// correspondences than a minimal sample ([`Error::NotEnoughPoints`]), bad
/// config ([`Error::InvalidConfig`]), no model ever fitted
/// ([`Error::Degenerate`]), best model below `min_inliers`
/// ([`Error::TooFewInliers`]).
pub fn ransac<E: Estimator>(
    est: &E,
    config: &RansacConfig,
    rng: &mut Rng,
    inliers: &mut [bool],
) -> Result<RansacResult<E::Model>, Error> {
    config.validate()?;
    let n = est.len();
    let s = E::SAMPLE_SIZE;
    if inliers.len() != n {
        return Err(Error::LengthMismatch);
    }
    if s == 0 || s > MAX_SAMPLE_SIZE {
        return Err(Error::InvalidConfig);
    }
    if n < s {
        return Err(Error::NotEnoughPoints);
    }
    let th2 = config.threshold * config.threshold;
    let mut best: Option<(E::Model, f64, usize)> = None;
    let mut sample = [0usize; MAX_SAMPLE_SIZE];
    let mut models: Models<E::Model> = Models::new();
    let mut needed = config.max_iterations;
    let mut iterations = 0u32;
    while iterations < needed.max(config.min_iterations) && iterations < config.max_iterations {
        iterations += 1;
        models.clear();
        for _ in 0..SAMPLE_ATTEMPTS {
            draw_sample(rng, n, s, &mut sample);
            est.fit_minimal(&sample[..s], &mut models);
            if !models.is_empty() {
                break;
            }
        }
        for m in models.iter() {
            let (cost, count) = score(est, m, th2, None);
            let better = match &best {
                None => true,
                Some((_, c, _)) => cost < *c,
            };
            if better {
                best = Some((*m, cost, count));
                let ratio = count as f64 / n as f64;
                needed = adaptive_iterations(ratio, s, config.confidence, config.max_iterations);
            }
        }
    }
    let (mut model, mut cost, _) = best.ok_or(Error::Degenerate)?;
    let (_, mut count) = score(est, &model, th2, Some(inliers));
    for _ in 0..config.refine_rounds {
        let Some(refined) = est.refine(&model, inliers) else {
            break;
        };
        let (c, _) = score(est, &refined, th2, None);
        if !(c <= cost) {
            break;
        }
        model = refined;
        cost = c;
        count = score(est, &model, th2, Some(inliers)).1;
    }
    if count < config.min_inliers.max(s) {
        return Err(Error::TooFewInliers);
    }
    Ok(RansacResult {
        model,
        num_inliers: count,
        iterations,
        cost,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2D line `y = a x + b` through two points: a minimal toy estimator.
    struct Line<'a> {
        pts: &'a [(f64, f64)],
    }

    impl Estimator for Line<'_> {
        type Model = (f64, f64);
        const SAMPLE_SIZE: usize = 2;
        fn len(&self) -> usize {
            self.pts.len()
        }
        fn fit_minimal(&self, sample: &[usize], out: &mut Models<(f64, f64)>) {
            let (Some(p), Some(q)) = (self.pts.get(sample[0]), self.pts.get(sample[1])) else {
                return;
            };
            let dx = q.0 - p.0;
            if dx.abs() < 1e-12 {
                return;
            }
            let a = (q.1 - p.1) / dx;
            let _ = out.push((a, p.1 - a * p.0));
        }
        fn residual(&self, m: &(f64, f64), i: usize) -> f64 {
            self.pts
                .get(i)
                .map_or(f64::INFINITY, |p| (p.1 - m.0 * p.0 - m.1).abs())
        }
        fn refine(&self, _m: &(f64, f64), inliers: &[bool]) -> Option<(f64, f64)> {
            let (mut sx, mut sy, mut sxx, mut sxy, mut k) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (p, _) in self.pts.iter().zip(inliers).filter(|(_, &f)| f) {
                sx += p.0;
                sy += p.1;
                sxx += p.0 * p.0;
                sxy += p.0 * p.1;
                k += 1.0;
            }
            let det = k * sxx - sx * sx;
            if det.abs() < 1e-12 {
                return None;
            }
            let a = (k * sxy - sx * sy) / det;
            Some((a, (sy - a * sx) / k))
        }
    }

    #[test]
    fn line_with_outliers() {
        let mut rng = Rng::new(3);
        let mut pts = [(0.0, 0.0); 100];
        for (i, p) in pts.iter_mut().enumerate() {
            let x = i as f64 * 0.1;
            *p = if i % 3 == 0 {
                (x, rng.uniform_range(-10.0, 10.0))
            } else {
                (x, 2.0 * x - 1.0)
            };
        }
        let est = Line { pts: &pts };
        let mut mask = [false; 100];
        let cfg = RansacConfig {
            threshold: 1e-6,
            ..RansacConfig::default()
        };
        let r = ransac(&est, &cfg, &mut rng, &mut mask).unwrap();
        assert!((r.model.0 - 2.0).abs() < 1e-9 && (r.model.1 + 1.0).abs() < 1e-9);
        for (i, m) in mask.iter().enumerate() {
            // outliers landing exactly on the line are impossible here
            assert_eq!(*m, i % 3 != 0, "index {i}");
        }
        assert!(r.iterations < 100, "adaptive stop: {}", r.iterations);
        // wrong mask length
        let mut short = [false; 3];
        assert_eq!(
            ransac(&est, &cfg, &mut rng, &mut short),
            Err(Error::LengthMismatch)
        );
    }

    #[test]
    fn adaptive_count_matches_formula() {
        // 50% inliers, s = 5, p = 0.99: log(0.01)/log(1 - 1/32) = 145.05
        assert_eq!(adaptive_iterations(0.5, 5, 0.99, 10_000), 146);
        assert_eq!(adaptive_iterations(1.0, 5, 0.99, 10_000), 1);
        assert_eq!(adaptive_iterations(0.0, 5, 0.99, 77), 77);
    }
}
