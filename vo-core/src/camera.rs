//! Camera models: a pinhole projection composed with a lens distortion.
//!
//! A point `p` in the camera frame (z forward) goes to normalised coordinates
//! `(x, y) = (p.x / p.z, p.y / p.z)`, through the distortion `d(x, y)`, then
//! through the intrinsics `u = fx * xd + cx`, `v = fy * yd + cy`. Pixel centres
//! are at integer coordinates.

use nalgebra::{Matrix2, Matrix2x3};

use crate::error::Error;
use crate::geometry::{Vec2, Vec3};

/// Points closer than this to the image plane (z, metres) do not project.
const MIN_DEPTH: f64 = 1e-6;

/// Lens distortion applied to normalised image coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Distortion {
    /// No distortion (ideal pinhole).
    #[default]
    None,
    /// Radial-tangential (plumb bob, OpenCV's 5-coefficient model): `k1,
    /// k2, k3` radial, `p1, p2` tangential. EuRoC calibrations have `k3 = 0`;
    /// the TUM RGB-D freiburg1/2 ones do not (OpenCV order `k1 k2 p1 p2 k3`).
    RadTan {
        /// Radial coefficient of r^2.
        k1: f64,
        /// Radial coefficient of r^4.
        k2: f64,
        /// First tangential coefficient.
        p1: f64,
        /// Second tangential coefficient.
        p2: f64,
        /// Radial coefficient of r^6.
        k3: f64,
    },
    /// Equidistant / Kannala-Brandt fisheye: `theta_d = theta (1 + k1 theta^2 +
    /// k2 theta^4 + k3 theta^6 + k4 theta^8)`.
    Equidistant {
        /// Coefficient of theta^2.
        k1: f64,
        /// Coefficient of theta^4.
        k2: f64,
        /// Coefficient of theta^6.
        k3: f64,
        /// Coefficient of theta^8.
        k4: f64,
    },
}

impl Distortion {
    /// Distort normalised coordinates; also returns `d(distorted)/d(x, y)`.
    pub fn distort_with_jacobian(&self, p: &Vec2) -> (Vec2, Matrix2<f64>) {
        let (x, y) = (p.x, p.y);
        match *self {
            Distortion::None => (*p, Matrix2::identity()),
            Distortion::RadTan { k1, k2, p1, p2, k3 } => {
                let r2 = x * x + y * y;
                // the k3 term is added last, so with k3 = 0 the result has
                // the bits of the 4-coefficient model
                let radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
                let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
                let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
                // d radial / d x = (2 k1 + 4 k2 r2 + 6 k3 r2^2) x
                let dr = 2.0 * k1 + 4.0 * k2 * r2 + 6.0 * k3 * r2 * r2;
                let j00 = radial + x * dr * x + 2.0 * p1 * y + 6.0 * p2 * x;
                let j01 = x * dr * y + 2.0 * p1 * x + 2.0 * p2 * y;
                let j10 = y * dr * x + 2.0 * p1 * x + 2.0 * p2 * y;
                let j11 = radial + y * dr * y + 6.0 * p1 * y + 2.0 * p2 * x;
                (Vec2::new(xd, yd), Matrix2::new(j00, j01, j10, j11))
            }
            Distortion::Equidistant { k1, k2, k3, k4 } => {
                let r2 = x * x + y * y;
                let r = libm::sqrt(r2);
                if r < 1e-9 {
                    // theta ~ r: the distortion is the identity to first order
                    return (*p, Matrix2::identity());
                }
                let th = libm::atan(r);
                let th2 = th * th;
                let poly = 1.0 + th2 * (k1 + th2 * (k2 + th2 * (k3 + th2 * k4)));
                let thd = th * poly;
                let s = thd / r;
                // d thd / d th and d th / d r
                let dthd =
                    1.0 + th2 * (3.0 * k1 + th2 * (5.0 * k2 + th2 * (7.0 * k3 + th2 * 9.0 * k4)));
                let dth_dr = 1.0 / (1.0 + r2);
                let ds_dr = (dthd * dth_dr * r - thd) / r2;
                // d s / d x = ds_dr * x / r
                let j00 = s + x * ds_dr * x / r;
                let j01 = x * ds_dr * y / r;
                let j10 = y * ds_dr * x / r;
                let j11 = s + y * ds_dr * y / r;
                (Vec2::new(x * s, y * s), Matrix2::new(j00, j01, j10, j11))
            }
        }
    }

