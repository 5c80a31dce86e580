//! Loader tests: the real slices in `../shared/data` and small fixtures of
//! all four layouts written to a temp dir, plus bad input.

use std::fs;
use std::path::Path;

use vo_core::{Distortion, Se3, So3, Vec3};

use super::*;
use crate::testutil::{shared_data, TempDir};
use crate::trajectory::write_times;

const W: u32 = 32;
const H: u32 = 24;

pub(super) fn grey(seed: u8, w: u32, h: u32) -> GrayImage {
    let data = (0..w * h)
        .map(|i| (i as u8).wrapping_mul(7).wrapping_add(seed))
        .collect();
    GrayImage {
        width: w,
        height: h,
        data,
    }
}

fn pose(i: usize) -> Se3 {
    let a = i as f64;
    Se3::new(
        So3::exp(&Vec3::new(0.01 * a, 0.02 * a, -0.01 * a)),
        Vec3::new(0.1 * a, -0.05 * a, 0.3 * a),
    )
}

fn close(a: &Se3, b: &Se3, tol: f64) -> bool {
    (a.translation - b.translation).norm() < tol
        && (a.rotation.inverse() * b.rotation).angle() < tol
}

fn write(path: &Path, text: &str) {
    fs::create_dir_all(path.parent().unwrap()).unwrap();
    fs::write(path, text).unwrap();
}

// ---------------------------------------------------------------- fixtures

const T_BS: [f64; 12] = [
    0.0, -1.0, 0.0, 0.1, 1.0, 0.0, 0.0, -0.2, 0.0, 0.0, 1.0, 0.05,
];

