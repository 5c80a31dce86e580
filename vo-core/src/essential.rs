//! Essential matrix from bearing correspondences: the 5-point solver
//! (Stewénius, Engels & Nistér 2006, action-matrix form), a linear 8-point
//! refit, the symmetric angular epipolar residual, and decomposition into the
//! four `(R, t)` candidates.
//!
//! Convention: the relative pose `T_b_a` maps points of frame `a` into frame
//! `b` (`X_b = R X_a + t`), `E = [t]x R`, and a correspondence of bearings
//! `f_a`, `f_b` satisfies `f_b^T E f_a = 0`.

use nalgebra::{SMatrix, SVector};

use crate::bearing::{validate_pairs, MIN_NORM};
use crate::error::Error;
use crate::geometry::{hat, Mat3, Se3, So3, Vec3};
use crate::linalg::lm_step;
use crate::ransac::{pair_residual, sample_pairs, Estimator, Models};

type Mat9 = SMatrix<f64, 9, 9>;
type Mat10 = SMatrix<f64, 10, 10>;
type Vec9 = SVector<f64, 9>;
type Vec10 = SVector<f64, 10>;

/// SVD iteration cap (nalgebra converges in a few dozen sweeps on 9x9).
const SVD_ITERS: usize = 200;

/// The 3x3 matrix whose row-major entries are `v[0..9]`.
fn mat3_from_row_major(v: &Vec9) -> Mat3 {
    Mat3::new(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8])
}

/// The epipolar constraint `f_b^T E f_a = 0` as a row over row-major `E`.
fn epipolar_row(fa: &Vec3, fb: &Vec3) -> Vec9 {
    Vec9::from_fn(|k, _| fb[k / 3] * fa[k % 3])
}

/// Frobenius-normalise a 3x3 matrix; `None` when it is (near) zero.
fn normalise_mat3(m: &Mat3) -> Option<Mat3> {
    let n = libm::sqrt(m.norm_squared());
    if n.is_finite() && n > MIN_NORM {
        Some(m / n)
    } else {
        None
    }
}

/// Closest essential matrix (two equal singular values, one zero), unit
/// Frobenius norm.
pub fn project_to_essential(m: &Mat3) -> Option<Mat3> {
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let svd = m.try_svd(true, true, f64::EPSILON, SVD_ITERS)?;
    let (u, v_t) = (svd.u?, svd.v_t?);
    let d = Mat3::from_diagonal(&Vec3::new(1.0, 1.0, 0.0));
    normalise_mat3(&(u * d * v_t))
}

/// Essential matrix of a relative pose `T_b_a`: `[t]x R` (not normalised).
pub fn essential_from_pose(pose_b_a: &Se3) -> Mat3 {
    hat(&pose_b_a.translation) * pose_b_a.rotation.matrix()
}

/// Sines of the angles between each bearing and the epipolar plane of its
/// partner: `(d_a, d_b)`. A bearing on the epipole (zero plane normal) scores 0.
pub fn epipolar_errors(e: &Mat3, fa: &Vec3, fb: &Vec3) -> (f64, f64) {
    let nb = e * fa; // epipolar plane normal in frame b
    let na = e.transpose() * fb;
    let side = |f: &Vec3, n: &Vec3| {
        let d = libm::sqrt(f.norm_squared() * n.norm_squared());
        if d > MIN_NORM * MIN_NORM {
            (f.dot(n) / d).abs()
        } else {
            0.0
        }
    };
    (side(fa, &na), side(fb, &nb))
}

/// Symmetric angular epipolar error (about radians for small errors): the
/// root mean square of the two sides of [`epipolar_errors`].
pub fn epipolar_residual(e: &Mat3, fa: &Vec3, fb: &Vec3) -> f64 {
    let (da, db) = epipolar_errors(e, fa, fb);
    let r = libm::sqrt(0.5 * (da * da + db * db));
    if r.is_finite() {
        r
    } else {
        f64::INFINITY
    }
}

