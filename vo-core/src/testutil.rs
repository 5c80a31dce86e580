//! Synthetic scenes with exact ground truth for the geometry tests and
//! benchmarks (other crates: the `testscene` feature).

use crate::geometry::{Se3, So3, Vec3};
use crate::Rng;

/// A random relative pose `T_b_a`: rotation angle up to `rot` rad about a
/// random axis, translation of length `trans` in a random direction.
pub fn random_pose(rng: &mut Rng, rot: f64, trans: f64) -> Se3 {
    let axis = random_unit(rng);
    let r = So3::exp(&(axis * rng.uniform_range(0.2 * rot, rot)));
    Se3::new(r, random_unit(rng) * trans)
}

/// A uniformly random unit vector.
pub fn random_unit(rng: &mut Rng) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.uniform_range(-1.0, 1.0),
            rng.uniform_range(-1.0, 1.0),
            rng.uniform_range(-1.0, 1.0),
        );
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

/// A random point of frame `a` in front of both cameras (z in 2..8 m,
/// within about a 60 degree field of view of camera a).
pub fn random_point(rng: &mut Rng, pose_b_a: &Se3) -> Vec3 {
    loop {
        let z = rng.uniform_range(2.0, 8.0);
        let p = Vec3::new(
            rng.uniform_range(-0.6, 0.6) * z,
            rng.uniform_range(-0.6, 0.6) * z,
            z,
        );
        if pose_b_a.transform(&p).z > 0.5 {
            return p;
        }
    }
}

/// `N` random points and their unit bearings in both views.
pub fn random_scene<const N: usize>(rng: &mut Rng, pose_b_a: &Se3) -> ([Vec3; N], [Vec3; N]) {
    let (a, b, _) = random_scene_points::<N>(rng, pose_b_a);
    (a, b)
}

/// `N` random points (frame a) with their unit bearings in both views.
pub fn random_scene_points<const N: usize>(
    rng: &mut Rng,
    pose_b_a: &Se3,
) -> ([Vec3; N], [Vec3; N], [Vec3; N]) {
    let mut fa = [Vec3::zeros(); N];
    let mut fb = [Vec3::zeros(); N];
    let mut pts = [Vec3::zeros(); N];
    for i in 0..N {
        let p = random_point(rng, pose_b_a);
        pts[i] = p;
        fa[i] = p.normalize();
        fb[i] = pose_b_a.transform(&p).normalize();
    }
    (fa, fb, pts)
}

/// Perturb a unit bearing by a Gaussian angular error of `sigma` rad.
pub fn noisy(rng: &mut Rng, f: &Vec3, sigma: f64) -> Vec3 {
    let d = Vec3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()) * sigma;
    let d = d - f * f.dot(&d);
    (f + d).normalize()
}
