//! Homography between two views of a plane, from bearing correspondences:
//! 4-point DLT on unit bearings (which are already well conditioned, the
//! role Hartley normalisation plays for pixels), least-squares refit,
//! symmetric angular transfer residual, and the Faugeras SVD decomposition
//! into the eight `(R, t, n)` candidates (as in ORB-SLAM's initialiser).
//!
//! Convention: `f_b ~ H f_a`; for the plane `n^T X_a = d` (`d > 0`) seen by
//! `T_b_a`, `H = R + t n^T / d`. The sign of `H` is fixed so that
//! `f_b . (H f_a) > 0` for points in front of both cameras.

use nalgebra::SMatrix;

use crate::bearing::{angle_between, normalised, validate_pairs, MIN_NORM};
use crate::error::Error;
use crate::geometry::{Mat3, Se3, So3, Vec3};
use crate::ransac::{pair_residual, sample_pairs, Estimator, Models};

type Mat9 = SMatrix<f64, 9, 9>;
type Row9 = SMatrix<f64, 1, 9>;

/// A homography with its inverse (both needed by the symmetric residual).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography {
    /// `f_b ~ h f_a`, unit Frobenius norm, sign fixed (see module doc).
    pub h: Mat3,
    /// Inverse of `h` (up to scale): `f_a ~ h_inv f_b`.
    pub h_inv: Mat3,
}

impl Homography {
    /// Wrap `h`: normalises it and computes the inverse. `None` when `h` is
    /// singular or not finite.
    pub fn new(h: &Mat3) -> Option<Self> {
        if h.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let n = libm::sqrt(h.norm_squared());
        if !(n > MIN_NORM) {
            return None;
        }
        let h = h / n;
        let h_inv = h.try_inverse()?;
        if h_inv.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(Self { h, h_inv })
    }

    /// The homography induced by the plane `n^T X_a = d` under `T_b_a`.
    pub fn from_plane(pose_b_a: &Se3, n: &Vec3, d: f64) -> Option<Self> {
        if !(d.abs() > MIN_NORM) {
            return None;
        }
        Self::new(&(pose_b_a.rotation.matrix() + pose_b_a.translation * n.transpose() / d))
    }

    /// Angles `(e_a, e_b)` between each bearing and the transfer of its
    /// partner (radians; up to pi for a point mapped behind).
    pub fn transfer_errors(&self, fa: &Vec3, fb: &Vec3) -> (f64, f64) {
        (
            angle_between(fa, &(self.h_inv * fb)),
            angle_between(fb, &(self.h * fa)),
        )
    }

    /// Symmetric transfer error: RMS of the sines of the two transfer angles
    /// (radians for small errors; no trigonometry, it is RANSAC's inner
    /// loop). Infinite when a transfer points away from its partner.
    pub fn residual(&self, fa: &Vec3, fb: &Vec3) -> f64 {
        let sa = sin2_angle(fa, &(self.h_inv * fb));
        let sb = sin2_angle(fb, &(self.h * fa));
        let r = libm::sqrt(0.5 * (sa + sb));
        if r.is_finite() {
            r
        } else {
            f64::INFINITY
        }
    }
}

/// Squared sine of the angle between `a` and `b`; infinite when the angle is
/// 90 degrees or more (or a vector is zero).
fn sin2_angle(a: &Vec3, b: &Vec3) -> f64 {
    let d = a.dot(b);
    let n2 = a.norm_squared() * b.norm_squared();
    if !(d > 0.0 && n2 > 0.0) {
        return f64::INFINITY;
    }
    a.cross(b).norm_squared() / n2
}

/// The two independent rows of `f_b x (H f_a) = 0` plus the third, over
/// row-major `H`.
fn dlt_rows(fa: &Vec3, fb: &Vec3) -> [Row9; 3] {
    let mut r = [Row9::zeros(); 3];
    for j in 0..3 {
        // row 0: fb_y (h2.fa) - fb_z (h1.fa)
        r[0][3 + j] = -fb.z * fa[j];
        r[0][6 + j] = fb.y * fa[j];
        // row 1: fb_z (h0.fa) - fb_x (h2.fa)
        r[1][j] = fb.z * fa[j];
        r[1][6 + j] = -fb.x * fa[j];
        // row 2: fb_x (h1.fa) - fb_y (h0.fa)
        r[2][j] = -fb.y * fa[j];
        r[2][3 + j] = fb.x * fa[j];
    }
    r
}

