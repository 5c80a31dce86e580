//! Per-frame cost of `Vo::process` on 752x480 frames (EuRoC size) of a
//! synthetic textured room, tracking with the default configuration.
//! Run: `cargo bench -p vo-core --bench vo_frame`.

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use vo_core::{storage_bytes, Camera, Config, Decisions, ImageView, Se3, So3, Stage, Vec3, Vo};

fn hash(a: i64, b: i64, c: i64) -> f64 {
    let mut h = (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (c as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h & 0xFFFF) as f64 / 65535.0
}

fn shade(o: &Vec3, d: &Vec3) -> f64 {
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
            let a = hash((u / 0.12).floor() as i64, (v / 0.12).floor() as i64, id);
            let b = hash(
                (u / 0.37).floor() as i64,
                (v / 0.37).floor() as i64,
                id + 17,
            );
            val = 40.0 + 150.0 * (0.6 * a + 0.4 * b);
        }
    }
    val
}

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
    let (w, h) = (cam.width as usize, cam.height as usize);
    let mut img = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let d = p.rotation.act(&Vec3::new(
                (x as f64 - cam.cx) / cam.fx,
                (y as f64 - cam.cy) / cam.fy,
                1.0,
            ));
            img[y * w + x] = shade(&p.translation, &d) as u8;
        }
    }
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
