use super::*;
use crate::testutil::{noisy, random_point, random_unit};
use crate::So3;

const N: usize = 200;

fn rot_err(a: &Se3, b: &Se3) -> f64 {
    (a.rotation.inverse() * b.rotation).angle()
}

fn dir_err(a: &Se3, b: &Se3) -> f64 {
    (a.translation.normalize() - b.translation.normalize()).norm()
}

/// A forward-ish camera motion with sideways components (VO-like).
fn vo_pose(rng: &mut Rng) -> Se3 {
    let r = So3::exp(&(random_unit(rng) * rng.uniform_range(0.02, 0.15)));
    let t = Vec3::new(
        rng.uniform_range(-1.0, 1.0),
        rng.uniform_range(-0.3, 0.3),
        rng.uniform_range(-1.0, 1.0),
    );
    Se3::new(r, t * (0.5 / t.norm()))
}

fn scene(rng: &mut Rng, pose: &Se3, sigma: f64) -> ([Vec3; N], [Vec3; N], [Vec3; N]) {
    let mut a = [Vec3::zeros(); N];
    let mut b = [Vec3::zeros(); N];
    let mut p = [Vec3::zeros(); N];
    for i in 0..N {
        p[i] = random_point(rng, pose);
        a[i] = noisy(rng, &p[i].normalize(), sigma);
        b[i] = noisy(rng, &pose.transform(&p[i]).normalize(), sigma);
    }
    (a, b, p)
}

#[test]
fn exact_general_scene_recovers_pose_to_1e9() {
    let mut rng = Rng::new(100);
    for trial in 0..10 {
        let pose = vo_pose(&mut rng);
        let (a, b, p) = scene(&mut rng, &pose, 0.0);
        let mut mask = [false; N];
        let mut pts = [Vec3::zeros(); N];
        let cfg = TwoViewConfig::default();
        let r = two_view_init(&a, &b, &cfg, &mut rng, &mut mask, &mut pts).unwrap();
        assert_eq!(r.model, TwoViewModel::Essential, "trial {trial}");
        assert!(
            rot_err(&r.pose_b_a, &pose) < 1e-9,
            "{}",
            rot_err(&r.pose_b_a, &pose)
        );
        assert!(
            dir_err(&r.pose_b_a, &pose) < 1e-9,
            "{}",
            dir_err(&r.pose_b_a, &pose)
        );
        assert_eq!(r.num_triangulated, N);
        let s = pose.translation.norm(); // true baseline: points scale by 1/s
        for i in 0..N {
            assert!(mask[i]);
            assert!((pts[i] * s - p[i]).norm() < 1e-8 * p[i].norm());
        }
    }
}

#[test]
fn noisy_scene_with_30_percent_outliers() {
    let mut rng = Rng::new(7);
    let sigma = 1.0 / 500.0; // 1 px at f = 500
    for _ in 0..5 {
        let pose = vo_pose(&mut rng);
        let (a, mut b, _) = scene(&mut rng, &pose, sigma);
        let mut is_out = [false; N];
        for i in 0..N {
            if i % 10 < 3 {
                b[i] = random_unit(&mut rng);
                b[i].z = b[i].z.abs() + 0.5;
                is_out[i] = true;
            }
        }
        let mut mask = [false; N];
        let mut pts = [Vec3::zeros(); N];
        let cfg = TwoViewConfig::from_pixel_sigma(1.0, 500.0);
        let r = two_view_init(&a, &b, &cfg, &mut rng, &mut mask, &mut pts).unwrap();
        assert_eq!(r.model, TwoViewModel::Essential);
        // the accuracy this noise allows: the maximum-likelihood pose on
        // the true inliers, found from the ground truth
        let clean: [bool; N] = core::array::from_fn(|i| !is_out[i]);
        let ml = crate::essential::refine_relative_pose(&pose, &a, &b, Some(&clean), 50).unwrap();
        let (re, ml_re) = (rot_err(&r.pose_b_a, &pose), rot_err(&ml, &pose));
        let (te, ml_te) = (dir_err(&r.pose_b_a, &pose), dir_err(&ml, &pose));
        // the result is the optimum of its own inlier set...
        let own =
            crate::essential::refine_relative_pose(&r.pose_b_a, &a, &b, Some(&mask), 50).unwrap();
        let moved = rot_err(&own, &r.pose_b_a);
        assert!(moved < 1e-3, "{moved:e}");
        // ...and as accurate as this noise and geometry allow (the
        // truncated inlier set moves the optimum by about the ML error)
        assert!(
            re < 3.0 * ml_re + 1e-3 && re < 1.5e-2,
            "rot {re:e} (ML {ml_re:e})"
        );
        assert!(
            te < 3.0 * ml_te + 1e-2 && te < 1e-1,
            "dir {te:e} (ML {ml_te:e})"
        );
        let flagged_out = (0..N).filter(|&i| is_out[i] && mask[i]).count();
        let kept_in = (0..N).filter(|&i| !is_out[i] && mask[i]).count();
        // a random outlier can land near its epipolar line by chance
        assert!(flagged_out <= 3, "{flagged_out} outliers kept");
        assert!(kept_in >= 125, "{kept_in} of 140 inliers kept");
    }
}

