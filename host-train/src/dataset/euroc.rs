//! EuRoC MAV, ASL layout: `mav0/cam0/{data.csv, data/, sensor.yaml}` and
//! `mav0/state_groundtruth_estimate0/data.csv` (body poses `T_WB`).
//!
//! Camera poses are `T_WC = T_WB * T_BS` with `T_BS` from `sensor.yaml`; the
//! body poses are interpolated to the image times.

use std::path::{Path, PathBuf};

use vo_core::{Camera, Distortion, Se3};

use super::yaml::FlatYaml;
use super::{ground_truth_at, Format, Sequence};
use crate::error::{Error, Result};
use crate::textfile::{data_lines, parse_ns, read_to_string, Monotonic};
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
    let y = FlatYaml::parse(&read_to_string(path)?);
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
                let d = y.numbers_n(path, "distortion_coefficients", None, 4)?;
                Distortion::RadTan {
                    k1: d[0],
                    k2: d[1],
                    p1: d[2],
                    p2: d[3],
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
    let csv = cam_dir.join("data.csv");
    let text = read_to_string(&csv)?;
    let mut stamps = Vec::new();
    let mut images = Vec::new();
    let mut mono = Monotonic::new();
    for (line, fields) in data_lines(&text) {
        if fields.len() != 2 {
            return Err(Error::ColumnCount {
                path: csv.clone(),
                line,
                expected: 2,
                found: fields.len(),
            });
        }
        let t = parse_ns(&csv, line, fields[0])?;
        mono.check(&csv, line, t)?;
        stamps.push(t);
        images.push(cam_dir.join("data").join(fields[1]));
    }
    let gt_csv = mav0.join("state_groundtruth_estimate0/data.csv");
    let ground_truth = if gt_csv.is_file() {
        let body = Trajectory::read_euroc_csv(&gt_csv)?;
        stamps
            .iter()
            .map(|&t| ground_truth_at(&body, t, EUROC_GT_MAX_GAP).map(|p| p * t_bs))
            .collect()
    } else {
        vec![None; stamps.len()]
    };
    Sequence::from_parts(path, Format::Euroc, camera, stamps, images, ground_truth)
}
