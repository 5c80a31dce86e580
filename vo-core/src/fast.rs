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

/// Pixels [`score_segment`] scores at once: its per-pixel accumulators
/// (six arrays of `SEG` bytes or `u16`) stay in a few hundred stack bytes
/// and in L1.
const SEG: usize = 64;

/// Widest span of image columns [`detect_grid`] scores in one pass (512
/// columns plus the one-pixel NMS margin on both sides): wider runs of free
/// cells are split, re-scoring two margin columns per split, to keep the
/// score ring small on the stack.
const RING_W: usize = 514;

/// Most cells [`detect_grid`] handles in one pass over a run of free cells
/// (bounds its per-cell best array).
const RUN_CELLS: usize = 64;

/// Whether the 16-bit circle mask `m` holds 9 contiguous set bits (with
/// wrap-around), by doubling the run length: runs of 2, 4, 8, then 9.
#[inline]
fn has_arc9(m: u16) -> bool {
    let r2 = m & m.rotate_right(1);
    let r4 = r2 & r2.rotate_right(2);
    let r8 = r4 & r4.rotate_right(4);
    r8 & m.rotate_right(8) != 0
}

/// FAST-9 scores of the pixels `xa .. xa + out.len()` of the centre row of
/// `rows` (see [`window`]) into `out` (at most [`SEG`] pixels): exactly
/// [`score_in_window`] of each pixel, 0 where it is not a corner.
///
/// Every pixel gets all 16 circle comparisons in straight-line passes over
/// the segment (vectorisable, no per-pixel branches): on textured images a
/// third of the pixels pass the pre-tests of [`score_in_window`], so its
/// early exits mispredict more than they save. In `u8` arithmetic
/// `v.saturating_sub(c.saturating_add(t))` is `max(v - (c + t), 0)` and
/// `c.saturating_sub(t).saturating_sub(v)` is `max((c - t) - v, 0)`: the
/// same bright/dark tests and sums as the `i32` reference.
///
/// That holds where the passes run in SIMD lanes (x86-64, aarch64). A
/// core without them (the Cortex-M7) runs the passes one pixel at a time:
/// there the reference's per-pixel early exits are cheaper (a keyframe of
/// KITTI 07 at 320x240 costs about 15 M more instructions with the
/// passes), so it scores pixel by pixel with [`score_in_window`]. Both give
/// the same scores.
fn score_segment(rows: &[&[u8]; 7], xa: usize, threshold: u8, out: &mut [u16]) {
    if cfg!(any(target_arch = "x86_64", target_arch = "aarch64")) {
        if !score_segment_into(rows, xa, threshold, out) {
            out.fill(0);
        }
    } else {
        score_segment_scalar(rows, xa, threshold, out);
    }
}

/// [`score_segment`] pixel by pixel, with the reference's early exits.
fn score_segment_scalar(rows: &[&[u8]; 7], xa: usize, threshold: u8, out: &mut [u16]) {
    for (i, o) in out.iter_mut().enumerate() {
        *o = score_in_window(rows, xa + i, threshold);
    }
}

/// [`score_segment`]; `false` (with `out` partly written) when a circle
/// slice falls outside the rows, which [`detect_grid`]'s border rules out.
fn score_segment_into(rows: &[&[u8]; 7], xa: usize, threshold: u8, out: &mut [u16]) -> bool {
    let n = out.len();
    if n > SEG || xa < 3 {
        return false;
    }
    // every circle slice up front, so the passes below index in bounds
    let mut ring: [&[u8]; 16] = [&[]; 16];
    for (r, &(dx, dy)) in ring.iter_mut().zip(CIRCLE.iter()) {
        let x = xa.wrapping_add_signed(dx as isize);
        match rows
            .get((dy + 3) as usize)
            .and_then(|row| row.get(x..x + n))
        {
            Some(v) => *r = v,
            None => return false,
        }
    }
    let Some(centre) = rows[3].get(xa..xa + n) else {
        return false;
    };
    let (mut hi, mut lo) = ([0u8; SEG], [0u8; SEG]);
    for ((h, l), &c) in hi.iter_mut().zip(lo.iter_mut()).zip(centre) {
        *h = c.saturating_add(threshold);
        *l = c.saturating_sub(threshold);
    }
    let (mut bright, mut dark) = ([0u16; SEG], [0u16; SEG]);
    let (mut sb, mut sd) = ([0u16; SEG], [0u16; SEG]);
    for (k, v) in ring.iter().enumerate() {
        let bit = 1u16 << k;
        let px = v.iter().zip(&hi).zip(&lo);
        let acc = bright.iter_mut().zip(&mut dark).zip(&mut sb).zip(&mut sd);
        for ((((b, d), sb), sd), ((&v, &h), &l)) in acc.zip(px) {
            let db = v.saturating_sub(h);
            let dd = l.saturating_sub(v);
            *b |= if db != 0 { bit } else { 0 };
            *d |= if dd != 0 { bit } else { 0 };
            // at most 16 * 255: no overflow
            *sb += u16::from(db);
            *sd += u16::from(dd);
        }
    }
    let px = bright.iter().zip(&dark).zip(&sb).zip(&sd);
    for (o, (((&b, &d), &sb), &sd)) in out.iter_mut().zip(px) {
        let mb = if has_arc9(b) { sb } else { 0 };
        let md = if has_arc9(d) { sd } else { 0 };
        // an arc has 9 pixels beyond the threshold, each adding >= 1 to
        // its sum: the reference's clamp to >= 1 never applies
        *o = mb.max(md);
    }
    true
}

