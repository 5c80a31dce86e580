//! Image sequences of the four benchmark layouts behind one [`Sequence`].
//!
//! ```no_run
//! use host_train::dataset::Sequence;
//! # fn main() -> host_train::Result<()> {
//! let seq = Sequence::open("../shared/data/kitti/sequences/07", None)?; // format auto-detected
//! let cam = seq.camera();
//! for i in 0..seq.len() {
//!     let img = seq.image(i)?; // decoded lazily, greyscale u8, size checked against `cam`
//!     let _gt = seq.ground_truth(i); // T_world_cam, when the dataset has it
//! #   let _ = (img, cam);
//! }
//! # Ok(()) }
//! ```
//!
//! | format | directory given to [`Sequence::open`] | ground truth |
//! | --- | --- | --- |
//! | EuRoC ASL | the sequence (holding `mav0/`) or `mav0/` | `state_groundtruth_estimate0/data.csv` x `T_BS` |
//! | TUM RGB-D | the sequence (holding `rgb.txt`) | `groundtruth.txt` |
//! | KITTI odometry | `sequences/NN` | `../../poses/NN.txt` |
//! | TartanAir | the trajectory (holding `image_left/`) | `pose_left.txt` (NED -> camera axes) |
//!
//! Poses are `T_world_cam` with camera axes x right, y down, z forward.

mod euroc;
mod kitti;
mod resize;
mod tartanair;
mod tum;
mod yaml;

pub use resize::resize_area;

use std::path::{Path, PathBuf};

use vo_core::{Camera, ImageView, Se3};

use crate::error::{Error, Result};
use crate::textfile::{data_lines, read_to_string, Monotonic};
use crate::trajectory::Trajectory;

pub(crate) use euroc::read_sensor_yaml;
pub use euroc::EUROC_GT_MAX_GAP;
pub use tartanair::{ned_to_camera, TARTANAIR_CAMERA};
pub use tum::{tum_default_camera, TUM_GT_MAX_GAP};

/// A dataset layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// EuRoC MAV, ASL layout (`mav0/cam0`).
    Euroc,
    /// TUM RGB-D (`rgb.txt`, `groundtruth.txt`).
    Tum,
    /// KITTI odometry (`image_0`, `calib.txt`, `times.txt`).
    Kitti,
    /// TartanAir (`image_left`, `pose_left.txt`).
    TartanAir,
}

impl std::str::FromStr for Format {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "euroc" => Ok(Self::Euroc),
            "tum" => Ok(Self::Tum),
            "kitti" => Ok(Self::Kitti),
            "tartanair" | "tartan" => Ok(Self::TartanAir),
            other => Err(Error::InvalidArgument(format!(
                "unknown dataset format `{other}` (euroc, tum, kitti, tartanair)"
            ))),
        }
    }
}

impl Format {
    /// Guess the layout of the directory `path` from the files it holds.
    pub fn detect(path: &Path) -> Result<Self> {
        if !path.is_dir() {
            return Err(Error::io(
                path,
                std::io::Error::new(std::io::ErrorKind::NotFound, "not a directory"),
            ));
        }
        if euroc::mav0_dir(path).is_some() {
            Ok(Self::Euroc)
        } else if path.join("rgb.txt").is_file() {
            Ok(Self::Tum)
        } else if path.join("calib.txt").is_file() && path.join("image_0").is_dir() {
            Ok(Self::Kitti)
        } else if path.join("image_left").is_dir() {
            Ok(Self::TartanAir)
        } else {
            Err(Error::UnknownFormat {
                path: path.to_path_buf(),
                msg: "expected mav0/cam0/data.csv (EuRoC), rgb.txt (TUM), calib.txt + image_0 \
                      (KITTI) or image_left (TartanAir)"
                    .into(),
            })
        }
    }
}

/// A decoded greyscale image, row-major, one byte a pixel, no padding.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GrayImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` luma values.
    pub data: Vec<u8>,
}

