//! Bearing-vector helpers shared by the two-view and absolute-pose estimators.
//!
//! A bearing is a direction from a camera centre to a point, in that camera's
//! frame (`Camera::unproject` gives one). The estimators accept any finite,
//! non-zero 3-vector and normalise where the length matters, so normalised
//! image coordinates `(x, y)` work as `(x, y, 1)` ([`from_normalised`]).

use crate::geometry::{Vec2, Vec3};

/// Shortest vector accepted as a direction.
pub(crate) const MIN_NORM: f64 = 1e-12;

/// The bearing `(x, y, 1)` of normalised image coordinates (not unit length).
pub fn from_normalised(p: &Vec2) -> Vec3 {
    Vec3::new(p.x, p.y, 1.0)
}

/// Unit-length copy of `v`; `None` when `v` is not finite or (near) zero.
pub fn normalised(v: &Vec3) -> Option<Vec3> {
    if !is_finite(v) {
        return None;
    }
    let n = libm::sqrt(v.norm_squared());
    if n > MIN_NORM {
        Some(v / n)
    } else {
        None
    }
}

/// True when every component is finite.
pub fn is_finite(v: &Vec3) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite()
}

/// Angle between two directions in `[0, pi]` (robust near 0 and pi).
pub fn angle_between(a: &Vec3, b: &Vec3) -> f64 {
    libm::atan2(libm::sqrt(a.cross(b).norm_squared()), a.dot(b))
}

/// Validate a bearing correspondence set: equal lengths, all finite and
/// non-zero.
pub(crate) fn validate_pairs(a: &[Vec3], b: &[Vec3]) -> Result<(), crate::Error> {
    if a.len() != b.len() {
        return Err(crate::Error::LengthMismatch);
    }
    for v in a.iter().chain(b.iter()) {
        if !is_finite(v) {
            return Err(crate::Error::NonFinite);
        }
        if v.norm_squared() <= MIN_NORM * MIN_NORM {
            return Err(crate::Error::Degenerate);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_and_normalisation() {
        let a = Vec3::new(1.0, 0.0, 0.0);
        let b = Vec3::new(0.0, 2.0, 0.0);
        assert!((angle_between(&a, &b) - core::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!(angle_between(&a, &(a * 3.0)).abs() < 1e-15);
        assert!((angle_between(&a, &-a) - core::f64::consts::PI).abs() < 1e-15);
        assert!(normalised(&Vec3::zeros()).is_none());
        assert!(normalised(&Vec3::new(f64::NAN, 0.0, 1.0)).is_none());
        let f = from_normalised(&Vec2::new(0.1, -0.2));
        assert_eq!(f, Vec3::new(0.1, -0.2, 1.0));
        assert_eq!(
            validate_pairs(&[a], &[a, b]),
            Err(crate::Error::LengthMismatch)
        );
        assert_eq!(
            validate_pairs(&[a], &[Vec3::new(f64::INFINITY, 0.0, 0.0)]),
            Err(crate::Error::NonFinite)
        );
        assert_eq!(
            validate_pairs(&[a], &[Vec3::zeros()]),
            Err(crate::Error::Degenerate)
        );
    }
}