/// EuRoC: 5 images at 20 Hz, body ground truth at 40 Hz starting half a
/// sample early so every image time needs interpolation.
fn euroc_fixture(root: &Path) -> Trajectory {
    let cam = root.join("mav0/cam0");
    let mut csv = String::from("#timestamp [ns],filename\n");
    let t0: u64 = 1_403_715_273_262_142_976;
    for i in 0..5u64 {
        let ns = t0 + i * 50_000_000;
        csv.push_str(&format!("{ns},{ns}.png\n"));
        fs::create_dir_all(cam.join("data")).unwrap();
        grey(i as u8, W, H)
            .write_png(&cam.join(format!("data/{ns}.png")))
            .unwrap();
    }
    write(&cam.join("data.csv"), &csv);
    let m: Vec<String> = T_BS.iter().map(|v| v.to_string()).collect();
    write(
        &cam.join("sensor.yaml"),
        &format!(
            "%YAML:1.0\nsensor_type: camera\nT_BS:\n  cols: 4\n  rows: 4\n  data: [{},\n    {},\n    {},\n    0.0, 0.0, 0.0, 1.0]\nrate_hz: 20\nresolution: [{W}, {H}]\ncamera_model: pinhole\nintrinsics: [30.0, 31.0, 15.5, 11.5] #fu, fv, cu, cv\ndistortion_model: radial-tangential\ndistortion_coefficients: [-0.28, 0.07, 0.0002, 1.7e-05]\n",
            m[..4].join(", "),
            m[4..8].join(", "),
            m[8..].join(", ")
        ),
    );
    let mut gt = String::from("#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], v_x\n");
    let mut body = Trajectory::default();
    for k in 0..12u64 {
        let ns = t0 - 12_500_000 + k * 25_000_000;
        let p = pose(k as usize);
        let a = p.to_array7();
        gt.push_str(&format!(
            "{ns},{},{},{},{},{},{},{},0.0\n",
            a[0], a[1], a[2], a[6], a[3], a[4], a[5]
        ));
        body.stamps
            .push((ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 * 1e-9);
        body.poses.push(p);
    }
    write(&root.join("mav0/state_groundtruth_estimate0/data.csv"), &gt);
    body
}

/// TUM: 4 colour images, ground truth at 4x the rate; the last image lies
/// after the end of the ground truth.
fn tum_fixture(root: &Path) -> Trajectory {
    let mut rgb = String::from("# color images\n# file: 'x.bag'\n# timestamp filename\n");
    for i in 0..4 {
        let t = 1305031102.175304 + i as f64 * 0.04;
        rgb.push_str(&format!("{t:.6} rgb/{t:.6}.png\n"));
        fs::create_dir_all(root.join("rgb")).unwrap();
        let img = image::RgbImage::from_fn(W, H, |x, _| image::Rgb([200, (x * 4) as u8, 10]));
        img.save(root.join(format!("rgb/{t:.6}.png"))).unwrap();
    }
    write(&root.join("rgb.txt"), &rgb);
    let mut gt = Trajectory::default();
    for k in 0..13 {
        gt.stamps.push(1305031102.17 + k as f64 * 0.01);
        gt.poses.push(pose(k));
    }
    gt.write_tum(root.join("groundtruth.txt")).unwrap();
    write(
        &root.join("calibration.txt"),
        "# fx fy cx cy\n30 30 15.5 11.5\n",
    );
    gt
}

/// KITTI: `dataset/sequences/05` with 6 images, 7 times and 6 poses.
pub(super) fn kitti_fixture(dataset: &Path) -> std::path::PathBuf {
    let seq = dataset.join("sequences/05");
    fs::create_dir_all(seq.join("image_0")).unwrap();
    for i in 0..6 {
        grey(i as u8, W, H)
            .write_png(&seq.join(format!("image_0/{i:06}.png")))
            .unwrap();
    }
    write(
        &seq.join("calib.txt"),
        "P0: 3.0e+01 0 1.55e+01 0 0 3.1e+01 1.15e+01 0 0 0 1 0\nP1: 3.0e+01 0 1.55e+01 -1.0e+01 0 3.1e+01 1.15e+01 0 0 0 1 0\n",
    );
    write_times(seq.join("times.txt"), &[0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]).unwrap();
    let traj = Trajectory {
        stamps: (0..6).map(|i| i as f64).collect(),
        poses: (0..6).map(pose).collect(),
    };
    fs::create_dir_all(dataset.join("poses")).unwrap();
    traj.write_kitti(dataset.join("poses/05.txt")).unwrap();
    seq
}

/// TartanAir: 3 images, the camera flies north (NED x) while yawing.
fn tartanair_fixture(root: &Path) {
    fs::create_dir_all(root.join("image_left")).unwrap();
    let mut poses = String::new();
    for i in 0..3 {
        grey(i as u8, 640, 480)
            .write_png(&root.join(format!("image_left/{i:06}_left.png")))
            .unwrap();
        let yaw = So3::exp(&Vec3::new(0.0, 0.0, 0.1 * i as f64)); // about NED down
        let q = yaw.quaternion_xyzw();
        poses.push_str(&format!(
            "{} 0 0 {} {} {} {}\n",
            i as f64, q[0], q[1], q[2], q[3]
        ));
    }
    write(&root.join("pose_left.txt"), &poses);
}

// ------------------------------------------------------------- fixture tests

#[test]
fn euroc_fixture_reads_camera_poses_via_t_bs() {
    let dir = TempDir::new("ds_euroc");
    let body = euroc_fixture(dir.path());
    let seq = Sequence::open(dir.path(), None).unwrap();
    assert_eq!(seq.format(), Format::Euroc);
    assert_eq!(seq.len(), 5);
    let c = seq.camera();
    assert_eq!(
        (c.width, c.height, c.fx, c.fy, c.cx, c.cy),
        (W, H, 30.0, 31.0, 15.5, 11.5)
    );
    assert!(matches!(c.distortion, Distortion::RadTan { k1, .. } if k1 == -0.28));
    let t_bs = Se3::from_matrix3x4(&T_BS).unwrap();
    for i in 0..5 {
        let t = seq.timestamp(i).unwrap();
        let expect = body.pose_at(t).unwrap() * t_bs;
        assert!(
            close(&seq.ground_truth(i).unwrap(), &expect, 1e-9),
            "frame {i}"
        );
        // the image time sits between two samples: not equal to either
        assert!(!close(
            &seq.ground_truth(i).unwrap(),
            &(body.poses[2 * i] * t_bs),
            1e-3
        ));
        assert_eq!(seq.image(i).unwrap(), grey(i as u8, W, H));
    }
    // the same through mav0/ directly and with the format given
    let again = Sequence::open(dir.path().join("mav0"), Some(Format::Euroc)).unwrap();
    assert_eq!(again.len(), 5);
    assert_eq!(seq.ground_truth_trajectory().len(), 5);
}

#[test]
fn tum_fixture_associates_ground_truth_and_converts_colour() {
    let dir = TempDir::new("ds_tum");
    let gt = tum_fixture(dir.path());
    let seq = Sequence::open(dir.path(), None).unwrap();
    assert_eq!(seq.format(), Format::Tum);
    assert_eq!(seq.len(), 4);
    assert_eq!(seq.camera().fx, 30.0);
    assert_eq!(seq.camera().distortion, Distortion::None);
    for i in 0..3 {
        let t = seq.timestamp(i).unwrap();
        assert!(close(
            &seq.ground_truth(i).unwrap(),
            &gt.pose_at(t).unwrap(),
            1e-9
        ));
    }
    assert!(seq.ground_truth(3).is_none(), "after the ground truth ends");
    let img = seq.image(1).unwrap();
    assert_eq!((img.width, img.height), (W, H));
    // luma of (200, 4x, 10): grows with x, about 0.2126*200 + 0.7152*4x + 0.0722*10
    let row: Vec<u8> = img.data[..W as usize].to_vec();
    assert!(row.windows(2).all(|w| w[1] >= w[0]));
    assert!((row[0] as i32 - 43).abs() <= 2, "{}", row[0]);
}

#[test]
fn tum_without_calibration_uses_freiburg_defaults() {
    let dir = TempDir::new("ds_rgbd_dataset_freiburg3_x");
    tum_fixture(dir.path());
    fs::remove_file(dir.path().join("calibration.txt")).unwrap();
    // the published calibrations are for 640x480 frames (a principal point
    // at 320 is outside a smaller image: refused as an absurd calibration)
    let e = Sequence::open(dir.path(), Some(Format::Tum)).unwrap_err();
    assert!(matches!(e, Error::InvalidCamera { .. }), "{e:?}");
    for entry in fs::read_dir(dir.path().join("rgb")).unwrap() {
        grey(0, 640, 480).write_png(&entry.unwrap().path()).unwrap();
    }
    let seq = Sequence::open(dir.path(), Some(Format::Tum)).unwrap();
    assert_eq!(seq.camera().fx, 535.4);
    assert_eq!((seq.camera().width, seq.camera().height), (640, 480));
    let fr1 = tum_default_camera(1).unwrap();
    assert!(matches!(fr1.distortion, Distortion::RadTan { .. }));
    assert!(tum_default_camera(4).is_none());
}

#[test]
fn kitti_fixture_reads_calib_times_and_poses() {
    let dir = TempDir::new("ds_kitti");
    let seq_dir = kitti_fixture(dir.path());
    let seq = Sequence::open(&seq_dir, None).unwrap();
    assert_eq!(seq.format(), Format::Kitti);
    assert_eq!(seq.name(), "05");
    assert_eq!(seq.len(), 6);
    let c = seq.camera();
    assert_eq!(
        (c.width, c.height, c.fx, c.fy, c.cx, c.cy),
        (W, H, 30.0, 31.0, 15.5, 11.5)
    );
    assert_eq!(seq.timestamp(5), Some(0.5));
    assert_eq!(seq.timestamp(6), None);
    for i in 0..6 {
        assert!(close(&seq.ground_truth(i).unwrap(), &pose(i), 1e-12));
    }
    assert_eq!(seq.image(4).unwrap(), grey(4, W, H));
    // no poses file: no ground truth, still a sequence
    fs::remove_file(dir.path().join("poses/05.txt")).unwrap();
    let seq = Sequence::open(&seq_dir, None).unwrap();
    assert!(!seq.has_ground_truth());
}

#[test]
fn tartanair_fixture_converts_ned_to_camera_axes() {
    let dir = TempDir::new("ds_tartan");
    tartanair_fixture(dir.path());
    let seq = Sequence::open(dir.path(), None).unwrap();
    assert_eq!(seq.format(), Format::TartanAir);
    assert_eq!(*seq.camera(), TARTANAIR_CAMERA);
    assert_eq!(seq.len(), 3);
    assert_eq!(seq.timestamp(2), Some(2.0));
    // flying north = forward: camera z grows, x and y stay 0
    let p2 = seq.ground_truth(2).unwrap();
    assert!((p2.translation - Vec3::new(0.0, 0.0, 2.0)).norm() < 1e-12);
    // yaw about NED down = rotation about the camera y axis (also down)
    let rv = p2.rotation.log();
    assert!((rv - Vec3::new(0.0, 0.2, 0.0)).norm() < 1e-9, "{rv:?}");
    // the camera's optical axis (z) in the world equals the NED forward axis
    // mapped into camera-world axes
    let z_world = p2.rotation.act(&Vec3::z());
    assert!((z_world - Vec3::new(0.2f64.sin(), 0.0, 0.2f64.cos())).norm() < 1e-9);
    assert_eq!(seq.image(0).unwrap().data.len(), 640 * 480);
}

// ------------------------------------------------------------- bad input

#[test]
fn missing_and_unknown_layouts_are_typed_errors() {
    let dir = TempDir::new("ds_unknown");
    assert!(matches!(
        Sequence::open(dir.path(), None),
        Err(Error::UnknownFormat { .. })
    ));
    assert!(matches!(
        Sequence::open(dir.path().join("nope"), None),
        Err(Error::Io { .. })
    ));
    let e = Sequence::open(dir.path(), Some(Format::Tum)).unwrap_err();
    assert!(
        matches!(e, Error::Io { .. }) && e.to_string().contains("rgb.txt"),
        "{e}"
    );
    let e = Sequence::open(dir.path(), Some(Format::Kitti)).unwrap_err();
    assert!(e.to_string().contains("calib.txt"), "{e}");
    assert!("bogus".parse::<Format>().is_err());
    assert_eq!("TartanAir".parse::<Format>().unwrap(), Format::TartanAir);
}

#[test]
fn euroc_yaml_takes_four_or_five_radtan_coefficients() {
    let dir = TempDir::new("ds_euroc_k3");
    euroc_fixture(dir.path());
    let y = dir.path().join("mav0/cam0/sensor.yaml");
    let text = fs::read_to_string(&y).unwrap();
    let four = "[-0.28, 0.07, 0.0002, 1.7e-05]";
    fs::write(
        &y,
        text.replace(four, "[-0.28, 0.07, 0.0002, 1.7e-05, 0.05]"),
    )
    .unwrap();
    let (c, _) = euroc::read_sensor_yaml(&y).unwrap();
    assert_eq!(
        c.distortion,
        Distortion::RadTan {
            k1: -0.28,
            k2: 0.07,
            p1: 0.0002,
            p2: 1.7e-05,
            k3: 0.05
        }
    );
    fs::write(&y, text.replace(four, "[-0.28, 0.07, 0.0002]")).unwrap();
    assert!(matches!(
        euroc::read_sensor_yaml(&y),
        Err(Error::ColumnCount { found: 3, .. })
    ));
}

#[test]
fn euroc_bad_files_name_file_and_line() {
    let dir = TempDir::new("ds_euroc_bad");
    euroc_fixture(dir.path());
    let csv = dir.path().join("mav0/cam0/data.csv");
    let good = fs::read_to_string(&csv).unwrap();
    // malformed stamp on line 3
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[2] = "12x4,foo.png".into();
    fs::write(&csv, lines.join("\n")).unwrap();
    let e = Sequence::open(dir.path(), None).unwrap_err();
    assert!(matches!(e, Error::Malformed { line: 3, .. }), "{e:?}");
    assert!(e.to_string().contains("data.csv:3"), "{e}");
    // non-monotonic stamps
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines.swap(2, 3);
    fs::write(&csv, lines.join("\n")).unwrap();
    let e = Sequence::open(dir.path(), None).unwrap_err();
    assert!(
        matches!(e, Error::NonMonotonicTimestamp { line: 4, .. }),
        "{e:?}"
    );
    fs::write(&csv, &good).unwrap();
    // non-unit quaternion in the ground truth, line 2
    let gt = dir.path().join("mav0/state_groundtruth_estimate0/data.csv");
    let text = fs::read_to_string(&gt).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[1].split(',').map(String::from).collect();
    f[4] = "3.0".into();
    lines[1] = f.join(",");
    fs::write(&gt, lines.join("\n")).unwrap();
    let e = Sequence::open(dir.path(), None).unwrap_err();
    assert!(
        matches!(e, Error::NonUnitQuaternion { line: 2, .. }),
        "{e:?}"
    );
    fs::write(&gt, &text).unwrap();
    // broken sensor.yaml
    let y = dir.path().join("mav0/cam0/sensor.yaml");
    let text = fs::read_to_string(&y)
        .unwrap()
        .replace("intrinsics: [30.0,", "intrinsics: [nan,");
    fs::write(&y, text).unwrap();
    let e = Sequence::open(dir.path(), None).unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e:?}");
}