impl GrayImage {
    /// The image as the VO's borrowed view.
    pub fn view(&self) -> std::result::Result<ImageView<'_>, vo_core::Error> {
        ImageView::new(&self.data, self.width as usize, self.height as usize)
    }

    /// Decode an image file (any colour type; colour is converted to luma).
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let img = image::load_from_memory(&bytes).map_err(|e| Error::ImageDecode {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })?;
        let luma = img.to_luma8();
        Ok(Self {
            width: luma.width(),
            height: luma.height(),
            data: luma.into_raw(),
        })
    }

    /// Write as an 8-bit greyscale PNG.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        image::save_buffer(
            path,
            &self.data,
            self.width,
            self.height,
            image::ExtendedColorType::L8,
        )
        .map_err(|e| match e {
            image::ImageError::IoError(io) => Error::io(path, io),
            e => Error::ImageDecode {
                path: path.to_path_buf(),
                msg: e.to_string(),
            },
        })
    }
}

/// The size all of `images` share, from their headers (no full decode):
/// the most common one, so that an odd image is reported under its own
/// name ([`Error::ImageSize`]) rather than every other image under theirs;
/// a missing or unreadable image is reported here too, before any frame is
/// processed.
pub(crate) fn common_image_size(images: &[PathBuf]) -> Result<(u32, u32)> {
    let sizes = images
        .iter()
        .map(|p| image_size(p))
        .collect::<Result<Vec<_>>>()?;
    let mut counts: Vec<((u32, u32), usize)> = Vec::new();
    for s in &sizes {
        match counts.iter_mut().find(|(c, _)| c == s) {
            Some((_, n)) => *n += 1,
            None => counts.push((*s, 1)),
        }
    }
    // the first size among the most common (ties: the earliest seen)
    let common = counts
        .iter()
        .fold(None::<((u32, u32), usize)>, |best, &(s, n)| match best {
            Some((_, bn)) if bn >= n => best,
            _ => Some((s, n)),
        })
        .map(|(s, _)| s)
        .ok_or_else(|| Error::Empty {
            path: PathBuf::from("<no images>"),
        })?;
    check_image_sizes(images, &sizes, common)?;
    Ok(common)
}

/// [`Error::ImageSize`] for the first of `images` (with header sizes
/// `sizes`) that is not `expected`.
fn check_image_sizes(images: &[PathBuf], sizes: &[(u32, u32)], expected: (u32, u32)) -> Result<()> {
    match images.iter().zip(sizes).find(|(_, s)| **s != expected) {
        Some((p, &(width, height))) => Err(Error::ImageSize {
            path: p.clone(),
            expected_width: expected.0,
            expected_height: expected.1,
            width,
            height,
        }),
        None => Ok(()),
    }
}

/// Every one of `images` exists, is an image and is `w x h` (from the
/// headers): what a calibration file states, checked before any frame is
/// processed.
pub(crate) fn check_images(images: &[PathBuf], (w, h): (u32, u32)) -> Result<()> {
    let sizes = images
        .iter()
        .map(|p| image_size(p))
        .collect::<Result<Vec<_>>>()?;
    check_image_sizes(images, &sizes, (w, h))
}

/// Width and height of an image file from its header (no full decode).
pub(crate) fn image_size(path: &Path) -> Result<(u32, u32)> {
    if !path.is_file() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "image not found"),
        ));
    }
    image::image_dimensions(path).map_err(|e| Error::ImageDecode {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })
}

/// A monocular image sequence with its camera, timestamps and (optional)
/// ground truth. Images are decoded only when asked for.
#[derive(Clone, Debug)]
pub struct Sequence {
    name: String,
    format: Format,
    root: PathBuf,
    camera: Camera,
    /// The size of the image files (the camera's unless
    /// [`Sequence::cropped`] or [`Sequence::resized`]).
    file_size: (u32, u32),
    /// The window `(x, y, width, height)` of the files the frames are cut
    /// from (the whole file unless [`Sequence::cropped`]).
    window: (u32, u32, u32, u32),
    stamps: Vec<f64>,
    images: Vec<PathBuf>,
    ground_truth: Vec<Option<Se3>>,
}

impl Sequence {
    /// Open the sequence in directory `path`; `format: None` detects the
    /// layout ([`Format::detect`]). Reads all text files (calibration,
    /// timestamps, ground truth) now and checks them; images are decoded by
    /// [`Sequence::image`].
    pub fn open(path: impl AsRef<Path>, format: Option<Format>) -> Result<Self> {
        let path = path.as_ref();
        let format = match format {
            Some(f) => f,
            None => Format::detect(path)?,
        };
        match format {
            Format::Euroc => euroc::open(path),
            Format::Tum => tum::open(path),
            Format::Kitti => kitti::open(path),
            Format::TartanAir => tartanair::open(path),
        }
    }

