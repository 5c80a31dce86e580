//! Two-view geometry benchmarks on 200 synthetic correspondences (1 px noise
//! at f = 500 px, 30% outliers): RANSAC essential (5-point + refit), the full
//! two-view initialisation (H and E RANSAC, selection, triangulation), and
//! P3P RANSAC for relocalisation.
//!
//! Run: `cargo bench -p vo-core --bench twoview`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use vo_core::essential::{five_point, EssentialEstimator};
use vo_core::pnp::absolute_pose_ransac;
use vo_core::ransac::{ransac, Models, RansacConfig};
use vo_core::testutil::{noisy, random_point, random_unit};
use vo_core::twoview::{two_view_init, TwoViewConfig};
use vo_core::{Rng, Se3, So3, Vec3};

const N: usize = 200;
const SIGMA: f64 = 1.0 / 500.0;

/// Points of frame a, bearings in a and b (30% of b replaced by outliers).
fn scene(rng: &mut Rng) -> (Se3, Vec<Vec3>, Vec<Vec3>, Vec<Vec3>) {
    let pose = Se3::new(
        So3::exp(&Vec3::new(0.03, -0.08, 0.02)),
        Vec3::new(0.4, 0.05, 0.3),
    );
    let (mut pts, mut a, mut b) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..N {
        let p = random_point(rng, &pose);
        let pb = pose.transform(&p);
        pts.push(p);
        a.push(noisy(rng, &p.normalize(), SIGMA));
        b.push(if i % 10 < 3 {
            random_unit(rng)
        } else {
            noisy(rng, &pb.normalize(), SIGMA)
        });
    }
    (pose, pts, a, b)
}

fn bench(c: &mut Criterion) {
    let mut rng = Rng::new(1);
    let (pose, pts, a, b) = scene(&mut rng);
    let cfg = TwoViewConfig::from_pixel_sigma(1.0, 500.0);

    c.bench_function("five_point_minimal", |bch| {
        let fa = [a[1], a[2], a[4], a[5], a[6]];
        let fb = [b[1], b[2], b[4], b[5], b[6]];
        bch.iter(|| {
            let mut out = Models::new();
            five_point(black_box(&fa), black_box(&fb), &mut out);
            out.len()
        })
    });

    c.bench_function("ransac_essential_200", |bch| {
        let est = EssentialEstimator::new(&a, &b).unwrap();
        let mut mask = vec![false; N];
        let mut r = Rng::new(7);
        bch.iter(|| {
            ransac(&est, &cfg.ransac_essential, &mut r, &mut mask)
                .map(|x| x.num_inliers)
                .unwrap_or(0)
        })
    });

    c.bench_function("two_view_init_200", |bch| {
        let mut mask = vec![false; N];
        let mut out = vec![Vec3::zeros(); N];
        let mut r = Rng::new(7);
        bch.iter(|| {
            two_view_init(&a, &b, &cfg, &mut r, &mut mask, &mut out)
                .map(|x| x.num_triangulated)
                .unwrap_or(0)
        })
    });

    // relocalisation: the frame-a points seen from b
    let fb: Vec<Vec3> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if i % 10 < 3 {
                random_unit(&mut rng)
            } else {
                noisy(&mut rng, &pose.transform(p).normalize(), SIGMA)
            }
        })
        .collect();
    c.bench_function("ransac_p3p_200", |bch| {
        let cfg = RansacConfig {
            threshold: 3.0 * SIGMA,
            min_inliers: 20,
            ..RansacConfig::default()
        };
        let mut mask = vec![false; N];
        let mut r = Rng::new(7);
        bch.iter(|| {
            absolute_pose_ransac(&pts, &fb, &cfg, &mut r, &mut mask)
                .map(|x| x.num_inliers)
                .unwrap_or(0)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
