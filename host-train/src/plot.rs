//! Top-down trajectory plots (PNG), drawn with the `image` crate and a
//! built-in bitmap font, so no system fonts or plotting stack is needed.
//!
//! The plotted plane is the pair of axes along which the ground truth
//! extends most (for camera-frame trajectories such as KITTI that is x-z,
//! the ground plane); both axes have the same scale. The plot has a frame
//! with tick labels in metres, a scale bar, a legend, and marks the start.

mod font;

use std::path::Path;

use image::{Rgb, RgbImage};
use vo_core::Vec3;

use crate::error::{Error, Result};
use crate::eval::{associate_and_align, Alignment};
use crate::trajectory::Trajectory;

/// Ground-truth colour.
pub const GT_COLOUR: Rgb<u8> = Rgb([40, 40, 40]);
/// Estimate colour.
pub const EST_COLOUR: Rgb<u8> = Rgb([220, 50, 40]);
const BACKGROUND: Rgb<u8> = Rgb([255, 255, 255]);
const AXIS: Rgb<u8> = Rgb([90, 90, 90]);
const GRID: Rgb<u8> = Rgb([232, 232, 232]);

/// One polyline of a plot.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Line colour.
    pub colour: Rgb<u8>,
    /// 3D points; the plot picks two coordinates.
    pub points: Vec<Vec3>,
}

/// Plot settings.
#[derive(Clone, Debug)]
pub struct PlotOptions {
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
    /// Title line at the top.
    pub title: String,
    /// The two axes to plot (0 = x, 1 = y, 2 = z); `None` chooses the plane
    /// of largest extent of the first series.
    pub axes: Option<(usize, usize)>,
}

impl Default for PlotOptions {
    fn default() -> Self {
        Self {
            width: 900,
            height: 800,
            title: String::new(),
            axes: None,
        }
    }
}

/// The two axes along which `points` extend most, in axis order
/// (horizontal first), e.g. `(0, 2)` for a camera trajectory on the ground.
pub fn plane_of_largest_extent(points: &[Vec3]) -> (usize, usize) {
    let mut range = [0.0f64; 3];
    for (k, r) in range.iter_mut().enumerate() {
        let (lo, hi) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[k]), hi.max(p[k]))
            });
        *r = if hi >= lo { hi - lo } else { 0.0 };
    }
    // drop the axis of least extent; on ties drop y (the camera's down
    // axis) first, then z
    let smallest = [1, 2, 0]
        .into_iter()
        .min_by(|&a, &b| range[a].total_cmp(&range[b]))
        .unwrap_or(1);
    match smallest {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

/// A "nice" step (1, 2 or 5 times a power of ten) close to `raw`.
fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    let k = if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    };
    k * p
}

/// A metre value for labels: no trailing zeros.
fn label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil() as usize
    };
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    format!("{v:.decimals$}")
}

struct Canvas {
    img: RgbImage,
}