    /// Assemble a sequence (used by the readers): checks that there is one
    /// stamp and one ground-truth slot per image, stamps strictly increase
    /// and the camera is valid.
    pub(crate) fn from_parts(
        root: &Path,
        format: Format,
        camera: Camera,
        stamps: Vec<f64>,
        images: Vec<PathBuf>,
        ground_truth: Vec<Option<Se3>>,
    ) -> Result<Self> {
        if images.is_empty() {
            return Err(Error::Empty {
                path: root.to_path_buf(),
            });
        }
        for (what, n) in [
            ("timestamps", stamps.len()),
            ("ground truth", ground_truth.len()),
        ] {
            if n != images.len() {
                return Err(Error::LengthMismatch {
                    path: root.to_path_buf(),
                    what: format!("{what} per image"),
                    expected: images.len(),
                    found: n,
                });
            }
        }
        if let Some(i) = stamps
            .windows(2)
            .position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
        {
            return Err(Error::NonMonotonicTimestamp {
                path: root.to_path_buf(),
                line: i + 2,
                previous: stamps[i],
                stamp: stamps[i + 1],
            });
        }
        let fault = camera
            .validate()
            .err()
            .map(|_| "rejected by the VO")
            .or_else(|| firmware_sim::replay::camera_fault(&camera));
        if let Some(reason) = fault {
            return Err(Error::InvalidCamera {
                path: root.to_path_buf(),
                msg: format!("{reason} ({camera:?})"),
            });
        }
        let name = sequence_name(root);
        Ok(Self {
            name,
            format,
            root: root.to_path_buf(),
            camera,
            file_size: (camera.width, camera.height),
            window: (0, 0, camera.width, camera.height),
            stamps,
            images,
            ground_truth,
        })
    }

    /// A short name (the sequence directory, e.g. `07`, `V1_01_easy`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The layout it was read from.
    pub fn format(&self) -> Format {
        self.format
    }