/// End to end through a real camera model: EuRoC cam0 intrinsics and
/// radial-tangential distortion, 0.7 px Gaussian pixel noise, 30%
/// mismatched keypoints; bearings come from `Camera::unproject`.
#[test]
fn pixel_noise_through_euroc_camera() {
    use crate::{Camera, Distortion};
    let cam = Camera {
        distortion: Distortion::RadTan {
            k1: -0.28340811,
            k2: 0.07395907,
            p1: 0.00019359,
            p2: 1.76187114e-05,
            k3: 0.0,
        },
        ..Camera::pinhole(752, 480, 458.654, 457.296, 367.215, 248.375)
    };
    let mut rng = Rng::new(21);
    let px = 0.7;
    let mut done = 0;
    while done < 3 {
        let pose = vo_pose(&mut rng);
        let mut a = [Vec3::zeros(); N];
        let mut b = [Vec3::zeros(); N];
        let mut is_out = [false; N];
        let mut k = 0;
        while k < N {
            let p = random_point(&mut rng, &pose);
            let (Some(ua), Some(ub)) = (cam.project(&p), cam.project(&pose.transform(&p))) else {
                continue;
            };
            if !(cam.is_in_image(&ua, 2.0) && cam.is_in_image(&ub, 2.0)) {
                continue;
            }
            let jitter = |rng: &mut Rng| crate::Vec2::new(rng.gaussian(), rng.gaussian()) * px;
            let ua = ua + jitter(&mut rng);
            let ub = if k % 10 < 3 {
                is_out[k] = true;
                crate::Vec2::new(rng.uniform_range(0.0, 751.0), rng.uniform_range(0.0, 479.0))
            } else {
                ub + jitter(&mut rng)
            };
            let (Some(fa), Some(fb)) = (cam.unproject(&ua), cam.unproject(&ub)) else {
                continue;
            };
            a[k] = fa;
            b[k] = fb;
            k += 1;
        }
        let mut mask = [false; N];
        let mut pts = [Vec3::zeros(); N];
        let cfg = TwoViewConfig::from_pixel_sigma(px, cam.fx);
        let r = two_view_init(&a, &b, &cfg, &mut rng, &mut mask, &mut pts).unwrap();
        assert_eq!(r.model, TwoViewModel::Essential);
        let clean: [bool; N] = core::array::from_fn(|i| !is_out[i]);
        let ml = refine_relative_pose(&pose, &a, &b, Some(&clean), 50).unwrap();
        let (re, te) = (rot_err(&r.pose_b_a, &pose), dir_err(&r.pose_b_a, &pose));
        let (ml_re, ml_te) = (rot_err(&ml, &pose), dir_err(&ml, &pose));
        // the result is at least as good, on its own inlier set, as the
        // optimum next to the truth (the cost has several minima along
        // its flat valley), and near the accuracy the clean data allow:
        // a kept near-line outlier or dropped tail inlier moves it along
        // that valley
        let cost = |p: &Se3| {
            let e = crate::essential::essential_from_pose(p);
            (0..N)
                .filter(|&i| mask[i])
                .map(|i| crate::essential::sampson_error(&e, &a[i], &b[i]).powi(2))
                .sum::<f64>()
        };
        let near_truth = refine_relative_pose(&pose, &a, &b, Some(&mask), 50).unwrap();
        let ratio = cost(&r.pose_b_a) / cost(&near_truth);
        assert!(ratio <= 1.0 + 1e-3, "{ratio}");
        assert!(
            re < 3.0 * ml_re + 3e-3 && re < 1.5e-2,
            "rot {re:e} ML {ml_re:e}"
        );
        assert!(
            te < 3.0 * ml_te + 3e-2 && te < 1e-1,
            "dir {te:e} ML {ml_te:e}"
        );
        let kept_out = (0..N).filter(|&i| is_out[i] && mask[i]).count();
        let kept_in = (0..N).filter(|&i| !is_out[i] && mask[i]).count();
        assert!(kept_out <= 3 && kept_in >= 120, "{kept_out} {kept_in}");
        // scale: unit baseline, points consistent with the true geometry
        assert!((r.pose_b_a.translation.norm() - 1.0).abs() < 1e-12);
        done += 1;
    }
}

