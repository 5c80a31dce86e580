//! A tiny ray-cast renderer of textured box rooms, for tests and benchmarks
//! with exact ground truth (the realistic renderer lives host-side).
//!
//! vo-core's unit tests always have it; other crates' tests and benches get
//! it through the non-default `testscene` feature (a dev-dependency). It
//! renders into a caller's buffer, so it needs no allocator either.

use crate::camera::Camera;
use crate::error::Error;
use crate::geometry::{Se3, Vec3};

/// One axis-aligned wall: the plane `p[axis] = at`, textured with `id`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall {
    /// 0, 1 or 2: the plane is `x`, `y` or `z` = `at`.
    pub axis: usize,
    /// Position of the plane (metres, world frame).
    pub at: f64,
    /// Texture seed of the wall.
    pub id: i64,
}

impl Wall {
    /// The wall `p[axis] = at` with texture seed `id`.
    pub const fn new(axis: usize, at: f64, id: i64) -> Self {
        Wall { axis, at, id }
    }
}

/// A room of walls with a two-scale random mosaic texture: intensity
/// `base + gain (0.6 a + 0.4 b)`, `a` and `b` uniform in `[0, 1]` per square
/// of side `fine` and `coarse` metres (the coarse squares use the seed `id +
/// coarse_seed`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Room<'a> {
    /// The walls (the nearest one along a ray is seen).
    pub walls: &'a [Wall],
    /// Side of the fine texture squares (m).
    pub fine: f64,
    /// Side of the coarse texture squares (m).
    pub coarse: f64,
    /// Seed offset of the coarse squares.
    pub coarse_seed: i64,
    /// Darkest intensity.
    pub base: f64,
    /// Intensity range above `base`.
    pub gain: f64,
    /// Rays per pixel: `false` one through the pixel centre, `true` 2 x 2
    /// (anti-aliased edges).
    pub supersample: bool,
}

/// vo-core's test room: back wall z = 8, floor y = 1.5, ceiling y = -2.5,
/// side walls x = +-3, 2 x 2 supersampled.
pub const ROOM: Room<'static> = Room {
    walls: &[
        Wall::new(2, 8.0, 1),
        Wall::new(1, 1.5, 2),
        Wall::new(1, -2.5, 3),
        Wall::new(0, -3.0, 4),
        Wall::new(0, 3.0, 5),
    ],
    fine: 0.12,
    coarse: 0.37,
    coarse_seed: 17,
    base: 40.0,
    gain: 150.0,
    supersample: true,
};

fn hash(a: i64, b: i64, c: i64) -> f64 {
    let mut h = (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (c as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h & 0xFFFF) as f64 / 65535.0
}

impl Room<'_> {
    /// Texture of wall `id` at wall coordinates `(u, v)`.
    fn texture(&self, u: f64, v: f64, id: i64) -> f64 {
        let a = hash(
            libm::floor(u / self.fine) as i64,
            libm::floor(v / self.fine) as i64,
            id,
        );
        let b = hash(
            libm::floor(u / self.coarse) as i64,
            libm::floor(v / self.coarse) as i64,
            id + self.coarse_seed,
        );
        self.base + self.gain * (0.6 * a + 0.4 * b)
    }

    /// Intensity seen along the world ray `o + s d` (0 when no wall is hit).
    pub fn shade(&self, o: &Vec3, d: &Vec3) -> f64 {
        let mut best = f64::MAX;
        let mut val = 0.0;
        for w in self.walls {
            let (Some(&dk), Some(&ok)) = (d.get(w.axis), o.get(w.axis)) else {
                continue;
            };
            if dk.abs() < 1e-12 {
                continue;
            }
            let s = (w.at - ok) / dk;
            if s > 1e-6 && s < best {
                let p = o + d * s;
                let (u, v) = match w.axis {
                    0 => (p.z, p.y),
                    1 => (p.x, p.z),
                    _ => (p.x, p.y),
                };
                best = s;
                val = self.texture(u, v, w.id);
            }
        }
        val
    }

    /// Renders the view of `cam` (distortion ignored) from the pose
    /// `t_w_c` into `out` (row-major, `width * height` bytes);
    /// [`Error::LengthMismatch`] for another length.
    pub fn render_into(&self, cam: &Camera, t_w_c: &Se3, out: &mut [u8]) -> Result<(), Error> {
        const ONE: [(f64, f64); 1] = [(0.0, 0.0)];
        const FOUR: [(f64, f64); 4] = [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)];
        let w = cam.width as usize;
        if out.len() != w * cam.height as usize {
            return Err(Error::LengthMismatch);
        }
        let rays: &[(f64, f64)] = if self.supersample { &FOUR } else { &ONE };
        let norm = 1.0 / rays.len() as f64;
        let r = t_w_c.rotation;
        let o = t_w_c.translation;
        for (y, row) in out.chunks_exact_mut(w.max(1)).enumerate() {
            for (x, px) in row.iter_mut().enumerate() {
                let mut acc = 0.0;
                for &(dx, dy) in rays {
                    let xn = (x as f64 + dx - cam.cx) / cam.fx;
                    let yn = (y as f64 + dy - cam.cy) / cam.fy;
                    acc += self.shade(&o, &r.act(&Vec3::new(xn, yn, 1.0)));
                }
                *px = (acc * norm).clamp(0.0, 255.0) as u8;
            }
        }
        Ok(())
    }
}

/// Test camera: 376x240 pinhole.
#[cfg(test)]
pub fn camera() -> Camera {
    Camera::pinhole(376, 240, 300.0, 300.0, 187.5, 119.5)
}

/// Render [`ROOM`] from `t_w_c`.
#[cfg(test)]
pub fn render(cam: &Camera, t_w_c: &Se3) -> std::vec::Vec<u8> {
    let mut img = std::vec![0u8; cam.width as usize * cam.height as usize];
    // the buffer has the camera's size
    let _ = ROOM.render_into(cam, t_w_c, &mut img);
    img
}

/// A smooth trajectory: forward drift with a sideways sway and gentle yaw.
#[cfg(test)]
pub fn pose(k: usize, speed: f64) -> Se3 {
    use crate::geometry::So3;
    let t = k as f64 * speed;
    Se3::new(
        So3::exp(&Vec3::new(
            0.02 * libm::sin(0.7 * t),
            0.15 * libm::sin(0.5 * t),
            0.0,
        )),
        Vec3::new(0.8 * libm::sin(0.5 * t), 0.1 * libm::sin(0.9 * t), 0.6 * t),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn render_checks_the_buffer_and_sees_texture() {
        let cam = camera();
        let mut small = [0u8; 10];
        assert_eq!(
            ROOM.render_into(&cam, &Se3::identity(), &mut small),
            Err(Error::LengthMismatch)
        );
        let img = render(&cam, &pose(3, 0.1));
        let (lo, hi) = img
            .iter()
            .fold((255u8, 0u8), |(l, h), &v| (l.min(v), h.max(v)));
        // every ray hits a wall, and the mosaic spans most of its range
        assert!(lo >= 40 && hi <= 190 && hi - lo > 100, "{lo}..{hi}");
    }
}
