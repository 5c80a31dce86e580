//! TUM RGB-D: `rgb.txt` (`t rgb/NNN.png` lines), `groundtruth.txt` (TUM
//! trajectory, about 100 Hz) and an optional `calibration.txt`.
//!
//! Intrinsics come from `calibration.txt` when present (one line:
//! `fx fy cx cy`, `fx fy cx cy k1 k2 p1 p2` or `fx fy cx cy k1 k2 p1 p2 k3`,
//! the TUM/OpenCV order `d0..d4`), else from the published Kinect
//! calibration of the freiburg camera named in the directory (`freiburg2` /
//! `fr2`, `freiburg3` / `fr3`, otherwise freiburg1), k3 included (fr1:
//! 1.1633, tens of pixels at the image corners).
//! Ground truth is interpolated to the image times.

use std::path::Path;

use vo_core::{Camera, Distortion};

use super::{associate_ground_truth, common_image_size, read_image_list, Format, Sequence};
use crate::error::{Error, Result};
use crate::textfile::{data_lines, parse_f64, read_to_string};
use crate::trajectory::Trajectory;

/// Ground-truth samples further apart than this (s) are not interpolated
/// between, so frames in a tracking gap get no ground truth.
pub const TUM_GT_MAX_GAP: f64 = 0.05;

/// The published calibration of TUM RGB-D camera `freiburg` (1, 2 or 3),
/// 640x480; `None` for other numbers.
pub fn tum_default_camera(freiburg: u8) -> Option<Camera> {
    // https://cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats:
    // fx fy cx cy d0 d1 d2 d3 d4 (OpenCV: k1 k2 p1 p2 k3)
    let (fx, fy, cx, cy, d) = match freiburg {
        1 => (
            517.3,
            516.5,
            318.6,
            255.3,
            [0.2624, -0.9531, -0.0054, 0.0026, 1.1633],
        ),
        2 => (
            520.9,
            521.0,
            325.1,
            249.7,
            [0.2312, -0.7849, -0.0033, -0.0001, 0.9172],
        ),
        3 => (535.4, 539.2, 320.1, 247.6, [0.0; 5]),
        _ => return None,
    };
    let mut c = Camera::pinhole(640, 480, fx, fy, cx, cy);
    if freiburg != 3 {
        c.distortion = opencv_radtan(&d);
    }
    Some(c)
}

/// Radial-tangential distortion from coefficients in OpenCV order
/// (`k1 k2 p1 p2 [k3]`, 4 or 5 values; callers check the count).
fn opencv_radtan(d: &[f64]) -> Distortion {
    let at = |i: usize| d.get(i).copied().unwrap_or(0.0);
    Distortion::RadTan {
        k1: at(0),
        k2: at(1),
        p1: at(2),
        p2: at(3),
        k3: at(4),
    }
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
fn read_calibration(path: &Path, size: (u32, u32)) -> Result<Camera> {
    parse_calibration(&read_to_string(path)?, path, size)
}

/// [`read_calibration`] on text in memory.
pub(super) fn parse_calibration(text: &str, path: &Path, (w, h): (u32, u32)) -> Result<Camera> {
    let (line, fields) = data_lines(text)
        .next()
        .ok_or_else(|| Error::Empty { path: path.into() })?;
    if ![4, 8, 9].contains(&fields.len()) {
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
    if v.len() > 4 {
        c.distortion = opencv_radtan(&v[4..]);
    }
    Ok(c)
}

pub(super) fn open(path: &Path) -> Result<Sequence> {
    let rgb = path.join("rgb.txt");
    let (stamps, images) = read_image_list(&rgb, path, parse_f64)?;
    if images.is_empty() {
        return Err(Error::Empty { path: rgb });
    }
    let size = common_image_size(&images)?;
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
    let ground_truth = associate_ground_truth(
        &path.join("groundtruth.txt"),
        |p| Trajectory::read_tum(p),
        &stamps,
        TUM_GT_MAX_GAP,
    )?;
    Sequence::from_parts(path, Format::Tum, camera, stamps, images, ground_truth)
}
