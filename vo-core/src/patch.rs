//! Image patches and KLT feature alignment (translation plus mean offset).
//!
//! A patch is `PATCH x PATCH` bilinear samples at integer steps around a real
//! centre; inner sample `i` lies at `centre - HALF + i`. Bordered patches carry
//! one more sample on each side so the reference gradients can be taken by
//! central differences.

use crate::pyramid::{from_level, to_level, Level, LEVELS};

/// Patch side in samples.
pub const PATCH: usize = 8;
/// Offset of the first inner sample from the centre.
pub const HALF: usize = PATCH / 2;
/// Side of a bordered patch.
pub const BORDERED: usize = PATCH + 2;
/// A bordered reference patch (row-major).
pub type Bordered = [f32; BORDERED * BORDERED];
/// An inner patch (row-major).
pub type Inner = [f32; PATCH * PATCH];

/// Sample an `S x S` block whose top-left sample is at `(x0, y0)`; `false`
/// when any sample would leave the image.
fn sample_block<const S: usize, const N: usize>(
    level: &Level,
    x0: f32,
    y0: f32,
    out: &mut [f32; N],
) -> bool {
    if !(x0 >= 0.0 && y0 >= 0.0) || N != S * S {
        return false;
    }
    let ix = x0 as usize;
    let iy = y0 as usize;
    if ix + S >= level.width() || iy + S >= level.height() {
        return false;
    }
    let fx = x0 - ix as f32;
    let fy = y0 - iy as f32;
    let w00 = (1.0 - fx) * (1.0 - fy);
    let w10 = fx * (1.0 - fy);
    let w01 = (1.0 - fx) * fy;
    let w11 = fx * fy;
    for j in 0..S {
        let (Some(r0), Some(r1)) = (level.row(iy + j), level.row(iy + j + 1)) else {
            return false;
        };
        let (Some(r0), Some(r1)) = (r0.get(ix..ix + S + 1), r1.get(ix..ix + S + 1)) else {
            return false;
        };
        let o = &mut out[j * S..(j + 1) * S];
        for i in 0..S {
            o[i] = w00 * r0[i] as f32
                + w10 * r0[i + 1] as f32
                + w01 * r1[i] as f32
                + w11 * r1[i + 1] as f32;
        }
    }
    true
}

/// Bordered patch centred at `(x, y)` of `level`.
pub fn extract_bordered(level: &Level, x: f32, y: f32, out: &mut Bordered) -> bool {
    sample_block::<BORDERED, { BORDERED * BORDERED }>(
        level,
        x - (HALF + 1) as f32,
        y - (HALF + 1) as f32,
        out,
    )
}

/// Inner patch centred at `(x, y)` of `level`.
pub fn extract_inner(level: &Level, x: f32, y: f32, out: &mut Inner) -> bool {
    sample_block::<PATCH, { PATCH * PATCH }>(level, x - HALF as f32, y - HALF as f32, out)
}

/// Bordered patch quantised to bytes (for compact keyframe storage).
pub fn quantise(p: &Bordered, out: &mut [u8; BORDERED * BORDERED]) {
    for (o, v) in out.iter_mut().zip(p.iter()) {
        *o = libm::roundf(v.clamp(0.0, 255.0)) as u8;
    }
}

/// A quantised patch back to floats.
pub fn dequantise(p: &[u8; BORDERED * BORDERED], out: &mut Bordered) {
    for (o, v) in out.iter_mut().zip(p.iter()) {
        *o = *v as f32;
    }
}

/// Precomputed inverse-compositional data of a reference patch.
struct Reference {
    /// Mean-free reference intensities.
    r: Inner,
    gx: Inner,
    gy: Inner,
    /// Inverse of the 2x2 Gauss-Newton Hessian.
    hinv: [f32; 3],
}