/// Detect at most one corner per free grid cell: the highest FAST score that
/// is a 3x3 local maximum, at least `border` pixels inside the image.
/// `occupied[cell]` marks cells to skip. Corners go to `emit` in cell order;
/// `emit` returns `false` to stop.
///
/// Each cell row is scored row by row over runs of neighbouring free cells
/// (so the NMS margin between two cells is scored once), into a 3-row ring
/// of scores (3 x `RING_W` `u16`, about 3 KiB of stack; the whole
/// detector takes about 4.5 KiB, where the per-cell score block it replaced
/// alone took 8.7 KiB).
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
    if w <= 2 * border || h <= 2 * border || grid.cell == 0 {
        return;
    }
    // a run's columns plus margins must fit the ring
    let run_max = RUN_CELLS.min((RING_W - 2) / grid.cell).max(1);
    let mut ring = [[0u16; RING_W]; 3];
    // the inside columns of cell `cx`, or `None` when it has none or is occupied
    let span = |cx: usize, cell: usize| -> Option<(usize, usize)> {
        if occupied.get(cell).copied().unwrap_or(false) {
            return None;
        }
        let x0 = (cx * grid.cell).max(border);
        let x1 = ((cx + 1) * grid.cell).min(w - border);
        (x0 < x1).then_some((x0, x1))
    };
    for cy in 0..grid.rows {
        let y0 = (cy * grid.cell).max(border);
        let y1 = ((cy + 1) * grid.cell).min(h - border);
        if y0 >= y1 {
            continue;
        }
        let mut cx = 0;
        while cx < grid.cols {
            let first = cy * grid.cols + cx;
            if span(cx, first).is_none() {
                cx += 1;
                continue;
            }
            let mut end = cx + 1;
            while end < grid.cols && end - cx < run_max && span(end, first + end - cx).is_some() {
                end += 1;
            }
            let run = Run {
                cx0: cx,
                cx1: end,
                first,
                y0,
                y1,
            };
            if !detect_run(level, &run, &span, threshold, &mut ring, &mut emit) {
                return;
            }
            cx = end;
        }
    }
}

/// Consecutive usable cells `cx0 .. cx1` of one cell row (rows `y0 .. y1`);
/// `first` is the index of cell `cx0`.
struct Run {
    cx0: usize,
    cx1: usize,
    first: usize,
    y0: usize,
    y1: usize,
}

