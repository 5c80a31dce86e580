//! Geometry, determinism and world-layout checks of the synthetic pipeline.

use vo_core::{Camera, Distortion, Se3, So3, Vec2, Vec3};

use super::photometric::{Photometric, Remap};
use super::raster::{self, RenderTarget};
use super::scene::{Material, Quad, Scene};
use super::texture::{Texture, TEXTURE_SIZE};
use super::{FrameBuffer, SynthSequence, SynthSpec, WorldFamily};

/// A white texture with dark Gaussian dots on an `n x n` grid of texel
/// centres; returns the texture and the dots' (s, t) quad coordinates.
fn dot_texture(n: usize) -> (&'static Texture, Vec<(f64, f64)>) {
    let size = TEXTURE_SIZE as f64;
    let sigma = 2.5;
    let mut centres = Vec::new();
    for a in 0..n {
        for b in 0..n {
            centres.push(((a as f64 + 0.5) / n as f64, (b as f64 + 0.5) / n as f64));
        }
    }
    let mut v = vec![1.0f32; TEXTURE_SIZE * TEXTURE_SIZE];
    for y in 0..TEXTURE_SIZE {
        for x in 0..TEXTURE_SIZE {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            for &(s, t) in &centres {
                let d2 = (px - s * size).powi(2) + (py - t * size).powi(2);
                if d2 < 200.0 {
                    v[y * TEXTURE_SIZE + x] -= 0.8 * (-d2 / (2.0 * sigma * sigma)).exp() as f32;
                }
            }
        }
    }
    (Box::leak(Box::new(Texture::from_values(&v))), centres)
}

/// Intensity-weighted centroid of the darkness around `guess`.
fn dark_centroid(img: &[f32], w: usize, h: usize, guess: Vec2, radius: i64) -> Option<Vec2> {
    let (gx, gy) = (guess.x.round() as i64, guess.y.round() as i64);
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for y in gy - radius..=gy + radius {
        for x in gx - radius..=gx + radius {
            if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                return None;
            }
            let d = (255.0 - img[y as usize * w + x as usize] as f64).max(0.0);
            // ignore the faint tail so the window edge does not bias
            let d = (d - 4.0).max(0.0);
            sw += d;
            sx += d * x as f64;
            sy += d * y as f64;
        }
    }
    (sw > 0.0).then(|| Vec2::new(sx / sw, sy / sw))
}

fn dot_scene() -> (Scene, Vec<Vec3>) {
    let (tex, centres) = dot_texture(6);
    let m = Material {
        texture: tex,
        texels_per_metre: None,
        offset: (0.0, 0.0),
        gain: 1.0,
        bias: 0.0,
    };
    // a 3 m panel 2.5 m ahead, turned 25 degrees about the vertical axis so
    // that perspective is not trivial
    let rot = So3::exp(&Vec3::new(0.0, 0.4363, 0.0));
    let normal = rot.act(&Vec3::new(0.0, 0.0, -1.0));
    let quad = Quad::facing(
        Vec3::new(0.1, 0.05, 2.5),
        normal,
        Vec3::new(0.0, -1.0, 0.0),
        3.0,
        3.0,
        &m,
    );
    let points = centres
        .iter()
        .map(|&(s, t)| quad.origin + quad.edge_u * s + quad.edge_v * t)
        .collect();
    let scene = Scene {
        quads: vec![quad],
        background: 255.0,
    };
    (scene, points)
}

