//! Sensor model: exposure (drift, flicker, low-light segments), vignetting,
//! seeded noise, quantisation; and the lens-distortion remap.

use vo_core::{Camera, Distortion, Vec2};

use super::rng::{mix64, Rng};
use super::texture::round_small;

/// Photometric settings of a sequence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Photometric {
    /// Mean exposure gain (radiance -> digital number).
    pub exposure: f64,
    /// Amplitude of the slow relative exposure drift (auto-exposure hunting).
    pub drift: f64,
    /// Standard deviation of the per-frame relative flicker.
    pub flicker: f64,
    /// Expected number of low-light segments per 100 frames.
    pub low_light_rate: f64,
    /// Exposure factor inside a low-light segment (e.g. 0.25).
    pub low_light_gain: f64,
    /// Vignetting: brightness falls as `1 / ((1 + k x^2) (1 + k y^2))^2`,
    /// `(x, y)` normalised image coordinates (a separable cos^4-like law).
    pub vignette: f64,
    /// Read noise, digital numbers (standard deviation).
    pub read_noise: f64,
    /// Shot noise: variance added per digital number of signal.
    pub shot_noise: f64,
    /// Motion blur: sub-frame renders averaged per frame (1 = none).
    pub blur_subframes: usize,
    /// Exposure time as a fraction of the frame interval (motion blur).
    pub shutter: f64,
}

impl Default for Photometric {
    /// A clean but realistic sensor: light noise and vignetting, no
    /// exposure changes, no blur.
    fn default() -> Self {
        Self {
            exposure: 1.0,
            drift: 0.0,
            flicker: 0.0,
            low_light_rate: 0.0,
            low_light_gain: 0.3,
            vignette: 0.1,
            read_noise: 1.0,
            shot_noise: 0.05,
            blur_subframes: 1,
            shutter: 0.5,
        }
    }
}

impl Photometric {
    /// No noise, no vignetting: exact images for geometry tests.
    pub fn ideal() -> Self {
        Self {
            vignette: 0.0,
            read_noise: 0.0,
            shot_noise: 0.0,
            ..Self::default()
        }
    }

    /// Random settings for training episodes: from clean to hard (drift,
    /// flicker, dark stretches, strong noise, motion blur).
    pub fn random(rng: &mut Rng) -> Self {
        let hard = rng.f64();
        Self {
            exposure: rng.range(0.6, 1.3),
            drift: rng.range(0.0, 0.3) * hard,
            flicker: if rng.chance(0.3) {
                rng.range(0.0, 0.08)
            } else {
                0.0
            },
            low_light_rate: if rng.chance(0.25) {
                rng.range(0.2, 1.0)
            } else {
                0.0
            },
            low_light_gain: rng.range(0.15, 0.4),
            vignette: rng.range(0.0, 0.4),
            read_noise: rng.range(0.5, 3.0),
            shot_noise: rng.range(0.0, 0.3),
            blur_subframes: if rng.chance(0.2) { 3 } else { 1 },
            shutter: rng.range(0.2, 0.8),
        }
    }

    /// Per-frame exposure gains for `frames` frames (deterministic for `seed`).
    pub fn schedule(&self, frames: usize, seed: u64) -> Vec<f32> {
        let mut rng = Rng::derive(seed, 0xE790);
        let period = rng.range(60.0, 240.0);
        let phase = rng.range(0.0, core::f64::consts::TAU);
        let mut dark = vec![false; frames];
        let segments = (self.low_light_rate * frames as f64 / 100.0).round() as usize;
        for _ in 0..segments {
            let len = 10 + rng.below(40);
            let start = rng.below(frames.max(1));
            for d in dark.iter_mut().skip(start).take(len) {
                *d = true;
            }
        }
        // smooth transitions into and out of dark stretches (auto exposure
        // cannot follow at once)
        let mut level = 1.0;
        (0..frames)
            .map(|i| {
                let target = if dark[i] { self.low_light_gain } else { 1.0 };
                level += (target - level) * 0.25;
                let drift = 1.0
                    + self.drift * libm::sin(core::f64::consts::TAU * i as f64 / period + phase);
                let flick = 1.0 + self.flicker * rng.normal();
                (self.exposure * drift * flick * level).max(0.01) as f32
            })
            .collect()
    }

    /// Radiance -> 8-bit image: exposure `gain`, vignetting about the
    /// principal point, noise seeded by `noise_seed`, rounding and clipping.
    pub fn apply(
        &self,
        radiance: &[f32],
        camera: &Camera,
        gain: f32,
        noise_seed: u64,
        out: &mut [u8],
    ) {
        let (w, h) = (camera.width as usize, camera.height as usize);
        // separable falloff (x and y factors) so a pixel costs one multiply
        let falloff = |t: f64| {
            let v = 1.0 / (1.0 + self.vignette * t * t);
            (v * v) as f32
        };
        let col: Vec<f32> = (0..w)
            .map(|i| falloff((i as f64 - camera.cx) / camera.fx))
            .collect();
        let read2 = (self.read_noise * self.read_noise) as f32;
        let shot = self.shot_noise as f32;
        let noisy = read2 > 0.0 || shot > 0.0;
        let table = noise_table();
        for j in 0..h {
            let vy = falloff((j as f64 - camera.cy) / camera.fy) * gain;
            let row = j * w;
            let (Some(src), Some(dst)) = (radiance.get(row..row + w), out.get_mut(row..row + w))
            else {
                return;
            };
            // each piece of a row reads the normal table from its own
            // offset, drawn per (frame, row, piece): one hash per piece
            // instead of one per pixel, and a loop that vectorises
            for (piece, ((src, dst), col)) in src
                .chunks(NOISE_PIECE)
                .zip(dst.chunks_mut(NOISE_PIECE))
                .zip(col.chunks(NOISE_PIECE))
                .enumerate()
            {
                let key = noise_seed ^ mix64(((j as u64) << 20) | piece as u64);
                let off = (mix64(key) >> 48) as usize;
                let noise = &table[off..off + src.len()];
                if noisy {
                    for (((s, d), c), &n) in src.iter().zip(dst.iter_mut()).zip(col).zip(noise) {
                        let x = s * vy * c;
                        let sigma = (read2 + shot * x.max(0.0)).sqrt();
                        let x = x + n * sigma;
                        *d = round_small(x.clamp(0.0, 255.0)) as u8;
                    }
                } else {
                    for ((s, d), c) in src.iter().zip(dst.iter_mut()).zip(col) {
                        *d = round_small((s * vy * c).clamp(0.0, 255.0)) as u8;
                    }
                }
            }
        }
    }
}

