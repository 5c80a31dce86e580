//! Per-frame cost of `Vo::process` on 752x480 frames (EuRoC size) of a
//! synthetic textured room, tracking with the default configuration.
//! Run: `cargo bench -p vo-core --bench vo_frame`.

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use vo_core::testscene::{Room, Wall};
use vo_core::{storage_bytes, Camera, Config, Decisions, ImageView, Se3, So3, Stage, Vec3, Vo};

/// A deeper room than the unit tests' (back wall at 12 m, walls at +-3.5 m),
/// one ray per pixel.
const ROOM: Room<'static> = Room {
    walls: &[
        Wall::new(2, 12.0, 1),
        Wall::new(1, 1.5, 2),
        Wall::new(1, -2.5, 3),
        Wall::new(0, -3.5, 4),
        Wall::new(0, 3.5, 5),
    ],
    supersample: false,
    ..vo_core::testscene::ROOM
};

fn pose(k: usize) -> Se3 {
    let t = k as f64 / 20.0;
    Se3::new(
        So3::exp(&Vec3::new(
            0.03 * (1.4 * t).sin(),
            0.2 * (0.9 * t).sin(),
            0.0,
        )),
        Vec3::new(0.8 * (0.9 * t).sin(), 0.15 * (1.7 * t).sin(), 0.9 * t),
    )
}

fn render(cam: &Camera, p: &Se3) -> Vec<u8> {
    let mut img = vec![0u8; cam.width as usize * cam.height as usize];
    ROOM.render_into(cam, p, &mut img).expect("frame size");
    img
}

fn bench(c: &mut Criterion) {
    let cam = Camera::pinhole(752, 480, 458.0, 458.0, 375.5, 239.5);
    let n = 40;
    let frames: Vec<Vec<u8>> = (0..n).map(|k| render(&cam, &pose(k))).collect();
    c.bench_function("vo_process_752x480_tracking", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut done = 0u64;
            while done < iters {
                let mut vo: Box<Vo<Vec<u8>>> = Box::new(
                    Vo::new(cam, Config::default(), vec![0u8; storage_bytes(752, 480)]).unwrap(),
                );
                for (k, img) in frames.iter().enumerate() {
                    let view = ImageView::new(img, 752, 480).unwrap();
                    let was = vo.stage();
                    let t0 = Instant::now();
                    let r = vo
                        .process(view, k as f64, Decisions::HEURISTIC, Some(&pose(k)))
                        .unwrap();
                    let dt = t0.elapsed();
                    // time tracking frames only (initialisation is a one-off)
                    if was == Stage::Tracking && r.stage == Stage::Tracking {
                        total += dt;
                        done += 1;
                        if done >= iters {
                            break;
                        }
                    }
                }
            }
            total
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
