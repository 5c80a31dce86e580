//! KITTI odometry: `sequences/NN/{image_0/*.png, calib.txt, times.txt}` and
//! the ground truth `poses/NN.txt` two levels up (sequences 00-10 only).
//!
//! The image size is the one all images share (it differs between
//! sequences; read from the image headers, so one odd image is reported
//! under its own name). Each image is matched to its time and pose by its
//! file name (`NNNNNN.png` is line `NNNNNN + 1` of `times.txt` and of the
//! pose file), and a missing frame number is an [`Error::FrameGap`]: a list
//! position would give every later frame its predecessor's time and pose.

use std::path::{Path, PathBuf};

use vo_core::Camera;

use super::{common_image_size, sorted_images, Format, Sequence};
use crate::error::{Error, Result};
use crate::textfile::{data_lines, parse_exact, read_to_string};
use crate::trajectory::{read_times, Trajectory};

/// `fx, fy, cx, cy` from the `P0:` line of a KITTI `calib.txt`.
pub(crate) fn read_calib_p0(path: &Path) -> Result<[f64; 4]> {
    parse_calib_p0(&read_to_string(path)?, path)
}

/// `fx, fy, cx, cy` from the `P0:` line of KITTI `calib.txt` text; `path`
/// only names the source in errors.
pub fn parse_calib_p0(text: &str, path: &Path) -> Result<[f64; 4]> {
    for (line, fields) in data_lines(text) {
        if fields.first() == Some(&"P0:") {
            let p = parse_exact(path, line, &fields[1..], 12)?;
            return Ok([p[0], p[5], p[2], p[6]]);
        }
    }
    Err(Error::malformed(path, 0, "no `P0:` line"))
}

/// The frame numbers `first..=last` of KITTI image files `NNNNNN.png`
/// (sorted by name); a name that is not a number is [`Error::Malformed`], a
/// skipped number an [`Error::FrameGap`].
fn frame_numbers(dir: &Path, images: &[PathBuf]) -> Result<(usize, usize)> {
    let number = |p: &PathBuf| -> Result<usize> {
        p.file_stem()
            .and_then(|s| s.to_str())
            .filter(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| Error::malformed(p, 0, "not a KITTI frame name (NNNNNN.png)"))
    };
    let name = |p: &PathBuf| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let first = number(
        images
            .first()
            .ok_or_else(|| Error::Empty { path: dir.into() })?,
    )?;
    let mut expected = first;
    for (i, p) in images.iter().enumerate() {
        let n = number(p)?;
        if n != expected {
            return Err(Error::FrameGap {
                path: dir.to_path_buf(),
                missing: expected,
                before: images.get(i.wrapping_sub(1)).map(name).unwrap_or_default(),
                after: name(p),
            });
        }
        expected = n + 1;
    }
    Ok((first, expected - 1))
}

/// Entries `first..=last` of a per-frame file (times or poses) with `len`
/// entries; [`Error::LengthMismatch`] naming the frame it lacks.
fn frame_range(file: &Path, len: usize, first: usize, last: usize, what: &str) -> Result<()> {
    if last < len {
        return Ok(());
    }
    Err(Error::LengthMismatch {
        path: file.to_path_buf(),
        what: format!("one {what} per frame up to image_0/{last:06}.png (from {first:06})"),
        expected: last + 1,
        found: len,
    })
}

pub(super) fn open(path: &Path) -> Result<Sequence> {
    let calib = path.join("calib.txt");
    let [fx, fy, cx, cy] = read_calib_p0(&calib)?;
    let image_dir = path.join("image_0");
    let images = sorted_images(&image_dir, "png")?;
    let (first, last) = frame_numbers(&image_dir, &images)?;
    let (w, h) = common_image_size(&images)?;
    let camera = Camera::pinhole(w, h, fx, fy, cx, cy);
    // blame the calibration file, not the sequence (the same check runs
    // again for every format in `Sequence::from_parts`)
    if let Some(reason) = firmware_sim::replay::camera_fault(&camera) {
        return Err(Error::InvalidCamera {
            path: calib,
            msg: format!("P0: {reason} (fx {fx}, fy {fy}, cx {cx}, cy {cy})"),
        });
    }
    let times_path = path.join("times.txt");
    let stamps = read_times(&times_path)?;
    frame_range(&times_path, stamps.len(), first, last, "time")?;
    let stamps = stamps[first..=last].to_vec();
    let ground_truth = match kitti_poses_path(path) {
        Some(poses) => {
            let gt = Trajectory::read_kitti(&poses, None::<&Path>)?;
            frame_range(&poses, gt.len(), first, last, "pose")?;
            gt.poses[first..=last].iter().copied().map(Some).collect()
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