/// Smallest right singular vector of the accumulated normal matrix as `H`,
/// or `None` when the null space is not one-dimensional.
fn solve_normal(ata: &Mat9) -> Option<Mat3> {
    let svd = ata.try_svd(false, true, f64::EPSILON, 200)?;
    let v_t = svd.v_t?;
    if svd.singular_values[7] <= 1e-14 * svd.singular_values[0].max(MIN_NORM) {
        return None;
    }
    let v = v_t.row(8);
    Some(Mat3::new(
        v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8],
    ))
}

/// Flip the sign of `h` so that most pairs satisfy `f_b . (H f_a) > 0`;
/// `None` when `require_all` and the pairs disagree (an inconsistent sample).
fn fix_sign<'a, I>(h: Mat3, pairs: I, require_all: bool) -> Option<Mat3>
where
    I: Iterator<Item = (&'a Vec3, &'a Vec3)>,
{
    let (mut pos, mut neg) = (0usize, 0usize);
    for (fa, fb) in pairs {
        if fb.dot(&(h * fa)) > 0.0 {
            pos += 1;
        } else {
            neg += 1;
        }
    }
    if require_all && pos > 0 && neg > 0 {
        return None;
    }
    Some(if neg > pos { -h } else { h })
}

/// Exact homography through four pairs with `h22 = 1`: the 8x8 DLT system
/// on the image planes `z = 1` of both views. `None` when a bearing is not
/// in front (`z` small) or the system is singular.
fn four_point_plane(fa: &[Vec3; 4], fb: &[Vec3; 4]) -> Option<Mat3> {
    let mut m = SMatrix::<f64, 8, 8>::zeros();
    let mut rhs = SMatrix::<f64, 8, 1>::zeros();
    for (k, (pa, pb)) in fa.iter().zip(fb.iter()).enumerate() {
        let (na, nb) = (normalised(pa)?, normalised(pb)?);
        if !(na.z > 0.1 && nb.z > 0.1) {
            return None;
        }
        let (x, y) = (na.x / na.z, na.y / na.z);
        let (u, v) = (nb.x / nb.z, nb.y / nb.z);
        let r = 2 * k;
        for (j, val) in [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]
            .iter()
            .enumerate()
        {
            m[(r, j)] = *val;
        }
        for (j, val) in [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]
            .iter()
            .enumerate()
        {
            m[(r + 1, j)] = *val;
        }
        rhs[r] = u;
        rhs[r + 1] = v;
    }
    let h = m.lu().solve(&rhs)?;
    if !h.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Mat3::new(
        h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0,
    ))
}

/// Homography through four bearing pairs; `None` for a degenerate sample
/// (three collinear points, or points on both sides of the plane). Uses the
/// 8x8 system for bearings in front of both cameras and the SVD of the
/// cross-product constraints otherwise (wide-angle bearings).
pub fn four_point(fa: &[Vec3; 4], fb: &[Vec3; 4]) -> Option<Homography> {
    let h = match four_point_plane(fa, fb) {
        Some(h) => h,
        None => {
            let mut ata = Mat9::zeros();
            for (pa, pb) in fa.iter().zip(fb.iter()) {
                let (na, nb) = (normalised(pa)?, normalised(pb)?);
                for r in dlt_rows(&na, &nb) {
                    ata += r.transpose() * r;
                }
            }
            solve_normal(&ata)?
        }
    };
    let h = fix_sign(h, fa.iter().zip(fb.iter()), true)?;
    let hom = Homography::new(&h)?;
    // collinear triples make H singular or nearly so
    let det = hom.h.determinant().abs();
    if !(det > 1e-9) {
        return None;
    }
    Some(hom)
}

/// Least-squares homography of the pairs flagged in `mask` (all when `None`).
pub fn fit_homography(fa: &[Vec3], fb: &[Vec3], mask: Option<&[bool]>) -> Option<Homography> {
    let mut ata = Mat9::zeros();
    let mut count = 0usize;
    let used = |i: usize| mask.is_none_or(|m| m.get(i).copied().unwrap_or(false));
    for (i, (pa, pb)) in fa.iter().zip(fb.iter()).enumerate() {
        if !used(i) {
            continue;
        }
        let (Some(na), Some(nb)) = (normalised(pa), normalised(pb)) else {
            continue;
        };
        for r in dlt_rows(&na, &nb) {
            ata += r.transpose() * r;
        }
        count += 1;
    }
    if count < 4 {
        return None;
    }
    let h = solve_normal(&ata)?;
    let pairs = fa
        .iter()
        .zip(fb.iter())
        .enumerate()
        .filter(|(i, _)| used(*i))
        .map(|(_, p)| p);
    let h = fix_sign(h, pairs, false)?;
    Homography::new(&h)
}

