//! Absolute pose from 3D points and bearings, for relocalisation against a
//! keyframe's map points: a P3P minimal solver, its RANSAC estimator, and a
//! Levenberg-Marquardt pose refinement on the tangent-plane bearing error.
//!
//! Convention: the pose is `T_c_w` (`X_c = R X_w + t`), mapping the points'
//! frame (world or keyframe) into the camera that observes the bearings.
//!
//! P3P follows Grunert's formulation (Haralick et al. 1994): with ranges
//! `s2 = u s1`, `s3 = v s1`, two of the three law-of-cosines constraints are
//! quadratics in `u` whose coefficients are polynomials in `v`; their
//! resultant is a quartic in `v`. The quartic's coefficients are computed by
//! polynomial arithmetic here rather than from hand-expanded formulas, and
//! every solution is polished by Newton steps on the three constraints before
//! the rigid transform is recovered by [`crate::umeyama()`].

use nalgebra::{SMatrix, SVector};

use crate::bearing::{angle_between, is_finite, normalised, MIN_NORM};
use crate::error::Error;
use crate::geometry::{Mat3, Se3, Vec3, Vec6};
use crate::linalg::lm_step;
use crate::poly::{eval, real_roots, MAX_DEGREE};
use crate::ransac::{
    pair_residual, ransac, sample_pairs, Estimator, Models, RansacConfig, RansacResult,
};
use crate::rng::Rng;
use crate::umeyama::umeyama;

/// Polynomial in `v` of degree <= 4, ascending powers.
type P4 = [f64; 5];

fn pmul(a: &P4, b: &P4) -> P4 {
    let mut r = [0.0; 5];
    for (i, &ai) in a.iter().enumerate() {
        for (j, &bj) in b.iter().enumerate() {
            if let Some(slot) = r.get_mut(i + j) {
                *slot += ai * bj;
            }
        }
    }
    r
}

fn psub(a: &P4, b: &P4) -> P4 {
    core::array::from_fn(|i| a[i] - b[i])
}

/// Up to four poses `T_c_w` with `bearings[i] ~ T_c_w * points[i]`.
/// Degenerate input (collinear points, parallel bearings) gives none.
pub fn p3p(points: &[Vec3; 3], bearings: &[Vec3; 3], out: &mut Models<Se3>) {
    let [x1, x2, x3] = *points;
    let (Some(y1), Some(y2), Some(y3)) = (
        normalised(&bearings[0]),
        normalised(&bearings[1]),
        normalised(&bearings[2]),
    ) else {
        return;
    };
    if !(is_finite(&x1) && is_finite(&x2) && is_finite(&x3)) {
        return;
    }
    let a2 = (x2 - x3).norm_squared();
    let b2 = (x1 - x3).norm_squared();
    let c2 = (x1 - x2).norm_squared();
    let area2 = (x2 - x1).cross(&(x3 - x1)).norm_squared();
    let size2 = a2.max(b2).max(c2);
    if !(area2 > 1e-12 * size2 * size2) || !(size2 > MIN_NORM) {
        return; // collinear or coincident points
    }
    let (ca, cb, cg) = (y2.dot(&y3), y1.dot(&y3), y1.dot(&y2));
    // P(u) = b2 u^2 - 2 b2 cg u + (b2 - c2 (1 + v^2 - 2 cb v))
    // Q(u) = -b2 u^2 + 2 b2 ca v u + (a2 (1 + v^2 - 2 cb v) - b2 v^2)
    let p2 = [b2, 0.0, 0.0, 0.0, 0.0];
    let p1 = [-2.0 * b2 * cg, 0.0, 0.0, 0.0, 0.0];
    let p0 = [b2 - c2, 2.0 * c2 * cb, -c2, 0.0, 0.0];
    let q2 = [-b2, 0.0, 0.0, 0.0, 0.0];
    let q1 = [0.0, 2.0 * b2 * ca, 0.0, 0.0, 0.0];
    let q0 = [a2, -2.0 * a2 * cb, a2 - b2, 0.0, 0.0];
    // resultant of two quadratics in u
    let m = psub(&pmul(&p2, &q0), &pmul(&p0, &q2));
    let n1 = psub(&pmul(&p2, &q1), &pmul(&p1, &q2));
    let n2 = psub(&pmul(&p1, &q0), &pmul(&p0, &q1));
    let quartic = psub(&pmul(&m, &m), &pmul(&n1, &n2));
    let mut roots = [0.0; MAX_DEGREE];
    let nr = real_roots(&quartic, &mut roots);
    let ys = [y1, y2, y3];
    let dist2 = [c2, b2, a2]; // pairs (1,2), (1,3), (2,3)
    for &v in roots.iter().take(nr) {
        if !(v > 0.0) {
            continue;
        }
        // P + Q cancels u^2 (p2 = -q2): linear in u
        let den = eval(&p1, v) + eval(&q1, v);
        if !(den.abs() > 1e-300) {
            continue;
        }
        let u = -(eval(&p0, v) + eval(&q0, v)) / den;
        let k = 1.0 + u * u - 2.0 * u * cg;
        if !(u > 0.0 && k > 0.0) {
            continue;
        }
        let s1 = libm::sqrt(c2 / k);
        let Some(s) = polish_ranges([s1, u * s1, v * s1], &[ca, cb, cg], &dist2) else {
            continue;
        };
        let cam = [ys[0] * s[0], ys[1] * s[1], ys[2] * s[2]];
        let Ok(sim) = umeyama(points, &cam, false) else {
            continue;
        };
        let pose = sim.to_se3();
        // reject spurious roots: every bearing must be reproduced
        let ok = (0..3).all(|i| angle_between(&ys[i], &pose.transform(&points[i])) < 1e-6);
        if ok && out.push(pose).is_err() {
            return;
        }
    }
}