/// Entries of the normal table a row piece can start at (`2^16`).
const NOISE_OFFSETS: usize = 1 << 16;
/// Longest run of pixels that reads the table from one offset.
const NOISE_PIECE: usize = 512;
/// Table steps per standard deviation: draws are rounded to multiples of
/// `1 / NOISE_SCALE` and clamped to +-3.97 sigma (the range of an `i8`).
const NOISE_SCALE: f64 = 32.0;

/// A fixed table of quantised standard normal draws (see [`NOISE_SCALE`];
/// built once per process from a fixed seed; `f32` so the pixel loop needs
/// no conversion): sensor noise reads it at per-row seeded offsets, far
/// cheaper than a hash per pixel.
pub(crate) fn noise_table() -> &'static [f32] {
    static TABLE: std::sync::OnceLock<Vec<f32>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut rng = Rng::derive(0x0015_E000, 0x7AB1E);
        (0..NOISE_OFFSETS + NOISE_PIECE)
            .map(|_| {
                let steps = (rng.normal() * NOISE_SCALE).round().clamp(-127.0, 127.0);
                (steps / NOISE_SCALE) as f32
            })
            .collect()
    })
}

/// Maps a distorted camera's pixels into a larger ideal pinhole render.
#[derive(Clone, Debug)]
pub struct Remap {
    /// The pinhole camera to render with (same focal lengths; image grown
    /// and principal point shifted to cover every distorted pixel's ray).
    pub canvas: Camera,
    /// Per output pixel: canvas coordinates (x, y) of its ray.
    coords: Vec<(f32, f32)>,
}

impl Remap {
    /// The remap for `camera`; `None` when it has no distortion.
    pub fn new(camera: &Camera) -> Option<Self> {
        if camera.distortion == Distortion::None {
            return None;
        }
        let (w, h) = (camera.width as usize, camera.height as usize);
        let ideal = camera.undistorted();
        let mut pts = Vec::with_capacity(w * h);
        let (mut xmin, mut ymin) = (f64::INFINITY, f64::INFINITY);
        let (mut xmax, mut ymax) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for j in 0..h {
            for i in 0..w {
                let p = camera
                    .undistort_pixel(&Vec2::new(i as f64, j as f64))
                    .unwrap_or(Vec2::new(f64::NAN, f64::NAN));
                if p.x.is_finite() && p.y.is_finite() {
                    xmin = xmin.min(p.x);
                    xmax = xmax.max(p.x);
                    ymin = ymin.min(p.y);
                    ymax = ymax.max(p.y);
                }
                pts.push(p);
            }
        }
        if !xmin.is_finite() {
            return None;
        }
        let x0 = (xmin.floor() - 2.0).min(0.0);
        let y0 = (ymin.floor() - 2.0).min(0.0);
        let cw = ((xmax.ceil() + 3.0).max(w as f64) - x0) as u32;
        let ch = ((ymax.ceil() + 3.0).max(h as f64) - y0) as u32;
        let canvas = Camera::pinhole(cw, ch, ideal.fx, ideal.fy, ideal.cx - x0, ideal.cy - y0);
        let coords = pts
            .iter()
            .map(|p| ((p.x - x0) as f32, (p.y - y0) as f32))
            .collect();
        Some(Self { canvas, coords })
    }

    /// Bilinear resampling of a canvas radiance image into `out`; nearest
    /// sampling of `depth` into `depth_out`.
    pub fn apply(
        &self,
        radiance: &[f32],
        depth: &[f32],
        out: &mut Vec<f32>,
        depth_out: &mut Vec<f32>,
    ) {
        let cw = self.canvas.width as usize;
        let ch = self.canvas.height as usize;
        out.clear();
        depth_out.clear();
        for &(x, y) in &self.coords {
            if !(x >= 0.0 && y >= 0.0 && x < (cw - 1) as f32 && y < (ch - 1) as f32) {
                out.push(0.0);
                depth_out.push(f32::INFINITY);
                continue;
            }
            let (xf, yf) = (x.floor(), y.floor());
            let (ax, ay) = (x - xf, y - yf);
            let p = yf as usize * cw + xf as usize;
            let top = radiance[p] + (radiance[p + 1] - radiance[p]) * ax;
            let bot = radiance[p + cw] + (radiance[p + cw + 1] - radiance[p + cw]) * ax;
            out.push(top + (bot - top) * ay);
            let near = (y + 0.5) as usize * cw + (x + 0.5) as usize;
            depth_out.push(depth[near]);
        }
    }
}
