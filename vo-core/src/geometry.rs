//! Rigid and similarity transforms: SO(3), SE(3), Sim(3) on nalgebra.
//!
//! Conventions: quaternions are Hamilton, stored by nalgebra; tangent vectors of
//! SE(3) are `[rho (translation part), phi (rotation part)]`. Every
//! transcendental function goes through `libm` so that results are identical on
//! the host and on the firmware target.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector2, Vector3, Vector6};

/// 2-vector of f64 (pixels, normalised image coordinates).
pub type Vec2 = Vector2<f64>;
/// 3-vector of f64 (points, translations, rotation vectors).
pub type Vec3 = Vector3<f64>;
/// 6-vector of f64 (SE(3) tangent: translation part first).
pub type Vec6 = Vector6<f64>;
/// 3x3 matrix of f64.
pub type Mat3 = Matrix3<f64>;

/// Below this angle (radians) closed forms switch to their Taylor expansions.
const SMALL_ANGLE: f64 = 1e-8;

/// Skew-symmetric matrix of `v`: `hat(v) * w == v.cross(&w)`.
pub fn hat(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// A 3D rotation, stored as a unit quaternion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct So3 {
    q: UnitQuaternion<f64>,
}

impl Default for So3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl So3 {
    /// The identity rotation.
    pub fn identity() -> Self {
        Self {
            q: UnitQuaternion::identity(),
        }
    }

    /// Rotation from a quaternion given as `(x, y, z, w)`; normalises it.
    ///
    /// Returns `None` when a component is not finite or the norm is zero
    /// (callers that must reject non-unit input check the norm themselves).
    pub fn from_quaternion_xyzw(x: f64, y: f64, z: f64, w: f64) -> Option<Self> {
        if !(x.is_finite() && y.is_finite() && z.is_finite() && w.is_finite()) {
            return None;
        }
        let n2 = x * x + y * y + z * z + w * w;
        if n2 < 1e-24 {
            return None;
        }
        let n = libm::sqrt(n2);
        Some(Self {
            q: UnitQuaternion::new_unchecked(Quaternion::new(w / n, x / n, y / n, z / n)),
        })
    }

    /// The quaternion as `[x, y, z, w]` with `w >= 0`.
    pub fn quaternion_xyzw(&self) -> [f64; 4] {
        let c = self.q.quaternion().coords; // nalgebra stores (i, j, k, w)
        if c.w < 0.0 {
            [-c.x, -c.y, -c.z, -c.w]
        } else {
            [c.x, c.y, c.z, c.w]
        }
    }

    /// Exponential map: rotation of angle `|w|` about `w / |w|`.
    pub fn exp(w: &Vec3) -> Self {
        let theta2 = w.norm_squared();
        let theta = libm::sqrt(theta2);
        let (real, k) = if theta < SMALL_ANGLE {
            // sin(t/2)/t ~ 1/2 - t^2/48
            (1.0 - theta2 / 8.0, 0.5 - theta2 / 48.0)
        } else {
            let half = 0.5 * theta;
            (libm::cos(half), libm::sin(half) / theta)
        };
        let q = Quaternion::new(real, k * w.x, k * w.y, k * w.z);
        Self {
            q: UnitQuaternion::new_normalize(q),
        }
    }

    /// Logarithm map: the rotation vector (axis * angle, angle in `[0, pi]`).
    pub fn log(&self) -> Vec3 {
        let [x, y, z, w] = self.quaternion_xyzw();
        let v = Vec3::new(x, y, z);
        let n = v.norm();
        if n < SMALL_ANGLE {
            // theta ~ 2 n / w for tiny angles
            return v * (2.0 / w.max(1e-300));
        }
        let theta = 2.0 * libm::atan2(n, w);
        v * (theta / n)
    }

