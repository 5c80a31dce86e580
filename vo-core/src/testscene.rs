//! A tiny ray-cast renderer of a textured box room, for tests with exact
//! ground truth (the realistic renderer lives host-side).

use std::vec::Vec;

use crate::camera::Camera;
use crate::geometry::{Se3, So3, Vec3};

/// Test camera: 376x240 pinhole.
pub fn camera() -> Camera {
    Camera::pinhole(376, 240, 300.0, 300.0, 187.5, 119.5)
}

fn hash(a: i64, b: i64, c: i64) -> f64 {
    let mut h = (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (c as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h & 0xFFFF) as f64 / 65535.0
}

/// Mosaic texture: piecewise-constant random squares at two scales.
fn texture(u: f64, v: f64, plane: i64) -> f64 {
    let a = hash(
        libm::floor(u / 0.12) as i64,
        libm::floor(v / 0.12) as i64,
        plane,
    );
    let b = hash(
        libm::floor(u / 0.37) as i64,
        libm::floor(v / 0.37) as i64,
        plane + 17,
    );
    40.0 + 150.0 * (0.6 * a + 0.4 * b)
}

/// Intensity seen along world ray `o + s d`.
fn shade(o: &Vec3, d: &Vec3) -> f64 {
    // planes: back wall z = 8, floor y = 1.5, ceiling y = -2.5, walls x = +-3
    let mut best = f64::MAX;
    let mut val = 0.0;
    let mut try_plane = |axis: usize, at: f64, id: i64| {
        if d[axis].abs() < 1e-12 {
            return;
        }
        let s = (at - o[axis]) / d[axis];
        if s > 1e-6 && s < best {
            let p = o + d * s;
            let (u, v) = match axis {
                0 => (p.z, p.y),
                1 => (p.x, p.z),
                _ => (p.x, p.y),
            };
            best = s;
            val = texture(u, v, id);
        }
    };
    try_plane(2, 8.0, 1);
    try_plane(1, 1.5, 2);
    try_plane(1, -2.5, 3);
    try_plane(0, -3.0, 4);
    try_plane(0, 3.0, 5);
    val
}

/// Render the view from `t_w_c` (2x2 supersampled).
pub fn render(cam: &Camera, t_w_c: &Se3) -> Vec<u8> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let mut img = std::vec![0u8; w * h];
    let r = t_w_c.rotation;
    let o = t_w_c.translation;
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (dx, dy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                let xn = (x as f64 + dx - cam.cx) / cam.fx;
                let yn = (y as f64 + dy - cam.cy) / cam.fy;
                let d = r.act(&Vec3::new(xn, yn, 1.0));
                acc += shade(&o, &d);
            }
            img[y * w + x] = (acc * 0.25).clamp(0.0, 255.0) as u8;
        }
    }
    img
}

/// A smooth trajectory: forward drift with a sideways sway and gentle yaw.
pub fn pose(k: usize, speed: f64) -> Se3 {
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
