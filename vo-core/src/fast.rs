//! FAST-9 corner detection with a corner score, 3x3 non-maximum suppression
//! and one best corner per grid cell.

use crate::pyramid::Level;

/// The Bresenham circle of radius 3 (16 pixels, clockwise from the top).
const CIRCLE: [(i32, i32); 16] = [
    (0, -3),
    (1, -3),
    (2, -2),
    (3, -1),
    (3, 0),
    (3, 1),
    (2, 2),
    (1, 3),
    (0, 3),
    (-1, 3),
    (-2, 2),
    (-3, 1),
    (-3, 0),
    (-3, -1),
    (-2, -2),
    (-1, -3),
];

/// Largest number of grid cells (smallest cell on the largest image).
pub const MAX_CELLS: usize = 2048;
/// Largest supported cell side (pixels).
pub const MAX_CELL_PX: usize = 64;

/// A regular grid of square cells over the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grid {
    /// Cell side in pixels.
    pub cell: usize,
    /// Cells per row.
    pub cols: usize,
    /// Cell rows.
    pub rows: usize,
}

impl Grid {
    /// The grid of `cell`-pixel cells over a `width x height` image; `None`
    /// when it would need more than [`MAX_CELLS`] cells.
    pub fn new(width: usize, height: usize, cell: usize) -> Option<Self> {
        if cell == 0 || cell > MAX_CELL_PX {
            return None;
        }
        let cols = width.div_ceil(cell);
        let rows = height.div_ceil(cell);
        (cols * rows <= MAX_CELLS).then_some(Self { cell, cols, rows })
    }

    /// Index of the cell holding level-0 pixel `(x, y)`.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<usize> {
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let cx = x as usize / self.cell;
        let cy = y as usize / self.cell;
        (cx < self.cols && cy < self.rows).then_some(cy * self.cols + cx)
    }
}

/// A detected corner (level-0 pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corner {
    /// Column.
    pub x: u16,
    /// Row.
    pub y: u16,
    /// FAST score (sum of the circle's absolute differences beyond the threshold).
    pub score: u16,
}

/// FAST-9 score of pixel `(x, y)`: 0 when it is not a corner. The pixel must
/// lie at least 3 pixels inside the image (else 0).
pub fn fast_score(level: &Level, x: usize, y: usize, threshold: u8) -> u16 {
    if y < 3 {
        return 0;
    }
    match window(level, y) {
        Some(rows) => score_in_window(&rows, x, threshold),
        None => 0,
    }
}

/// The seven rows `y - 3 ..= y + 3` around row `y`.
fn window<'a>(level: &Level<'a>, y: usize) -> Option<[&'a [u8]; 7]> {
    let y0 = y.checked_sub(3)?;
    let mut rows: [&[u8]; 7] = [&[]; 7];
    for (k, r) in rows.iter_mut().enumerate() {
        *r = level.row(y0 + k)?;
    }
    Some(rows)
}

/// FAST-9 score of column `x` of the centre row of `rows` (see [`window`]).
/// Row slices are fetched once per image row: per-pixel `Level::pixel`
/// calls dominated keyframe time.
fn score_in_window(rows: &[&[u8]; 7], x: usize, threshold: u8) -> u16 {
    let w = rows[3].len();
    if x < 3 || x + 3 >= w {
        return 0;
    }
    let px = |dx: i32, dy: i32| -> i32 {
        rows[(dy + 3) as usize]
            .get((x as i32 + dx) as usize)
            .copied()
            .unwrap_or(0) as i32
    };
    let c = px(0, 0);
    let t = threshold as i32;
    let (hi, lo) = (c + t, c - t);
    // a 9-arc holds one of any two circle pixels 8 apart: top or bottom first
    let (top, bottom) = (px(0, -3), px(0, 3));
    if (top <= hi && top >= lo) && (bottom <= hi && bottom >= lo) {
        return 0;
    }
    // then it covers at least two of the four compass points
    let compass = [top, px(3, 0), bottom, px(-3, 0)];
    let nb = compass.iter().filter(|&&v| v > hi).count();
    let nd = compass.iter().filter(|&&v| v < lo).count();
    if nb < 2 && nd < 2 {
        return 0;
    }
    let mut vals = [0i32; 16];
    let (mut bright, mut dark) = (0u32, 0u32);
    for (k, (dx, dy)) in CIRCLE.iter().enumerate() {
        let v = px(*dx, *dy);
        vals[k] = v;
        if v > hi {
            bright |= 1 << k;
        } else if v < lo {
            dark |= 1 << k;
        }
    }
    let has_arc = |m: u32| {
        let m = m | (m << 16);
        let mut r = m;
        for k in 1..9 {
            r &= m >> k;
        }
        r & 0xFFFF != 0
    };
    let (is_b, is_d) = (has_arc(bright), has_arc(dark));
    if !is_b && !is_d {
        return 0;
    }
    let mut sb = 0i32;
    let mut sd = 0i32;
    for v in vals {
        sb += (v - hi).max(0);
        sd += (lo - v).max(0);
    }
    let s = match (is_b, is_d) {
        (true, false) => sb,
        (false, true) => sd,
        _ => sb.max(sd),
    };
    s.clamp(1, u16::MAX as i32) as u16
}

