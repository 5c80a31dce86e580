//! Writing synthetic sequences to disk: EuRoC ASL and TUM RGB-D layouts,
//! and PNG previews.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{FrameBuffer, SynthSequence};
use crate::dataset::GrayImage;
use crate::error::Error;

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::io(path, source)
}

/// Write an 8-bit greyscale PNG.
pub fn write_png(path: &Path, image: &[u8], width: usize, height: usize) -> Result<(), Error> {
    if image.len() != width * height {
        return Err(Error::InvalidArgument(format!(
            "image buffer of {} bytes for {width}x{height}",
            image.len()
        )));
    }
    GrayImage {
        width: width as u32,
        height: height as u32,
        data: image.to_vec(),
    }
    .write_png(path)
}

fn create_dir(path: &Path) -> Result<(), Error> {
    fs::create_dir_all(path).map_err(io_err(path))
}

fn write_file(path: &Path, text: &str) -> Result<(), Error> {
    let mut f = fs::File::create(path).map_err(io_err(path))?;
    f.write_all(text.as_bytes()).map_err(io_err(path))
}

/// Nanosecond timestamp of a sequence time (EuRoC file names).
fn nanos(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// Write `seq` as EuRoC ASL: `DIR/mav0/cam0/{data/*.png, data.csv,
/// sensor.yaml}` (T_BS identity: the body is the camera) and
/// `DIR/mav0/state_groundtruth_estimate0/data.csv`. Calls `progress` after
/// each frame.
pub fn write_euroc(
    seq: &SynthSequence,
    dir: &Path,
    mut progress: impl FnMut(),
) -> Result<PathBuf, Error> {
    let cam_dir = dir.join("mav0").join("cam0");
    let data_dir = cam_dir.join("data");
    let gt_dir = dir.join("mav0").join("state_groundtruth_estimate0");
    create_dir(&data_dir)?;
    create_dir(&gt_dir)?;
    let cam = seq.camera();
    let (dist_model, coeffs) = match cam.distortion {
        vo_core::Distortion::None => ("radial-tangential", vec![0.0; 4]),
        // OpenCV's 5-coefficient order when k3 is set (the reader takes both)
        vo_core::Distortion::RadTan { k1, k2, p1, p2, k3 } if k3 != 0.0 => {
            ("radial-tangential", vec![k1, k2, p1, p2, k3])
        }
        vo_core::Distortion::RadTan { k1, k2, p1, p2, .. } => {
            ("radial-tangential", vec![k1, k2, p1, p2])
        }
        vo_core::Distortion::Equidistant { k1, k2, k3, k4 } => {
            ("equidistant", vec![k1, k2, k3, k4])
        }
    };
    let coeffs = coeffs
        .iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let rate = 1.0 / frame_interval(seq);
    let yaml = format!(
        "%YAML:1.0\n# rlvo synthetic camera ({world}, seed {seed})\nsensor_type: camera\ncomment: rlvo synth\n\n\
T_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, 0.0,\n         0.0, 1.0, 0.0, 0.0,\n         0.0, 0.0, 1.0, 0.0,\n         0.0, 0.0, 0.0, 1.0]\n\n\
rate_hz: {rate}\nresolution: [{w}, {h}]\ncamera_model: pinhole\nintrinsics: [{fx}, {fy}, {cx}, {cy}] #fu, fv, cu, cv\n\
distortion_model: {dist_model}\ndistortion_coefficients: [{coeffs}]\n",
        world = seq.spec().world,
        seed = seq.spec().seed,
        w = cam.width,
        h = cam.height,
        fx = cam.fx,
        fy = cam.fy,
        cx = cam.cx,
        cy = cam.cy,
    );
    write_file(&cam_dir.join("sensor.yaml"), &yaml)?;
    let mut csv = String::from("#timestamp [ns],filename\n");
    let mut gt = String::from(
        "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], \
v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], \
b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\n",
    );
    let mut frame = FrameBuffer::default();
    let poses = seq.poses();
    let times = seq.timestamps();
    for i in 0..seq.len() {
        seq.render(i, &mut frame)?;
        let ns = nanos(times[i]);
        let name = format!("{ns}.png");
        let (w, h) = frame.size();
        write_png(&data_dir.join(&name), frame.image(), w, h)?;
        csv.push_str(&format!("{ns},{name}\n"));
        let p = poses[i].translation;
        let q = poses[i].rotation.quaternion_xyzw();
        // velocity by central differences of the ground truth
        let (a, b) = (i.saturating_sub(1), (i + 1).min(seq.len() - 1));
        let dt = times[b] - times[a];
        let v = if dt > 0.0 {
            (poses[b].translation - poses[a].translation) / dt
        } else {
            vo_core::Vec3::zeros()
        };
        gt.push_str(&format!(
            "{ns},{},{},{},{},{},{},{},{},{},{},0,0,0,0,0,0\n",
            p.x, p.y, p.z, q[3], q[0], q[1], q[2], v.x, v.y, v.z
        ));
        progress();
    }
    write_file(&cam_dir.join("data.csv"), &csv)?;
    write_file(&gt_dir.join("data.csv"), &gt)?;
    write_file(&dir.join("groundtruth_tum.txt"), &tum_trajectory(seq))?;
    Ok(dir.to_path_buf())
}

fn frame_interval(seq: &SynthSequence) -> f64 {
    let t = seq.timestamps();
    if t.len() > 1 {
        (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64
    } else {
        1.0 / seq.spec().fps
    }
}

/// The ground truth as TUM trajectory text (`timestamp tx ty tz qx qy qz qw`).
pub fn tum_trajectory(seq: &SynthSequence) -> String {
    let mut s = String::from("# timestamp tx ty tz qx qy qz qw\n");
    for (t, p) in seq.timestamps().iter().zip(seq.poses()) {
        let a = p.to_array7();
        s.push_str(&format!(
            "{t:.6} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}\n",
            a[0], a[1], a[2], a[3], a[4], a[5], a[6]
        ));
    }
    s
}

/// Write `seq` in the TUM RGB-D layout: `DIR/rgb/<t>.png`, `rgb.txt`,
/// `groundtruth.txt`, and `calibration.txt` (`fx fy cx cy [k1 k2 p1 p2]`,
/// which the TUM reader takes over the published Kinect calibration).
pub fn write_tum(
    seq: &SynthSequence,
    dir: &Path,
    mut progress: impl FnMut(),
) -> Result<PathBuf, Error> {
    let rgb_dir = dir.join("rgb");
    create_dir(&rgb_dir)?;
    let mut list =
        String::from("# color images\n# rlvo synthetic sequence\n# timestamp filename\n");
    let mut frame = FrameBuffer::default();
    for i in 0..seq.len() {
        seq.render(i, &mut frame)?;
        let t = seq.timestamps()[i];
        let name = format!("rgb/{t:.6}.png");
        let (w, h) = frame.size();
        write_png(&dir.join(&name), frame.image(), w, h)?;
        list.push_str(&format!("{t:.6} {name}\n"));
        progress();
    }
    write_file(&dir.join("rgb.txt"), &list)?;
    write_file(&dir.join("groundtruth.txt"), &tum_trajectory(seq))?;
    let cam = seq.camera();
    let calib = match cam.distortion {
        vo_core::Distortion::RadTan { k1, k2, p1, p2, k3 } => {
            format!(
                "{} {} {} {} {k1} {k2} {p1} {p2} {k3}\n",
                cam.fx, cam.fy, cam.cx, cam.cy
            )
        }
        _ => format!("{} {} {} {}\n", cam.fx, cam.fy, cam.cx, cam.cy),
    };
    write_file(
        &dir.join("calibration.txt"),
        &format!("# fx fy cx cy [k1 k2 p1 p2 k3]\n{calib}"),
    )?;
    Ok(dir.to_path_buf())
}