    /// The directory it was opened from.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The calibrated camera (image size, intrinsics, distortion).
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.images.len()
    }

    /// True when there are no frames (never for an opened sequence).
    pub fn is_empty(&self) -> bool {
        self.images.is_empty()
    }

    /// Timestamp of frame `i` in seconds.
    pub fn timestamp(&self, i: usize) -> Option<f64> {
        self.stamps.get(i).copied()
    }

    /// All timestamps (seconds), strictly increasing.
    pub fn timestamps(&self) -> &[f64] {
        &self.stamps
    }

    /// Ground-truth pose `T_world_cam` of frame `i`, where known.
    pub fn ground_truth(&self, i: usize) -> Option<Se3> {
        self.ground_truth.get(i).copied().flatten()
    }

    /// True when at least one frame has ground truth.
    pub fn has_ground_truth(&self) -> bool {
        self.ground_truth.iter().any(Option::is_some)
    }

    /// The ground truth of the frames that have it, as a trajectory stamped
    /// with the image times.
    pub fn ground_truth_trajectory(&self) -> Trajectory {
        let mut t = Trajectory::default();
        for (s, g) in self.stamps.iter().zip(&self.ground_truth) {
            if let Some(g) = g {
                t.stamps.push(*s);
                t.poses.push(*g);
            }
        }
        t
    }

    /// Path of the image of frame `i`.
    pub fn image_path(&self, i: usize) -> Option<&Path> {
        self.images.get(i).map(PathBuf::as_path)
    }

    /// The same sequence with every frame cut to the window `x, y, width,
    /// height` (pixels of the current frames) and the principal point moved
    /// to match: a narrower view with the same pixels, e.g. a 4:3 window of
    /// a wide driving camera before [`Sequence::resized`]. A window outside
    /// the frame is an [`Error::InvalidCamera`]; call it before `resized`.
    pub fn cropped(mut self, x: u32, y: u32, width: u32, height: u32) -> Result<Self> {
        let (cw, ch) = (self.camera.width, self.camera.height);
        let inside = width > 0
            && height > 0
            && u64::from(x) + u64::from(width) <= u64::from(cw)
            && u64::from(y) + u64::from(height) <= u64::from(ch);
        if !inside || (cw, ch) != (self.window.2, self.window.3) {
            return Err(Error::InvalidCamera {
                path: self.root.clone(),
                msg: format!(
                    "crop window {width}x{height} at ({x}, {y}) is not inside the \
                     {cw}x{ch} frames{}",
                    if (cw, ch) != (self.window.2, self.window.3) {
                        " (crop before resizing)"
                    } else {
                        ""
                    }
                ),
            });
        }
        let c = &mut self.camera;
        c.width = width;
        c.height = height;
        c.cx -= f64::from(x);
        c.cy -= f64::from(y);
        self.window = (self.window.0 + x, self.window.1 + y, width, height);
        Ok(self)
    }

    /// The same sequence with every frame resized to `width x height` by
    /// area averaging ([`resize_area`]) and the calibration scaled to match
    /// ([`Camera::resized`]; the two axes scale independently when the
    /// aspect ratio changes). A size the VO refuses is an
    /// [`Error::InvalidCamera`].
    pub fn resized(mut self, width: u32, height: u32) -> Result<Self> {
        let camera = self.camera.resized(width, height);
        let fault = if width == 0 || height == 0 {
            Some("zero frame size")
        } else {
            camera
                .validate()
                .err()
                .map(|_| "rejected by the VO")
                .or_else(|| firmware_sim::replay::camera_fault(&camera))
        };
        if let Some(reason) = fault {
            return Err(Error::InvalidCamera {
                path: self.root.clone(),
                msg: format!("resized to {width}x{height}: {reason} ({camera:?})"),
            });
        }
        self.camera = camera;
        Ok(self)
    }

    /// Decode frame `i` to greyscale (resized to the camera's size after
    /// [`Sequence::resized`]); an image file whose size differs from the
    /// calibration's is an [`Error::ImageSize`].
    pub fn image(&self, i: usize) -> Result<GrayImage> {
        let path = self.images.get(i).ok_or(Error::FrameOutOfRange {
            index: i,
            len: self.len(),
        })?;
        let img = GrayImage::read(path)?;
        let (fw, fh) = self.file_size;
        if img.width != fw || img.height != fh {
            return Err(Error::ImageSize {
                path: path.clone(),
                expected_width: fw,
                expected_height: fh,
                width: img.width,
                height: img.height,
            });
        }
        let (x, y, w, h) = self.window;
        let img = if (x, y, w, h) == (0, 0, fw, fh) {
            img
        } else {
            let (x, y, w, h) = (x as usize, y as usize, w as usize, h as usize);
            let stride = fw as usize;
            GrayImage {
                width: w as u32,
                height: h as u32,
                data: (y..y + h)
                    .flat_map(|r| img.data[r * stride + x..r * stride + x + w].iter().copied())
                    .collect(),
            }
        };
        if (img.width, img.height) == (self.camera.width, self.camera.height) {
            return Ok(img);
        }
        Ok(resize_area(&img, self.camera.width, self.camera.height))
    }
}

/// The name of a sequence directory (`mav0` is skipped for the parent).
fn sequence_name(root: &Path) -> String {
    let mut p = root;
    if p.file_name().is_some_and(|n| n == "mav0") {
        p = p.parent().unwrap_or(p);
    }
    p.canonicalize()
        .ok()
        .as_deref()
        .unwrap_or(p)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sequence".into())
}

/// The ground-truth pose at time `t`: interpolated between the bracketing
/// samples when they are at most `max_gap` apart, else `None` (so frames in a
/// gap of the ground truth get none rather than a guess).
pub(crate) fn ground_truth_at(gt: &Trajectory, t: f64, max_gap: f64) -> Option<Se3> {
    let hi = gt.stamps.partition_point(|&s| s < t);
    let exact = gt.stamps.get(hi).is_some_and(|&s| s == t);
    if exact {
        return gt.poses.get(hi).copied();
    }
    let (t0, t1) = (*gt.stamps.get(hi.checked_sub(1)?)?, *gt.stamps.get(hi)?);
    if t1 - t0 > max_gap {
        return None;
    }
    gt.pose_at(t)
}