#[test]
fn wrong_size_and_missing_images_are_typed_errors() {
    let dir = TempDir::new("ds_kitti_bad");
    let seq_dir = kitti_fixture(dir.path());
    grey(0, W + 1, H)
        .write_png(&seq_dir.join("image_0/000003.png"))
        .unwrap();
    // found when the sequence is opened, under the odd image's own name
    let e = Sequence::open(&seq_dir, None).unwrap_err();
    assert!(
        matches!(e, Error::ImageSize { width, expected_width, .. } if width == W + 1 && expected_width == W),
        "{e:?}"
    );
    assert!(e.to_string().contains("000003.png"), "{e}");
    grey(3, W, H)
        .write_png(&seq_dir.join("image_0/000003.png"))
        .unwrap();
    fs::write(seq_dir.join("image_0/000004.png"), b"not a png").unwrap();
    let e = Sequence::open(&seq_dir, None).unwrap_err();
    assert!(matches!(e, Error::ImageDecode { .. }), "{e:?}");
    assert!(e.to_string().contains("000004.png"), "{e}");
    grey(4, W, H)
        .write_png(&seq_dir.join("image_0/000004.png"))
        .unwrap();
    let seq = Sequence::open(&seq_dir, None).unwrap();
    // an image replaced after opening is still caught when decoded
    grey(0, W + 1, H)
        .write_png(&seq_dir.join("image_0/000003.png"))
        .unwrap();
    let e = seq.image(3).unwrap_err();
    assert!(matches!(e, Error::ImageSize { .. }), "{e:?}");
    assert!(e.to_string().contains("000003.png"));
    assert!(matches!(
        seq.image(6),
        Err(Error::FrameOutOfRange { index: 6, len: 6 })
    ));
    grey(3, W, H)
        .write_png(&seq_dir.join("image_0/000003.png"))
        .unwrap();
    fs::remove_file(seq_dir.join("image_0/000005.png")).unwrap();
    fs::write(seq_dir.join("times.txt"), "0\n0.1\n0.1\n0.3\n0.4\n").unwrap();
    let e = Sequence::open(&seq_dir, None).unwrap_err();
    assert!(
        matches!(e, Error::NonMonotonicTimestamp { line: 3, .. }),
        "{e:?}"
    );
    fs::write(seq_dir.join("times.txt"), "0\n0.1\n").unwrap();
    let e = Sequence::open(&seq_dir, None).unwrap_err();
    assert!(
        matches!(
            e,
            Error::LengthMismatch {
                found: 2,
                expected: 5,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn tartanair_and_tum_bad_poses_are_typed_errors() {
    let dir = TempDir::new("ds_tartan_bad");
    tartanair_fixture(dir.path());
    let p = dir.path().join("pose_left.txt");
    fs::write(&p, "0 0 0 0 0 0 1\n1 0 NaN 0 0 0 1\n2 0 0 0 0 0 1\n").unwrap();
    let e = Sequence::open(dir.path(), None).unwrap_err();
    assert!(matches!(e, Error::NonFinite { line: 2, .. }), "{e:?}");
    fs::write(&p, "0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n").unwrap();
    let e = Sequence::open(dir.path(), None).unwrap_err();
    assert!(
        matches!(
            e,
            Error::LengthMismatch {
                found: 2,
                expected: 3,
                ..
            }
        ),
        "{e:?}"
    );

    let dir = TempDir::new("ds_tum_bad");
    tum_fixture(dir.path());
    let gt = dir.path().join("groundtruth.txt");
    let mut text = fs::read_to_string(&gt).unwrap();
    text.push_str("1305031200.0 0 0 0 0.5 0.5 0.5 0.6\n");
    fs::write(&gt, &text).unwrap();
    let e = Sequence::open(dir.path(), None).unwrap_err();
    assert!(
        matches!(e, Error::NonUnitQuaternion { line: 15, .. }),
        "{e:?}"
    );
    fs::write(dir.path().join("rgb.txt"), "1.0 rgb/a.png extra\n").unwrap();
    let e = Sequence::open(dir.path(), None).unwrap_err();
    assert!(
        matches!(
            e,
            Error::ColumnCount {
                line: 1,
                found: 3,
                ..
            }
        ),
        "{e:?}"
    );
}

// ------------------------------------------------------------- real data

#[test]
fn reads_kitti_07_slice() {
    let Some(data) = shared_data() else { return };
    let seq = Sequence::open(data.join("kitti/sequences/07"), None).unwrap();
    assert_eq!(seq.format(), Format::Kitti);
    assert_eq!(seq.name(), "07");
    assert_eq!(seq.len(), 160);
    let c = seq.camera();
    assert_eq!((c.width, c.height), (1226, 370));
    assert!((c.fx - 707.0912).abs() < 1e-9 && (c.cx - 601.8873).abs() < 1e-9);
    assert!((seq.timestamp(1).unwrap() - 0.1038752).abs() < 1e-12);
    let gt = Trajectory::read_kitti(data.join("kitti/poses/07.txt"), None::<&Path>).unwrap();
    assert!(close(&seq.ground_truth(0).unwrap(), &Se3::identity(), 1e-9));
    assert!(close(
        &seq.ground_truth(159).unwrap(),
        &gt.poses[159],
        1e-12
    ));
    let path_len = seq.ground_truth_trajectory().path_length();
    assert!((60.0..150.0).contains(&path_len), "{path_len}");
    for i in [0, 159] {
        let img = seq.image(i).unwrap();
        assert_eq!(img.data.len(), 1226 * 370);
        assert!(img.view().is_ok());
    }
}

#[test]
fn reads_euroc_v1_01_slice() {
    let Some(data) = shared_data() else { return };
    let root = data.join("euroc/V1_01_easy_first95");
    let seq = Sequence::open(&root, None).unwrap();
    assert_eq!(seq.format(), Format::Euroc);
    assert_eq!(seq.name(), "V1_01_easy_first95");
    assert_eq!(seq.len(), 95);
    let c = seq.camera();
    assert_eq!(
        (c.width, c.height, c.fx, c.cy),
        (752, 480, 458.654, 248.375)
    );
    assert!(
        matches!(c.distortion, Distortion::RadTan { k1, p2, .. } if k1 == -0.28340811 && p2 == 1.76187114e-05)
    );
    assert!((seq.timestamp(0).unwrap() - 1403715273.262143).abs() < 1e-6);
    // the first image and ground-truth stamps coincide: T_WC = T_WB * T_BS exactly
    let body =
        Trajectory::read_euroc_csv(root.join("mav0/state_groundtruth_estimate0/data.csv")).unwrap();
    let (_, t_bs) = euroc::read_sensor_yaml(&root.join("mav0/cam0/sensor.yaml")).unwrap();
    assert_eq!(body.stamps[0], seq.timestamp(0).unwrap());
    assert!(close(
        &seq.ground_truth(0).unwrap(),
        &(body.poses[0] * t_bs),
        1e-12
    ));
    assert_eq!(seq.ground_truth_trajectory().len(), 95);
    // camera looks roughly forward-down: its z axis is not the body's
    let g = seq.ground_truth(94).unwrap();
    assert!((g.translation - body.poses[0].translation).norm() < 0.2);
    let img = seq.image(94).unwrap();
    assert_eq!((img.width, img.height), (752, 480));
}

/// A TUM freiburg1 sequence as the benchmark ships it (no
/// `calibration.txt`): the reader must keep the published k3 = 1.1633.
/// Images are blank 640x480 frames; the ground truth is the real fr1_xyz
/// trajectory from `../shared/data/trajectories/tum`.
#[test]
fn reads_tum_fr1_with_k3_distortion() {
    let Some(data) = shared_data() else { return };
    let gt_src = data.join("trajectories/tum/fr1_xyz.txt");
    let gt = Trajectory::read_tum(&gt_src).unwrap();
    let dir = TempDir::new("ds_rgbd_dataset_freiburg1_xyz");
    fs::copy(&gt_src, dir.path().join("groundtruth.txt")).unwrap();
    fs::create_dir_all(dir.path().join("rgb")).unwrap();
    let mut rgb = String::from("# timestamp filename\n");
    let t0 = gt.stamps[0] + 0.5;
    for i in 0..3 {
        // the camera ran at 30 Hz
        let t = t0 + i as f64 / 30.0;
        rgb.push_str(&format!("{t:.6} rgb/{t:.6}.png\n"));
        image::GrayImage::new(640, 480)
            .save(dir.path().join(format!("rgb/{t:.6}.png")))
            .unwrap();
    }
    write(&dir.path().join("rgb.txt"), &rgb);
    let seq = Sequence::open(dir.path(), None).unwrap();
    assert_eq!(seq.format(), Format::Tum);
    let cam = seq.camera();
    assert_eq!(
        (cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy),
        (640, 480, 517.3, 516.5, 318.6, 255.3)
    );
    assert_eq!(
        cam.distortion,
        Distortion::RadTan {
            k1: 0.2624,
            k2: -0.9531,
            p1: -0.0054,
            p2: 0.0026,
            k3: 1.1633,
        }
    );
    for i in 0..3 {
        let t = seq.timestamp(i).unwrap();
        assert!(close(
            &seq.ground_truth(i).unwrap(),
            &gt.pose_at(t).unwrap(),
            1e-9
        ));
    }
    // every pixel of the fr1 image undistorts and reprojects (with k3 the
    // corners move by tens of pixels more than without it)
    let no_k3 = vo_core::Camera {
        distortion: Distortion::RadTan {
            k1: 0.2624,
            k2: -0.9531,
            p1: -0.0054,
            p2: 0.0026,
            k3: 0.0,
        },
        ..*cam
    };
    for (u, v) in [
        (0.0, 0.0),
        (639.0, 0.0),
        (0.0, 479.0),
        (639.0, 479.0),
        (320.0, 240.0),
    ] {
        let uv = vo_core::Vec2::new(u, v);
        let b = cam.unproject(&uv).unwrap();
        assert!((cam.project(&b).unwrap() - uv).norm() < 1e-6);
        let moved = (no_k3.project(&b).unwrap() - uv).norm();
        if u != 320.0 {
            assert!(moved > 20.0, "({u}, {v}): k3 moves it {moved} px");
        }
    }
    // the same model written out as a 9-value calibration.txt, and the
    // 8-value form (k3 = 0)
    write(
        &dir.path().join("calibration.txt"),
        "# fx fy cx cy d0 d1 d2 d3 d4\n517.3 516.5 318.6 255.3 0.2624 -0.9531 -0.0054 0.0026 1.1633\n",
    );
    let again = Sequence::open(dir.path(), None).unwrap();
    assert_eq!(again.camera(), cam);
    write(
        &dir.path().join("calibration.txt"),
        "517.3 516.5 318.6 255.3 0.2624 -0.9531 -0.0054 0.0026\n",
    );
    assert_eq!(*Sequence::open(dir.path(), None).unwrap().camera(), no_k3);
    write(
        &dir.path().join("calibration.txt"),
        "517.3 516.5 318.6 255.3 0.2624 -0.9531\n",
    );
    assert!(matches!(
        Sequence::open(dir.path(), None),
        Err(Error::ColumnCount {
            line: 1,
            found: 6,
            ..
        })
    ));
}

// ------------------------------------------------------ frames matched by name

#[test]
fn kitti_image_missing_in_the_middle_is_a_frame_gap() {
    // frames used to be matched to times and poses by list position: with
    // 000002.png gone, every later frame got its predecessor's time and pose
    let dir = TempDir::new("ds_kitti_gap");
    let seq_dir = kitti_fixture(dir.path());
    fs::remove_file(seq_dir.join("image_0/000002.png")).unwrap();
    let e = Sequence::open(&seq_dir, None).unwrap_err();
    assert!(
        matches!(&e, Error::FrameGap { missing: 2, before, after, .. }
            if before == "000001.png" && after == "000003.png"),
        "{e:?}"
    );
    assert!(e.to_string().contains("image_0"), "{e}");
}

#[test]
fn kitti_slice_takes_times_and_poses_by_file_name() {
    // a slice that starts at frame 2 gets the times and poses of frames 2..
    let dir = TempDir::new("ds_kitti_slice");
    let seq_dir = kitti_fixture(dir.path());
    for i in 0..2 {
        fs::remove_file(seq_dir.join(format!("image_0/{i:06}.png"))).unwrap();
    }
    let seq = Sequence::open(&seq_dir, None).unwrap();
    assert_eq!(seq.len(), 4);
    assert_eq!(seq.timestamp(0), Some(0.2));
    for i in 0..4 {
        assert!(close(&seq.ground_truth(i).unwrap(), &pose(i + 2), 1e-12));
    }
    // a file name that is no frame number
    fs::write(seq_dir.join("image_0/left.png"), b"x").unwrap();
    let e = Sequence::open(&seq_dir, None).unwrap_err();
    assert!(e.to_string().contains("left.png"), "{e}");
    fs::remove_file(seq_dir.join("image_0/left.png")).unwrap();
    // times.txt too short for the last frame: named with the frame
    write_times(seq_dir.join("times.txt"), &[0.0, 0.1, 0.2, 0.3, 0.4]).unwrap();
    let e = Sequence::open(&seq_dir, None).unwrap_err();
    assert!(
        matches!(
            e,
            Error::LengthMismatch {
                expected: 6,
                found: 5,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("000005.png"), "{e}");
}

#[test]
fn kitti_odd_first_image_is_reported_under_its_own_name() {
    // the size used to come from the first image alone, so a wrong-size
    // first image made the next (correct) one the culprit
    let dir = TempDir::new("ds_kitti_first");
    let seq_dir = kitti_fixture(dir.path());
    grey(0, W, H + 2)
        .write_png(&seq_dir.join("image_0/000000.png"))
        .unwrap();
    let e = Sequence::open(&seq_dir, None).unwrap_err();
    assert!(
        matches!(e, Error::ImageSize { height, expected_height, .. } if height == H + 2 && expected_height == H),
        "{e:?}"
    );
    assert!(e.to_string().contains("000000.png"), "{e}");
}

#[test]
fn euroc_listed_image_missing_is_an_error_at_open() {
    let dir = TempDir::new("ds_euroc_gap");
    euroc_fixture(dir.path());
    let data = dir.path().join("mav0/cam0/data");
    let mut names: Vec<_> = fs::read_dir(&data)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    fs::remove_file(&names[2]).unwrap();
    let e = Sequence::open(dir.path(), None).unwrap_err();
    assert!(matches!(e, Error::Io { .. }), "{e:?}");
    let name = names[2].file_name().unwrap().to_string_lossy().into_owned();
    assert!(e.to_string().contains(&name), "{e}");
}

#[test]
fn euroc_coefficients_without_distortion_model_are_an_error() {
    // they used to be dropped without a word
    let dir = TempDir::new("ds_euroc_nomodel");
    euroc_fixture(dir.path());
    let y = dir.path().join("mav0/cam0/sensor.yaml");
    let text = fs::read_to_string(&y).unwrap();
    let no_model = text.replace("distortion_model: radial-tangential\n", "");
    assert_ne!(no_model, text);
    fs::write(&y, &no_model).unwrap();
    let e = Sequence::open(dir.path(), None).unwrap_err();
    assert!(matches!(e, Error::Malformed { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("sensor.yaml") && msg.contains("distortion_model"),
        "{msg}"
    );
    // neither model nor coefficients: an undistorted camera
    let none: String = no_model
        .lines()
        .filter(|l| !l.starts_with("distortion_coefficients"))
        .map(|l| format!("{l}\n"))
        .collect();
    fs::write(&y, none).unwrap();
    let seq = Sequence::open(dir.path(), None).unwrap();
    assert_eq!(seq.camera().distortion, Distortion::None);
}

#[test]
fn absurd_calibration_is_an_error_naming_the_calibration_file() {
    let dir = TempDir::new("ds_kitti_fx");
    let seq_dir = kitti_fixture(dir.path());
    write(
        &seq_dir.join("calib.txt"),
        "P0: 1e300 0 1.55e+01 0 0 3.1e+01 1.15e+01 0 0 0 1 0\n",
    );
    let e = Sequence::open(&seq_dir, None).unwrap_err();
    assert!(matches!(e, Error::InvalidCamera { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains("05") && msg.contains("focal length"), "{msg}");
    assert!(
        msg.contains("calib.txt: invalid camera: P0: focal length"),
        "{msg}"
    );
    assert!(!msg.contains("invalid camera parameters: invalid camera parameters"));
}