impl Reference {
    fn new(b: &Bordered) -> Option<Self> {
        let mut r = [0.0f32; PATCH * PATCH];
        let mut gx = [0.0f32; PATCH * PATCH];
        let mut gy = [0.0f32; PATCH * PATCH];
        let (mut hxx, mut hxy, mut hyy, mut mean) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for j in 0..PATCH {
            for i in 0..PATCH {
                let c = (j + 1) * BORDERED + i + 1;
                let k = j * PATCH + i;
                r[k] = b[c];
                mean += b[c];
                gx[k] = 0.5 * (b[c + 1] - b[c - 1]);
                gy[k] = 0.5 * (b[c + BORDERED] - b[c - BORDERED]);
                hxx += gx[k] * gx[k];
                hxy += gx[k] * gy[k];
                hyy += gy[k] * gy[k];
            }
        }
        mean /= (PATCH * PATCH) as f32;
        for v in r.iter_mut() {
            *v -= mean;
        }
        let det = hxx * hyy - hxy * hxy;
        // a patch without two-dimensional texture cannot be aligned
        let tr = hxx + hyy;
        if !(det > 1e-4 * tr * tr && tr > 10.0) {
            return None;
        }
        Some(Self {
            r,
            gx,
            gy,
            hinv: [hyy / det, -hxy / det, hxx / det],
        })
    }
}

/// Settings of one KLT alignment.
#[derive(Clone, Copy, Debug)]
pub struct KltSettings {
    /// Gauss-Newton iterations per level.
    pub max_iterations: u32,
    /// Convergence: squared update below this (level pixels squared).
    pub min_update_sq: f32,
}

/// Align a reference patch into `level`, starting at `pos` (level pixels).
/// Returns the mean absolute residual after convergence, `None` when the patch
/// leaves the image, has no texture, or does not converge.
pub fn align(
    reference: &Bordered,
    level: &Level,
    pos: &mut (f32, f32),
    s: &KltSettings,
) -> Option<f32> {
    let rf = Reference::new(reference)?;
    align_prepared(&rf, level, pos, s)
}

fn align_prepared(
    rf: &Reference,
    level: &Level,
    pos: &mut (f32, f32),
    s: &KltSettings,
) -> Option<f32> {
    let mut cur = [0.0f32; PATCH * PATCH];
    let n = (PATCH * PATCH) as f32;
    for _ in 0..s.max_iterations {
        if !extract_inner(level, pos.0, pos.1, &mut cur) {
            return None;
        }
        let mean = cur.iter().sum::<f32>() / n;
        let (mut bx, mut by, mut abs) = (0.0f32, 0.0f32, 0.0f32);
        for k in 0..PATCH * PATCH {
            let e = cur[k] - mean - rf.r[k];
            bx += rf.gx[k] * e;
            by += rf.gy[k] * e;
            abs += e.abs();
        }
        let dx = rf.hinv[0] * bx + rf.hinv[1] * by;
        let dy = rf.hinv[1] * bx + rf.hinv[2] * by;
        if !(dx.is_finite() && dy.is_finite()) {
            return None;
        }
        pos.0 -= dx;
        pos.1 -= dy;
        if dx * dx + dy * dy < s.min_update_sq {
            return Some(abs / n);
        }
    }
    None
}

/// Pyramidal KLT of a feature from `prev` (position `from`, level 0) into
/// `cur`, starting at the prediction `pred`, from level `top` down to 0.
/// Coarse levels where the patch does not fit are skipped. Returns the level-0
/// position and its mean absolute residual.
pub fn track_pyramidal(
    prev: &[Level; LEVELS],
    cur: &[Level; LEVELS],
    from: (f32, f32),
    pred: (f32, f32),
    top: usize,
    s: &KltSettings,
) -> Option<((f32, f32), f32)> {
    let mut refs: [Option<Bordered>; LEVELS] = [None; LEVELS];
    for (l, slot) in refs.iter_mut().enumerate().take(top.min(LEVELS - 1) + 1) {
        let mut b = [0.0f32; BORDERED * BORDERED];
        if extract_bordered(&prev[l], to_level(from.0, l), to_level(from.1, l), &mut b) {
            *slot = Some(b);
        }
    }
    track_with_references(&refs, cur, pred, top, s)
}