/// Detect at most one corner per free grid cell: the highest FAST score that
/// is a 3x3 local maximum, at least `border` pixels inside the image.
/// `occupied[cell]` marks cells to skip. Corners go to `emit` in cell order;
/// `emit` returns `false` to stop.
pub fn detect_grid(
    level: &Level,
    grid: &Grid,
    occupied: &[bool],
    border: usize,
    threshold: u8,
    mut emit: impl FnMut(Corner) -> bool,
) {
    let border = border.max(4);
    let (w, h) = (level.width(), level.height());
    if w <= 2 * border || h <= 2 * border {
        return;
    }
    const SIDE: usize = MAX_CELL_PX + 2;
    let mut scores = [0u16; SIDE * SIDE];
    for cy in 0..grid.rows {
        for cx in 0..grid.cols {
            let cell = cy * grid.cols + cx;
            if occupied.get(cell).copied().unwrap_or(false) {
                continue;
            }
            let x0 = (cx * grid.cell).max(border);
            let y0 = (cy * grid.cell).max(border);
            let x1 = ((cx + 1) * grid.cell).min(w - border);
            let y1 = ((cy + 1) * grid.cell).min(h - border);
            if x0 >= x1 || y0 >= y1 {
                continue;
            }
            // scores over the cell plus a one-pixel margin for the 3x3 test
            let (sw, sh) = (x1 - x0 + 2, y1 - y0 + 2);
            let mut any = false;
            for j in 0..sh {
                let Some(rows) = window(level, y0 + j - 1) else {
                    for i in 0..sw {
                        if let Some(slot) = scores.get_mut(j * SIDE + i) {
                            *slot = 0;
                        }
                    }
                    continue;
                };
                // vectorisable pre-tests over the row, the first two tests
                // of `score_in_window` (top or bottom circle pixel off the
                // centre, then two of the four compass points on one side):
                // most pixels stop here. `border >= 4` keeps x - 3 and
                // x + 3 inside the row.
                let xa = x0 - 1;
                let mut cand = [false; SIDE];
                if let (Some(t), Some(c), Some(b), Some(l), Some(r)) = (
                    rows[0].get(xa..xa + sw),
                    rows[3].get(xa..xa + sw),
                    rows[6].get(xa..xa + sw),
                    rows[3].get(xa - 3..xa - 3 + sw),
                    rows[3].get(xa + 3..xa + 3 + sw),
                ) {
                    let th = threshold as i16;
                    let px = t.iter().zip(c).zip(b).zip(l).zip(r);
                    for (f, ((((&t, &c), &b), &l), &r)) in cand.iter_mut().zip(px) {
                        let (hi, lo) = (c as i16 + th, c as i16 - th);
                        let (t, b, l, r) = (t as i16, b as i16, l as i16, r as i16);
                        let off = t > hi || t < lo || b > hi || b < lo;
                        let nb = (t > hi) as u8 + (r > hi) as u8 + (b > hi) as u8 + (l > hi) as u8;
                        let nd = (t < lo) as u8 + (r < lo) as u8 + (b < lo) as u8 + (l < lo) as u8;
                        *f = off && (nb >= 2 || nd >= 2);
                    }
                }
                for i in 0..sw {
                    let s = if cand.get(i).copied().unwrap_or(false) {
                        score_in_window(&rows, x0 + i - 1, threshold)
                    } else {
                        0
                    };
                    any |= s > 0 && i > 0 && j > 0 && i + 1 < sw && j + 1 < sh;
                    if let Some(slot) = scores.get_mut(j * SIDE + i) {
                        *slot = s;
                    }
                }
            }
            if !any {
                continue;
            }
            let mut best: Option<Corner> = None;
            for j in 1..sh - 1 {
                for i in 1..sw - 1 {
                    let s = scores.get(j * SIDE + i).copied().unwrap_or(0);
                    if s == 0 || best.is_some_and(|b| b.score >= s) {
                        continue;
                    }
                    let mut is_max = true;
                    for (dj, di) in [
                        (0, 0),
                        (0, 1),
                        (0, 2),
                        (1, 0),
                        (1, 2),
                        (2, 0),
                        (2, 1),
                        (2, 2),
                    ] {
                        let n = scores
                            .get((j + dj - 1) * SIDE + i + di - 1)
                            .copied()
                            .unwrap_or(0);
                        // ties go to the first pixel in scan order
                        if n > s || (n == s && (dj < 1 || (dj == 1 && di < 1))) {
                            is_max = false;
                            break;
                        }
                    }
                    if is_max {
                        best = Some(Corner {
                            x: (x0 + i - 1) as u16,
                            y: (y0 + j - 1) as u16,
                            score: s,
                        });
                    }
                }
            }
            if let Some(b) = best {
                if !emit(b) {
                    return;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_square_corners_one_per_cell() {
        let (w, h) = (120usize, 100usize);
        let mut img = std::vec![20u8; w * h];
        // two bright squares: their corners are FAST corners
        for (sx, sy) in [(20usize, 20usize), (70, 50)] {
            for y in sy..sy + 20 {
                for x in sx..sx + 20 {
                    img[y * w + x] = 220;
                }
            }
        }
        let lv = Level::new(&img, w, h).unwrap();
        assert!(fast_score(&lv, 20, 20, 30) > 0);
        assert_eq!(fast_score(&lv, 30, 30, 30), 0);
        assert_eq!(fast_score(&lv, 5, 5, 30), 0);
        let grid = Grid::new(w, h, 20).unwrap();
        let occ = [false; MAX_CELLS];
        let mut found = std::vec::Vec::new();
        detect_grid(&lv, &grid, &occ, 8, 30, |c| {
            found.push(c);
            true
        });
        // the first square lies in one cell, the second spans four
        assert_eq!(found.len(), 5, "{found:?}");
        let mut cells: std::vec::Vec<usize> = found
            .iter()
            .map(|c| grid.cell_of(c.x as f64, c.y as f64).unwrap())
            .collect();
        cells.dedup();
        assert_eq!(cells.len(), found.len());
        for c in &found {
            let near = [
                (20, 20),
                (39, 20),
                (20, 39),
                (39, 39),
                (70, 50),
                (89, 50),
                (70, 69),
                (89, 69),
            ]
            .iter()
            .any(|(x, y)| (c.x as i32 - x).abs() <= 2 && (c.y as i32 - y).abs() <= 2);
            assert!(near, "{c:?}");
        }
        // occupied cells are skipped
        let mut occ2 = [true; MAX_CELLS];
        occ2[grid.cell_of(20.0, 20.0).unwrap()] = false;
        let mut n = 0;
        detect_grid(&lv, &grid, &occ2, 8, 30, |_| {
            n += 1;
            true
        });
        assert_eq!(n, 1);
    }

    #[test]
    fn blank_image_has_no_corners() {
        let img = std::vec![255u8; 100 * 100];
        let lv = Level::new(&img, 100, 100).unwrap();
        let grid = Grid::new(100, 100, 25).unwrap();
        let mut n = 0;
        detect_grid(&lv, &grid, &[false; MAX_CELLS], 8, 10, |_| {
            n += 1;
            true
        });
        assert_eq!(n, 0);
    }
}