// ---------------------------------------------------------------------------
// 5-point solver: polynomials of degree <= 3 in (x, y, z)
// ---------------------------------------------------------------------------

/// Number of monomials of degree <= 3 in three variables.
const N_MONO: usize = 20;

/// Exponents `(x, y, z)` of the monomials: the ten cubics first (eliminated),
/// then the ten of degree <= 2 (the quotient-ring basis of the action matrix).
const MONOMIALS: [(u8, u8, u8); N_MONO] = [
    (3, 0, 0),
    (2, 1, 0),
    (2, 0, 1),
    (1, 2, 0),
    (1, 1, 1),
    (1, 0, 2),
    (0, 3, 0),
    (0, 2, 1),
    (0, 1, 2),
    (0, 0, 3),
    (2, 0, 0),
    (1, 1, 0),
    (1, 0, 1),
    (0, 2, 0),
    (0, 1, 1),
    (0, 0, 2),
    (1, 0, 0),
    (0, 1, 0),
    (0, 0, 1),
    (0, 0, 0),
];

/// Marks an exponent triple of degree above 3 in [`MONO_INDEX`].
const NO_MONO: u8 = u8::MAX;

/// `MONO_INDEX[i][j][k]`: index of `x^i y^j z^k` in [`MONOMIALS`].
const MONO_INDEX: [[[u8; 4]; 4]; 4] = {
    let mut t = [[[NO_MONO; 4]; 4]; 4];
    let mut m = 0;
    while m < N_MONO {
        let (i, j, k) = MONOMIALS[m];
        t[i as usize][j as usize][k as usize] = m as u8;
        m += 1;
    }
    t
};

/// Index of monomial `x^i y^j z^k` in [`MONOMIALS`], or `None` above degree 3.
fn mono_index(i: u8, j: u8, k: u8) -> Option<usize> {
    let v = *MONO_INDEX
        .get(usize::from(i))?
        .get(usize::from(j))?
        .get(usize::from(k))?;
    (v != NO_MONO).then_some(usize::from(v))
}

/// First index in [`MONOMIALS`] of a monomial of degree at most `d`: the
/// coefficients of a polynomial of degree `d` live in `first(d)..N_MONO`.
fn first_of_degree(d: u8) -> usize {
    match d {
        0 => 19,
        1 => 16,
        2 => 10,
        _ => 0,
    }
}

/// A polynomial of degree <= 3 in `(x, y, z)` (coefficients over
/// [`MONOMIALS`]) with its degree, so products skip the zero blocks.
#[derive(Clone, Copy)]
struct Poly {
    c: [f64; N_MONO],
    deg: u8,
}

impl Poly {
    /// `a x + b y + c z + d`.
    fn linear(a: f64, b: f64, c: f64, d: f64) -> Poly {
        let mut p = [0.0; N_MONO];
        p[16] = a;
        p[17] = b;
        p[18] = c;
        p[19] = d;
        Poly { c: p, deg: 1 }
    }

    fn add(&self, o: &Poly) -> Poly {
        Poly {
            c: core::array::from_fn(|i| self.c[i] + o.c[i]),
            deg: self.deg.max(o.deg),
        }
    }

    fn sub(&self, o: &Poly) -> Poly {
        Poly {
            c: core::array::from_fn(|i| self.c[i] - o.c[i]),
            deg: self.deg.max(o.deg),
        }
    }

    fn scale(&self, s: f64) -> Poly {
        Poly {
            c: self.c.map(|c| c * s),
            deg: self.deg,
        }
    }

    /// Product; terms above degree 3 cannot occur for the products used here
    /// (degrees add to at most 3) and are dropped.
    fn mul(&self, o: &Poly) -> Poly {
        let mut r = [0.0; N_MONO];
        let (sa, sb) = (first_of_degree(self.deg), first_of_degree(o.deg));
        for (ma, &ca) in MONOMIALS.iter().zip(self.c.iter()).skip(sa) {
            for (mb, &cb) in MONOMIALS.iter().zip(o.c.iter()).skip(sb) {
                if let Some(k) = mono_index(ma.0 + mb.0, ma.1 + mb.1, ma.2 + mb.2) {
                    r[k] += ca * cb;
                }
            }
        }
        Poly {
            c: r,
            deg: (self.deg + o.deg).min(3),
        }
    }
}