    /// Rotation from a (near-)orthonormal matrix (Shepperd's method).
    pub fn from_matrix(m: &Mat3) -> Option<Self> {
        if m.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let tr = m[(0, 0)] + m[(1, 1)] + m[(2, 2)];
        let (w, x, y, z);
        if tr > 0.0 {
            let s = libm::sqrt(tr + 1.0) * 2.0;
            w = 0.25 * s;
            x = (m[(2, 1)] - m[(1, 2)]) / s;
            y = (m[(0, 2)] - m[(2, 0)]) / s;
            z = (m[(1, 0)] - m[(0, 1)]) / s;
        } else if m[(0, 0)] > m[(1, 1)] && m[(0, 0)] > m[(2, 2)] {
            let s = libm::sqrt(1.0 + m[(0, 0)] - m[(1, 1)] - m[(2, 2)]) * 2.0;
            w = (m[(2, 1)] - m[(1, 2)]) / s;
            x = 0.25 * s;
            y = (m[(0, 1)] + m[(1, 0)]) / s;
            z = (m[(0, 2)] + m[(2, 0)]) / s;
        } else if m[(1, 1)] > m[(2, 2)] {
            let s = libm::sqrt(1.0 + m[(1, 1)] - m[(0, 0)] - m[(2, 2)]) * 2.0;
            w = (m[(0, 2)] - m[(2, 0)]) / s;
            x = (m[(0, 1)] + m[(1, 0)]) / s;
            y = 0.25 * s;
            z = (m[(1, 2)] + m[(2, 1)]) / s;
        } else {
            let s = libm::sqrt(1.0 + m[(2, 2)] - m[(0, 0)] - m[(1, 1)]) * 2.0;
            w = (m[(1, 0)] - m[(0, 1)]) / s;
            x = (m[(0, 2)] + m[(2, 0)]) / s;
            y = (m[(1, 2)] + m[(2, 1)]) / s;
            z = 0.25 * s;
        }
        Self::from_quaternion_xyzw(x, y, z, w)
    }

    /// The rotation matrix.
    pub fn matrix(&self) -> Mat3 {
        self.q.to_rotation_matrix().into_inner()
    }

    /// The underlying nalgebra unit quaternion.
    pub fn unit_quaternion(&self) -> &UnitQuaternion<f64> {
        &self.q
    }

    /// Inverse rotation.
    pub fn inverse(&self) -> Self {
        Self {
            q: self.q.inverse(),
        }
    }

    /// Rotate a vector.
    pub fn act(&self, v: &Vec3) -> Vec3 {
        self.q * v
    }

    /// Geodesic interpolation: `t = 0` gives `self`, `t = 1` gives `other`.
    pub fn interpolate(&self, other: &Self, t: f64) -> Self {
        let d = (self.inverse() * *other).log();
        *self * Self::exp(&(d * t))
    }

    /// Angle of this rotation in radians, in `[0, pi]`.
    pub fn angle(&self) -> f64 {
        self.log().norm()
    }

    /// Re-normalise the quaternion (after long chains of products).
    pub fn renormalized(&self) -> Self {
        let c = self.q.quaternion().coords;
        Self::from_quaternion_xyzw(c.x, c.y, c.z, c.w).unwrap_or_default()
    }
}

impl core::ops::Mul for So3 {
    type Output = So3;
    fn mul(self, rhs: So3) -> So3 {
        // nalgebra's unit-quaternion product does not renormalise: rounding
        // drift compounds through chains such as the constant-velocity
        // prediction `pose * (prev^-1 * pose)` (norm error grows ~2.4x per
        // frame) until `act` is no longer a rotation, so renormalise here.
        let c = (self.q * rhs.q).into_inner().coords;
        let n2 = c.x * c.x + c.y * c.y + c.z * c.z + c.w * c.w;
        let inv = 1.0 / libm::sqrt(n2);
        So3 {
            q: UnitQuaternion::new_unchecked(Quaternion::new(
                c.w * inv,
                c.x * inv,
                c.y * inv,
                c.z * inv,
            )),
        }
    }
}

/// A rigid transform `p -> R p + t`.
///
/// A pose `T_a_b` maps points from frame `b` into frame `a`; camera poses in
/// trajectories are `T_world_cam`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Se3 {
    /// Rotation part.
    pub rotation: So3,
    /// Translation part.
    pub translation: Vec3,
}