#[test]
fn planar_scene_takes_homography_path() {
    let mut rng = Rng::new(9);
    let sigma = 1.0 / 500.0;
    for _ in 0..5 {
        // sideways motion (a drone crossing over a wall or the ground)
        let r = So3::exp(&(random_unit(&mut rng) * 0.1));
        let t = Vec3::new(
            1.0,
            rng.uniform_range(-0.3, 0.3),
            rng.uniform_range(-0.3, 0.3),
        );
        let pose = Se3::new(r, t * (0.5 / t.norm()));
        // a tilted ground-like plane, points in front of both cameras
        let n = Vec3::new(0.1, -0.3, 0.95).normalize();
        let d = 4.0;
        let mut a = [Vec3::zeros(); N];
        let mut b = [Vec3::zeros(); N];
        let mut k = 0;
        while k < N {
            let dir = Vec3::new(
                rng.uniform_range(-0.6, 0.6),
                rng.uniform_range(-0.6, 0.6),
                1.0,
            );
            let den = n.dot(&dir);
            if den < 0.05 {
                continue;
            }
            let p = dir * (d / den);
            let pb = pose.transform(&p);
            if p.norm() < 25.0 && pb.z > 0.5 {
                a[k] = noisy(&mut rng, &p.normalize(), sigma);
                b[k] = noisy(&mut rng, &pb.normalize(), sigma);
                k += 1;
            }
        }
        let mut mask = [false; N];
        let mut pts = [Vec3::zeros(); N];
        let cfg = TwoViewConfig::from_pixel_sigma(1.0, 500.0);
        let r = two_view_init(&a, &b, &cfg, &mut rng, &mut mask, &mut pts).unwrap();
        assert_eq!(
            r.model,
            TwoViewModel::Homography,
            "gric {} {}",
            r.gric_homography,
            r.gric_essential
        );
        assert!(
            rot_err(&r.pose_b_a, &pose) < 6e-3,
            "{}",
            rot_err(&r.pose_b_a, &pose)
        );
        assert!(
            dir_err(&r.pose_b_a, &pose) < 5e-2,
            "{}",
            dir_err(&r.pose_b_a, &pose)
        );
        // triangulated points lie on the plane (scaled by the baseline):
        // depth noise grows as the parallax shrinks, so most within 10%
        let s = pose.translation.norm();
        let (mut near, mut total) = (0usize, 0usize);
        for (p, m) in pts.iter().zip(mask.iter()) {
            if *m {
                total += 1;
                near += usize::from((n.dot(&(p * s)) - d).abs() < 0.1 * d);
            }
        }
        assert!(
            total >= 150 && near * 100 >= total * 95,
            "{near} of {total}"
        );
    }
}

