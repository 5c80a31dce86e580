//! `rlvo record`: turn a dataset sequence into a compact replay file for the
//! firmware (`firmware_sim::replay`), optionally resized and shortened.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use clap::Args;
use firmware_sim::replay::ReplayWriter;
use indicatif::{ProgressBar, ProgressStyle};
use vo_core::Camera;

use crate::dataset::{Format, GrayImage, Sequence};
use crate::error::{Error, Result};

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

/// Area weights of source samples for each of `dst` output samples (1-D):
/// output `i` covers source interval `[i, i + 1) * src / dst`.
fn area_weights(src: u32, dst: u32) -> Vec<Vec<(usize, f32)>> {
    let scale = src as f64 / dst as f64;
    (0..dst)
        .map(|i| {
            let a = i as f64 * scale;
            let b = (i + 1) as f64 * scale;
            let mut w = Vec::new();
            let mut s = a.floor() as usize;
            while (s as f64) < b && s < src as usize {
                let lo = a.max(s as f64);
                let hi = b.min((s + 1) as f64);
                if hi > lo {
                    w.push((s, ((hi - lo) / scale) as f32));
                }
                s += 1;
            }
            w
        })
        .collect()
}

/// Resize a greyscale image to `w x h` by area averaging (exact box filter,
/// so downscaling does not alias; upscaling replicates pixels).
pub fn resize_area(img: &GrayImage, w: u32, h: u32) -> GrayImage {
    if img.width == w && img.height == h {
        return img.clone();
    }
    let wx = area_weights(img.width, w);
    let wy = area_weights(img.height, h);
    let sw = img.width as usize;
    // horizontal pass into f32 rows, then vertical
    let rows: Vec<f32> = (0..img.height as usize)
        .flat_map(|y| {
            let row = &img.data[y * sw..(y + 1) * sw];
            wx.iter()
                .map(move |ws| ws.iter().map(|&(x, k)| row[x] as f32 * k).sum::<f32>())
        })
        .collect();
    let mut data = Vec::with_capacity(w as usize * h as usize);
    for ws in &wy {
        for x in 0..w as usize {
            let v: f32 = ws.iter().map(|&(y, k)| rows[y * w as usize + x] * k).sum();
            data.push(v.round().clamp(0.0, 255.0) as u8);
        }
    }
    GrayImage {
        width: w,
        height: h,
        data,
    }
}

/// Record `args.dataset` into `args.out`.
pub fn record(args: &RecordArgs) -> Result<RecordSummary> {
    let seq = Sequence::open(&args.dataset, args.format)?;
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
    let native = *seq.camera();
    let (camera, size) = match args.resize.as_deref() {
        None => (native, None),
        Some(&[w, h]) if w > 0 && h > 0 => (native.resized(w, h), Some((w, h))),
        Some(other) => {
            return Err(Error::InvalidArgument(format!(
                "--resize needs two positive numbers, got {other:?}"
            )))
        }
    };
    let file = std::fs::File::create(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let replay_err = |path: &Path, source: firmware_sim::Error| Error::Replay {
        path: path.to_path_buf(),
        source,
    };
    let mut writer = ReplayWriter::new(BufWriter::new(file), &camera, count as u32)
        .map_err(|e| replay_err(&args.out, e))?;
    let bar = ProgressBar::new(count as u64).with_style(
        ProgressStyle::with_template("recording {bar:40} {pos}/{len} frames {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    for i in start..start + count {
        let img = seq.image(i)?;
        let img = match size {
            Some((w, h)) => resize_area(&img, w, h),
            None => img,
        };
        let t = seq.timestamp(i).unwrap_or(i as f64);
        writer
            .write_frame(t, seq.ground_truth(i).as_ref(), &img.data)
            .map_err(|e| replay_err(&args.out, e))?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    writer.finish().map_err(|e| replay_err(&args.out, e))?;
    let bytes = std::fs::metadata(&args.out)
        .map_err(|e| Error::io(&args.out, e))?
        .len();
    Ok(RecordSummary {
        frames: count as u32,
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
    fn area_resize_averages_blocks() {
        let img = GrayImage {
            width: 4,
            height: 2,
            data: vec![0, 100, 200, 255, 10, 30, 50, 70],
        };
        let r = resize_area(&img, 2, 1);
        assert_eq!(r.data, vec![35, 144]); // (0+100+10+30)/4, (200+255+50+70)/4
        let r = resize_area(&img, 3, 2); // fractional footprints keep the mean
        let mean = |d: &[u8]| d.iter().map(|&v| v as f64).sum::<f64>() / d.len() as f64;
        assert!((mean(&r.data) - mean(&img.data)).abs() < 1.0);
    }

    #[test]
    fn resized_camera_keeps_pixel_centres() {
        let c = Camera::pinhole(752, 480, 458.0, 457.0, 367.0, 248.0);
        let r = c.resized(188, 120);
        assert_eq!(r, c.scaled(0.25));
    }
}
