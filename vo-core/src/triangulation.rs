//! Two-view triangulation of bearing pairs: midpoint and linear (DLT)
//! methods, with the parallax angle, cheirality and reprojection checks the
//! initialiser and the mapper need.
//!
//! The pose is `T_b_a` (`X_b = R X_a + t`); points come out in frame `a`.
//! Depths are ranges along the bearings (distance from the camera centre);
//! the inverse depth the agent sees is `1 / depth_a`.

use nalgebra::{SMatrix, Vector4};

use crate::bearing::{angle_between, normalised};
use crate::geometry::{hat, Se3, Vec3};

/// A triangulated point with its quality measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangulated {
    /// The point in frame `a`.
    pub point_a: Vec3,
    /// Signed range from camera `a` along its bearing (negative: behind).
    pub depth_a: f64,
    /// Signed range from camera `b` along its bearing.
    pub depth_b: f64,
    /// Angle between the two viewing rays (radians).
    pub parallax: f64,
    /// Largest angle between an input bearing and the direction to the
    /// triangulated point in that view (radians).
    pub reprojection: f64,
}

impl Triangulated {
    /// Inverse range from camera `a` (0 for a point behind or at infinity).
    pub fn inverse_depth_a(&self) -> f64 {
        if self.depth_a > 0.0 && self.depth_a.is_finite() {
            1.0 / self.depth_a
        } else {
            0.0
        }
    }

    /// True when the point is in front of both cameras, seen with at least
    /// `min_parallax` rad of parallax and reprojects within `max_error` rad.
    pub fn is_good(&self, min_parallax: f64, max_error: f64) -> bool {
        self.depth_a > 0.0
            && self.depth_b > 0.0
            && self.parallax >= min_parallax
            && self.reprojection <= max_error
    }
}

/// Parallax angle of a bearing pair under `pose_b_a`: the angle between the
/// two rays expressed in frame `a` (independent of the translation).
pub fn parallax(pose_b_a: &Se3, fa: &Vec3, fb: &Vec3) -> f64 {
    let g = pose_b_a.rotation.inverse().act(fb);
    angle_between(fa, &g)
}

/// Quality measures of a point `p_a` for the bearings `fa`, `fb` (unit).
fn measure(pose_b_a: &Se3, fa: &Vec3, fb: &Vec3, p_a: Vec3) -> Option<Triangulated> {
    let p_b = pose_b_a.transform(&p_a);
    if !(crate::bearing::is_finite(&p_a) && crate::bearing::is_finite(&p_b)) {
        return None;
    }
    let depth_a = fa.dot(&p_a);
    let depth_b = fb.dot(&p_b);
    let reprojection = angle_between(fa, &p_a).max(angle_between(fb, &p_b));
    Some(Triangulated {
        point_a: p_a,
        depth_a,
        depth_b,
        parallax: parallax(pose_b_a, fa, fb),
        reprojection,
    })
}

/// Midpoint triangulation: the point halfway between the closest points of
/// the two rays. `None` for (near-)parallel rays or non-finite input.
pub fn triangulate_midpoint(pose_b_a: &Se3, fa: &Vec3, fb: &Vec3) -> Option<Triangulated> {
    let fa = normalised(fa)?;
    let fb = normalised(fb)?;
    let r_inv = pose_b_a.rotation.inverse();
    let c = -r_inv.act(&pose_b_a.translation); // centre of b in frame a
    let g = r_inv.act(&fb);
    // minimise |s fa - (c + u g)|^2 over the ray parameters s, u
    let b = fa.dot(&g);
    let d = fa.dot(&c);
    let e = g.dot(&c);
    let den = 1.0 - b * b;
    if !(den > 1e-14) {
        return None;
    }
    let s = (d - b * e) / den;
    let u = (b * d - e) / den;
    let p = (fa * s + c + g * u) * 0.5;
    measure(pose_b_a, &fa, &fb, p)
}

