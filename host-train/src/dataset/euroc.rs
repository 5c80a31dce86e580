//! EuRoC MAV, ASL layout: `mav0/cam0/{data.csv, data/, sensor.yaml}` and
//! `mav0/state_groundtruth_estimate0/data.csv` (body poses `T_WB`).
//!
//! Camera poses are `T_WC = T_WB * T_BS` with `T_BS` from `sensor.yaml`; the
//! body poses are interpolated to the image times.

use std::path::{Path, PathBuf};

use vo_core::{Camera, Distortion, Se3};

use super::yaml::FlatYaml;
use super::{associate_ground_truth, check_images, read_image_list, Format, Sequence};
use crate::error::{Error, Result};
use crate::textfile::{parse_ns, read_to_string};
use crate::trajectory::{checked_matrix3x4, Trajectory};

/// Ground-truth samples further apart than this (s) are not interpolated
/// between (EuRoC's ground truth runs at 200 Hz, decimated copies at 20 Hz).
pub const EUROC_GT_MAX_GAP: f64 = 0.1;

/// The `mav0` directory of a EuRoC sequence given as the sequence or `mav0` itself.
pub(super) fn mav0_dir(path: &Path) -> Option<PathBuf> {
    [path.join("mav0"), path.to_path_buf()]
        .into_iter()
        .find(|p| p.join("cam0/data.csv").is_file())
}

/// The camera and `T_BS` of a `sensor.yaml`.
pub(crate) fn read_sensor_yaml(path: &Path) -> Result<(Camera, Se3)> {
    parse_sensor_yaml(&read_to_string(path)?, path)
}

/// [`read_sensor_yaml`] on text in memory. Without `distortion_model` the
/// camera is undistorted only when the file gives no
/// `distortion_coefficients` either: coefficients without a model to read
/// them by are an error, not silently dropped.
pub(crate) fn parse_sensor_yaml(text: &str, path: &Path) -> Result<(Camera, Se3)> {
    let y = FlatYaml::parse(text);
    let t = y.numbers_n(path, "T_BS", Some("data"), 16)?;
    let mut m = [0.0; 12];
    m.copy_from_slice(&t[..12]);
    let t_bs = checked_matrix3x4(path, 0, &m)?;
    let res = y.numbers_n(path, "resolution", None, 2)?;
    let k = y.numbers_n(path, "intrinsics", None, 4)?;
    if y.has("camera_model") {
        let model = y.string(path, "camera_model")?;
        if model != "pinhole" {
            return Err(Error::malformed(
                path,
                0,
                format!("camera_model `{model}` (only pinhole)"),
            ));
        }
    }
    let distortion = if y.has("distortion_model") {
        let model = y.string(path, "distortion_model")?;
        match model.as_str() {
            "radial-tangential" | "radtan" | "plumb_bob" => {
                // kalibr writes 4 coefficients, OpenCV 5 (`k1 k2 p1 p2 k3`)
                let d = y.numbers_of_len(path, "distortion_coefficients", None, &[4, 5])?;
                Distortion::RadTan {
                    k1: d[0],
                    k2: d[1],
                    p1: d[2],
                    p2: d[3],
                    k3: d.get(4).copied().unwrap_or(0.0),
                }
            }
            "equidistant" => {
                let d = y.numbers_n(path, "distortion_coefficients", None, 4)?;
                Distortion::Equidistant {
                    k1: d[0],
                    k2: d[1],
                    k3: d[2],
                    k4: d[3],
                }
            }
            "none" => Distortion::None,
            other => {
                return Err(Error::malformed(
                    path,
                    0,
                    format!("distortion_model `{other}` (radial-tangential, equidistant, none)"),
                ))
            }
        }
    } else if y.has("distortion_coefficients") {
        return Err(Error::malformed(
            path,
            y.line_of("distortion_coefficients"),
            "`distortion_coefficients` without `distortion_model` (radial-tangential, \
             equidistant or none): the coefficients cannot be interpreted",
        ));
    } else {
        Distortion::None
    };
    let size_ok = |v: f64| (1.0..=65535.0).contains(&v) && v.fract() == 0.0;
    if !(size_ok(res[0]) && size_ok(res[1])) {
        return Err(Error::InvalidCamera {
            path: path.to_path_buf(),
            msg: format!("resolution {}x{}", res[0], res[1]),
        });
    }
    let camera = Camera {
        width: res[0] as u32,
        height: res[1] as u32,
        fx: k[0],
        fy: k[1],
        cx: k[2],
        cy: k[3],
        distortion,
    };
    Ok((camera, t_bs))
}

pub(super) fn open(path: &Path) -> Result<Sequence> {
    let mav0 = mav0_dir(path).ok_or_else(|| Error::UnknownFormat {
        path: path.to_path_buf(),
        msg: "no mav0/cam0/data.csv".into(),
    })?;
    let cam_dir = mav0.join("cam0");
    let (camera, t_bs) = read_sensor_yaml(&cam_dir.join("sensor.yaml"))?;
    let (stamps, images) =
        read_image_list(&cam_dir.join("data.csv"), &cam_dir.join("data"), parse_ns)?;
    // every listed image exists and has the calibrated size, before any
    // frame is processed
    check_images(&images, (camera.width, camera.height))?;
    let ground_truth = associate_ground_truth(
        &mav0.join("state_groundtruth_estimate0/data.csv"),
        |p| Trajectory::read_euroc_csv(p),
        &stamps,
        EUROC_GT_MAX_GAP,
    )?
    .into_iter()
    .map(|body| body.map(|p| p * t_bs))
    .collect();
    Sequence::from_parts(path, Format::Euroc, camera, stamps, images, ground_truth)
}