/// [`detect_grid`] over one run of cells: score the rows `y0 - 1 ..= y1`
/// over the run's columns plus a one-pixel margin, and as each row lands
/// test the row above it for 3x3 maxima, keeping the best per cell. Returns
/// `false` when `emit` asked to stop.
fn detect_run(
    level: &Level,
    run: &Run,
    span: &impl Fn(usize, usize) -> Option<(usize, usize)>,
    threshold: u8,
    ring: &mut [[u16; RING_W]; 3],
    emit: &mut impl FnMut(Corner) -> bool,
) -> bool {
    let cells = run.cx1 - run.cx0;
    let (Some((xa, _)), Some((_, xb))) = (
        span(run.cx0, run.first),
        span(run.cx1 - 1, run.first + cells - 1),
    ) else {
        return true;
    };
    // columns xs .. xs + width, with the margin (`border >= 4` keeps the
    // circle inside the image)
    let xs = xa - 1;
    let width = xb - xa + 2;
    if width > RING_W || cells > RUN_CELLS {
        return true;
    }
    let none = Corner {
        x: 0,
        y: 0,
        score: 0,
    };
    let mut best = [none; RUN_CELLS];
    for j in 0..run.y1 - run.y0 + 2 {
        let y = run.y0 + j - 1;
        if let Some(dst) = ring.get_mut(j % 3).and_then(|r| r.get_mut(..width)) {
            match window(level, y) {
                Some(rows) => {
                    for (k, seg) in dst.chunks_mut(SEG).enumerate() {
                        score_segment(&rows, xs + k * SEG, threshold, seg);
                    }
                }
                None => dst.fill(0),
            }
        }
        if j < 2 {
            continue;
        }
        // rows y - 2 (above), y - 1 (tested), y (below)
        let [r0, r1, r2] = &*ring;
        let (above, mid, below) = match j % 3 {
            0 => (r1, r2, r0),
            1 => (r2, r0, r1),
            _ => (r0, r1, r2),
        };
        for (k, b) in best.iter_mut().enumerate().take(cells) {
            let Some((x0, x1)) = span(run.cx0 + k, run.first + k) else {
                continue;
            };
            // 3-wide windows centred on columns x0 .. x1
            let (i0, i1) = (x0 - xs - 1, x1 - xs + 1);
            let (Some(a), Some(m), Some(c)) =
                (above.get(i0..i1), mid.get(i0..i1), below.get(i0..i1))
            else {
                continue;
            };
            let wins = a.windows(3).zip(m.windows(3)).zip(c.windows(3));
            for (x, ((a, m), c)) in (x0..).zip(wins) {
                let s = m[1];
                // the first of equal scores in scan order wins: beat
                // strictly what came before, at least match what follows
                if s <= b.score
                    || a[0] >= s
                    || a[1] >= s
                    || a[2] >= s
                    || m[0] >= s
                    || m[2] > s
                    || c[0] > s
                    || c[1] > s
                    || c[2] > s
                {
                    continue;
                }
                *b = Corner {
                    x: x as u16,
                    y: (y - 1) as u16,
                    score: s,
                };
            }
        }
    }
    for b in best.iter().take(cells) {
        if b.score > 0 && !emit(*b) {
            return false;
        }
    }
    true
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

    use crate::rng::Rng;
    use std::vec::Vec;

    /// The detector spelled out: `fast_score` at every pixel, the 3x3 test
    /// with ties to the first in scan order, the best per free cell.
    fn reference(lv: &Level, grid: &Grid, occ: &[bool], border: usize, t: u8) -> Vec<Corner> {
        let border = border.max(4);
        let (w, h) = (lv.width(), lv.height());
        let mut out = Vec::new();
        if w <= 2 * border || h <= 2 * border {
            return out;
        }
        let s: Vec<u16> = (0..h)
            .flat_map(|y| (0..w).map(move |x| fast_score(lv, x, y, t)))
            .collect();
        let at = |x: usize, y: usize| s[y * w + x];
        for cy in 0..grid.rows {
            for cx in 0..grid.cols {
                if occ.get(cy * grid.cols + cx).copied().unwrap_or(false) {
                    continue;
                }
                let x0 = (cx * grid.cell).max(border);
                let y0 = (cy * grid.cell).max(border);
                let x1 = ((cx + 1) * grid.cell).min(w - border);
                let y1 = ((cy + 1) * grid.cell).min(h - border);
                let mut best: Option<Corner> = None;
                for y in y0..y1 {
                    for x in x0..x1 {
                        let v = at(x, y);
                        let is_max = (0..3).all(|dj| {
                            (0..3).all(|di| {
                                let n = at(x + di - 1, y + dj - 1);
                                match (dj, di).cmp(&(1, 1)) {
                                    core::cmp::Ordering::Less => n < v,
                                    core::cmp::Ordering::Equal => true,
                                    core::cmp::Ordering::Greater => n <= v,
                                }
                            })
                        });
                        if v > 0 && is_max && best.is_none_or(|b| v > b.score) {
                            let (x, y) = (x as u16, y as u16);
                            best = Some(Corner { x, y, score: v });
                        }
                    }
                }
                out.extend(best);
            }
        }
        out
    }

    /// Test images of `kind`: noise, ties, blobs, squares, dots, extremes.
    fn image(kind: usize, w: usize, h: usize, rng: &mut Rng) -> Vec<u8> {
        let mut img: Vec<u8> = (0..w * h).map(|_| rng.below(256) as u8).collect();
        match kind {
            // plateaus of equal values: many equal scores, the tie rule
            1 => img.iter_mut().for_each(|p| *p = (*p / 86) * 120),
            // smoothed noise: blob-like structure
            2 => {
                let src = img.clone();
                for y in 0..h {
                    for x in 0..w {
                        let (mut sum, mut n) = (0u32, 0u32);
                        for yy in y.saturating_sub(2)..(y + 3).min(h) {
                            for xx in x.saturating_sub(2)..(x + 3).min(w) {
                                sum += u32::from(src[yy * w + xx]);
                                n += 1;
                            }
                        }
                        img[y * w + x] = ((sum / n) as u8).wrapping_mul(3);
                    }
                }
            }
            // bright squares on a dark background, faint noise
            3 => {
                img.iter_mut().for_each(|p| *p = 30 + *p / 32);
                for _ in 0..(w * h / 400).max(2) {
                    let (sx, sy) = (rng.index(w), rng.index(h));
                    let side = 3 + rng.index(12);
                    let v = 120 + rng.below(136) as u8;
                    for y in sy..(sy + side).min(h) {
                        for x in sx..(sx + side).min(w) {
                            img[y * w + x] = v;
                        }
                    }
                }
            }
            // isolated dots on a flat image
            4 => img
                .iter_mut()
                .for_each(|p| *p = if *p < 8 { 255 - *p } else { 100 }),
            // values at both ends of the range (saturating thresholds)
            5 => img.iter_mut().for_each(|p| {
                *p = [0, 3, 252, 255][usize::from(*p % 4)];
            }),
            _ => {}
        }
        img
    }

    #[test]
    fn detect_grid_matches_reference() {
        let mut rng = Rng::new(7);
        let sizes = [(97, 83), (160, 120), (64, 40), (13, 13), (1400, 30)];
        let thresholds = [0u8, 1, 7, 15, 40, 100, 254, 255];
        let cells = [3usize, 5, 8, 16, 30, 64];
        let borders = [0usize, 4, 5, 9, 31];
        let mut compared = 0;
        for &(w, h) in &sizes {
            for kind in 0..6 {
                let img = image(kind, w, h, &mut rng);
                let lv = Level::new(&img, w, h).unwrap();
                for &t in &thresholds {
                    for _ in 0..3 {
                        let cell = cells[rng.index(cells.len())];
                        let Some(grid) = Grid::new(w, h, cell) else {
                            continue;
                        };
                        let border = borders[rng.index(borders.len())];
                        let p = [0, 30, 70, 100][rng.index(4)];
                        let n = (grid.cols * grid.rows).saturating_sub(rng.index(3));
                        let occ: Vec<bool> = (0..n).map(|_| rng.below(100) < p).collect();
                        let want = reference(&lv, &grid, &occ, border, t);
                        let mut got = Vec::new();
                        detect_grid(&lv, &grid, &occ, border, t, |c| {
                            got.push(c);
                            true
                        });
                        let case = (w, h, kind, t, cell, border, p);
                        assert_eq!(got, want, "{case:?}");
                        // stopping early yields a prefix
                        let stop = want.len() / 2;
                        let mut part = Vec::new();
                        detect_grid(&lv, &grid, &occ, border, t, |c| {
                            part.push(c);
                            part.len() < stop.max(1)
                        });
                        assert_eq!(part[..], want[..part.len()], "{case:?}");
                        compared += want.len();
                    }
                }
            }
        }
        assert!(compared > 1000, "{compared}");
    }

    #[test]
    fn segment_scores_match_fast_score() {
        let mut rng = Rng::new(11);
        let (w, h) = (150usize, 12usize);
        for kind in 0..6 {
            let img = image(kind, w, h, &mut rng);
            let lv = Level::new(&img, w, h).unwrap();
            for t in (0..=255u8).step_by(3) {
                for y in 3..h - 3 {
                    let rows = window(&lv, y).unwrap();
                    let mut xa = 3;
                    while xa < w - 3 {
                        let n = (1 + rng.index(SEG)).min(w - 3 - xa);
                        let (mut out, mut scalar) = ([0u16; SEG], [0u16; SEG]);
                        assert!(score_segment_into(&rows, xa, t, &mut out[..n]));
                        score_segment_scalar(&rows, xa, t, &mut scalar[..n]);
                        for (i, (&s, &c)) in out[..n].iter().zip(&scalar[..n]).enumerate() {
                            let want = fast_score(&lv, xa + i, y, t);
                            assert_eq!((s, c), (want, want), "{kind} {t} {y}");
                        }
                        xa += n;
                    }
                }
            }
        }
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