/// A candidate `(T_b_a with unit translation, plane normal in frame a)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarPose {
    /// Relative pose, translation of unit length.
    pub pose_b_a: Se3,
    /// Unit normal of the plane in frame `a`.
    pub normal_a: Vec3,
}

/// The eight `(R, t, n)` candidates of a homography (Faugeras & Lustman
/// 1988, the SVD method of ORB-SLAM). Errors: singular values (almost)
/// equal, as under pure rotation or a plane at infinity
/// ([`Error::InsufficientParallax`]); SVD failure ([`Error::Degenerate`]).
pub fn decompose_homography(hom: &Homography) -> Result<[PlanarPose; 8], Error> {
    let svd = hom
        .h
        .try_svd(true, true, f64::EPSILON, 200)
        .ok_or(Error::Degenerate)?;
    let (u, v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(Error::Degenerate),
    };
    let v = v_t.transpose();
    let s = u.determinant() * v_t.determinant();
    let (d1, d2, d3) = (
        svd.singular_values[0],
        svd.singular_values[1],
        svd.singular_values[2],
    );
    if !(d3 > MIN_NORM) {
        return Err(Error::Degenerate);
    }
    if d1 / d2 < 1.00001 || d2 / d3 < 1.00001 {
        return Err(Error::InsufficientParallax);
    }
    let (d1s, d2s, d3s) = (d1 * d1, d2 * d2, d3 * d3);
    let aux1 = libm::sqrt((d1s - d2s) / (d1s - d3s));
    let aux3 = libm::sqrt((d2s - d3s) / (d1s - d3s));
    let x1 = [aux1, aux1, -aux1, -aux1];
    let x3 = [aux3, -aux3, aux3, -aux3];
    let root = libm::sqrt((d1s - d2s) * (d2s - d3s));
    // d' = +d2
    let stheta = root / ((d1 + d3) * d2);
    let ctheta = (d2s + d1 * d3) / ((d1 + d3) * d2);
    // d' = -d2
    let sphi = root / ((d1 - d3) * d2);
    let cphi = (d1 * d3 - d2s) / ((d1 - d3) * d2);
    let sign = [1.0, -1.0, -1.0, 1.0];
    let mut out = [PlanarPose {
        pose_b_a: Se3::identity(),
        normal_a: Vec3::z(),
    }; 8];
    for i in 0..4 {
        let st = stheta * sign[i];
        let rp = Mat3::new(ctheta, 0.0, -st, 0.0, 1.0, 0.0, st, 0.0, ctheta);
        let tp = Vec3::new(x1[i], 0.0, -x3[i]) * (d1 - d3);
        let np = Vec3::new(x1[i], 0.0, x3[i]);
        out[i] = planar_candidate(&(u * rp * v_t * s), &(u * tp), &(v * np))?;
        let sp = sphi * sign[i];
        let rp = Mat3::new(cphi, 0.0, sp, 0.0, -1.0, 0.0, sp, 0.0, -cphi);
        let tp = Vec3::new(x1[i], 0.0, x3[i]) * (d1 + d3);
        out[4 + i] = planar_candidate(&(u * rp * v_t * s), &(u * tp), &(v * np))?;
    }
    Ok(out)
}

fn planar_candidate(r: &Mat3, t: &Vec3, n: &Vec3) -> Result<PlanarPose, Error> {
    let rotation = So3::from_matrix(r).ok_or(Error::Degenerate)?;
    let t = normalised(t).ok_or(Error::Degenerate)?;
    let n = normalised(n).ok_or(Error::Degenerate)?;
    Ok(PlanarPose {
        pose_b_a: Se3::new(rotation, t),
        normal_a: n,
    })
}

/// RANSAC estimator of a homography from bearing pairs: 4-point DLT,
/// least-squares refit, symmetric angular transfer residual (radians).
#[derive(Clone, Copy, Debug)]
pub struct HomographyEstimator<'a> {
    a: &'a [Vec3],
    b: &'a [Vec3],
}

impl<'a> HomographyEstimator<'a> {
    /// Estimator over `a[i] <-> b[i]`. Errors as
    /// [`crate::essential::EssentialEstimator::new`].
    pub fn new(a: &'a [Vec3], b: &'a [Vec3]) -> Result<Self, Error> {
        validate_pairs(a, b)?;
        Ok(Self { a, b })
    }
}