/// The `V` matrix of the SE(3)/Sim(3) exponential (left Jacobian of SO(3)).
fn so3_left_jacobian(phi: &Vec3) -> Mat3 {
    let theta2 = phi.norm_squared();
    let k = hat(phi);
    let k2 = k * k;
    if theta2 < SMALL_ANGLE * SMALL_ANGLE * 1e4 {
        Mat3::identity() + k * 0.5 + k2 * (1.0 / 6.0)
    } else {
        let theta = libm::sqrt(theta2);
        let a = (1.0 - libm::cos(theta)) / theta2;
        let b = (theta - libm::sin(theta)) / (theta2 * theta);
        Mat3::identity() + k * a + k2 * b
    }
}

/// Inverse of [`so3_left_jacobian`].
fn so3_left_jacobian_inv(phi: &Vec3) -> Mat3 {
    let theta2 = phi.norm_squared();
    let k = hat(phi);
    let k2 = k * k;
    if theta2 < SMALL_ANGLE * SMALL_ANGLE * 1e4 {
        Mat3::identity() - k * 0.5 + k2 * (1.0 / 12.0)
    } else {
        let theta = libm::sqrt(theta2);
        let half = 0.5 * theta;
        let c = (1.0 - half * libm::cos(half) / libm::sin(half)) / theta2;
        Mat3::identity() - k * 0.5 + k2 * c
    }
}

impl Se3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Self::default()
    }

    /// From rotation and translation.
    pub fn new(rotation: So3, translation: Vec3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// From a row-major 3x4 matrix `[R | t]` (the KITTI pose line).
    pub fn from_matrix3x4(m: &[f64; 12]) -> Option<Self> {
        let r = Mat3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
        let rotation = So3::from_matrix(&r)?;
        let translation = Vec3::new(m[3], m[7], m[11]);
        if !translation.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Self::new(rotation, translation))
    }

    /// Row-major 3x4 matrix `[R | t]`.
    pub fn to_matrix3x4(&self) -> [f64; 12] {
        let r = self.rotation.matrix();
        let t = self.translation;
        [
            r[(0, 0)],
            r[(0, 1)],
            r[(0, 2)],
            t.x,
            r[(1, 0)],
            r[(1, 1)],
            r[(1, 2)],
            t.y,
            r[(2, 0)],
            r[(2, 1)],
            r[(2, 2)],
            t.z,
        ]
    }

    /// `[tx, ty, tz, qx, qy, qz, qw]` (the TUM trajectory line without time).
    pub fn to_array7(&self) -> [f64; 7] {
        let q = self.rotation.quaternion_xyzw();
        let t = self.translation;
        [t.x, t.y, t.z, q[0], q[1], q[2], q[3]]
    }

    /// Exponential map of a twist `[rho, phi]`.
    pub fn exp(xi: &Vec6) -> Self {
        let rho = Vec3::new(xi[0], xi[1], xi[2]);
        let phi = Vec3::new(xi[3], xi[4], xi[5]);
        Self::new(So3::exp(&phi), so3_left_jacobian(&phi) * rho)
    }

    /// Logarithm map: the twist `[rho, phi]`.
    pub fn log(&self) -> Vec6 {
        let phi = self.rotation.log();
        let rho = so3_left_jacobian_inv(&phi) * self.translation;
        Vec6::new(rho.x, rho.y, rho.z, phi.x, phi.y, phi.z)
    }

    /// Inverse transform.
    pub fn inverse(&self) -> Self {
        let r_inv = self.rotation.inverse();
        Self::new(r_inv, -r_inv.act(&self.translation))
    }

    /// Apply to a point.
    pub fn transform(&self, p: &Vec3) -> Vec3 {
        self.rotation.act(p) + self.translation
    }

    /// Geodesic interpolation on SE(3): `t = 0` gives `self`, `t = 1` gives `other`.
    pub fn interpolate(&self, other: &Self, t: f64) -> Self {
        let d = (self.inverse() * *other).log();
        *self * Self::exp(&(d * t))
    }

    /// Interpolation as used for trajectories: slerp the rotation, lerp the
    /// translation (independent of the path's screw motion).
    pub fn interpolate_decoupled(&self, other: &Self, t: f64) -> Self {
        Self::new(
            self.rotation.interpolate(&other.rotation, t),
            self.translation + (other.translation - self.translation) * t,
        )
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array7().iter().all(|v| v.is_finite())
    }
}