/// A 3x3 matrix of polynomials, row-major.
type PolyMat = [[Poly; 3]; 3];

fn poly_mat_mul(a: &PolyMat, b: &PolyMat) -> PolyMat {
    core::array::from_fn(|i| {
        core::array::from_fn(|j| {
            a[i][0]
                .mul(&b[0][j])
                .add(&a[i][1].mul(&b[1][j]))
                .add(&a[i][2].mul(&b[2][j]))
        })
    })
}

/// Up to 10 essential matrices through five bearing correspondences
/// (minimal case). Each is unit-Frobenius; solutions are appended to `out`
/// until it is full.
pub fn five_point(fa: &[Vec3; 5], fb: &[Vec3; 5], out: &mut Models<Mat3>) {
    let mut rows = [[0.0; 9]; 5];
    for (row, (pa, pb)) in rows.iter_mut().zip(fa.iter().zip(fb.iter())) {
        let (Some(na), Some(nb)) = (
            crate::bearing::normalised(pa),
            crate::bearing::normalised(pb),
        ) else {
            return;
        };
        let r = epipolar_row(&na, &nb);
        for (d, v) in row.iter_mut().zip(r.iter()) {
            *d = *v;
        }
    }
    let Some([bx, by, bz, bw]) = null_space_5x9(rows) else {
        return; // the five constraints are not independent
    };
    let e: PolyMat = core::array::from_fn(|i| {
        core::array::from_fn(|j| Poly::linear(bx[(i, j)], by[(i, j)], bz[(i, j)], bw[(i, j)]))
    });
    // det(E) = 0 and 2 E E^T E - tr(E E^T) E = 0: ten cubics
    let det = e[0][0]
        .mul(&e[1][1].mul(&e[2][2]).sub(&e[1][2].mul(&e[2][1])))
        .sub(&e[0][1].mul(&e[1][0].mul(&e[2][2]).sub(&e[1][2].mul(&e[2][0]))))
        .add(&e[0][2].mul(&e[1][0].mul(&e[2][1]).sub(&e[1][1].mul(&e[2][0]))));
    let et: PolyMat = core::array::from_fn(|i| core::array::from_fn(|j| e[j][i]));
    let eet = poly_mat_mul(&e, &et);
    let trace = eet[0][0].add(&eet[1][1]).add(&eet[2][2]);
    let eete = poly_mat_mul(&eet, &e);
    let mut c = SMatrix::<f64, 10, 20>::zeros();
    for (k, coef) in det.c.iter().enumerate() {
        c[(0, k)] = *coef;
    }
    for i in 0..3 {
        for j in 0..3 {
            let p = eete[i][j].scale(2.0).sub(&trace.mul(&e[i][j]));
            for (k, coef) in p.c.iter().enumerate() {
                c[(1 + 3 * i + j, k)] = *coef;
            }
        }
    }
    // eliminate the cubic monomials: cubic = -G * basis
    let cubic: Mat10 = c.fixed_columns::<10>(0).into_owned();
    let rest: Mat10 = c.fixed_columns::<10>(10).into_owned();
    let Some(g) = cubic.lu().solve(&rest) else {
        return;
    };
    if g.iter().any(|v| !v.is_finite()) {
        return;
    }
    // action matrix of multiplication by x on [x2 xy xz y2 yz z2 x y z 1]
    let mut m = Mat10::zeros();
    for r in 0..6 {
        m.set_row(r, &(-g.row(r)));
    }
    m[(6, 0)] = 1.0; // x * x = x2
    m[(7, 1)] = 1.0; // x * y = xy
    m[(8, 2)] = 1.0; // x * z = xz
    m[(9, 6)] = 1.0; // x * 1 = x
    let Some(schur) = m.try_schur(f64::EPSILON, 10_000) else {
        return;
    };
    let eig = schur.complex_eigenvalues();
    let scale = m.amax().max(1.0);
    for (k, lambda) in eig.iter().enumerate() {
        if lambda.im.abs() > 1e-8 * scale || !lambda.re.is_finite() {
            continue;
        }
        // skip a repeated root (same real value listed twice)
        if eig
            .iter()
            .take(k)
            .any(|o| o.im.abs() <= 1e-8 * scale && (o.re - lambda.re).abs() <= 1e-12 * scale)
        {
            continue;
        }
        let Some(v) = eigenvector(&m, lambda.re) else {
            continue;
        };
        if v[9].abs() < 1e-12 {
            continue;
        }
        let (x, y, z) = (v[6] / v[9], v[7] / v[9], v[8] / v[9]);
        let em = bx * x + by * y + bz * z + bw;
        if let Some(en) = normalise_mat3(&em) {
            if out.push(en).is_err() {
                return;
            }
        }
    }
}