/// Newton steps on `s_i^2 + s_j^2 - 2 s_i s_j c_ij = d_ij^2`; `None` when a
/// range is not positive afterwards.
fn polish_ranges(mut s: [f64; 3], cos: &[f64; 3], dist2: &[f64; 3]) -> Option<[f64; 3]> {
    let [ca, cb, cg] = *cos;
    // (i, j, cos, d^2)
    let eqs = [
        (0, 1, cg, dist2[0]),
        (0, 2, cb, dist2[1]),
        (1, 2, ca, dist2[2]),
    ];
    for _ in 0..3 {
        let mut f = SVector::<f64, 3>::zeros();
        let mut j = SMatrix::<f64, 3, 3>::zeros();
        for (r, &(i, k, c, d2)) in eqs.iter().enumerate() {
            f[r] = s[i] * s[i] + s[k] * s[k] - 2.0 * s[i] * s[k] * c - d2;
            j[(r, i)] = 2.0 * s[i] - 2.0 * s[k] * c;
            j[(r, k)] = 2.0 * s[k] - 2.0 * s[i] * c;
        }
        let Some(step) = j.try_inverse().map(|ji| ji * f) else {
            break;
        };
        if !step.iter().all(|v| v.is_finite()) {
            break;
        }
        for (si, d) in s.iter_mut().zip(step.iter()) {
            *si -= d;
        }
    }
    if s.iter().all(|v| v.is_finite() && *v > 0.0) {
        Some(s)
    } else {
        None
    }
}

/// Angle between a bearing and the direction to `pose * point` (radians;
/// up to pi for a point behind the camera).
pub fn bearing_error(pose_c_w: &Se3, point_w: &Vec3, bearing: &Vec3) -> f64 {
    let r = angle_between(bearing, &pose_c_w.transform(point_w));
    if r.is_finite() {
        r
    } else {
        f64::INFINITY
    }
}

/// Two unit vectors orthogonal to the unit vector `f` (and to each other).
fn tangent_basis(f: &Vec3) -> (Vec3, Vec3) {
    let helper = if f.x.abs() < 0.6 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let b1 = f.cross(&helper);
    let b1 = b1 / libm::sqrt(b1.norm_squared());
    (b1, f.cross(&b1))
}

/// Settings of [`refine_pose`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseRefineConfig {
    /// Iterations at most.
    pub iterations: usize,
    /// Huber threshold on the bearing error (radians); `0` for plain least
    /// squares.
    pub huber: f64,
}

impl Default for PoseRefineConfig {
    fn default() -> Self {
        Self {
            iterations: 10,
            huber: 0.0,
        }
    }
}

