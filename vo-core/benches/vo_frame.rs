//! Per-frame cost of `Vo::process` on 752x480 frames (EuRoC size) of a
//! synthetic textured room, and on 1226x370 frames (KITTI size) driving
//! down a long textured street-like box at 10 Hz, tracking with the default
//! configuration. Run: `cargo bench -p vo-core --bench vo_frame`.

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

/// A street-like box for the KITTI-size bench: facades at +-7 m, road at
/// 1.65 m below the camera, a far wall at 120 m, coarser texture.
const STREET: Room<'static> = Room {
    walls: &[
        Wall::new(2, 120.0, 11),
        Wall::new(1, 1.65, 12),
        Wall::new(1, -12.0, 13),
        Wall::new(0, -7.0, 14),
        Wall::new(0, 7.0, 15),
    ],
    fine: 0.25,
    coarse: 1.5,
    supersample: false,
    ..vo_core::testscene::ROOM
};

/// Driving at 10 Hz: 0.8 m a frame with a gentle weave and yaw.
fn drive(k: usize) -> Se3 {
    let t = k as f64 / 10.0;
    Se3::new(
        So3::exp(&Vec3::new(0.0, 0.05 * (0.8 * t).sin(), 0.0)),
        Vec3::new(1.0 * (0.8 * t).sin(), 0.0, 8.0 * t),
    )
}

/// Time the tracking frames of `n` frames along `pose` (the VO restarts
/// from the first frame until criterion has its iterations).
fn bench_frames(
    c: &mut Criterion,
    name: &str,
    cam: Camera,
    room: &Room,
    pose: fn(usize) -> Se3,
    n: usize,
) {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let frames: Vec<Vec<u8>> = (0..n)
        .map(|k| {
            let mut img = vec![0u8; w * h];
            room.render_into(&cam, &pose(k), &mut img)
                .expect("frame size");
            img
        })
        .collect();
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut done = 0u64;
            while done < iters {
                let mut vo: Box<Vo<Vec<u8>>> = Box::new(
                    Vo::new(cam, Config::default(), vec![0u8; storage_bytes(w, h)]).unwrap(),
                );
                let before = done;
                for (k, img) in frames.iter().enumerate() {
                    let view = ImageView::new(img, w, h).unwrap();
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
                assert!(done > before, "{name}: the VO never tracked");
            }
            total
        })
    });
}

fn bench(c: &mut Criterion) {
    let euroc = Camera::pinhole(752, 480, 458.0, 458.0, 375.5, 239.5);
    bench_frames(c, "vo_process_752x480_tracking", euroc, &ROOM, pose, 40);
    let kitti = Camera::pinhole(1226, 370, 707.09, 707.09, 601.89, 183.11);
    bench_frames(c, "vo_process_1226x370_driving", kitti, &STREET, drive, 40);
}

criterion_group!(benches, bench);
criterion_main!(benches);