/// A basis of the 4-dimensional null space of a 5x9 matrix (rows), by
/// Gauss-Jordan elimination with full pivoting, as four 3x3 matrices
/// (row-major); `None` when the rank is below 5.
fn null_space_5x9(mut a: [[f64; 9]; 5]) -> Option<[Mat3; 4]> {
    let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(scale > 0.0) {
        return None;
    }
    let mut pivot_col = [0usize; 5];
    let mut is_pivot = [false; 9];
    for r in 0..5 {
        // the largest remaining entry becomes the pivot
        let (mut pr, mut pc, mut best) = (r, 0, -1.0);
        for (i, row) in a.iter().enumerate().skip(r) {
            for (j, v) in row.iter().enumerate() {
                if !is_pivot[j] && v.abs() > best {
                    (pr, pc, best) = (i, j, v.abs());
                }
            }
        }
        if !(best > 1e-10 * scale) {
            return None;
        }
        a.swap(r, pr);
        let inv = 1.0 / a[r][pc];
        for v in a[r].iter_mut() {
            *v *= inv;
        }
        let pivot_row = a[r];
        for (i, row) in a.iter_mut().enumerate() {
            if i != r {
                let f = row[pc];
                for (v, p) in row.iter_mut().zip(pivot_row.iter()) {
                    *v -= f * p;
                }
            }
        }
        pivot_col[r] = pc;
        is_pivot[pc] = true;
    }
    // one null vector per free column: 1 there, -a[r][free] at the pivots
    let mut out = [Mat3::zeros(); 4];
    let free = (0..9).filter(|&j| !is_pivot[j]);
    for (m, f) in out.iter_mut().zip(free) {
        let mut v = Vec9::zeros();
        v[f] = 1.0;
        for (row, &pc) in a.iter().zip(pivot_col.iter()) {
            v[pc] = -row[f];
        }
        *m = mat3_from_row_major(&(v / libm::sqrt(v.norm_squared())));
    }
    Some(out)
}

/// Eigenvector of `m` for the (real, simple) eigenvalue `lambda`, by inverse
/// iteration; unit length.
fn eigenvector(m: &Mat10, lambda: f64) -> Option<Vec10> {
    // a tiny shift keeps the LU factor invertible when lambda is exact
    let shift = lambda + 1e-10 * (1.0 + lambda.abs());
    let lu = (m - Mat10::identity() * shift).lu();
    let mut v = Vec10::from_element(1.0);
    for _ in 0..3 {
        let w = lu.solve(&v)?;
        let n = libm::sqrt(w.norm_squared());
        if !(n.is_finite() && n > 0.0) {
            return None;
        }
        v = w / n;
    }
    Some(v)
}