/// Pyramidal KLT with reference patches given per level (`None`: skip level).
pub fn track_with_references(
    refs: &[Option<Bordered>; LEVELS],
    cur: &[Level; LEVELS],
    pred: (f32, f32),
    top: usize,
    s: &KltSettings,
) -> Option<((f32, f32), f32)> {
    let mut p0 = pred;
    let mut residual = None;
    for l in (0..=top.min(LEVELS - 1)).rev() {
        let Some(Some(b)) = refs.get(l) else {
            if l == 0 {
                return None;
            }
            continue;
        };
        let Some(rf) = Reference::new(b) else {
            if l == 0 {
                return None;
            }
            continue;
        };
        let mut p = (to_level(p0.0, l), to_level(p0.1, l));
        match align_prepared(&rf, &cur[l], &mut p, s) {
            Some(r) => {
                p0 = (from_level(p.0, l), from_level(p.1, l));
                residual = Some(r);
            }
            None if l == 0 => return None,
            None => {}
        }
    }
    residual.map(|r| (p0, r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::ImageView;
    use crate::pyramid::{build_pyramid, levels, pyramid_bytes};

    fn blobs(w: usize, h: usize, dx: f32, dy: f32) -> std::vec::Vec<u8> {
        let mut v = std::vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let (fx, fy) = (x as f32 - dx, y as f32 - dy);
                let s = libm::sinf(fx * 0.21) * libm::cosf(fy * 0.17)
                    + 0.5 * libm::sinf(fx * 0.05 + fy * 0.09);
                v[y * w + x] = (128.0 + 80.0 * s) as u8;
            }
        }
        v
    }

    #[test]
    fn klt_recovers_subpixel_shift_across_pyramid() {
        let (w, h) = (200usize, 160usize);
        let a = blobs(w, h, 0.0, 0.0);
        let b = blobs(w, h, 6.3, -4.7);
        let mut pa = std::vec![0u8; pyramid_bytes(w, h)];
        let mut pb = pa.clone();
        build_pyramid(&ImageView::new(&a, w, h).unwrap(), &mut pa).unwrap();
        build_pyramid(&ImageView::new(&b, w, h).unwrap(), &mut pb).unwrap();
        let (la, lb) = (levels(&pa, w, h).unwrap(), levels(&pb, w, h).unwrap());
        let s = KltSettings {
            max_iterations: 30,
            min_update_sq: 1e-4,
        };
        let (p, r) = track_pyramidal(&la, &lb, (100.0, 80.0), (100.0, 80.0), 2, &s).unwrap();
        assert!(
            (p.0 - 106.3).abs() < 0.15 && (p.1 - 75.3).abs() < 0.15,
            "{p:?}"
        );
        assert!(r < 3.0);
    }

    #[test]
    fn flat_patches_and_borders_fail() {
        let (w, h) = (128usize, 128usize);
        let flat = std::vec![77u8; w * h];
        let mut pf = std::vec![0u8; pyramid_bytes(w, h)];
        build_pyramid(&ImageView::new(&flat, w, h).unwrap(), &mut pf).unwrap();
        let lf = levels(&pf, w, h).unwrap();
        let s = KltSettings {
            max_iterations: 10,
            min_update_sq: 1e-4,
        };
        assert!(track_pyramidal(&lf, &lf, (64.0, 64.0), (64.0, 64.0), 3, &s).is_none());
        assert!(track_pyramidal(&lf, &lf, (1.0, 64.0), (1.0, 64.0), 3, &s).is_none());
        assert!(track_pyramidal(&lf, &lf, (f32::NAN, 64.0), (64.0, 64.0), 3, &s).is_none());
    }
}
