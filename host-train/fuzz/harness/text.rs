//! The `text` fuzz harness, shared by the cargo-fuzz target
//! (`fuzz_targets/text.rs`) and the seed-corpus test
//! (`host-train/tests/fuzz_seeds.rs`): every text file format `rlvo` reads.
//! The first input byte picks the parser, the rest is the file's text.
//! Each parser must return a value or a typed error naming the file: no
//! panic, no hang; what it returns must hold the promised invariants
//! (finite values, strictly increasing stamps, rotations), and a parsed
//! trajectory must survive a write/read round trip.

use std::path::Path;

use host_train::dataset::text;
use host_train::eval::{evaluate, EvalConfig};
use host_train::trajectory::parse_times;
use host_train::{Error, Trajectory};

/// The parsers, in mode order.
pub const PARSERS: [&str; 10] = [
    "tum trajectory",
    "kitti poses",
    "euroc ground truth csv",
    "kitti times.txt",
    "kitti calib.txt",
    "euroc cam0/data.csv",
    "tum rgb.txt",
    "euroc sensor.yaml",
    "tum calibration.txt",
    "eval: two tum trajectories split by a NUL",
];

fn check_trajectory(t: &Trajectory) {
    assert_eq!(t.stamps.len(), t.poses.len());
    assert!(
        t.stamps.windows(2).all(|w| w[1] > w[0]),
        "stamps not increasing"
    );
    assert!(t.stamps.iter().all(|s| s.is_finite()));
    for p in &t.poses {
        assert!(p.is_finite());
        let q = p.rotation.quaternion_xyzw();
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((n - 1.0).abs() < 1e-9, "stored rotation not unit: {n}");
    }
}

fn check_stamps(stamps: &[f64]) {
    assert!(stamps.iter().all(|s| s.is_finite()));
    assert!(
        stamps.windows(2).all(|w| w[1] > w[0]),
        "stamps not increasing"
    );
}

/// An error must name the file it is about.
fn check_error(e: &Error, path: &Path) {
    let msg = e.to_string();
    assert!(
        msg.contains(&path.display().to_string()),
        "error does not name the file: {msg}"
    );
}

/// Run the harness on one input.
pub fn run(data: &[u8]) {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    // the readers read files as UTF-8 text (anything else is an I/O error)
    let Ok(s) = std::str::from_utf8(rest) else {
        return;
    };
    let p = Path::new("fuzz/input.txt");
    let dir = Path::new("fuzz");
    match usize::from(mode) % PARSERS.len() {
        0 => match Trajectory::parse_tum(s, p) {
            Ok(t) => {
                check_trajectory(&t);
                let back = Trajectory::parse_tum(&t.to_tum_string(), p).expect("round trip");
                assert_eq!(back.len(), t.len());
                assert_eq!(back.stamps, t.stamps);
            }
            Err(e) => check_error(&e, p),
        },
        1 => match Trajectory::parse_kitti_poses(s, p) {
            Ok(poses) => {
                let t = Trajectory {
                    stamps: (0..poses.len()).map(|i| i as f64).collect(),
                    poses,
                };
                check_trajectory(&t);
                let back =
                    Trajectory::parse_kitti_poses(&t.to_kitti_string(), p).expect("round trip");
                assert_eq!(back.len(), t.len());
            }
            Err(e) => check_error(&e, p),
        },
        2 => match Trajectory::parse_euroc_csv(s, p) {
            Ok(t) => check_trajectory(&t),
            Err(e) => check_error(&e, p),
        },
        3 => match parse_times(s, p) {
            Ok(t) => check_stamps(&t),
            Err(e) => check_error(&e, p),
        },
        4 => match text::kitti_calib(s, p) {
            Ok(k) => assert!(k.iter().all(|v| v.is_finite())),
            Err(e) => check_error(&e, p),
        },
        5 => match text::euroc_image_list(s, p, dir) {
            Ok((stamps, images)) => {
                check_stamps(&stamps);
                assert_eq!(stamps.len(), images.len());
            }
            Err(e) => check_error(&e, p),
        },
        6 => match text::tum_image_list(s, p, dir) {
            Ok((stamps, images)) => {
                check_stamps(&stamps);
                assert_eq!(stamps.len(), images.len());
            }
            Err(e) => check_error(&e, p),
        },
        7 => match text::euroc_sensor_yaml(s, p) {
            Ok((cam, t_bs)) => {
                assert!(cam.width > 0 && cam.height > 0);
                assert!(t_bs.is_finite());
            }
            Err(e) => check_error(&e, p),
        },
        8 => match text::tum_calibration(s, p, (640, 480)) {
            Ok(cam) => assert!(cam.fx.is_finite() && cam.cy.is_finite()),
            Err(e) => check_error(&e, p),
        },
        _ => {
            let (a, b) = s.split_once('\0').unwrap_or((s, s));
            let (Ok(gt), Ok(est)) = (Trajectory::parse_tum(a, p), Trajectory::parse_tum(b, p))
            else {
                return;
            };
            if let Ok(r) = evaluate(&gt, &est, &EvalConfig::default()) {
                // inf is an honest overflow of coordinates near f64::MAX; NaN
                // or a non-positive scale would be a wrong answer
                assert!(r.ate.rmse >= 0.0, "{r:?}");
                assert!(r.alignment.scale > 0.0, "{r:?}");
            }
        }
    }
}
