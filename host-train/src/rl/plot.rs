//! A minimal line-chart renderer for training curves (a grid of panels,
//! each with a title, y-range labels and one polyline), PNG-encoded. Text
//! uses a built-in 3x5 pixel font (upper case, digits, `.-+`).

use image::{Rgb, RgbImage};

const W: u32 = 360;
const H: u32 = 220;
const COLS: u32 = 2;
const MARGIN_L: i64 = 64;
const MARGIN_R: i64 = 12;
const MARGIN_T: i64 = 26;
const MARGIN_B: i64 = 30;
const SCALE: i64 = 2;

/// One panel: a title and `(x, y)` points.
pub struct Panel {
    /// Title drawn above the panel.
    pub title: &'static str,
    /// Points, in x order.
    pub points: Vec<(f64, f64)>,
}

impl Panel {
    /// A panel with `title` and `points`.
    pub fn new(title: &'static str, points: Vec<(f64, f64)>) -> Panel {
        Panel { title, points }
    }
}

/// A grid of panels sharing an x label.
pub struct Plot {
    /// Panels, row-major, two per row.
    pub panels: Vec<Panel>,
    /// Label under every panel's x axis.
    pub x_label: &'static str,
}

fn glyph(c: char) -> [u8; 5] {
    match c.to_ascii_uppercase() {
        'A' => [2, 5, 7, 5, 5],
        'B' => [6, 5, 6, 5, 6],
        'C' => [3, 4, 4, 4, 3],
        'D' => [6, 5, 5, 5, 6],
        'E' => [7, 4, 6, 4, 7],
        'F' => [7, 4, 6, 4, 4],
        'G' => [3, 4, 5, 5, 3],
        'H' => [5, 5, 7, 5, 5],
        'I' => [7, 2, 2, 2, 7],
        'J' => [1, 1, 1, 5, 2],
        'K' => [5, 5, 6, 5, 5],
        'L' => [4, 4, 4, 4, 7],
        'M' => [5, 7, 7, 5, 5],
        'N' => [6, 5, 5, 5, 5],
        'O' => [2, 5, 5, 5, 2],
        'P' => [6, 5, 6, 4, 4],
        'Q' => [2, 5, 5, 6, 3],
        'R' => [6, 5, 6, 5, 5],
        'S' => [3, 4, 2, 1, 6],
        'T' => [7, 2, 2, 2, 2],
        'U' => [5, 5, 5, 5, 7],
        'V' => [5, 5, 5, 5, 2],
        'W' => [5, 5, 7, 7, 5],
        'X' => [5, 5, 2, 5, 5],
        'Y' => [5, 5, 2, 2, 2],
        'Z' => [7, 1, 2, 4, 7],
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [6, 1, 2, 4, 7],
        '3' => [6, 1, 2, 1, 6],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 6, 1, 6],
        '6' => [3, 4, 7, 5, 7],
        '7' => [7, 1, 1, 2, 2],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 6],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        _ => [0; 5],
    }
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn text(img: &mut RgbImage, x: i64, y: i64, s: &str, c: Rgb<u8>) {
    for (i, ch) in s.chars().enumerate() {
        let g = glyph(ch);
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for dy in 0..SCALE {
                        for dx in 0..SCALE {
                            put(
                                img,
                                x + (i as i64 * 4 + col) * SCALE + dx,
                                y + row as i64 * SCALE + dy,
                                c,
                            );
                        }
                    }
                }
            }
        }
    }
}

fn line(img: &mut RgbImage, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: Rgb<u8>) {
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err) = (x0, y0, dx + dy);
    loop {
        put(img, x, y, c);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// Compact number label (`1.5E+3` style beyond 4 digits).
fn label(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.1E}").replace("E", "E+").replace("E+-", "E-")
    } else {
        format!("{v:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

impl Plot {
    /// Render to PNG bytes.
    pub fn render_png(&self) -> Result<Vec<u8>, String> {
        let rows = (self.panels.len() as u32).div_ceil(COLS).max(1);
        let mut img = RgbImage::from_pixel(W * COLS, H * rows, Rgb([255, 255, 255]));
        let axis = Rgb([60, 60, 60]);
        let curve = Rgb([20, 90, 200]);
        let grid = Rgb([225, 225, 225]);
        for (k, p) in self.panels.iter().enumerate() {
            let ox = i64::from((k as u32 % COLS) * W);
            let oy = i64::from((k as u32 / COLS) * H);
            let (l, r) = (ox + MARGIN_L, ox + i64::from(W) - MARGIN_R);
            let (t, b) = (oy + MARGIN_T, oy + i64::from(H) - MARGIN_B);
            text(&mut img, l, oy + 6, p.title, axis);
            let pts: Vec<(f64, f64)> = p
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            for f in 1..4 {
                let y = t + (b - t) * f / 4;
                line(&mut img, (l, y), (r, y), grid);
            }
            line(&mut img, (l, t), (l, b), axis);
            line(&mut img, (l, b), (r, b), axis);
            text(&mut img, l, b + 6, self.x_label, axis);
            if pts.is_empty() {
                text(&mut img, l + 10, (t + b) / 2, "NO DATA", axis);
                continue;
            }
            let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
            let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
            for &(x, y) in &pts {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
            if x1 - x0 < 1e-12 {
                x1 = x0 + 1.0;
            }
            if y1 - y0 < 1e-12 {
                y0 -= 0.5;
                y1 += 0.5;
            }
            text(&mut img, ox + 2, t, &label(y1), axis);
            text(&mut img, ox + 2, b - 10, &label(y0), axis);
            let xmax = label(x1);
            text(&mut img, r - xmax.len() as i64 * 8, b + 6, &xmax, axis);
            let map = |(x, y): (f64, f64)| {
                (
                    l + ((x - x0) / (x1 - x0) * (r - l) as f64).round() as i64,
                    b - ((y - y0) / (y1 - y0) * (b - t) as f64).round() as i64,
                )
            };
            let mut prev = map(pts[0]);
            for &pt in &pts {
                let q = map(pt);
                line(&mut img, prev, q, curve);
                put(&mut img, q.0, q.1 - 1, curve);
                put(&mut img, q.0, q.1 + 1, curve);
                prev = q;
            }
        }
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png)
            .map_err(|e| format!("png encoding: {e}"))?;
        Ok(out.into_inner())
    }
}
