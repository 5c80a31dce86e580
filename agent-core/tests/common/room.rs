//! A small ray-cast renderer of a textured box room and a VO recorder, so
//! tests can build agent observations from real `vo_core::Vo` runs on
//! synthetic frames with exact ground truth.

use agent_core::observation::Observation;
use agent_core::{Pcg32, Rng};
use vo_core::geometry::{Se3, So3, Vec3};
use vo_core::{Camera, Config, Decisions, ImageView, Vo, GRID_CELL_SIZES};

pub const W: usize = 376;
pub const H: usize = 240;

pub fn camera() -> Camera {
    Camera::pinhole(W as u32, H as u32, 300.0, 300.0, 187.5, 119.5)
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

/// Two-scale random mosaic per wall.
fn texture(u: f64, v: f64, wall: i64) -> f64 {
    let a = hash((u / 0.11).floor() as i64, (v / 0.11).floor() as i64, wall);
    let b = hash(
        (u / 0.41).floor() as i64,
        (v / 0.41).floor() as i64,
        wall + 31,
    );
    35.0 + 160.0 * (0.6 * a + 0.4 * b)
}

/// Intensity along the ray `o + s d` in a room x in [-3, 3], y in [-2.5,
/// 1.5], z in [-2, 9].
fn shade(o: &Vec3, d: &Vec3) -> f64 {
    let mut best = f64::MAX;
    let mut val = 0.0;
    for (axis, at, id) in [
        (2, 9.0, 1),
        (2, -2.0, 6),
        (1, 1.5, 2),
        (1, -2.5, 3),
        (0, -3.0, 4),
        (0, 3.0, 5),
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

/// The view from `t_w_c`, one ray per pixel.
pub fn render(cam: &Camera, t_w_c: &Se3) -> Vec<u8> {
    let mut img = vec![0u8; W * H];
    for y in 0..H {
        for x in 0..W {
            let xn = (x as f64 - cam.cx) / cam.fx;
            let yn = (y as f64 - cam.cy) / cam.fy;
            let d = t_w_c.rotation.act(&Vec3::new(xn, yn, 1.0));
            img[y * W + x] = shade(&t_w_c.translation, &d).clamp(0.0, 255.0) as u8;
        }
    }
    img
}

/// A smooth trajectory with per-run sway, yaw and speed.
pub fn pose(k: usize, speed: f64, phase: f64, sway: f64) -> Se3 {
    let t = k as f64 * speed;
    Se3::new(
        So3::exp(&Vec3::new(
            0.03 * (0.7 * t + phase).sin(),
            0.2 * (0.5 * t + phase).sin(),
            0.01 * t.sin(),
        )),
        Vec3::new(
            sway * (0.5 * t + phase).sin(),
            0.15 * (0.9 * t).sin(),
            0.5 * t,
        ),
    )
}

/// Runs the VO over `frames` frames of run `seed` and returns the agent
/// observations of every agent step. Decisions at agent steps are random
/// (keyframe with probability `p_kf`, uniform grid cell), like an exploring
/// policy; other steps use the heuristic.
pub fn record(seed: u64, frames: usize, p_kf: f32) -> Vec<Observation> {
    let cam = camera();
    let mut vo: Box<Vo<Vec<u8>>> = Box::new(
        Vo::new(
            cam,
            Config::default(),
            vec![0u8; vo_core::storage_bytes(W, H)],
        )
        .expect("vo"),
    );
    let mut rng = Pcg32::new(seed, 77);
    let speed = 0.04 + 0.04 * f64::from(rng.next_f32());
    let phase = 6.0 * f64::from(rng.next_f32());
    let sway = 0.3 + 0.6 * f64::from(rng.next_f32());
    let mut out = Vec::new();
    let mut decisions = Decisions::HEURISTIC;
    for k in 0..frames {
        let gt = pose(k, speed, phase, sway);
        let img = render(&cam, &gt);
        let view = ImageView::new(&img, W, H).expect("view");
        let Ok(rep) = vo.process(view, k as f64 * 0.05, decisions, Some(&gt)) else {
            decisions = Decisions::HEURISTIC;
            continue;
        };
        decisions = if rep.is_agent_step() {
            out.push(Observation::from_report(rep));
            let kf = rng.next_f32() < p_kf;
            let g = (rng.next_u32() % 5) as usize;
            Decisions {
                keyframe: Some(kf),
                grid_cell_px: GRID_CELL_SIZES.get(g).copied(),
            }
        } else {
            Decisions::HEURISTIC
        };
    }
    out
}