    /// Distort normalised coordinates.
    pub fn distort(&self, p: &Vec2) -> Vec2 {
        self.distort_with_jacobian(p).0
    }

    /// Invert the distortion by Gauss-Newton; `None` if it does not converge.
    pub fn undistort(&self, pd: &Vec2) -> Option<Vec2> {
        if let Distortion::None = self {
            return Some(*pd);
        }
        let mut p = *pd;
        for _ in 0..30 {
            let (d, j) = self.distort_with_jacobian(&p);
            let r = d - pd;
            if r.norm_squared() < 1e-24 {
                return Some(p);
            }
            let step = j.try_inverse()? * r;
            p -= step;
            if !(p.x.is_finite() && p.y.is_finite()) {
                return None;
            }
        }
        let r = self.distort(&p) - pd;
        (r.norm_squared() < 1e-16).then_some(p)
    }
}

/// A calibrated camera: image size, pinhole intrinsics and distortion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length in x (pixels).
    pub fx: f64,
    /// Focal length in y (pixels).
    pub fy: f64,
    /// Principal point x (pixels).
    pub cx: f64,
    /// Principal point y (pixels).
    pub cy: f64,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl Camera {
    /// An undistorted pinhole camera.
    pub fn pinhole(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            distortion: Distortion::None,
        }
    }

    /// Check that the parameters are usable.
    pub fn validate(&self) -> Result<(), Error> {
        let ok = self.width > 0
            && self.height > 0
            && self.fx.is_finite()
            && self.fy.is_finite()
            && self.fx > 0.0
            && self.fy > 0.0
            && self.cx.is_finite()
            && self.cy.is_finite();
        let dist_ok = match self.distortion {
            Distortion::None => true,
            Distortion::RadTan { k1, k2, p1, p2, k3 } => {
                [k1, k2, p1, p2, k3].iter().all(|v| v.is_finite())
            }
            Distortion::Equidistant { k1, k2, k3, k4 } => {
                [k1, k2, k3, k4].iter().all(|v| v.is_finite())
            }
        };
        if ok && dist_ok {
            Ok(())
        } else {
            Err(Error::InvalidCamera)
        }
    }

    /// The same camera for an image scaled by `s` (pyramid level, training
    /// resolution); keeps pixel centres consistent.
    pub fn scaled(&self, s: f64) -> Self {
        let w = libm::round(self.width as f64 * s).max(1.0) as u32;
        let h = libm::round(self.height as f64 * s).max(1.0) as u32;
        self.resized_axes(w, h, s, s)
    }

    /// The same camera for an image resized to `width x height`: each axis
    /// scales by its own factor; keeps pixel centres consistent.
    pub fn resized(&self, width: u32, height: u32) -> Self {
        let sx = width as f64 / self.width.max(1) as f64;
        let sy = height as f64 / self.height.max(1) as f64;
        self.resized_axes(width, height, sx, sy)
    }

    fn resized_axes(&self, width: u32, height: u32, sx: f64, sy: f64) -> Self {
        Self {
            width,
            height,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            distortion: self.distortion,
        }
    }

    /// Same intrinsics without distortion (the ideal camera that
    /// [`Camera::undistort_pixel`] maps into).
    pub fn undistorted(&self) -> Self {
        Self {
            distortion: Distortion::None,
            ..*self
        }
    }

    /// Project a camera-frame point to pixels; `None` behind the camera.
    pub fn project(&self, p: &Vec3) -> Option<Vec2> {
        if !(p.z > MIN_DEPTH) {
            return None;
        }
        let xn = Vec2::new(p.x / p.z, p.y / p.z);
        let d = self.distortion.distort(&xn);
        let uv = Vec2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy);
        (uv.x.is_finite() && uv.y.is_finite()).then_some(uv)
    }

    /// Project and return `d(pixel)/d(point)`.
    pub fn project_with_jacobian(&self, p: &Vec3) -> Option<(Vec2, Matrix2x3<f64>)> {
        if !(p.z > MIN_DEPTH) {
            return None;
        }
        let iz = 1.0 / p.z;
        let xn = Vec2::new(p.x * iz, p.y * iz);
        let (d, jd) = self.distortion.distort_with_jacobian(&xn);
        let uv = Vec2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy);
        // d xn / d p
        let jn = Matrix2x3::new(iz, 0.0, -xn.x * iz, 0.0, iz, -xn.y * iz);
        let jk = Matrix2::new(self.fx, 0.0, 0.0, self.fy);
        let j = jk * jd * jn;
        (uv.x.is_finite() && uv.y.is_finite()).then_some((uv, j))
    }

    /// Pixel -> undistorted normalised coordinates on the plane z = 1.
    pub fn unproject_normalized(&self, uv: &Vec2) -> Option<Vec2> {
        if !(uv.x.is_finite() && uv.y.is_finite()) {
            return None;
        }
        let pd = Vec2::new((uv.x - self.cx) / self.fx, (uv.y - self.cy) / self.fy);
        self.distortion.undistort(&pd)
    }

    /// Pixel -> unit bearing vector in the camera frame.
    pub fn unproject(&self, uv: &Vec2) -> Option<Vec3> {
        let n = self.unproject_normalized(uv)?;
        Some(Vec3::new(n.x, n.y, 1.0).normalize())
    }

    /// Remove the distortion of a pixel: the pixel the ideal pinhole camera
    /// with the same intrinsics would see.
    pub fn undistort_pixel(&self, uv: &Vec2) -> Option<Vec2> {
        let n = self.unproject_normalized(uv)?;
        Some(Vec2::new(self.fx * n.x + self.cx, self.fy * n.y + self.cy))
    }

    /// True when `uv` lies at least `border` pixels inside the image.
    pub fn is_in_image(&self, uv: &Vec2, border: f64) -> bool {
        uv.x >= border
            && uv.y >= border
            && uv.x <= self.width as f64 - 1.0 - border
            && uv.y <= self.height as f64 - 1.0 - border
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// TUM RGB-D freiburg1 (published Kinect calibration, OpenCV order
    /// `d0..d4 = k1 k2 p1 p2 k3`): the one set with a large k3.
    fn tum_fr1() -> Camera {
        Camera {
            distortion: Distortion::RadTan {
                k1: 0.2624,
                k2: -0.9531,
                p1: -0.0054,
                p2: 0.0026,
                k3: 1.1633,
            },
            ..Camera::pinhole(640, 480, 517.3, 516.5, 318.6, 255.3)
        }
    }

    fn cameras() -> [Camera; 4] {
        let pin = Camera::pinhole(752, 480, 458.654, 457.296, 367.215, 248.375);
        let radtan = Camera {
            distortion: Distortion::RadTan {
                k1: -0.28340811,
                k2: 0.07395907,
                p1: 0.00019359,
                p2: 1.76187114e-05,
                k3: 0.0,
            },
            ..pin
        };
        let fisheye = Camera {
            distortion: Distortion::Equidistant {
                k1: -0.013,
                k2: 0.021,
                k3: -0.016,
                k4: 0.004,
            },
            ..Camera::pinhole(640, 480, 190.0, 190.0, 320.0, 240.0)
        };
        [pin, radtan, fisheye, tum_fr1()]
    }

    fn points() -> [Vec3; 5] {
        [
            Vec3::new(0.1, -0.2, 2.0),
            Vec3::new(-0.5, 0.3, 1.0),
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::new(0.6, 0.4, 1.5),
            Vec3::new(-0.01, 0.02, 0.3),
        ]
    }

    #[test]
    fn project_unproject_round_trip() {
        for cam in cameras() {
            for p in points() {
                let uv = cam.project(&p).unwrap();
                let b = cam.unproject(&uv).unwrap();
                assert!((b - p.normalize()).norm() < 1e-9, "{cam:?} {p:?}");
            }
        }
    }

    #[test]
    fn behind_camera_does_not_project() {
        let cam = cameras()[1];
        assert!(cam.project(&Vec3::new(0.0, 0.0, -1.0)).is_none());
        assert!(cam.project(&Vec3::new(0.0, 0.0, f64::NAN)).is_none());
        assert!(cam
            .project_with_jacobian(&Vec3::new(1.0, 0.0, 0.0))
            .is_none());
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let h = 1e-6;
        for cam in cameras() {
            for p in points() {
                let (_, j) = cam.project_with_jacobian(&p).unwrap();
                for k in 0..3 {
                    let mut pp = p;
                    let mut pm = p;
                    pp[k] += h;
                    pm[k] -= h;
                    let num = (cam.project(&pp).unwrap() - cam.project(&pm).unwrap()) / (2.0 * h);
                    for r in 0..2 {
                        let rel = (num[r] - j[(r, k)]).abs() / (1.0 + j[(r, k)].abs());
                        assert!(
                            rel < 1e-5,
                            "{cam:?} p={p:?} d{r}/d{k}: {} vs {}",
                            num[r],
                            j[(r, k)]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn undistort_pixel_matches_ideal_projection() {
        for cam in [cameras()[1], tum_fr1()] {
            let ideal = cam.undistorted();
            for p in points() {
                let uv = cam.project(&p).unwrap();
                let und = cam.undistort_pixel(&uv).unwrap();
                let expect = ideal.project(&p).unwrap();
                assert!((und - expect).norm() < 1e-7, "{cam:?} {p:?}");
            }
        }
    }

    #[test]
    fn k3_follows_the_opencv_formula() {
        // x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2),
        // written out independently of `distort_with_jacobian`
        let cam = tum_fr1();
        let (k1, k2, p1, p2, k3) = (0.2624, -0.9531, -0.0054, 0.0026, 1.1633);
        for p in points() {
            let (x, y) = (p.x / p.z, p.y / p.z);
            let r2 = x * x + y * y;
            let rad = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
            let xd = x * rad + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let yd = y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            let uv = cam.project(&p).unwrap();
            assert!((uv.x - (517.3 * xd + 318.6)).abs() < 1e-9);
            assert!((uv.y - (516.5 * yd + 255.3)).abs() < 1e-9);
        }
        // the k3 term matters: about 5 px at the fr1 image corner
        let corner = Vec3::new(-318.6 / 517.3, -255.3 / 516.5, 1.0);
        let without = Camera {
            distortion: Distortion::RadTan {
                k1,
                k2,
                p1,
                p2,
                k3: 0.0,
            },
            ..cam
        };
        let d = (cam.project(&corner).unwrap() - without.project(&corner).unwrap()).norm();
        assert!(d > 3.0, "k3 shifts the corner by {d} px");
    }

    #[test]
    fn tum_fr1_round_trips_every_pixel() {
        // unproject then project over the whole 640x480 image (step 8 px,
        // plus the last row and column): the k3 model is invertible there
        let cam = tum_fr1();
        let ideal = cam.undistorted();
        let xs = (0..640).step_by(8).chain([639]);
        for u in xs {
            for v in (0..480).step_by(8).chain([479]) {
                let uv = Vec2::new(u as f64, v as f64);
                let b = cam.unproject(&uv).unwrap_or_else(|| panic!("{u},{v}"));
                let back = cam.project(&b).unwrap();
                assert!((back - uv).norm() < 1e-6, "{u},{v}: {back:?}");
                let und = cam.undistort_pixel(&uv).unwrap();
                assert!((ideal.project(&b).unwrap() - und).norm() < 1e-6);
            }
        }
    }

    #[test]
    fn zero_k3_is_bit_identical_to_four_coefficients() {
        // the 4-coefficient formula as it was before k3 existed
        let (k1, k2, p1, p2) = (-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05);
        let d = Distortion::RadTan {
            k1,
            k2,
            p1,
            p2,
            k3: 0.0,
        };
        for p in points() {
            let (x, y) = (p.x / p.z, p.y / p.z);
            let r2 = x * x + y * y;
            let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
            let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            let got = d.distort(&Vec2::new(x, y));
            assert_eq!(
                (got.x.to_bits(), got.y.to_bits()),
                (xd.to_bits(), yd.to_bits())
            );
        }
    }

    #[test]
    fn scaled_camera_keeps_pixel_centres() {
        let cam = cameras()[0];
        let half = cam.scaled(0.5);
        assert_eq!((half.width, half.height), (376, 240));
        let p = Vec3::new(0.2, 0.1, 3.0);
        let full = cam.project(&p).unwrap();
        let h = half.project(&p).unwrap();
        assert!(((full.x + 0.5) * 0.5 - 0.5 - h.x).abs() < 1e-12);
    }

    #[test]
    fn validate_rejects_bad_parameters() {
        let mut cam = cameras()[0];
        assert!(cam.validate().is_ok());
        cam.fx = -1.0;
        assert_eq!(cam.validate(), Err(Error::InvalidCamera));
        cam.fx = f64::NAN;
        assert_eq!(cam.validate(), Err(Error::InvalidCamera));
        let mut fr1 = tum_fr1();
        assert!(fr1.validate().is_ok());
        if let Distortion::RadTan { k3, .. } = &mut fr1.distortion {
            *k3 = f64::INFINITY;
        }
        assert_eq!(fr1.validate(), Err(Error::InvalidCamera));
    }
}