/// Linear (DLT) triangulation from the cross-product constraints
/// `fa x X_a = 0`, `fb x (R X_a + t) = 0`, solved by SVD. `None` for a point
/// at infinity or a failed decomposition.
pub fn triangulate_dlt(pose_b_a: &Se3, fa: &Vec3, fb: &Vec3) -> Option<Triangulated> {
    let fa = normalised(fa)?;
    let fb = normalised(fb)?;
    let r = pose_b_a.rotation.matrix();
    let t = pose_b_a.translation;
    let ha = hat(&fa);
    let hb = hat(&fb);
    let hbr = hb * r;
    let hbt = hb * t;
    let mut a = SMatrix::<f64, 6, 4>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            a[(i, j)] = ha[(i, j)];
            a[(3 + i, j)] = hbr[(i, j)];
        }
        a[(3 + i, 3)] = hbt[i];
    }
    let svd = a.try_svd(false, true, f64::EPSILON, 200)?;
    let v_t = svd.v_t?;
    let x: Vector4<f64> = v_t.row(3).transpose();
    if !(x[3].abs() > 1e-12 * libm::sqrt(x.norm_squared())) {
        return None;
    }
    let p = Vec3::new(x[0], x[1], x[2]) / x[3];
    measure(pose_b_a, &fa, &fb, p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{random_pose, random_scene_points};
    use crate::Rng;

    #[test]
    fn both_methods_recover_exact_points() {
        let mut rng = Rng::new(21);
        for _ in 0..20 {
            let pose = random_pose(&mut rng, 0.3, 0.5);
            let (fa, fb, pts) = random_scene_points::<20>(&mut rng, &pose);
            for i in 0..20 {
                for tri in [
                    triangulate_midpoint(&pose, &fa[i], &fb[i]).unwrap(),
                    triangulate_dlt(&pose, &fa[i], &fb[i]).unwrap(),
                ] {
                    assert!((tri.point_a - pts[i]).norm() < 1e-9 * pts[i].norm());
                    assert!((tri.depth_a - pts[i].norm()).abs() < 1e-9 * pts[i].norm());
                    assert!(tri.depth_b > 0.0);
                    assert!(tri.reprojection < 1e-9);
                    assert!((tri.inverse_depth_a() - 1.0 / pts[i].norm()).abs() < 1e-9);
                    // parallax equals the angle subtended by the baseline
                    let cb = pose.inverse().translation;
                    let expect = angle_between(&pts[i], &(pts[i] - cb));
                    assert!((tri.parallax - expect).abs() < 1e-9);
                    assert!(tri.is_good(expect * 0.5, 1e-6));
                }
            }
        }
    }

    #[test]
    fn behind_parallel_and_nan() {
        let pose = Se3::new(crate::So3::identity(), Vec3::new(-1.0, 0.0, 0.0));
        let p = Vec3::new(0.5, 0.2, 4.0);
        let fa = p.normalize();
        let fb = pose.transform(&p).normalize();
        // flipped bearings triangulate behind both cameras
        let t = triangulate_midpoint(&pose, &-fa, &-fb).unwrap();
        assert!(t.depth_a < 0.0 && t.depth_b < 0.0 && !t.is_good(0.0, 1.0));
        assert_eq!(t.inverse_depth_a(), 0.0);
        // identical rays under pure rotation: parallel, no point
        let rot = Se3::new(crate::So3::exp(&Vec3::new(0.0, 0.1, 0.0)), Vec3::zeros());
        let fr = rot.transform(&fa);
        assert!(triangulate_midpoint(&rot, &fa, &fr).is_none());
        let nan = Vec3::new(f64::NAN, 0.0, 1.0);
        assert!(triangulate_midpoint(&pose, &nan, &fb).is_none());
        assert!(triangulate_dlt(&pose, &fa, &nan).is_none());
        assert!(triangulate_dlt(&pose, &Vec3::zeros(), &fb).is_none());
    }
}