/// Refine `T_c_w` by Levenberg-Marquardt on the tangent-plane bearing error
/// of the pairs flagged in `mask` (all when `None`), left-multiplicative
/// SE(3) updates in the `Se3::exp` twist order. Points behind the camera are
/// skipped. Errors: length mismatch ([`Error::LengthMismatch`]), fewer than
/// three usable pairs ([`Error::NotEnoughPoints`]), a non-finite start pose
/// ([`Error::NonFinite`]).
pub fn refine_pose(
    points_w: &[Vec3],
    bearings: &[Vec3],
    pose_c_w: &Se3,
    mask: Option<&[bool]>,
    config: &PoseRefineConfig,
) -> Result<Se3, Error> {
    type Mat6 = SMatrix<f64, 6, 6>;
    if points_w.len() != bearings.len() || mask.is_some_and(|m| m.len() != points_w.len()) {
        return Err(Error::LengthMismatch);
    }
    if !pose_c_w.is_finite() {
        return Err(Error::NonFinite);
    }
    let used = |i: usize| mask.is_none_or(|m| m.get(i).copied().unwrap_or(false));
    let huber = config.huber;
    let weight = |e: f64| {
        if huber > 0.0 && e > huber {
            huber / e
        } else {
            1.0
        }
    };
    // robust cost and normal equations at `pose`
    let linearise = |pose: &Se3, want_system: bool| {
        let mut h = Mat6::zeros();
        let mut g = Vec6::zeros();
        let mut cost = 0.0;
        let mut count = 0usize;
        for (i, (xw, f)) in points_w.iter().zip(bearings.iter()).enumerate() {
            if !used(i) {
                continue;
            }
            let Some(f) = normalised(f) else { continue };
            let p = pose.transform(xw);
            let pn2 = p.norm_squared();
            if !(is_finite(&p) && pn2 > MIN_NORM && p.dot(&f) > 0.0) {
                continue;
            }
            let pn = libm::sqrt(pn2);
            let ph = p / pn;
            let (b1, b2) = tangent_basis(&f);
            let e = [b1.dot(&ph), b2.dot(&ph)];
            let en = libm::sqrt(e[0] * e[0] + e[1] * e[1]);
            let w = weight(en);
            cost += if huber > 0.0 && en > huber {
                huber * (2.0 * en - huber)
            } else {
                en * en
            };
            count += 1;
            if !want_system {
                continue;
            }
            // d ph / d p = (I - ph ph^T) / |p|; d p / d xi = [I, -[p]x]
            let dph: Mat3 = (Mat3::identity() - ph * ph.transpose()) / pn;
            let hp = crate::geometry::hat(&p);
            for (k, bk) in [b1, b2].iter().enumerate() {
                let row3 = dph.transpose() * bk; // gradient of e_k w.r.t. p
                let jr = row3;
                let jphi = -(hp.transpose() * row3);
                let j = Vec6::new(jr.x, jr.y, jr.z, jphi.x, jphi.y, jphi.z);
                h += j * j.transpose() * w;
                g += j * (e[k] * w);
            }
        }
        (h, g, cost, count)
    };
    let mut pose = *pose_c_w;
    let (_, _, mut cost, count) = linearise(&pose, false);
    if count < 3 {
        return Err(Error::NotEnoughPoints);
    }
    let mut lambda = 1e-6;
    for _ in 0..config.iterations {
        let (h, g, _, _) = linearise(&pose, true);
        let step = lm_step(&h, &g, &mut lambda, cost, |delta| {
            let cand = Se3::exp(delta) * pose;
            let (_, _, c, n) = linearise(&cand, false);
            (n >= 3).then(|| (Se3::new(cand.rotation.renormalized(), cand.translation), c))
        });
        if step.apply(&mut pose, &mut cost) != Some(true) {
            break;
        }
    }
    Ok(pose)
}

/// RANSAC estimator of an absolute pose `T_c_w` from 3D points and bearings:
/// P3P minimal solver, [`refine_pose`] refit, [`bearing_error`] residual.
#[derive(Clone, Copy, Debug)]
pub struct PnpEstimator<'a> {
    points: &'a [Vec3],
    bearings: &'a [Vec3],
}

