//! `rlvo record`: turn a dataset sequence into a compact replay file for the
//! firmware (`firmware_sim::replay`), optionally resized and shortened.
//!
//! Only frame sizes the firmware runs are recorded ([`FIRMWARE_MIN_SIDE`] to
//! [`FIRMWARE_MAX_WIDTH`] x [`FIRMWARE_MAX_HEIGHT`]), checked before any
//! frame is read; the replay is written to a temporary file and renamed
//! over `--out` only once every frame is in, so a bad image half-way leaves
//! an existing replay untouched.

use std::path::{Path, PathBuf};

use clap::Args;
use firmware_sim::replay::ReplayWriter;
use indicatif::{ProgressBar, ProgressStyle};
use vo_core::Camera;

use crate::atomic_file::AtomicFile;
use crate::dataset::{Format, Sequence};
use crate::error::{Error, Result};

/// Smallest frame side the firmware's VO runs (`vo_core::pyramid::MIN_SIDE`).
pub const FIRMWARE_MIN_SIDE: u32 = vo_core::pyramid::MIN_SIDE as u32;
/// Widest frame of the firmware's static frame buffer.
pub const FIRMWARE_MAX_WIDTH: u32 = firmware_sim::firmware::MAX_WIDTH as u32;
/// Tallest frame of the firmware's static frame buffer.
pub const FIRMWARE_MAX_HEIGHT: u32 = firmware_sim::firmware::MAX_HEIGHT as u32;

/// `Err` naming `what` (the flag or the dataset) unless `w x h` is a size
/// the firmware runs.
pub fn check_firmware_size(w: u32, h: u32, what: &str) -> Result<()> {
    let ok = (FIRMWARE_MIN_SIDE..=FIRMWARE_MAX_WIDTH).contains(&w)
        && (FIRMWARE_MIN_SIDE..=FIRMWARE_MAX_HEIGHT).contains(&h);
    if ok {
        return Ok(());
    }
    Err(Error::InvalidArgument(format!(
        "{what}: {w}x{h} frames cannot run on the firmware, which takes \
         {FIRMWARE_MIN_SIDE}..={FIRMWARE_MAX_WIDTH} x {FIRMWARE_MIN_SIDE}..={FIRMWARE_MAX_HEIGHT} \
         pixels (give --resize W H within those bounds)"
    )))
}

/// Arguments of `rlvo record`.
#[derive(Args, Debug)]
pub struct RecordArgs {
    /// Dataset sequence directory (EuRoC, TUM RGB-D, KITTI or TartanAir).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Dataset layout; detected from the directory when left out.
    #[arg(long)]
    pub format: Option<Format>,
    /// Output replay file.
    #[arg(long)]
    pub out: PathBuf,
    /// Cut every frame of the dataset to the window X Y W H (pixels) before
    /// any resize; the principal point moves to match (e.g. `--crop 366 0
    /// 493 370` keeps a 4:3 window of KITTI's 1226x370 frames).
    #[arg(long, num_args = 4, value_names = ["X", "Y", "W", "H"])]
    pub crop: Option<Vec<u32>>,
    /// Resize every frame to W x H pixels (area average); the calibration is
    /// scaled to match.
    #[arg(long, num_args = 2, value_names = ["W", "H"])]
    pub resize: Option<Vec<u32>>,
    /// Record at most N frames.
    #[arg(long)]
    pub frames: Option<usize>,
    /// First frame to record.
    #[arg(long, default_value_t = 0)]
    pub start: usize,
}

/// What `rlvo record` wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordSummary {
    /// Frames written.
    pub frames: u32,
    /// Calibration stored (after resizing).
    pub camera: Camera,
    /// File size in bytes.
    pub bytes: u64,
}

/// Record `args.dataset` into `args.out`.
pub fn record(args: &RecordArgs) -> Result<RecordSummary> {
    let mut seq = Sequence::open(&args.dataset, args.format)?;
    let start = args.start.min(seq.len());
    let count = args.frames.unwrap_or(usize::MAX).min(seq.len() - start);
    if count == 0 {
        return Err(Error::InvalidArgument(format!(
            "{}: no frames to record (sequence has {}, start {})",
            args.dataset.display(),
            seq.len(),
            args.start
        )));
    }
    if let Some(&[x, y, w, h]) = args.crop.as_deref() {
        seq = seq.cropped(x, y, w, h)?;
    }
    match args.resize.as_deref() {
        None => {
            let what = format!("{} (no --resize)", args.dataset.display());
            let c = seq.camera();
            check_firmware_size(c.width, c.height, &what)?;
        }
        Some(&[w, h]) => {
            check_firmware_size(w, h, &format!("--resize {w} {h}"))?;
            seq = seq.resized(w, h)?;
        }
        Some(other) => {
            return Err(Error::InvalidArgument(format!(
                "--resize needs two numbers, got {other:?}"
            )))
        }
    };
    let count = u32::try_from(count).map_err(|_| Error::Limit {
        what: "--frames".into(),
        value: count as u64,
        limit: u64::from(u32::MAX),
    })?;
    let replay_err = |path: &Path, source: firmware_sim::Error| Error::Replay {
        path: path.to_path_buf(),
        source,
    };
    let camera = *seq.camera();
    let file = AtomicFile::create(&args.out)?;
    let mut writer =
        ReplayWriter::new(file, &camera, count).map_err(|e| replay_err(&args.out, e))?;
    let bar = ProgressBar::new(count as u64).with_style(
        ProgressStyle::with_template("recording {bar:40} {pos}/{len} frames {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    for i in start..start + count as usize {
        let img = seq.image(i)?;
        let t = seq.timestamp(i).unwrap_or(i as f64);
        writer
            .write_frame(t, seq.ground_truth(i).as_ref(), &img.data)
            .map_err(|e| replay_err(&args.out, e))?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    // only a complete replay replaces `--out`
    writer
        .finish()
        .map_err(|e| replay_err(&args.out, e))?
        .commit()?;
    let bytes = std::fs::metadata(&args.out)
        .map_err(|e| Error::io(&args.out, e))?
        .len();
    Ok(RecordSummary {
        frames: count,
        camera,
        bytes,
    })
}

/// `rlvo record` entry point: record and print a one-line summary.
pub fn run(args: &RecordArgs) -> Result<()> {
    let s = record(args)?;
    println!(
        "wrote {}: {} frames of {}x{} ({} bytes)",
        args.out.display(),
        s.frames,
        s.camera.width,
        s.camera.height,
        s.bytes
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resized_camera_keeps_pixel_centres() {
        let c = Camera::pinhole(752, 480, 458.0, 457.0, 367.0, 248.0);
        let r = c.resized(188, 120);
        assert_eq!(r, c.scaled(0.25));
    }
}
