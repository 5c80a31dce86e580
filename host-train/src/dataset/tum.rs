//! TUM RGB-D: `rgb.txt` (`t rgb/NNN.png` lines), `groundtruth.txt` (TUM
//! trajectory, about 100 Hz) and an optional `calibration.txt`.
//!
//! Intrinsics come from `calibration.txt` when present (one line:
//! `fx fy cx cy` or `fx fy cx cy k1 k2 p1 p2`), else from the published Kinect
//! calibration of the freiburg camera named in the directory (`freiburg2` /
//! `fr2`, `freiburg3` / `fr3`, otherwise freiburg1). The published fr1/fr2
//! models have a fifth coefficient k3 that `vo_core::Distortion::RadTan`
//! cannot hold; it is dropped (about 2 % of the radius at the image corners).
//! Ground truth is interpolated to the image times.

use std::path::Path;

use vo_core::{Camera, Distortion};

use super::{ground_truth_at, image_size, Format, Sequence};
use crate::error::{Error, Result};
use crate::textfile::{data_lines, parse_f64, read_to_string, Monotonic};
use crate::trajectory::Trajectory;

/// Ground-truth samples further apart than this (s) are not interpolated
/// between, so frames in a tracking gap get no ground truth.
pub const TUM_GT_MAX_GAP: f64 = 0.05;

/// The published calibration of TUM RGB-D camera `freiburg` (1, 2 or 3),
/// 640x480; `None` for other numbers.
pub fn tum_default_camera(freiburg: u8) -> Option<Camera> {
    let (fx, fy, cx, cy, k1, k2, p1, p2) = match freiburg {
        1 => (517.3, 516.5, 318.6, 255.3, 0.2624, -0.9531, -0.0054, 0.0026),
        2 => (
            520.9, 521.0, 325.1, 249.7, 0.2312, -0.7849, -0.0033, -0.0001,
        ),
        3 => (535.4, 539.2, 320.1, 247.6, 0.0, 0.0, 0.0, 0.0),
        _ => return None,
    };
    let mut c = Camera::pinhole(640, 480, fx, fy, cx, cy);
    if freiburg != 3 {
        c.distortion = Distortion::RadTan { k1, k2, p1, p2 };
    }
    Some(c)
}

/// Which freiburg camera a directory name refers to (1 when none is named).
fn freiburg_of(path: &Path) -> u8 {
    let name = path
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().to_lowercase()))
        .unwrap_or_default();
    if name.contains("freiburg2") || name.contains("fr2") {
        2
    } else if name.contains("freiburg3") || name.contains("fr3") {
        3
    } else {
        1
    }
}

/// Intrinsics from a `calibration.txt` (first data line); size from `(w, h)`.
fn read_calibration(path: &Path, (w, h): (u32, u32)) -> Result<Camera> {
    let text = read_to_string(path)?;
    let (line, fields) = data_lines(&text)
        .next()
        .ok_or_else(|| Error::Empty { path: path.into() })?;
    if fields.len() != 4 && fields.len() != 8 {
        return Err(Error::ColumnCount {
            path: path.into(),
            line,
            expected: 4,
            found: fields.len(),
        });
    }
    let v: Vec<f64> = fields
        .iter()
        .map(|f| parse_f64(path, line, f))
        .collect::<Result<_>>()?;
    let mut c = Camera::pinhole(w, h, v[0], v[1], v[2], v[3]);
    if v.len() == 8 {
        c.distortion = Distortion::RadTan {
            k1: v[4],
            k2: v[5],
            p1: v[6],
            p2: v[7],
        };
    }
    Ok(c)
}

pub(super) fn open(path: &Path) -> Result<Sequence> {
    let rgb = path.join("rgb.txt");
    let text = read_to_string(&rgb)?;
    let mut stamps = Vec::new();
    let mut images = Vec::new();
    let mut mono = Monotonic::new();
    for (line, fields) in data_lines(&text) {
        if fields.len() != 2 {
            return Err(Error::ColumnCount {
                path: rgb.clone(),
                line,
                expected: 2,
                found: fields.len(),
            });
        }
        let t = parse_f64(&rgb, line, fields[0])?;
        mono.check(&rgb, line, t)?;
        stamps.push(t);
        images.push(path.join(fields[1]));
    }
    let first = images
        .first()
        .ok_or_else(|| Error::Empty { path: rgb.clone() })?;
    let size = image_size(first)?;
    let calib = path.join("calibration.txt");
    let camera = if calib.is_file() {
        read_calibration(&calib, size)?
    } else {
        // freiburg_of returns 1..=3, all of which have a calibration
        let c = tum_default_camera(freiburg_of(path))
            .unwrap_or_else(|| Camera::pinhole(640, 480, 517.3, 516.5, 318.6, 255.3));
        Camera {
            width: size.0,
            height: size.1,
            ..c
        }
    };
    let gt_path = path.join("groundtruth.txt");
    let ground_truth = if gt_path.is_file() {
        let gt = Trajectory::read_tum(&gt_path)?;
        stamps
            .iter()
            .map(|&t| ground_truth_at(&gt, t, TUM_GT_MAX_GAP))
            .collect()
    } else {
        vec![None; stamps.len()]
    };
    Sequence::from_parts(path, Format::Tum, camera, stamps, images, ground_truth)
}