#[test]
fn rendered_points_land_where_the_camera_projects_them() {
    let (scene, points) = dot_scene();
    let pinhole = Camera::pinhole(640, 480, 400.0, 410.0, 315.3, 242.7);
    let radtan = Camera {
        distortion: Distortion::RadTan {
            k1: -0.28340811,
            k2: 0.07395907,
            p1: 0.00019359,
            p2: 1.76187114e-05,
            k3: 0.0,
        },
        ..Camera::pinhole(752, 480, 458.654, 457.296, 367.215, 248.375)
    };
    // the camera moved: pose of the camera in the world
    let t_world_cam = Se3::new(
        So3::exp(&Vec3::new(0.02, -0.03, 0.01)),
        Vec3::new(0.05, -0.02, 0.1),
    );
    let t_cam_world = t_world_cam.inverse();
    for cam in [pinhole, radtan] {
        let mut target = RenderTarget::default();
        let (img, w, h) = match Remap::new(&cam) {
            None => {
                raster::render(&scene, &cam, &t_cam_world, &mut target);
                (
                    target.radiance.clone(),
                    cam.width as usize,
                    cam.height as usize,
                )
            }
            Some(remap) => {
                raster::render(&scene, &remap.canvas, &t_cam_world, &mut target);
                let (mut out, mut depth) = (Vec::new(), Vec::new());
                remap.apply(&target.radiance, &target.depth, &mut out, &mut depth);
                (out, cam.width as usize, cam.height as usize)
            }
        };
        let mut checked = 0;
        let mut worst = 0.0f64;
        for p in &points {
            let Some(uv) = cam.project(&t_cam_world.transform(p)) else {
                continue;
            };
            let Some(c) = dark_centroid(&img, w, h, uv, 9) else {
                continue;
            };
            let err = (c - uv).norm();
            // the centroid of a foreshortened dot is itself biased by a few
            // hundredths of a pixel on this oblique panel
            let tol = if cam.distortion == Distortion::None {
                0.08
            } else {
                0.12
            };
            assert!(
                err < tol,
                "{:?}: dot at {uv:?} rendered at {c:?} ({err} px)",
                cam.distortion
            );
            checked += 1;
            worst = worst.max(err);
        }
        eprintln!("{:?}: {checked} dots, worst {worst:.4} px", cam.distortion);
        assert!(checked >= 12, "only {checked} dots in view");
    }
}

#[test]
fn rendered_depth_agrees_with_ray_casting() {
    for world in [
        WorldFamily::Office,
        WorldFamily::Clutter,
        WorldFamily::Street,
    ] {
        let spec = SynthSpec::new(world, 11).with_frames(12);
        let seq = SynthSequence::new(spec).unwrap();
        let cam = *seq.camera();
        let mut frame = FrameBuffer::default();
        seq.render(7, &mut frame).unwrap();
        let pose = frame.pose();
        let (mut checked, mut bad) = (0, 0);
        for v in (0..cam.height as usize).step_by(7) {
            for u in (0..cam.width as usize).step_by(7) {
                let bearing = cam.unproject(&Vec2::new(u as f64, v as f64)).unwrap();
                let cast = seq.scene().depth_along(&pose, &bearing);
                let rendered = frame.depth()[v * cam.width as usize + u];
                match cast {
                    Some(z) => {
                        checked += 1;
                        if ((rendered as f64 - z) / z).abs() > 1e-4 {
                            bad += 1;
                        }
                    }
                    None => assert!(
                        rendered.is_infinite(),
                        "{world}: depth {rendered} where the ray hits nothing"
                    ),
                }
            }
        }
        // pixels whose centre lies exactly on a silhouette may differ
        assert!(checked > 1000, "{world}: {checked} pixels hit geometry");
        assert!(
            bad * 1000 <= checked,
            "{world}: {bad} of {checked} depths disagree"
        );
    }
}

#[test]
fn same_seed_same_images_in_any_order() {
    let spec = SynthSpec::training(WorldFamily::Hall, 42, 10).unwrap();
    let a = SynthSequence::new(spec.clone()).unwrap();
    let b = SynthSequence::new(spec).unwrap();
    let mut fa = FrameBuffer::default();
    let mut fb = FrameBuffer::default();
    a.render(9, &mut fa).unwrap();
    b.render(3, &mut fb).unwrap();
    b.render(9, &mut fb).unwrap();
    assert_eq!(fa.image(), fb.image());
    assert_eq!(fa.pose(), fb.pose());
    let c = SynthSequence::new(SynthSpec::training(WorldFamily::Hall, 43, 10).unwrap()).unwrap();
    let mut fc = FrameBuffer::default();
    c.render(9, &mut fc).unwrap();
    assert_ne!(fa.image(), fc.image());
    assert!(a.render(10, &mut fa).is_err());
    assert!(SynthSpec::training(WorldFamily::Hall, super::TRAIN_SEED_END, 10).is_err());
}

