//! A small built-in synthetic scene for `rlvo demo`: a textured box room
//! rendered by ray casting along a smooth path, with exact ground truth.
//! (The full synthetic worlds live in the `synth` module when present.)

use vo_core::{Camera, Se3, So3, Vec3};

use crate::error::Result;
use crate::runner::FrameSource;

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
    let a = hash((u / 0.12).floor() as i64, (v / 0.12).floor() as i64, plane);
    let b = hash(
        (u / 0.37).floor() as i64,
        (v / 0.37).floor() as i64,
        plane + 17,
    );
    40.0 + 150.0 * (0.6 * a + 0.4 * b)
}

fn shade(o: &Vec3, d: &Vec3) -> f64 {
    // back wall z = 12, floor y = 1.5, ceiling y = -2.5, walls x = +-3.5
    let mut best = f64::MAX;
    let mut val = 0.0;
    for (axis, at, id) in [
        (2usize, 12.0, 1i64),
        (1, 1.5, 2),
        (1, -2.5, 3),
        (0, -3.5, 4),
        (0, 3.5, 5),
    ] {
        if d[axis].abs() < 1e-12 {
            continue;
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
    }
    val
}

/// The demo sequence.
#[derive(Clone, Debug)]
pub struct RoomSequence {
    /// Camera (EuRoC-sized pinhole).
    pub camera: Camera,
    /// Number of frames.
    pub frames: usize,
    /// Frame rate (Hz).
    pub rate: f64,
}

impl Default for RoomSequence {
    fn default() -> Self {
        Self {
            camera: Camera::pinhole(752, 480, 458.0, 458.0, 375.5, 239.5),
            frames: 150,
            rate: 20.0,
        }
    }
}

impl RoomSequence {
    /// Ground-truth pose `T_world_cam` of frame `k`: forward drift with a
    /// sideways sway and gentle yaw / pitch.
    pub fn pose(&self, k: usize) -> Se3 {
        let t = k as f64 / self.rate;
        Se3::new(
            So3::exp(&Vec3::new(
                0.03 * (1.4 * t).sin(),
                0.2 * (0.9 * t).sin(),
                0.02 * t.sin(),
            )),
            Vec3::new(0.8 * (0.9 * t).sin(), 0.15 * (1.7 * t).sin(), 0.9 * t),
        )
    }

    /// Render frame `k` (2x2 supersampled).
    pub fn render(&self, k: usize) -> Vec<u8> {
        let cam = &self.camera;
        let (w, h) = (cam.width as usize, cam.height as usize);
        let pose = self.pose(k);
        let mut img = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for (dx, dy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                    let xn = (x as f64 + dx - cam.cx) / cam.fx;
                    let yn = (y as f64 + dy - cam.cy) / cam.fy;
                    let d = pose.rotation.act(&Vec3::new(xn, yn, 1.0));
                    acc += shade(&pose.translation, &d);
                }
                img[y * w + x] = (acc * 0.25).clamp(0.0, 255.0) as u8;
            }
        }
        img
    }
}

impl FrameSource for RoomSequence {
    fn camera(&self) -> Camera {
        self.camera
    }
    fn len(&self) -> usize {
        self.frames
    }
    fn frame(&self, i: usize) -> Result<(Vec<u8>, f64, Option<Se3>)> {
        Ok((self.render(i), i as f64 / self.rate, Some(self.pose(i))))
    }
}