impl Estimator for HomographyEstimator<'_> {
    type Model = Homography;
    const SAMPLE_SIZE: usize = 4;

    fn len(&self) -> usize {
        self.a.len()
    }

    fn fit_minimal(&self, sample: &[usize], out: &mut Models<Homography>) {
        let Some((fa, fb)) = sample_pairs::<4, Vec3>(sample, self.a, self.b) else {
            return;
        };
        if let Some(h) = four_point(&fa, &fb) {
            let _ = out.push(h);
        }
    }

    fn residual(&self, model: &Homography, i: usize) -> f64 {
        pair_residual(self.a, self.b, i, |x, y| model.residual(x, y))
    }

    fn refine(&self, _model: &Homography, inliers: &[bool]) -> Option<Homography> {
        fit_homography(self.a, self.b, Some(inliers))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{random_pose, random_unit};
    use crate::Rng;

    /// Bearings of `N` random points on the plane `n^T X = d` in front of both.
    fn planar_scene<const N: usize>(
        rng: &mut Rng,
        pose: &Se3,
        n: &Vec3,
        d: f64,
    ) -> ([Vec3; N], [Vec3; N]) {
        let mut fa = [Vec3::zeros(); N];
        let mut fb = [Vec3::zeros(); N];
        let mut k = 0;
        while k < N {
            let dir = Vec3::new(
                rng.uniform_range(-0.6, 0.6),
                rng.uniform_range(-0.6, 0.6),
                1.0,
            );
            let den = n.dot(&dir);
            if den.abs() < 1e-3 {
                continue;
            }
            let p = dir * (d / den);
            let pb = pose.transform(&p);
            if p.z > 0.5 && pb.z > 0.5 && p.norm() < 30.0 {
                fa[k] = p.normalize();
                fb[k] = pb.normalize();
                k += 1;
            }
        }
        (fa, fb)
    }

    #[test]
    fn four_point_and_refit_recover_plane_homography() {
        let mut rng = Rng::new(8);
        for _ in 0..30 {
            let pose = random_pose(&mut rng, 0.2, 0.5);
            let mut n = random_unit(&mut rng);
            n.z = n.z.abs() + 0.5;
            let n = n.normalize();
            let truth = Homography::from_plane(&pose, &n, 4.0).unwrap();
            let (fa, fb) = planar_scene::<20>(&mut rng, &pose, &n, 4.0);
            let h4 =
                four_point(&[fa[0], fa[1], fa[2], fa[3]], &[fb[0], fb[1], fb[2], fb[3]]).unwrap();
            assert!(
                (h4.h - truth.h).norm() < 1e-9,
                "{}",
                (h4.h - truth.h).norm()
            );
            let hl = fit_homography(&fa, &fb, None).unwrap();
            assert!((hl.h - truth.h).norm() < 1e-9);
            for (pa, pb) in fa.iter().zip(fb.iter()) {
                assert!(hl.residual(pa, pb) < 1e-9);
            }
            // decomposition: the true (R, t, n) is among the eight
            let cands = decompose_homography(&hl).unwrap();
            let t = pose.translation.normalize();
            let found = cands.iter().any(|c| {
                (c.pose_b_a.rotation.inverse() * pose.rotation).angle() < 1e-8
                    && (c.pose_b_a.translation - t).norm() < 1e-8
                    && (c.normal_a - n).norm() < 1e-8
            });
            assert!(found, "{cands:?} vs {pose:?} {n:?}");
        }
    }

    #[test]
    fn degenerate_inputs() {
        // pure rotation: H = R has three equal singular values
        let r = Se3::new(So3::exp(&Vec3::new(0.1, 0.2, 0.0)), Vec3::zeros());
        let h = Homography::new(&r.rotation.matrix()).unwrap();
        assert_eq!(
            decompose_homography(&h).err(),
            Some(Error::InsufficientParallax)
        );
        // collinear sample
        let fa = [
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(0.1, 0.0, 1.0),
            Vec3::new(0.2, 0.0, 1.0),
            Vec3::new(0.3, 0.0, 1.0),
        ];
        assert!(four_point(&fa, &fa).is_none());
        assert!(Homography::new(&Mat3::zeros()).is_none());
        let mut bad = Mat3::identity();
        bad[(0, 1)] = f64::NAN;
        assert!(Homography::new(&bad).is_none());
    }
}
