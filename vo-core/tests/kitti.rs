//! Real-image check on the KITTI 07 slice in `../shared/data/kitti` (160
//! frames, ground-truth initialisation). Long: run with
//! `cargo test -p vo-core --release --test kitti -- --ignored --nocapture`.

use std::path::Path;

use vo_core::{storage_bytes, umeyama, Camera, Config, Decisions, ImageView, Se3, Stage, Vec3, Vo};

const ROOT: &str = "../shared/data/kitti";

fn load_poses(path: &Path) -> Vec<Se3> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            let m: [f64; 12] = v.try_into().unwrap();
            Se3::from_matrix3x4(&m).unwrap()
        })
        .collect()
}

fn run(cfg: Config) -> Option<(usize, usize, f64, f64, usize)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(ROOT);
    if !root.exists() {
        eprintln!("skipping: ../shared/data/kitti not found");
        return None;
    }
    let seq = root.join("sequences/07");
    let gt = load_poses(&root.join("poses/07.txt"));
    let cam = Camera::pinhole(1226, 370, 707.0912, 707.0912, 601.8873, 183.1104);
    let mut vo: Box<Vo<Vec<u8>>> =
        Box::new(Vo::new(cam, cfg, vec![0u8; storage_bytes(1226, 370)]).unwrap());
    let (mut est, mut truth) = (Vec::new(), Vec::new());
    let mut resets = 0;
    let mut kfs = 0;
    let t0 = std::time::Instant::now();
    for (i, g) in gt.iter().enumerate() {
        let img = image::open(seq.join(format!("image_0/{i:06}.png")))
            .unwrap()
            .to_luma8();
        let view =
            ImageView::new(img.as_raw(), img.width() as usize, img.height() as usize).unwrap();
        let r = vo
            .process(view, i as f64 * 0.1, Decisions::HEURISTIC, Some(g))
            .unwrap();
        if r.stage == Stage::Lost {
            resets += 1;
            if est.len() > 3 {
                let s = umeyama(&est, &truth, true).unwrap();
                let rmse = (est
                    .iter()
                    .zip(&truth)
                    .map(|(e, t)| (s.transform(e) - t).norm_squared())
                    .sum::<f64>()
                    / est.len() as f64)
                    .sqrt();
                eprintln!("segment of {} frames: ATE {rmse:.3} m", est.len());
            }
            est.clear();
            truth.clear();
        }
        kfs += r.keyframe_inserted as usize;
        if std::env::var("VO_VERBOSE").is_ok() {
            eprintln!(
                "{i} {:?} tracked {} landmarks {} kf {} kfs {} inl {} lost {}",
                r.stage,
                r.tracked,
                r.map_stats[0],
                r.keyframe_inserted,
                r.keyframes_in_map,
                r.inliers,
                r.lost
            );
        }
        if r.stage == Stage::Tracking {
            est.push(r.pose.translation);
            truth.push(g.translation);
        }
    }
    let ms = t0.elapsed().as_secs_f64() * 1e3 / gt.len() as f64;
    let s = umeyama(&est, &truth, true).ok()?;
    let rmse = (est
        .iter()
        .zip(&truth)
        .map(|(e, t)| (s.transform(e) - t).norm_squared())
        .sum::<f64>()
        / est.len() as f64)
        .sqrt();
    let dist: f64 = gt
        .windows(2)
        .map(|w| (w[1].translation - w[0].translation).norm())
        .sum();
    let _ = Vec3::zeros();
    Some((est.len(), resets, rmse, 100.0 * rmse / dist, kfs))
        .inspect(|_| eprintln!("ms/frame (incl. png decode) {ms:.1}"))
}

/// The KITTI 07 slice completes with ATE at most 2% of the distance.
#[test]
#[ignore]
fn kitti07_slice_gt_init() {
    let mut cfg = Config::default();
    if let Ok(s) = std::env::var("VO_CFG") {
        for kv in s.split(',') {
            let (k, v) = kv.split_once('=').unwrap();
            cfg.set(k, v.parse().unwrap()).unwrap();
        }
    }
    let Some((n, resets, ate, pct, kfs)) = run(cfg) else {
        return;
    };
    eprintln!("tracked {n}/160 resets {resets} ATE {ate:.3} m = {pct:.2}% keyframes {kfs}");
    assert_eq!(resets, 0);
    assert!(pct <= 2.0);
}