#[test]
fn camera_path_keeps_clear_of_every_surface_and_sees_texture() {
    for world in WorldFamily::ALL {
        for seed in [1u64, 2, 3] {
            let seq = SynthSequence::new(SynthSpec::new(world, seed).with_frames(200)).unwrap();
            let min = seq
                .poses()
                .iter()
                .map(|p| seq.scene().clearance(&p.translation))
                .fold(f64::INFINITY, f64::min);
            assert!(
                min > 0.9 * world.margin(),
                "{world} seed {seed}: camera {min} m from a surface"
            );
            let mut frame = FrameBuffer::default();
            for i in [0, 100, 199] {
                seq.render(i, &mut frame).unwrap();
                let img = frame.image();
                let (w, h) = frame.size();
                // mean absolute horizontal gradient: textured, not flat
                let mut g = 0u64;
                for y in 0..h {
                    for x in 1..w {
                        g += (img[y * w + x] as i64 - img[y * w + x - 1] as i64).unsigned_abs();
                    }
                }
                let mean = g as f64 / (w * h) as f64;
                assert!(
                    mean > 1.0,
                    "{world} seed {seed} frame {i}: mean gradient {mean}"
                );
            }
        }
    }
}

#[test]
fn photometric_effects_change_the_image_deterministically() {
    let spec = SynthSpec::new(WorldFamily::Office, 5).with_frames(6);
    let clean = SynthSequence::new(spec.clone().with_photometric(Photometric::ideal())).unwrap();
    let dark = Photometric {
        exposure: 0.3,
        blur_subframes: 3,
        ..Photometric::ideal()
    };
    let blurred = SynthSequence::new(spec.with_photometric(dark)).unwrap();
    let (mut a, mut b) = (FrameBuffer::default(), FrameBuffer::default());
    clean.render(4, &mut a).unwrap();
    blurred.render(4, &mut b).unwrap();
    let mean =
        |f: &FrameBuffer| f.image().iter().map(|&v| v as f64).sum::<f64>() / f.image().len() as f64;
    assert!(mean(&b) < 0.45 * mean(&a), "{} vs {}", mean(&b), mean(&a));
    // the exact middle sub-frame keeps the ground-truth depth
    assert_eq!(a.depth(), b.depth());
}

/// The frames are made for a sparse VO: FAST corners found in one frame are
/// tracked by vo-core's pyramidal KLT into the next to where the ground truth
/// (pose and rendered depth) says they are.
#[test]
fn fast_corners_track_with_klt_to_their_ground_truth_positions() {
    use vo_core::fast::{detect_grid, Grid};
    use vo_core::patch::{track_pyramidal, KltSettings};
    use vo_core::pyramid::{build_pyramid, levels, pyramid_bytes};
    let klt = KltSettings {
        max_iterations: 30,
        min_update_sq: 1e-4,
    };
    for world in WorldFamily::ALL {
        let seq = SynthSequence::new(SynthSpec::new(world, 4).with_frames(40)).unwrap();
        let cam = *seq.camera();
        let (w, h) = (cam.width as usize, cam.height as usize);
        let (mut fa, mut fb) = (FrameBuffer::default(), FrameBuffer::default());
        let (mut pa, mut pb) = (
            vec![0u8; pyramid_bytes(w, h)],
            vec![0u8; pyramid_bytes(w, h)],
        );
        let (mut total, mut good) = (0, 0);
        for i in [5, 20, 35] {
            seq.render(i, &mut fa).unwrap();
            seq.render(i + 1, &mut fb).unwrap();
            build_pyramid(&fa.view().unwrap(), &mut pa).unwrap();
            build_pyramid(&fb.view().unwrap(), &mut pb).unwrap();
            let (la, lb) = (levels(&pa, w, h).unwrap(), levels(&pb, w, h).unwrap());
            let grid = Grid::new(w, h, 30).unwrap();
            let mut corners = Vec::new();
            detect_grid(&la[0], &grid, &[], 8, 20, |c| {
                corners.push(c);
                true
            });
            // T_b_a: camera a -> camera b
            let rel = fb.pose().inverse() * fa.pose();
            for c in corners {
                let (x, y) = (c.x as usize, c.y as usize);
                let z = fa.depth()[y * w + x] as f64;
                if !z.is_finite() {
                    continue;
                }
                let n = cam
                    .unproject_normalized(&Vec2::new(x as f64, y as f64))
                    .unwrap();
                let Some(uv) = cam.project(&rel.transform(&(Vec3::new(n.x, n.y, 1.0) * z))) else {
                    continue;
                };
                if !cam.is_in_image(&uv, 16.0) {
                    continue;
                }
                total += 1;
                // start 1.5 px off, as from an imperfect motion prior
                let pred = (uv.x as f32 + 1.5, uv.y as f32 - 1.0);
                if let Some((p, _)) = track_pyramidal(&la, &lb, (x as f32, y as f32), pred, 2, &klt)
                {
                    if ((p.0 as f64 - uv.x).powi(2) + (p.1 as f64 - uv.y).powi(2)).sqrt() < 0.5 {
                        good += 1;
                    }
                }
            }
        }
        eprintln!("{world}: {good} of {total} corners tracked to within 0.5 px");
        assert!(total >= 60, "{world}: only {total} corners");
        // corners on silhouettes are not surface points and may fail
        assert!(good * 10 >= total * 7, "{world}: {good} of {total} tracked");
    }
}