impl<'a> PnpEstimator<'a> {
    /// Estimator over `points[i] <-> bearings[i]`. Errors: different lengths
    /// ([`Error::LengthMismatch`]), non-finite values ([`Error::NonFinite`]),
    /// a zero bearing ([`Error::Degenerate`]).
    pub fn new(points: &'a [Vec3], bearings: &'a [Vec3]) -> Result<Self, Error> {
        if points.len() != bearings.len() {
            return Err(Error::LengthMismatch);
        }
        if points.iter().chain(bearings.iter()).any(|v| !is_finite(v)) {
            return Err(Error::NonFinite);
        }
        if bearings
            .iter()
            .any(|f| f.norm_squared() <= MIN_NORM * MIN_NORM)
        {
            return Err(Error::Degenerate);
        }
        Ok(Self { points, bearings })
    }
}

impl Estimator for PnpEstimator<'_> {
    type Model = Se3;
    const SAMPLE_SIZE: usize = 3;

    fn len(&self) -> usize {
        self.points.len()
    }

    fn fit_minimal(&self, sample: &[usize], out: &mut Models<Se3>) {
        let Some((x, f)) = sample_pairs::<3, Vec3>(sample, self.points, self.bearings) else {
            return;
        };
        p3p(&x, &f, out);
    }

    fn residual(&self, model: &Se3, i: usize) -> f64 {
        pair_residual(self.points, self.bearings, i, |x, y| {
            bearing_error(model, x, y)
        })
    }

    fn refine(&self, model: &Se3, inliers: &[bool]) -> Option<Se3> {
        refine_pose(
            self.points,
            self.bearings,
            model,
            Some(inliers),
            &PoseRefineConfig::default(),
        )
        .ok()
    }
}

