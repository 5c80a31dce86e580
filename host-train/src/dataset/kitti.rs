//! KITTI odometry: `sequences/NN/{image_0/*.png, calib.txt, times.txt}` and
//! the ground truth `poses/NN.txt` two levels up (sequences 00-10 only).
//!
//! The image size is read from the first image's header (it differs between
//! sequences); the other images are checked against it when decoded.

use std::path::Path;

use vo_core::Camera;

use super::{image_size, sorted_images, Format, Sequence};
use crate::error::{Error, Result};
use crate::textfile::{data_lines, parse_exact, read_to_string};
use crate::trajectory::{read_times, Trajectory};

/// `fx, fy, cx, cy` from the `P0:` line of a KITTI `calib.txt`.
pub(crate) fn read_calib_p0(path: &Path) -> Result<[f64; 4]> {
    let text = read_to_string(path)?;
    for (line, fields) in data_lines(&text) {
        if fields.first() == Some(&"P0:") {
            let p = parse_exact(path, line, &fields[1..], 12)?;
            return Ok([p[0], p[5], p[2], p[6]]);
        }
    }
    Err(Error::malformed(path, 0, "no `P0:` line"))
}

pub(super) fn open(path: &Path) -> Result<Sequence> {
    let [fx, fy, cx, cy] = read_calib_p0(&path.join("calib.txt"))?;
    let images = sorted_images(&path.join("image_0"), "png")?;
    let first = images.first().ok_or_else(|| Error::Empty {
        path: path.join("image_0"),
    })?;
    let (w, h) = image_size(first)?;
    let camera = Camera::pinhole(w, h, fx, fy, cx, cy);
    let times_path = path.join("times.txt");
    let mut stamps = read_times(&times_path)?;
    if stamps.len() < images.len() {
        return Err(Error::LengthMismatch {
            path: times_path,
            what: "one time per image in image_0".into(),
            expected: images.len(),
            found: stamps.len(),
        });
    }
    stamps.truncate(images.len());
    let ground_truth = match kitti_poses_path(path) {
        Some(poses) => {
            let gt = Trajectory::read_kitti(&poses, None::<&Path>)?;
            if gt.len() < images.len() {
                return Err(Error::LengthMismatch {
                    path: poses,
                    what: "one pose per image in image_0".into(),
                    expected: images.len(),
                    found: gt.len(),
                });
            }
            gt.poses.into_iter().take(images.len()).map(Some).collect()
        }
        None => vec![None; images.len()],
    };
    Sequence::from_parts(path, Format::Kitti, camera, stamps, images, ground_truth)
}

/// `../../poses/NN.txt` for `sequences/NN`, when it exists.
fn kitti_poses_path(seq: &Path) -> Option<std::path::PathBuf> {
    let canon = seq.canonicalize().ok()?;
    let name = canon.file_name()?;
    let p = canon
        .parent()?
        .parent()?
        .join("poses")
        .join(format!("{}.txt", name.to_string_lossy()));
    p.is_file().then_some(p)
}