/// The pairs flagged in `mask` (all when `None`) as unit bearings, skipping
/// pairs with a zero or non-finite bearing.
fn unit_pairs<'a>(
    fa: &'a [Vec3],
    fb: &'a [Vec3],
    mask: Option<&'a [bool]>,
) -> impl Iterator<Item = (Vec3, Vec3)> + 'a {
    fa.iter()
        .zip(fb)
        .enumerate()
        .filter(move |(i, _)| mask.is_none_or(|m| m.get(*i).copied().unwrap_or(false)))
        .filter_map(|(_, (pa, pb))| {
            Some((
                crate::bearing::normalised(pa)?,
                crate::bearing::normalised(pb)?,
            ))
        })
}

/// Least-squares essential matrix of many correspondences (8-point on the
/// normal equations), projected onto the essential manifold. Uses the
/// correspondences where `mask` is true (all when `mask` is `None`).
pub fn eight_point(fa: &[Vec3], fb: &[Vec3], mask: Option<&[bool]>) -> Option<Mat3> {
    let mut ata = Mat9::zeros();
    let mut count = 0usize;
    // unit bearings weight every correspondence alike
    for (na, nb) in unit_pairs(fa, fb, mask) {
        let row = epipolar_row(&na, &nb);
        ata += row * row.transpose();
        count += 1;
    }
    if count < 8 {
        return None;
    }
    let svd = ata.try_svd(false, true, f64::EPSILON, SVD_ITERS)?;
    let v_t = svd.v_t?;
    if svd.singular_values[7] <= 1e-14 * svd.singular_values[0].max(MIN_NORM) {
        return None; // null space of dimension > 1: degenerate configuration
    }
    let e = mat3_from_row_major(&v_t.row(8).transpose());
    project_to_essential(&e)
}

/// The four relative poses `T_b_a` (unit translation) of an essential matrix:
/// `(R1, t)`, `(R1, -t)`, `(R2, t)`, `(R2, -t)`.
pub fn decompose_essential(e: &Mat3) -> Result<[Se3; 4], Error> {
    if e.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite);
    }
    let svd = e
        .try_svd(true, true, f64::EPSILON, SVD_ITERS)
        .ok_or(Error::Degenerate)?;
    let (mut u, mut v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(Error::Degenerate),
    };
    if svd.singular_values[1] <= 1e-9 * svd.singular_values[0].max(MIN_NORM) {
        return Err(Error::Degenerate);
    }
    if u.determinant() < 0.0 {
        u = -u;
    }
    if v_t.determinant() < 0.0 {
        v_t = -v_t;
    }
    let w = Mat3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let r1 = So3::from_matrix(&(u * w * v_t)).ok_or(Error::Degenerate)?;
    let r2 = So3::from_matrix(&(u * w.transpose() * v_t)).ok_or(Error::Degenerate)?;
    let t: Vec3 = u.column(2).into_owned();
    Ok([
        Se3::new(r1, t),
        Se3::new(r1, -t),
        Se3::new(r2, t),
        Se3::new(r2, -t),
    ])
}

/// First-order angular (Sampson) epipolar error on the sphere: the
/// constraint `f_b^T E f_a` over the norm of its gradient with respect to
/// tangent perturbations of both unit bearings. Returns `(c, w)` with the
/// error `c / w`; `w = 0` for a pair on the epipoles.
fn sampson_parts(e: &Mat3, fa: &Vec3, fb: &Vec3) -> (f64, f64) {
    let c = fb.dot(&(e * fa));
    let ga = e.transpose() * fb;
    let gb = e * fa;
    let ga = ga - fa * fa.dot(&ga);
    let gb = gb - fb * fb.dot(&gb);
    (c, libm::sqrt(ga.norm_squared() + gb.norm_squared()))
}

/// First-order geometric (Sampson) epipolar error of a bearing pair on the
/// unit sphere (radians): the cost [`refine_relative_pose`] minimises.
/// 0 for a pair on the epipoles; infinite for non-finite input.
pub fn sampson_error(e: &Mat3, fa: &Vec3, fb: &Vec3) -> f64 {
    let (Some(na), Some(nb)) = (
        crate::bearing::normalised(fa),
        crate::bearing::normalised(fb),
    ) else {
        return f64::INFINITY;
    };
    let (c, w) = sampson_parts(e, &na, &nb);
    let r = if w > MIN_NORM { (c / w).abs() } else { 0.0 };
    if r.is_finite() {
        r
    } else {
        f64::INFINITY
    }
}

