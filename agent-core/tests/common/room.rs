//! A textured box room (rendered by `vo_core::testscene`) and a VO
//! recorder, so tests can build agent observations from real `vo_core::Vo`
//! runs on synthetic frames with exact ground truth.

use agent_core::observation::Observation;
use agent_core::{Pcg32, Rng};
use vo_core::geometry::{Se3, So3, Vec3};
use vo_core::testscene::{Room, Wall};
use vo_core::{Camera, Config, Decisions, ImageView, Vo, GRID_CELL_SIZES};

pub const W: usize = 376;
pub const H: usize = 240;

pub fn camera() -> Camera {
    Camera::pinhole(W as u32, H as u32, 300.0, 300.0, 187.5, 119.5)
}

/// A closed room x in [-3, 3], y in [-2.5, 1.5], z in [-2, 9] (front and
/// back walls, so every view sees texture), one ray per pixel.
const ROOM: Room<'static> = Room {
    walls: &[
        Wall::new(2, 9.0, 1),
        Wall::new(2, -2.0, 6),
        Wall::new(1, 1.5, 2),
        Wall::new(1, -2.5, 3),
        Wall::new(0, -3.0, 4),
        Wall::new(0, 3.0, 5),
    ],
    fine: 0.11,
    coarse: 0.41,
    coarse_seed: 31,
    base: 35.0,
    gain: 160.0,
    supersample: false,
};

/// The view from `t_w_c`.
pub fn render(cam: &Camera, t_w_c: &Se3) -> Vec<u8> {
    let mut img = vec![0u8; W * H];
    ROOM.render_into(cam, t_w_c, &mut img).expect("frame size");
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
    let mut rng = Pcg32::with_stream(seed, 77);
    let speed = 0.04 + 0.04 * f64::from(rng.next_f32());
    let phase = 6.0 * f64::from(rng.next_f32());
    let sway = 0.3 + 0.6 * f64::from(rng.next_f32());
    let mut out = Vec::new();
    for k in 0..frames {
        let gt = pose(k, speed, phase, sway);
        let img = render(&cam, &gt);
        let view = ImageView::new(&img, W, H).expect("view");
        let Ok(rep) = vo.track(view, k as f64 * 0.05, Some(&gt)) else {
            continue;
        };
        if rep.is_agent_step() {
            out.push(Observation::from_report(rep));
            let kf = rng.next_f32() < p_kf;
            let g = (rng.next_u32() % 5) as usize;
            let decisions = Decisions {
                keyframe: Some(kf),
                grid_cell_px: GRID_CELL_SIZES.get(g).copied(),
            };
            if vo.decide(decisions).is_err() {
                continue;
            }
        }
    }
    out
}