#[test]
fn pure_rotation_is_insufficient_parallax() {
    let mut rng = Rng::new(13);
    for sigma in [0.0, 1.0 / 500.0] {
        let pose = Se3::new(So3::exp(&Vec3::new(0.05, -0.1, 0.02)), Vec3::zeros());
        let (a, b, _) = scene(&mut rng, &pose, sigma);
        let mut mask = [false; N];
        let mut pts = [Vec3::zeros(); N];
        let cfg = TwoViewConfig::default();
        let r = two_view_init(&a, &b, &cfg, &mut rng, &mut mask, &mut pts);
        assert_eq!(r.err(), Some(Error::InsufficientParallax), "sigma {sigma}");
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let mut rng = Rng::new(1);
    let pose = vo_pose(&mut rng);
    let (a, b, _) = scene(&mut rng, &pose, 0.0);
    let cfg = TwoViewConfig::default();
    let mut mask = [false; N];
    let mut pts = [Vec3::zeros(); N];
    let mut bad = a;
    bad[17].y = f64::NAN;
    assert_eq!(
        two_view_init(&bad, &b, &cfg, &mut rng, &mut mask, &mut pts).err(),
        Some(Error::NonFinite)
    );
    bad[17] = Vec3::zeros();
    assert_eq!(
        two_view_init(&bad, &b, &cfg, &mut rng, &mut mask, &mut pts).err(),
        Some(Error::Degenerate)
    );
    assert_eq!(
        two_view_init(
            &a[..5],
            &b[..5],
            &cfg,
            &mut rng,
            &mut mask[..5],
            &mut pts[..5]
        )
        .err(),
        Some(Error::NotEnoughPoints)
    );
    assert_eq!(
        two_view_init(&a, &b[..N - 1], &cfg, &mut rng, &mut mask, &mut pts).err(),
        Some(Error::LengthMismatch)
    );
    assert_eq!(
        two_view_init(&a, &b, &cfg, &mut rng, &mut mask[..3], &mut pts).err(),
        Some(Error::LengthMismatch)
    );
    // all bearings identical: nothing can be estimated
    let same = [Vec3::new(0.0, 0.0, 1.0); N];
    assert!(two_view_init(&same, &same, &cfg, &mut rng, &mut mask, &mut pts).is_err());
    // pure noise: no consistent model
    let mut ra = [Vec3::zeros(); N];
    let mut rb = [Vec3::zeros(); N];
    for i in 0..N {
        ra[i] = random_unit(&mut rng);
        rb[i] = random_unit(&mut rng);
    }
    assert!(two_view_init(&ra, &rb, &cfg, &mut rng, &mut mask, &mut pts).is_err());
    let bad_cfg = TwoViewConfig { sigma: -1.0, ..cfg };
    assert_eq!(
        two_view_init(&a, &b, &bad_cfg, &mut rng, &mut mask, &mut pts).err(),
        Some(Error::InvalidConfig)
    );
}

#[test]
fn same_seed_gives_identical_result() {
    let mut rng = Rng::new(5);
    let pose = vo_pose(&mut rng);
    let (a, b, _) = scene(&mut rng, &pose, 1.0 / 500.0);
    let cfg = TwoViewConfig::default();
    let run = |seed| {
        let mut r = Rng::new(seed);
        let mut mask = [false; N];
        let mut pts = [Vec3::zeros(); N];
        let res = two_view_init(&a, &b, &cfg, &mut r, &mut mask, &mut pts).unwrap();
        (res, mask, pts)
    };
    let (r1, m1, p1) = run(77);
    let (r2, m2, p2) = run(77);
    assert_eq!(r1, r2);
    assert_eq!(m1, m2);
    assert_eq!(p1, p2);
    let (r3, _, _) = run(78);
    // another seed still finds the same pose within noise
    assert!(rot_err(&r1.pose_b_a, &r3.pose_b_a) < 5e-3);
}