/// Two unit vectors completing `t` (unit) to an orthonormal basis.
fn tangent_basis(t: &Vec3) -> (Vec3, Vec3) {
    let helper = if t.x.abs() < 0.6 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let b1 = t.cross(&helper);
    let b1 = b1 / libm::sqrt(b1.norm_squared());
    (b1, t.cross(&b1))
}

/// Refine a relative pose `T_b_a` (the translation's direction only) by
/// Levenberg-Marquardt on the angular Sampson error of the pairs flagged in
/// `mask` (all when `None`), with `iterations` at most. The result has a unit
/// translation. `None` when fewer than 6 pairs are used or the pose is not
/// finite.
pub fn refine_relative_pose(
    pose_b_a: &Se3,
    fa: &[Vec3],
    fb: &[Vec3],
    mask: Option<&[bool]>,
    iterations: usize,
) -> Option<Se3> {
    type Mat5 = SMatrix<f64, 5, 5>;
    type Vec5 = SVector<f64, 5>;
    let cost_of = |pose: &Se3| {
        let e = essential_from_pose(pose);
        let mut cost = 0.0;
        for (na, nb) in unit_pairs(fa, fb, mask) {
            let (c, w) = sampson_parts(&e, &na, &nb);
            if w > MIN_NORM {
                cost += (c / w) * (c / w);
            }
        }
        cost
    };
    let t0 = crate::bearing::normalised(&pose_b_a.translation)?;
    let mut pose = Se3::new(pose_b_a.rotation, t0);
    if !pose.is_finite() {
        return None;
    }
    let mut cost = cost_of(&pose);
    let mut lambda = 1e-6;
    for _ in 0..iterations {
        let r = pose.rotation.matrix();
        let t = pose.translation;
        let e = hat(&t) * r;
        let (b1, b2) = tangent_basis(&t);
        // dE for rotation R <- exp(w) R and translation t <- t + b1 d1 + b2 d2
        let ht = hat(&t);
        let de: [Mat3; 5] = [
            ht * hat(&Vec3::x()) * r,
            ht * hat(&Vec3::y()) * r,
            ht * hat(&Vec3::z()) * r,
            hat(&b1) * r,
            hat(&b2) * r,
        ];
        let mut h = Mat5::zeros();
        let mut g = Vec5::zeros();
        let mut count = 0usize;
        for (na, nb) in unit_pairs(fa, fb, mask) {
            let (c, w) = sampson_parts(&e, &na, &nb);
            if !(w > MIN_NORM) {
                continue;
            }
            // the Sampson weight is held fixed within an iteration
            let j = Vec5::from_fn(|k, _| nb.dot(&(de[k] * na)) / w);
            h += j * j.transpose();
            g += j * (c / w);
            count += 1;
        }
        if count < 6 {
            return None;
        }
        // t is a unit vector and b1, b2 are orthogonal to it, so the new
        // translation has length >= 1 and always normalises
        let step = lm_step(&h, &g, &mut lambda, cost, |delta| {
            let rot = So3::exp(&Vec3::new(delta[0], delta[1], delta[2])) * pose.rotation;
            let tn = crate::bearing::normalised(&(t + b1 * delta[3] + b2 * delta[4]))?;
            let cand = Se3::new(rot, tn);
            let c = cost_of(&cand);
            Some((cand, c))
        });
        match step.apply(&mut pose, &mut cost) {
            Some(true) => {}
            Some(false) => break,
            None => return None,
        }
    }
    Some(pose)
}

/// Refine an essential matrix on the flagged pairs (Levenberg-Marquardt on
/// the angular Sampson error, parameterised by one of its decompositions).
pub fn refine_essential(e: &Mat3, fa: &[Vec3], fb: &[Vec3], mask: Option<&[bool]>) -> Option<Mat3> {
    let cands = decompose_essential(e).ok()?;
    let pose = refine_relative_pose(&cands[0], fa, fb, mask, 10)?;
    normalise_mat3(&essential_from_pose(&pose))
}