/// The table-based sensor noise has the configured spread, no bias, and
/// neither neighbouring rows nor consecutive frames share it.
#[test]
fn sensor_noise_has_the_configured_spread_and_is_fresh_per_row_and_frame() {
    let spec = SynthSpec::new(WorldFamily::Office, 3).with_frames(4);
    let clean = SynthSequence::new(spec.clone().with_photometric(Photometric::ideal())).unwrap();
    let noisy = Photometric {
        read_noise: 3.0,
        ..Photometric::ideal()
    };
    let noisy = SynthSequence::new(spec.with_photometric(noisy)).unwrap();
    let (mut c, mut n) = (FrameBuffer::default(), FrameBuffer::default());
    let mut residuals = Vec::new();
    for i in [1, 2] {
        clean.render(i, &mut c).unwrap();
        noisy.render(i, &mut n).unwrap();
        // mid-grey pixels only, so clipping at 0 / 255 plays no part
        let r: Vec<f64> = c
            .image()
            .iter()
            .zip(n.image())
            .map(|(&a, &b)| {
                if (20..235).contains(&a) {
                    b as f64 - a as f64
                } else {
                    f64::NAN
                }
            })
            .collect();
        residuals.push(r);
    }
    let w = c.size().0;
    let corr = |a: &[f64], b: &[f64]| {
        let pairs: Vec<(f64, f64)> = a
            .iter()
            .zip(b)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|(&x, &y)| (x, y))
            .collect();
        let n = pairs.len() as f64;
        let (ma, mb) = (
            pairs.iter().map(|p| p.0).sum::<f64>() / n,
            pairs.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let cov = pairs.iter().map(|p| (p.0 - ma) * (p.1 - mb)).sum::<f64>() / n;
        let va = pairs.iter().map(|p| (p.0 - ma).powi(2)).sum::<f64>() / n;
        let vb = pairs.iter().map(|p| (p.1 - mb).powi(2)).sum::<f64>() / n;
        (ma, va.sqrt(), cov / (va * vb).sqrt())
    };
    let r = &residuals[0];
    let (mean, std, _) = corr(r, r);
    // sigma 3 plus the rounding of both images (variance 1/12 each)
    assert!(mean.abs() < 0.05, "noise mean {mean}");
    assert!(
        (std - (9.0f64 + 1.0 / 6.0).sqrt()).abs() < 0.1,
        "noise std {std}"
    );
    let (_, _, rows) = corr(&r[..r.len() - w], &r[w..]);
    let (_, _, cols) = corr(&r[..r.len() - 1], &r[1..]);
    let (_, _, frames) = corr(r, &residuals[1]);
    for (what, rho) in [("rows", rows), ("columns", cols), ("frames", frames)] {
        assert!(rho.abs() < 0.02, "neighbouring {what} correlate: {rho}");
    }
}