impl core::ops::Mul for Se3 {
    type Output = Se3;
    fn mul(self, rhs: Se3) -> Se3 {
        Se3::new(
            self.rotation * rhs.rotation,
            self.rotation.act(&rhs.translation) + self.translation,
        )
    }
}

/// A similarity transform `p -> s R p + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sim3 {
    /// Scale `s > 0`.
    pub scale: f64,
    /// Rotation part.
    pub rotation: So3,
    /// Translation part.
    pub translation: Vec3,
}

impl Default for Sim3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Sim3 {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            scale: 1.0,
            rotation: So3::identity(),
            translation: Vec3::zeros(),
        }
    }

    /// From scale, rotation and translation.
    pub fn new(scale: f64, rotation: So3, translation: Vec3) -> Self {
        Self {
            scale,
            rotation,
            translation,
        }
    }

    /// Apply to a point.
    pub fn transform(&self, p: &Vec3) -> Vec3 {
        self.rotation.act(p) * self.scale + self.translation
    }

    /// Apply to a pose `T_world_cam`: rotates and scales the position, rotates
    /// the orientation.
    pub fn transform_pose(&self, pose: &Se3) -> Se3 {
        Se3::new(
            self.rotation * pose.rotation,
            self.transform(&pose.translation),
        )
    }

    /// Inverse transform.
    pub fn inverse(&self) -> Self {
        let r_inv = self.rotation.inverse();
        let s_inv = 1.0 / self.scale;
        Self::new(s_inv, r_inv, -(r_inv.act(&self.translation) * s_inv))
    }

    /// The rigid part (scale dropped).
    pub fn to_se3(&self) -> Se3 {
        Se3::new(self.rotation, self.translation)
    }
}