/// Robust absolute pose `T_c_w` (P3P + RANSAC + refinement on the inliers).
/// `inliers` (same length as the input) receives the inlier mask.
/// `config.threshold` is the bearing error in radians (about pixels / focal).
/// Errors as [`PnpEstimator::new`] and [`ransac`].
pub fn absolute_pose_ransac(
    points_w: &[Vec3],
    bearings: &[Vec3],
    config: &RansacConfig,
    rng: &mut Rng,
    inliers: &mut [bool],
) -> Result<RansacResult<Se3>, Error> {
    let est = PnpEstimator::new(points_w, bearings)?;
    ransac(&est, config, rng, inliers)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{noisy, random_unit};
    use crate::So3;

    fn pose_from_twist(rotation: &Vec3, translation: &Vec3) -> Se3 {
        Se3::new(So3::exp(rotation), *translation)
    }

    fn random_world(rng: &mut Rng, pose_c_w: &Se3) -> Vec3 {
        // a point in front of the camera, expressed in world coordinates
        let z = rng.uniform_range(2.0, 10.0);
        let pc = Vec3::new(
            rng.uniform_range(-0.7, 0.7) * z,
            rng.uniform_range(-0.7, 0.7) * z,
            z,
        );
        pose_c_w.inverse().transform(&pc)
    }

    fn random_pose(rng: &mut Rng) -> Se3 {
        pose_from_twist(
            &(random_unit(rng) * rng.uniform_range(0.0, 3.0)),
            &(random_unit(rng) * rng.uniform_range(0.0, 5.0)),
        )
    }

    fn pose_err(a: &Se3, b: &Se3) -> (f64, f64) {
        (
            (a.rotation.inverse() * b.rotation).angle(),
            (a.translation - b.translation).norm(),
        )
    }

    #[test]
    fn p3p_recovers_exact_pose() {
        let mut rng = Rng::new(31);
        for trial in 0..200 {
            let pose = random_pose(&mut rng);
            let x: [Vec3; 3] = core::array::from_fn(|_| random_world(&mut rng, &pose));
            let f: [Vec3; 3] = core::array::from_fn(|i| pose.transform(&x[i]).normalize());
            let mut out = Models::new();
            p3p(&x, &f, &mut out);
            let best = out
                .iter()
                .map(|p| {
                    let (r, t) = pose_err(p, &pose);
                    r.max(t)
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                best < 1e-9,
                "trial {trial}: {best:e} from {} sols",
                out.len()
            );
        }
    }

    #[test]
    fn p3p_degenerate_gives_nothing() {
        let mut out = Models::new();
        let x = [
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::new(1.0, 0.0, 5.0),
            Vec3::new(2.0, 0.0, 5.0),
        ];
        let f = [x[0].normalize(), x[1].normalize(), x[2].normalize()];
        p3p(&x, &f, &mut out);
        assert!(out.is_empty());
        let nan = [Vec3::new(f64::NAN, 0.0, 1.0), x[1], x[2]];
        p3p(&nan, &f, &mut out);
        p3p(&x, &nan, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn ransac_pnp_with_noise_and_outliers() {
        const N: usize = 150;
        let mut rng = Rng::new(77);
        let sigma = 1.0 / 500.0;
        for _ in 0..5 {
            let pose = random_pose(&mut rng);
            let mut x = [Vec3::zeros(); N];
            let mut f = [Vec3::zeros(); N];
            let mut outlier = [false; N];
            for i in 0..N {
                x[i] = random_world(&mut rng, &pose);
                f[i] = noisy(&mut rng, &pose.transform(&x[i]).normalize(), sigma);
                if i % 10 < 3 {
                    f[i] = random_unit(&mut rng);
                    outlier[i] = true;
                }
            }
            let cfg = RansacConfig {
                threshold: 3.0 * sigma,
                min_inliers: 20,
                ..RansacConfig::default()
            };
            let mut mask = [false; N];
            let r = absolute_pose_ransac(&x, &f, &cfg, &mut rng, &mut mask).unwrap();
            let (re, te) = pose_err(&r.model, &pose);
            assert!(re < 2e-3 && te < 2e-2, "rot {re:e} trans {te:e}");
            let kept_out = (0..N).filter(|&i| outlier[i] && mask[i]).count();
            let kept_in = (0..N).filter(|&i| !outlier[i] && mask[i]).count();
            assert!(kept_out <= 2 && kept_in >= 95, "{kept_out} {kept_in}");
            // robust refinement on all pairs (outliers included) from the
            // RANSAC pose and from a perturbed start reaches one optimum
            let cfg_r = PoseRefineConfig {
                iterations: 50,
                huber: 3.0 * sigma,
            };
            let start = Se3::exp(&Vec6::new(0.05, -0.03, 0.02, 0.01, 0.02, -0.01)) * r.model;
            let from_start = refine_pose(&x, &f, &start, None, &cfg_r).unwrap();
            let from_model = refine_pose(&x, &f, &r.model, None, &cfg_r).unwrap();
            let (dr, dt) = pose_err(&from_start, &from_model);
            assert!(dr < 1e-7 && dt < 1e-6, "{dr:e} {dt:e}");
            let (re, te) = pose_err(&from_model, &pose);
            assert!(re < 3e-3 && te < 3e-2, "robust: rot {re:e} trans {te:e}");
        }
    }

    #[test]
    fn refine_exact_and_bad_input() {
        let mut rng = Rng::new(3);
        let pose = random_pose(&mut rng);
        let x: [Vec3; 20] = core::array::from_fn(|_| random_world(&mut rng, &pose));
        let f: [Vec3; 20] = core::array::from_fn(|i| pose.transform(&x[i]).normalize());
        let start = Se3::exp(&Vec6::new(0.1, 0.0, -0.1, 0.02, -0.03, 0.01)) * pose;
        let cfg = PoseRefineConfig {
            iterations: 20,
            huber: 0.0,
        };
        let r = refine_pose(&x, &f, &start, None, &cfg).unwrap();
        let (re, te) = pose_err(&r, &pose);
        assert!(re < 1e-10 && te < 1e-9, "{re:e} {te:e}");
        assert_eq!(
            refine_pose(&x[..3], &f, &start, None, &cfg),
            Err(Error::LengthMismatch)
        );
        assert_eq!(
            refine_pose(&x[..2], &f[..2], &start, None, &cfg),
            Err(Error::NotEnoughPoints)
        );
        let mut bad = start;
        bad.translation.x = f64::NAN;
        assert_eq!(refine_pose(&x, &f, &bad, None, &cfg), Err(Error::NonFinite));
        let mut xb = x;
        xb[4].z = f64::INFINITY;
        assert_eq!(PnpEstimator::new(&xb, &f).err(), Some(Error::NonFinite));
        let mut fb = f;
        fb[2] = Vec3::zeros();
        assert_eq!(PnpEstimator::new(&x, &fb).err(), Some(Error::Degenerate));
    }
}