/// RANSAC estimator of the essential matrix from bearing pairs: 5-point
/// minimal solver, Levenberg-Marquardt refit on inliers (8-point when that
/// fails), [`epipolar_residual`]
/// (radians) as residual.
#[derive(Clone, Copy, Debug)]
pub struct EssentialEstimator<'a> {
    a: &'a [Vec3],
    b: &'a [Vec3],
}

impl<'a> EssentialEstimator<'a> {
    /// Estimator over `a[i] <-> b[i]`. Errors: different lengths
    /// ([`Error::LengthMismatch`]), a non-finite bearing ([`Error::NonFinite`]),
    /// a zero bearing ([`Error::Degenerate`]).
    pub fn new(a: &'a [Vec3], b: &'a [Vec3]) -> Result<Self, Error> {
        validate_pairs(a, b)?;
        Ok(Self { a, b })
    }
}

impl Estimator for EssentialEstimator<'_> {
    type Model = Mat3;
    const SAMPLE_SIZE: usize = 5;

    fn len(&self) -> usize {
        self.a.len()
    }

    fn fit_minimal(&self, sample: &[usize], out: &mut Models<Mat3>) {
        let Some((fa, fb)) = sample_pairs::<5, Vec3>(sample, self.a, self.b) else {
            return;
        };
        five_point(&fa, &fb, out);
    }

    fn residual(&self, model: &Mat3, i: usize) -> f64 {
        pair_residual(self.a, self.b, i, |x, y| epipolar_residual(model, x, y))
    }

    fn refine(&self, model: &Mat3, inliers: &[bool]) -> Option<Mat3> {
        refine_essential(model, self.a, self.b, Some(inliers))
            .or_else(|| eight_point(self.a, self.b, Some(inliers)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{random_pose, random_scene};
    use crate::Rng;

    fn same_up_to_sign(a: &Mat3, b: &Mat3) -> f64 {
        let a = normalise_mat3(a).unwrap();
        let b = normalise_mat3(b).unwrap();
        (a - b).norm().min((a + b).norm())
    }

    #[test]
    fn five_point_recovers_true_essential_exactly() {
        let mut rng = Rng::new(11);
        for trial in 0..50 {
            let pose = random_pose(&mut rng, 0.3, 1.0);
            let (fa, fb) = random_scene::<5>(&mut rng, &pose);
            let mut out = Models::new();
            five_point(&fa, &fb, &mut out);
            let truth = essential_from_pose(&pose);
            let best = out
                .iter()
                .map(|e| same_up_to_sign(e, &truth))
                .fold(f64::INFINITY, f64::min);
            assert!(
                best < 1e-9,
                "trial {trial}: {best:e} over {} sols",
                out.len()
            );
            for e in out.iter() {
                for (pa, pb) in fa.iter().zip(fb.iter()) {
                    assert!(epipolar_residual(e, pa, pb) < 1e-9);
                }
            }
        }
    }

    #[test]
    fn eight_point_and_decomposition() {
        let mut rng = Rng::new(5);
        let pose = random_pose(&mut rng, 0.3, 1.0);
        let (fa, fb) = random_scene::<30>(&mut rng, &pose);
        let e = eight_point(&fa, &fb, None).unwrap();
        let truth = essential_from_pose(&pose);
        assert!(same_up_to_sign(&e, &truth) < 1e-10);
        let cands = decompose_essential(&e).unwrap();
        let t_true = pose.translation.normalize();
        let found = cands.iter().any(|c| {
            (c.rotation.inverse() * pose.rotation).angle() < 1e-9
                && (c.translation - t_true).norm() < 1e-9
        });
        assert!(found);
        assert!(eight_point(&fa[..7], &fb[..7], None).is_none());
        assert!(decompose_essential(&Mat3::zeros()).is_err());
    }
}
