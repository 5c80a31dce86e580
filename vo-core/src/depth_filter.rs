//! Depth estimation of new features: an SVO-style inverse-depth filter.
//!
//! A seed is a bearing in its reference frame with a Gaussian over its inverse
//! depth. Each later frame's observation is triangulated against the reference
//! and fused, weighted by the depth uncertainty one pixel of error causes at
//! that baseline (Vogiatzis and Hernandez's model without the outlier mixture;
//! inconsistent measurements are counted instead and end the seed).

use crate::geometry::{Se3, Vec3};

/// An inverse-depth estimate of a feature.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seed {
    /// Pose of the reference frame `T_world_ref`.
    pub t_w_ref: Se3,
    /// Unit bearing of the feature in the reference frame.
    pub bearing: Vec3,
    /// Mean inverse depth (along the bearing).
    pub mu: f64,
    /// Variance of the inverse depth.
    pub sigma2: f64,
    /// Inverse-depth range of the scene (1 / minimum depth).
    pub z_range: f64,
    /// Fused measurements.
    pub updates: u16,
    /// Rejected (inconsistent) measurements.
    pub outliers: u16,
}

/// Outcome of one seed update.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeedUpdate {
    /// The measurement was fused.
    Fused,
    /// Too little parallax to say anything: nothing changed.
    NoParallax,
    /// The measurement was inconsistent with the estimate.
    Outlier,
}

impl Seed {
    /// A new seed at mean depth `depth_mean` with the scene's minimum depth.
    pub fn new(t_w_ref: Se3, bearing: Vec3, depth_mean: f64, depth_min: f64) -> Self {
        let z_range = 1.0 / depth_min.max(1e-3);
        Self {
            t_w_ref,
            bearing,
            mu: 1.0 / depth_mean.max(1e-3),
            sigma2: z_range * z_range / 36.0,
            z_range,
            updates: 0,
            outliers: 0,
        }
    }

    /// The mean-depth point in the world frame.
    pub fn point_world(&self) -> Vec3 {
        self.t_w_ref
            .transform(&(self.bearing * (1.0 / self.mu.max(1e-6))))
    }

    /// Converged: the inverse-depth deviation is below `z_range / ratio`.
    pub fn converged(&self, ratio: f64) -> bool {
        libm::sqrt(self.sigma2) < self.z_range / ratio
    }

    /// Fuse the observation `bearing_cur` (unit, current frame at `t_w_cur`).
    /// `px_angle` is the angle one pixel of error subtends.
    pub fn update(&mut self, t_w_cur: &Se3, bearing_cur: &Vec3, px_angle: f64) -> SeedUpdate {
        let t_ref_cur = self.t_w_ref.inverse() * *t_w_cur;
        let Some(depth) = depth_from_triangulation(&t_ref_cur, &self.bearing, bearing_cur) else {
            return SeedUpdate::NoParallax;
        };
        let Some(tau) = depth_uncertainty(&t_ref_cur.translation, &self.bearing, depth, px_angle)
        else {
            return SeedUpdate::NoParallax;
        };
        let x = 1.0 / depth;
        let tau_inv = 0.5 * (1.0 / (depth - tau).max(1e-7) - 1.0 / (depth + tau));
        let tau2 = tau_inv * tau_inv;
        if !(tau2.is_finite() && tau2 > 0.0) {
            return SeedUpdate::NoParallax;
        }
        let d = x - self.mu;
        if d * d > 9.0 * (self.sigma2 + tau2) {
            self.outliers = self.outliers.saturating_add(1);
            return SeedUpdate::Outlier;
        }
        let s2 = 1.0 / (1.0 / self.sigma2 + 1.0 / tau2);
        let mu = s2 * (self.mu / self.sigma2 + x / tau2);
        if !(mu.is_finite() && s2.is_finite()) || mu <= 0.0 {
            return SeedUpdate::NoParallax;
        }
        self.mu = mu.min(self.z_range * 2.0);
        self.sigma2 = s2;
        self.updates = self.updates.saturating_add(1);
        SeedUpdate::Fused
    }
}