/// A two-column image list (`stamp file` rows: EuRoC `data.csv`, TUM
/// `rgb.txt`): strictly increasing stamps parsed by `parse_stamp` and the
/// image paths, relative to `image_dir`.
pub(crate) fn read_image_list(
    list: &Path,
    image_dir: &Path,
    parse_stamp: fn(&Path, usize, &str) -> Result<f64>,
) -> Result<(Vec<f64>, Vec<PathBuf>)> {
    parse_image_list(&read_to_string(list)?, list, image_dir, parse_stamp)
}

/// [`read_image_list`] on text in memory.
fn parse_image_list(
    text: &str,
    list: &Path,
    image_dir: &Path,
    parse_stamp: fn(&Path, usize, &str) -> Result<f64>,
) -> Result<(Vec<f64>, Vec<PathBuf>)> {
    let mut stamps = Vec::new();
    let mut images = Vec::new();
    let mut mono = Monotonic::new();
    for (line, fields) in data_lines(text) {
        let [stamp, file] = fields[..] else {
            return Err(Error::ColumnCount {
                path: list.to_path_buf(),
                line,
                expected: 2,
                found: fields.len(),
            });
        };
        let t = parse_stamp(list, line, stamp)?;
        mono.check(list, line, t)?;
        stamps.push(t);
        images.push(image_dir.join(file));
    }
    Ok((stamps, images))
}

/// The ground truth of each image stamp ([`ground_truth_at`] with
/// `max_gap`) from the trajectory file `gt_file` read by `read`; all `None`
/// when the file does not exist.
pub(crate) fn associate_ground_truth(
    gt_file: &Path,
    read: impl FnOnce(&Path) -> Result<Trajectory>,
    stamps: &[f64],
    max_gap: f64,
) -> Result<Vec<Option<Se3>>> {
    if !gt_file.is_file() {
        return Ok(vec![None; stamps.len()]);
    }
    let gt = read(gt_file)?;
    Ok(stamps
        .iter()
        .map(|&t| ground_truth_at(&gt, t, max_gap))
        .collect())
}

/// The files in `dir` whose name ends in `ext` (case-insensitive), sorted by name.
pub(crate) fn sorted_images(dir: &Path, ext: &str) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut v = Vec::new();
    for e in rd {
        let p = e.map_err(|e| Error::io(dir, e))?.path();
        let ok = p
            .extension()
            .is_some_and(|x| x.to_string_lossy().eq_ignore_ascii_case(ext));
        if ok && p.is_file() {
            v.push(p);
        }
    }
    v.sort();
    Ok(v)
}

/// The dataset readers' text parsers on text in memory (`path` only names
/// the source in errors): what [`Sequence::open`] reads from the files,
/// for tools that hold the text already and for the fuzz targets.
pub mod text {
    use std::path::{Path, PathBuf};

    use vo_core::{Camera, Se3};

    use super::{euroc, kitti, parse_image_list, tum};
    use crate::error::Result;
    use crate::textfile::{parse_f64, parse_ns};

    /// A EuRoC `cam0/data.csv`: nanosecond stamps (as seconds) and image
    /// paths under `image_dir`.
    pub fn euroc_image_list(
        text: &str,
        path: &Path,
        image_dir: &Path,
    ) -> Result<(Vec<f64>, Vec<PathBuf>)> {
        parse_image_list(text, path, image_dir, parse_ns)
    }

    /// A TUM RGB-D `rgb.txt`: stamps in seconds and image paths under `dir`.
    pub fn tum_image_list(text: &str, path: &Path, dir: &Path) -> Result<(Vec<f64>, Vec<PathBuf>)> {
        parse_image_list(text, path, dir, parse_f64)
    }

    /// A EuRoC `sensor.yaml`: the camera and `T_BS`.
    pub fn euroc_sensor_yaml(text: &str, path: &Path) -> Result<(Camera, Se3)> {
        euroc::parse_sensor_yaml(text, path)
    }

    /// `fx, fy, cx, cy` of a KITTI `calib.txt` (its `P0:` line).
    pub fn kitti_calib(text: &str, path: &Path) -> Result<[f64; 4]> {
        kitti::parse_calib_p0(text, path)
    }

    /// A TUM `calibration.txt` for frames of `size`.
    pub fn tum_calibration(text: &str, path: &Path, size: (u32, u32)) -> Result<Camera> {
        tum::parse_calibration(text, path, size)
    }
}

#[cfg(test)]
mod tests;