impl core::ops::Mul for Sim3 {
    type Output = Sim3;
    fn mul(self, rhs: Sim3) -> Sim3 {
        Sim3::new(
            self.scale * rhs.scale,
            self.rotation * rhs.rotation,
            self.rotation.act(&rhs.translation) * self.scale + self.translation,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn so3_exp_log_round_trip() {
        for w in [
            Vec3::new(0.1, -0.2, 0.3),
            Vec3::new(1e-10, 0.0, -2e-10),
            Vec3::new(3.0, 0.1, 0.0),
            Vec3::zeros(),
        ] {
            let r = So3::exp(&w);
            let back = r.log();
            assert!((back - w).norm() < 1e-12, "{w:?} -> {back:?}");
        }
    }

    #[test]
    fn so3_matrix_round_trip_and_orthonormal() {
        let r = So3::exp(&Vec3::new(0.4, 1.2, -2.5));
        let m = r.matrix();
        assert!((m.transpose() * m - Mat3::identity()).norm() < 1e-12);
        assert!(close(m.determinant(), 1.0, 1e-12));
        let r2 = So3::from_matrix(&m).unwrap();
        assert!((r2.matrix() - m).norm() < 1e-12);
        // the rotation matrix of exp(w) equals the Rodrigues formula
        let w = Vec3::new(0.4, 1.2, -2.5);
        let th = w.norm();
        let k = hat(&(w / th));
        let rod = Mat3::identity() + k * th.sin() + k * k * (1.0 - th.cos());
        assert!((rod - m).norm() < 1e-12);
    }

    #[test]
    fn se3_exp_log_inverse_compose() {
        let xi = Vec6::new(0.5, -1.0, 2.0, 0.3, -0.1, 0.7);
        let t = Se3::exp(&xi);
        assert!((t.log() - xi).norm() < 1e-12);
        let p = Vec3::new(1.0, 2.0, 3.0);
        let id = t * t.inverse();
        assert!((id.transform(&p) - p).norm() < 1e-12);
        let t2 = Se3::exp(&Vec6::new(0.1, 0.2, 0.3, -0.4, 0.5, 0.6));
        let lhs = (t * t2).transform(&p);
        let rhs = t.transform(&t2.transform(&p));
        assert!((lhs - rhs).norm() < 1e-12);
        // small twist: first-order behaviour
        let tiny = Vec6::new(1e-9, 0.0, 0.0, 0.0, 1e-9, 0.0);
        assert!((Se3::exp(&tiny).log() - tiny).norm() < 1e-20);
    }

    #[test]
    fn se3_matrix3x4_round_trip() {
        let t = Se3::exp(&Vec6::new(0.5, -1.0, 2.0, 0.3, -0.1, 0.7));
        let m = t.to_matrix3x4();
        let back = Se3::from_matrix3x4(&m).unwrap();
        assert!((back.log() - t.log()).norm() < 1e-12);
        let mut bad = m;
        bad[3] = f64::NAN;
        assert!(Se3::from_matrix3x4(&bad).is_none());
    }

    #[test]
    fn interpolation_end_points_and_midpoint() {
        let a = Se3::exp(&Vec6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0));
        let b = Se3::exp(&Vec6::new(2.0, 0.0, 0.0, 0.0, 0.0, 1.0));
        let m = a.interpolate(&b, 0.5);
        assert!((m.rotation.angle() - 0.5).abs() < 1e-12);
        assert!((a.interpolate(&b, 1.0).log() - b.log()).norm() < 1e-12);
        let d = a.interpolate_decoupled(&b, 0.25);
        assert!((d.translation - b.translation * 0.25).norm() < 1e-12);
        assert!((d.rotation.angle() - 0.25).abs() < 1e-12);
    }

    #[test]
    fn sim3_inverse_and_compose() {
        let s = Sim3::new(
            2.5,
            So3::exp(&Vec3::new(0.1, 0.2, -0.3)),
            Vec3::new(1.0, -2.0, 0.5),
        );
        let p = Vec3::new(0.3, 0.4, 0.5);
        assert!(((s * s.inverse()).transform(&p) - p).norm() < 1e-12);
        assert!((s.inverse().transform(&s.transform(&p)) - p).norm() < 1e-12);
    }

    #[test]
    fn constant_velocity_chain_stays_a_rotation() {
        // pose_{k+1} = pose_k * (pose_{k-1}^-1 * pose_k): without
        // renormalisation the quaternion norm error grows ~2.4x per step and
        // `act` stops being a rotation within ~40 steps (the old VO collapse)
        let mut prev = Se3::new(So3::exp(&Vec3::new(0.01, 0.2, -0.03)), Vec3::zeros());
        let mut pose = Se3::new(
            So3::exp(&Vec3::new(0.012, 0.203, -0.031)),
            Vec3::new(0.0, 0.0, 0.1),
        );
        for _ in 0..200 {
            let next = pose * (prev.inverse() * pose);
            prev = pose;
            pose = next;
        }
        let q = pose.rotation.quaternion_xyzw();
        let n2: f64 = q.iter().map(|v| v * v).sum();
        assert!((n2 - 1.0).abs() < 1e-12, "norm^2 {n2}");
        let v = Vec3::new(0.3, -0.2, 1.0);
        let d = pose.rotation.act(&v) - pose.rotation.matrix() * v;
        assert!(d.norm() < 1e-12);
        assert!((pose.rotation.act(&v).norm() - v.norm()).abs() < 1e-12);
    }

    #[test]
    fn quaternion_rejects_nan_and_zero() {
        assert!(So3::from_quaternion_xyzw(f64::NAN, 0.0, 0.0, 1.0).is_none());
        assert!(So3::from_quaternion_xyzw(0.0, 0.0, 0.0, 0.0).is_none());
        let q = So3::from_quaternion_xyzw(0.0, 0.0, 0.0, -2.0).unwrap();
        assert_eq!(q.quaternion_xyzw(), [0.0, 0.0, 0.0, 1.0]);
    }
}
