//! Umeyama least-squares alignment of two point sets (SE(3) or Sim(3)).
//!
//! The single implementation shared by the RL reward (host-train) and the
//! trajectory evaluator, so both measure the same thing.

use crate::error::Error;
use crate::geometry::{Mat3, Sim3, So3, Vec3};

/// Least-squares transform mapping `src[i]` onto `dst[i]` (Umeyama 1991).
///
/// With `with_scale` the result is a full Sim(3); otherwise the scale is 1
/// (SE(3) alignment). The reflection case is fixed so the rotation always has
/// determinant +1.
///
/// Errors: different lengths or fewer than two pairs
/// ([`Error::NotEnoughPoints`]), non-finite input ([`Error::NonFinite`]), all
/// source points equal or the SVD failing ([`Error::Degenerate`]).
pub fn umeyama(src: &[Vec3], dst: &[Vec3], with_scale: bool) -> Result<Sim3, Error> {
    if src.len() != dst.len() || src.len() < 2 {
        return Err(Error::NotEnoughPoints);
    }
    if src
        .iter()
        .chain(dst.iter())
        .any(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(Error::NonFinite);
    }
    let n = src.len() as f64;
    let mu_s = src.iter().fold(Vec3::zeros(), |a, p| a + p) / n;
    let mu_d = dst.iter().fold(Vec3::zeros(), |a, p| a + p) / n;
    let mut cov = Mat3::zeros();
    let mut var_s = 0.0;
    for (s, d) in src.iter().zip(dst.iter()) {
        let ds = s - mu_s;
        let dd = d - mu_d;
        cov += dd * ds.transpose();
        var_s += ds.norm_squared();
    }
    cov /= n;
    var_s /= n;
    if var_s <= 1e-300 {
        return Err(Error::Degenerate);
    }
    let svd = cov
        .try_svd(true, true, 1e-15, 200)
        .ok_or(Error::Degenerate)?;
    let (u, v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(Error::Degenerate),
    };
    let mut s_diag = Vec3::new(1.0, 1.0, 1.0);
    if u.determinant() * v_t.determinant() < 0.0 {
        // reflection: flip the axis of the smallest singular value
        let mut min_i = 0;
        for i in 1..3 {
            if svd.singular_values[i] < svd.singular_values[min_i] {
                min_i = i;
            }
        }
        s_diag[min_i] = -1.0;
    }
    let r = u * Mat3::from_diagonal(&s_diag) * v_t;
    let rotation = So3::from_matrix(&r).ok_or(Error::Degenerate)?;
    let scale = if with_scale {
        let trace: f64 = (0..3).map(|i| svd.singular_values[i] * s_diag[i]).sum();
        trace / var_s
    } else {
        1.0
    };
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::Degenerate);
    }
    let translation = mu_d - rotation.act(&mu_s) * scale;
    Ok(Sim3::new(scale, rotation, translation))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points() -> [Vec3; 6] {
        [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.2, 0.0),
            Vec3::new(0.3, 1.5, 0.1),
            Vec3::new(-0.7, 0.4, 2.0),
            Vec3::new(2.0, -1.0, 0.5),
            Vec3::new(0.1, 0.9, -1.2),
        ]
    }

    #[test]
    fn recovers_known_sim3() {
        let truth = Sim3::new(
            0.37,
            So3::exp(&Vec3::new(0.3, -1.1, 2.0)),
            Vec3::new(4.0, -1.0, 2.0),
        );
        let src = points();
        let dst = src.map(|p| truth.transform(&p));
        let est = umeyama(&src, &dst, true).unwrap();
        assert!((est.scale - truth.scale).abs() < 1e-12);
        assert!((est.translation - truth.translation).norm() < 1e-12);
        assert!((est.rotation.matrix() - truth.rotation.matrix()).norm() < 1e-12);
        let se3 = umeyama(&src, &src.map(|p| truth.to_se3().transform(&p)), false).unwrap();
        assert_eq!(se3.scale, 1.0);
        assert!((se3.rotation.matrix() - truth.rotation.matrix()).norm() < 1e-12);
    }

    #[test]
    fn reflection_is_fixed() {
        let src = points();
        // a mirrored copy: the best proper rotation must still have det +1
        let dst = src.map(|p| Vec3::new(-p.x, p.y, p.z));
        let est = umeyama(&src, &dst, true).unwrap();
        assert!((est.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn errors() {
        let p = points();
        assert_eq!(umeyama(&p[..1], &p[..1], true), Err(Error::NotEnoughPoints));
        assert_eq!(umeyama(&p[..3], &p[..2], true), Err(Error::NotEnoughPoints));
        let same = [Vec3::new(1.0, 1.0, 1.0); 4];
        assert_eq!(umeyama(&same, &p[..4], true), Err(Error::Degenerate));
        let mut nan = p;
        nan[2].y = f64::NAN;
        assert_eq!(umeyama(&nan, &p, true), Err(Error::NonFinite));
    }
}
