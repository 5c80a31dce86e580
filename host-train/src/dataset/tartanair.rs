//! TartanAir: `image_left/NNNNNN_left.png` and `pose_left.txt`
//! (`tx ty tz qx qy qz qw` a line, one per image, in NED).
//!
//! TartanAir poses are in a north-east-down world with a body frame x
//! forward, y right, z down; [`ned_to_camera`] re-expresses them with camera
//! axes (x right, y down, z forward) in both the world and the camera, as
//! the TartanAir tools' `ned2cam` does. The files carry no timestamps: the
//! frame index is used (seconds = index).

use std::path::Path;

use vo_core::geometry::Mat3;
use vo_core::{Camera, Se3, So3, Vec3};

use super::{sorted_images, Format, Sequence};
use crate::error::{Error, Result};
use crate::textfile::{data_lines, parse_exact, read_to_string};
use crate::trajectory::checked_quaternion;

/// The fixed TartanAir camera: 640x480, fx = fy = 320, cx = 320, cy = 240.
pub const TARTANAIR_CAMERA: Camera = Camera {
    width: 640,
    height: 480,
    fx: 320.0,
    fy: 320.0,
    cx: 320.0,
    cy: 240.0,
    distortion: vo_core::Distortion::None,
};

/// `T * pose * T^-1` with `T` mapping NED axes to camera axes
/// (`cam = (ned.y, ned.z, ned.x)`).
pub fn ned_to_camera(pose: &Se3) -> Se3 {
    let r = Mat3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0);
    // a permutation matrix with det +1: always a valid rotation
    let t = Se3::new(So3::from_matrix(&r).unwrap_or_default(), Vec3::zeros());
    t * *pose * t.inverse()
}

pub(super) fn open(path: &Path) -> Result<Sequence> {
    let images = sorted_images(&path.join("image_left"), "png")?;
    let pose_path = path.join("pose_left.txt");
    let ground_truth = if pose_path.is_file() {
        let text = read_to_string(&pose_path)?;
        let mut gt = Vec::new();
        for (line, fields) in data_lines(&text) {
            let v = parse_exact(&pose_path, line, &fields, 7)?;
            let q = checked_quaternion(&pose_path, line, v[3], v[4], v[5], v[6])?;
            gt.push(Some(ned_to_camera(&Se3::new(
                q,
                Vec3::new(v[0], v[1], v[2]),
            ))));
        }
        if gt.len() != images.len() {
            return Err(Error::LengthMismatch {
                path: pose_path,
                what: "one pose per image in image_left".into(),
                expected: images.len(),
                found: gt.len(),
            });
        }
        gt
    } else {
        vec![None; images.len()]
    };
    let stamps = (0..images.len()).map(|i| i as f64).collect();
    Sequence::from_parts(
        path,
        Format::TartanAir,
        TARTANAIR_CAMERA,
        stamps,
        images,
        ground_truth,
    )
}