impl Canvas {
    fn put(&mut self, x: i64, y: i64, c: Rgb<u8>) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            self.img.put_pixel(x as u32, y as u32, c);
        }
    }

    fn dot(&mut self, x: f64, y: f64, radius: f64, c: Rgb<u8>) {
        let r = radius.ceil() as i64;
        let (cx, cy) = (x.round() as i64, y.round() as i64);
        for dy in -r..=r {
            for dx in -r..=r {
                if ((dx * dx + dy * dy) as f64) <= radius * radius + 0.25 {
                    self.put(cx + dx, cy + dy, c);
                }
            }
        }
    }

    fn line(&mut self, a: (f64, f64), b: (f64, f64), width: f64, c: Rgb<u8>) {
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        if !len.is_finite() {
            return;
        }
        let n = (len * 2.0).ceil().max(1.0) as usize;
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            if width <= 1.0 {
                self.put(x.round() as i64, y.round() as i64, c);
            } else {
                self.dot(x, y, 0.5 * width, c);
            }
        }
    }

    fn text(&mut self, x: i64, y: i64, s: &str, scale: u32, c: Rgb<u8>) {
        for (i, ch) in s.chars().enumerate() {
            let rows = font::glyph(ch);
            let x0 = x + (i as u32 * font::ADVANCE * scale) as i64;
            for (ry, bits) in rows.iter().enumerate() {
                for rx in 0..5u32 {
                    if bits & (0x10 >> rx) != 0 {
                        for sy in 0..scale {
                            for sx in 0..scale {
                                self.put(
                                    x0 + (rx * scale + sx) as i64,
                                    y + (ry as u32 * scale + sy) as i64,
                                    c,
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}

fn text_width(s: &str, scale: u32) -> i64 {
    (s.chars().count() as u32 * font::ADVANCE * scale) as i64
}

/// Draw `series` top-down. Non-finite points are skipped.
pub fn plot(series: &[Series], opts: &PlotOptions) -> Result<RgbImage> {
    let (w, h) = (opts.width.max(200), opts.height.max(200));
    let first: Vec<Vec3> = series.first().map(|s| s.points.clone()).unwrap_or_default();
    let (ax_u, ax_v) = match opts.axes {
        Some((u, v)) if u < 3 && v < 3 && u != v => (u, v),
        Some(a) => return Err(Error::InvalidArgument(format!("plot axes {a:?}"))),
        None => plane_of_largest_extent(&first),
    };
    let finite = |p: &&Vec3| p.iter().all(|v| v.is_finite());
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().filter(finite).map(|p| (p[ax_u], p[ax_v])))
        .collect();
    if pts.is_empty() {
        return Err(Error::InvalidArgument("nothing to plot".into()));
    }
    let (mut u0, mut u1, mut v0, mut v1) = pts.iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), &(u, v)| (a.min(u), b.max(u), c.min(v), d.max(v)),
    );
    let span = (u1 - u0).max(v1 - v0).max(1e-3);
    let pad = 0.05 * span;
    u0 -= pad;
    u1 += pad;
    v0 -= pad;
    v1 += pad;
    let (left, right, top, bottom) = (80.0, 24.0, 44.0, 56.0);
    let (aw, ah) = (w as f64 - left - right, h as f64 - top - bottom);
    let scale = (aw / (u1 - u0)).min(ah / (v1 - v0));
    // centre the data in the plot area with equal axis scales
    let uc = 0.5 * (u0 + u1);
    let vc = 0.5 * (v0 + v1);
    let (u0, u1) = (uc - 0.5 * aw / scale, uc + 0.5 * aw / scale);
    let (v0, v1) = (vc - 0.5 * ah / scale, vc + 0.5 * ah / scale);
    let to_px = |u: f64, v: f64| (left + (u - u0) * scale, top + (v1 - v) * scale);

    let mut cv = Canvas {
        img: RgbImage::from_pixel(w, h, BACKGROUND),
    };
    // grid and ticks
    let step = nice_step((u1 - u0).max(v1 - v0) / 8.0);
    let names = ["x", "y", "z"];
    let mut t = (u0 / step).ceil() * step;
    while t <= u1 {
        let (x, _) = to_px(t, v0);
        cv.line((x, top), (x, top + ah), 1.0, GRID);
        let l = label(t, step);
        cv.text(
            x as i64 - text_width(&l, 1) / 2,
            (top + ah + 6.0) as i64,
            &l,
            1,
            AXIS,
        );
        t += step;
    }
    let mut t = (v0 / step).ceil() * step;
    while t <= v1 {
        let (_, y) = to_px(u0, t);
        cv.line((left, y), (left + aw, y), 1.0, GRID);
        let l = label(t, step);
        cv.text(
            left as i64 - 6 - text_width(&l, 1),
            y as i64 - 3,
            &l,
            1,
            AXIS,
        );
        t += step;
    }
    // frame
    let frame = [
        (left, top),
        (left + aw, top),
        (left + aw, top + ah),
        (left, top + ah),
        (left, top),
    ];
    for p in frame.windows(2) {
        cv.line(p[0], p[1], 1.0, AXIS);
    }
    let xl = format!("{} (m)", names[ax_u]);
    cv.text(
        (left + aw / 2.0) as i64 - text_width(&xl, 2) / 2,
        (h as f64 - 24.0) as i64,
        &xl,
        2,
        AXIS,
    );
    let yl = format!("{} (m)", names[ax_v]);
    cv.text(8, (top - 22.0) as i64, &yl, 2, AXIS);
    cv.text(left as i64 + 60, 12, &opts.title, 2, Rgb([0, 0, 0]));

    // series, then start markers
    for s in series {
        let px: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(finite)
            .map(|p| to_px(p[ax_u], p[ax_v]))
            .collect();
        for seg in px.windows(2) {
            cv.line(seg[0], seg[1], 2.0, s.colour);
        }
        if let Some(&(x, y)) = px.first() {
            cv.dot(x, y, 5.0, s.colour);
        }
    }
    // legend (top left inside the frame)
    let (lx, mut ly) = (left as i64 + 12, top as i64 + 12);
    for s in series {
        cv.line(
            (lx as f64, ly as f64 + 7.0),
            (lx as f64 + 30.0, ly as f64 + 7.0),
            3.0,
            s.colour,
        );
        cv.text(lx + 40, ly, &s.label, 2, Rgb([0, 0, 0]));
        ly += 22;
    }
    cv.text(lx + 40, ly, "start: filled circle", 1, AXIS);
    // scale bar (bottom right inside the frame)
    let bar = nice_step((u1 - u0) / 5.0);
    let bar_px = bar * scale;
    let (bx1, by) = (left + aw - 16.0, top + ah - 20.0);
    let bx0 = bx1 - bar_px;
    cv.line((bx0, by), (bx1, by), 3.0, Rgb([0, 0, 0]));
    cv.line((bx0, by - 6.0), (bx0, by + 6.0), 2.0, Rgb([0, 0, 0]));
    cv.line((bx1, by - 6.0), (bx1, by + 6.0), 2.0, Rgb([0, 0, 0]));
    let bl = format!("{} m", label(bar, bar));
    cv.text(
        ((bx0 + bx1) / 2.0) as i64 - text_width(&bl, 2) / 2,
        by as i64 - 24,
        &bl,
        2,
        Rgb([0, 0, 0]),
    );
    Ok(cv.img)
}

/// Align `est` to `gt` (as the evaluator does) and write the top-down plot
/// of both as a PNG.
pub fn plot_pair(
    gt: &Trajectory,
    est: &Trajectory,
    max_diff: f64,
    alignment: Alignment,
    out: &Path,
    title: &str,
) -> Result<()> {
    let pair = associate_and_align(gt, est, max_diff, alignment)?;
    let est_aligned: Vec<Vec3> = est
        .poses
        .iter()
        .map(|p| pair.transform.transform(&p.translation))
        .collect();
    let label = match alignment {
        Alignment::None => "estimate".to_string(),
        Alignment::Se3 => "estimate (se3 aligned)".to_string(),
        Alignment::Sim3 => "estimate (sim3 aligned)".to_string(),
    };
    let series = [
        Series {
            label: "ground truth".into(),
            colour: GT_COLOUR,
            points: gt.positions(),
        },
        Series {
            label,
            colour: EST_COLOUR,
            points: est_aligned,
        },
    ];
    let img = plot(
        &series,
        &PlotOptions {
            title: title.to_string(),
            ..PlotOptions::default()
        },
    )?;
    img.save(out).map_err(|e| match e {
        image::ImageError::IoError(io) => Error::io(out, io),
        e => Error::Plot {
            path: out.to_path_buf(),
            msg: e.to_string(),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TempDir;
    use vo_core::{Se3, So3};

    fn circle(n: usize, r: f64, plane_xz: bool) -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let a = i as f64 / n as f64 * 6.0;
                if plane_xz {
                    Vec3::new(r * a.cos(), 0.1 * a.sin(), r * a.sin())
                } else {
                    Vec3::new(r * a.cos(), r * a.sin(), 0.01)
                }
            })
            .collect()
    }

    #[test]
    fn picks_the_plane_of_largest_extent() {
        assert_eq!(plane_of_largest_extent(&circle(50, 10.0, true)), (0, 2));
        assert_eq!(plane_of_largest_extent(&circle(50, 10.0, false)), (0, 1));
        assert_eq!(plane_of_largest_extent(&[]), (0, 2));
        assert_eq!(nice_step(7.3), 5.0);
        assert_eq!(nice_step(0.18), 0.2);
        assert_eq!(label(2.5, 0.5), "2.5");
        assert_eq!(label(-20.0, 10.0), "-20");
    }

    #[test]
    fn plot_draws_both_series_with_their_colours() {
        let gt = circle(200, 20.0, true);
        let est: Vec<Vec3> = gt
            .iter()
            .map(|p| p * 1.1 + Vec3::new(1.0, 0.0, 0.0))
            .collect();
        let series = [
            Series {
                label: "ground truth".into(),
                colour: GT_COLOUR,
                points: gt,
            },
            Series {
                label: "estimate".into(),
                colour: EST_COLOUR,
                points: est,
            },
        ];
        let img = plot(
            &series,
            &PlotOptions {
                width: 400,
                height: 300,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(img.dimensions(), (400, 300));
        let count = |c: Rgb<u8>| img.pixels().filter(|p| **p == c).count();
        assert!(count(GT_COLOUR) > 300, "{}", count(GT_COLOUR));
        assert!(count(EST_COLOUR) > 300, "{}", count(EST_COLOUR));
        assert!(plot(&[], &PlotOptions::default()).is_err());
        let bad = PlotOptions {
            axes: Some((1, 1)),
            ..Default::default()
        };
        assert!(plot(&series, &bad).is_err());
    }

    #[test]
    fn plot_pair_writes_a_png() {
        let dir = TempDir::new("plot");
        let mut gt = Trajectory::default();
        for (i, p) in circle(100, 5.0, true).into_iter().enumerate() {
            gt.stamps.push(i as f64 * 0.1);
            gt.poses.push(Se3::new(So3::identity(), p));
        }
        let est = Trajectory {
            stamps: gt.stamps.clone(),
            poses: gt
                .poses
                .iter()
                .map(|p| Se3::new(p.rotation, p.translation * 0.3))
                .collect(),
        };
        let out = dir.path().join("p.png");
        plot_pair(&gt, &est, 0.01, Alignment::Sim3, &out, "test").unwrap();
        let back = image::open(&out).unwrap();
        assert_eq!((back.width(), back.height()), (900, 800));
        let e = plot_pair(
            &gt,
            &est,
            0.01,
            Alignment::Sim3,
            &dir.path().join("no/dir/p.png"),
            "",
        );
        assert!(matches!(e, Err(Error::Io { .. })), "{e:?}");
    }
}