/// Depth along `f_ref` of the point seen along `f_ref` in the reference frame
/// and along `f_cur` in the current frame (least squares on both rays).
pub fn depth_from_triangulation(t_ref_cur: &Se3, f_ref: &Vec3, f_cur: &Vec3) -> Option<f64> {
    // z_r f_r = z_c R f_c + t
    let a = *f_ref;
    let b = t_ref_cur.rotation.act(f_cur);
    let t = t_ref_cur.translation;
    let (aa, ab, bb) = (a.dot(&a), a.dot(&b), b.dot(&b));
    let det = aa * bb - ab * ab;
    if !(det > 1e-12) {
        return None;
    }
    let (at, bt) = (a.dot(&t), b.dot(&t));
    let zr = (bb * at - ab * bt) / det;
    let zc = (ab * at - aa * bt) / det;
    (zr > 0.0 && zc > 0.0 && zr.is_finite()).then_some(zr)
}

/// Depth change along `f_ref` that one pixel (`px_angle`) of error in the
/// current view causes (SVO's `computeTau`).
pub fn depth_uncertainty(t: &Vec3, f_ref: &Vec3, depth: f64, px_angle: f64) -> Option<f64> {
    let t_norm = t.norm();
    if !(t_norm > 1e-12) {
        return None;
    }
    let a = f_ref * depth - t;
    let a_norm = a.norm();
    if !(a_norm > 1e-12) {
        return None;
    }
    let alpha = libm::acos((f_ref.dot(t) / t_norm).clamp(-1.0, 1.0));
    let beta = libm::acos((a.dot(&(-t)) / (t_norm * a_norm)).clamp(-1.0, 1.0));
    let beta_plus = beta + px_angle;
    let gamma = core::f64::consts::PI - alpha - beta_plus;
    let sg = libm::sin(gamma);
    if !(sg > 1e-9) {
        return None;
    }
    let z_plus = t_norm * libm::sin(beta_plus) / sg;
    let tau = z_plus - depth;
    (tau.is_finite() && tau > 0.0).then_some(tau)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::So3;

    #[test]
    fn triangulation_is_exact_on_clean_rays() {
        let t_ref_cur = Se3::new(
            So3::exp(&Vec3::new(0.01, -0.02, 0.03)),
            Vec3::new(0.3, 0.05, -0.1),
        );
        let p_ref = Vec3::new(0.4, -0.2, 2.5);
        let p_cur = t_ref_cur.inverse().transform(&p_ref);
        let d =
            depth_from_triangulation(&t_ref_cur, &p_ref.normalize(), &p_cur.normalize()).unwrap();
        assert!((d - p_ref.norm()).abs() < 1e-9);
        // no baseline: no depth
        let rot_only = Se3::new(t_ref_cur.rotation, Vec3::zeros());
        let pc = rot_only.inverse().transform(&p_ref);
        assert!(depth_from_triangulation(&rot_only, &p_ref.normalize(), &pc.normalize()).is_none());
    }

    #[test]
    fn seed_converges_to_true_depth() {
        let p_w = Vec3::new(0.3, 0.1, 3.0);
        let mut seed = Seed::new(Se3::identity(), p_w.normalize(), 1.0, 0.5);
        let px_angle = 2.0 * libm::atan(0.5 / 400.0);
        for k in 1..30 {
            let t_w_cur = Se3::new(So3::identity(), Vec3::new(0.02 * k as f64, 0.0, 0.0));
            let f = t_w_cur.inverse().transform(&p_w).normalize();
            seed.update(&t_w_cur, &f, px_angle);
        }
        assert!(seed.converged(50.0), "{seed:?}");
        assert!(
            (1.0 / seed.mu - p_w.norm()).abs() < 0.05 * p_w.norm(),
            "{seed:?}"
        );
        assert!((seed.point_world() - p_w).norm() < 0.15);
    }

    #[test]
    fn inconsistent_measurement_is_an_outlier() {
        let p_w = Vec3::new(0.0, 0.0, 2.0);
        let mut seed = Seed::new(Se3::identity(), p_w.normalize(), 2.0, 0.5);
        let px_angle = 2.0 * libm::atan(0.5 / 400.0);
        for k in 1..20 {
            let t = Se3::new(So3::identity(), Vec3::new(0.03 * k as f64, 0.0, 0.0));
            let f = t.inverse().transform(&p_w).normalize();
            seed.update(&t, &f, px_angle);
        }
        let t = Se3::new(So3::identity(), Vec3::new(0.6, 0.0, 0.0));
        let wrong = t.inverse().transform(&Vec3::new(0.0, 0.0, 8.0)).normalize();
        assert_eq!(seed.update(&t, &wrong, px_angle), SeedUpdate::Outlier);
    }
}
