//! Image pyramids in caller-owned byte buffers.
//!
//! Level `l` has size `(w >> l, h >> l)`; each pixel is the rounded mean of a
//! 2x2 block of the level below, so pixel centres map as
//! `x_l = (x_0 + 0.5) / 2^l - 0.5` (the convention of [`crate::Camera::scaled`]).

use crate::error::Error;
use crate::image::ImageView;

/// Number of pyramid levels (level 0 = full resolution).
pub const LEVELS: usize = 4;
/// Largest supported image width.
pub const MAX_WIDTH: usize = 1280;
/// Largest supported image height.
pub const MAX_HEIGHT: usize = 512;
/// Smallest supported image side (the coarsest level must hold a patch).
pub const MIN_SIDE: usize = 96;

/// Bytes one pyramid of a `width x height` image occupies.
pub const fn pyramid_bytes(width: usize, height: usize) -> usize {
    let mut total = 0;
    let mut l = 0;
    while l < LEVELS {
        total += (width >> l) * (height >> l);
        l += 1;
    }
    total
}

/// Byte offset of level `l` inside a pyramid buffer.
const fn level_offset(width: usize, height: usize, l: usize) -> usize {
    let mut total = 0;
    let mut k = 0;
    while k < l {
        total += (width >> k) * (height >> k);
        k += 1;
    }
    total
}

/// Level-0 coordinate -> level-`l` coordinate (pixel-centre convention).
#[inline]
pub fn to_level(x: f32, l: usize) -> f32 {
    let s = (1u32 << l) as f32;
    (x + 0.5) / s - 0.5
}

/// Level-`l` coordinate -> level-0 coordinate.
#[inline]
pub fn from_level(x: f32, l: usize) -> f32 {
    let s = (1u32 << l) as f32;
    (x + 0.5) * s - 0.5
}

/// One borrowed pyramid level (tightly packed rows).
#[derive(Clone, Copy, Debug)]
pub struct Level<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
}

impl<'a> Level<'a> {
    /// A level view; `None` when `data` is too short.
    pub fn new(data: &'a [u8], width: usize, height: usize) -> Option<Self> {
        (data.len() >= width * height).then_some(Self {
            data,
            width,
            height,
        })
    }

    /// Width in pixels.
    #[inline]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    #[inline]
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row `y`, or `None` outside.
    #[inline]
    pub fn row(&self, y: usize) -> Option<&'a [u8]> {
        if y >= self.height {
            return None;
        }
        self.data.get(y * self.width..(y + 1) * self.width)
    }

    /// Pixel `(x, y)`, or `None` outside.
    #[inline]
    pub fn pixel(&self, x: usize, y: usize) -> Option<u8> {
        if x >= self.width {
            return None;
        }
        self.row(y).and_then(|r| r.get(x).copied())
    }

    /// Bilinear intensity at a real position, `None` unless the 2x2
    /// neighbourhood is inside the image.
    pub fn sample(&self, x: f32, y: f32) -> Option<f32> {
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let ix = x as usize;
        let iy = y as usize;
        let fx = x - ix as f32;
        let fy = y - iy as f32;
        let r0 = self.row(iy)?.get(ix..ix + 2)?;
        let r1 = self.row(iy + 1)?.get(ix..ix + 2)?;
        let top = r0[0] as f32 * (1.0 - fx) + r0[1] as f32 * fx;
        let bottom = r1[0] as f32 * (1.0 - fx) + r1[1] as f32 * fx;
        Some(top * (1.0 - fy) + bottom * fy)
    }

    /// Bilinear intensity and its gradient `(I, dI/dx, dI/dy)` by central
    /// differences of the interpolated image.
    pub fn sample_with_gradient(&self, x: f32, y: f32) -> Option<(f32, f32, f32)> {
        let c = self.sample(x, y)?;
        let gx = 0.5 * (self.sample(x + 1.0, y)? - self.sample(x - 1.0, y)?);
        let gy = 0.5 * (self.sample(x, y + 1.0)? - self.sample(x, y - 1.0)?);
        Some((c, gx, gy))
    }

    /// Mean and standard deviation of the intensities.
    pub fn mean_std(&self) -> (f32, f32) {
        let n = self.width * self.height;
        let mut sum = 0u64;
        let mut sq = 0u64;
        for v in self.data.iter().take(n) {
            let v = *v as u64;
            sum += v;
            sq += v * v;
        }
        if n == 0 {
            return (0.0, 0.0);
        }
        let mean = sum as f64 / n as f64;
        let var = (sq as f64 / n as f64 - mean * mean).max(0.0);
        (mean as f32, libm::sqrt(var) as f32)
    }
}

/// The levels of one pyramid stored in `buf` (see [`build_pyramid`]).
pub fn levels(buf: &[u8], width: usize, height: usize) -> Option<[Level<'_>; LEVELS]> {
    let mut out = [Level {
        data: &[],
        width: 0,
        height: 0,
    }; LEVELS];
    for (l, slot) in out.iter_mut().enumerate() {
        let off = level_offset(width, height, l);
        let (w, h) = (width >> l, height >> l);
        *slot = Level::new(buf.get(off..off + w * h)?, w, h)?;
    }
    Some(out)
}

/// Build the pyramid of `img` into `out` (at least [`pyramid_bytes`] long).
pub fn build_pyramid(img: &ImageView, out: &mut [u8]) -> Result<(), Error> {
    let (w, h) = (img.width(), img.height());
    if w > MAX_WIDTH || h > MAX_HEIGHT || w < MIN_SIDE || h < MIN_SIDE {
        return Err(Error::ImageSizeMismatch);
    }
    if out.len() < pyramid_bytes(w, h) {
        return Err(Error::InvalidImage);
    }
    for y in 0..h {
        let src = img.row(y).ok_or(Error::InvalidImage)?;
        let dst = out.get_mut(y * w..(y + 1) * w).ok_or(Error::InvalidImage)?;
        dst.copy_from_slice(src);
    }
    build_upper_levels(out, w, h)
}

/// Build levels 1.. of a pyramid whose level 0 (`w x h`, row-major at the
/// start of `out`) is already in place: [`build_pyramid`] without the copy
/// of the image, for a frame written straight into the storage.
pub fn build_upper_levels(out: &mut [u8], w: usize, h: usize) -> Result<(), Error> {
    if w > MAX_WIDTH || h > MAX_HEIGHT || w < MIN_SIDE || h < MIN_SIDE {
        return Err(Error::ImageSizeMismatch);
    }
    if out.len() < pyramid_bytes(w, h) {
        return Err(Error::InvalidImage);
    }
    for l in 1..LEVELS {
        let (pw, ph) = (w >> (l - 1), h >> (l - 1));
        let (cw, ch) = (w >> l, h >> l);
        let poff = level_offset(w, h, l - 1);
        let coff = level_offset(w, h, l);
        let (lower, upper) = out.split_at_mut(coff);
        let src = lower.get(poff..poff + pw * ph).ok_or(Error::InvalidImage)?;
        let dst = upper.get_mut(..cw * ch).ok_or(Error::InvalidImage)?;
        for y in 0..ch {
            let r0 = src
                .get(2 * y * pw..2 * y * pw + pw)
                .ok_or(Error::InvalidImage)?;
            let r1 = src
                .get((2 * y + 1) * pw..(2 * y + 1) * pw + pw)
                .ok_or(Error::InvalidImage)?;
            let d = dst
                .get_mut(y * cw..(y + 1) * cw)
                .ok_or(Error::InvalidImage)?;
            for (x, o) in d.iter_mut().enumerate() {
                let a = r0.get(2 * x..2 * x + 2).ok_or(Error::InvalidImage)?;
                let b = r1.get(2 * x..2 * x + 2).ok_or(Error::InvalidImage)?;
                let s = a[0] as u16 + a[1] as u16 + b[0] as u16 + b[1] as u16;
                *o = ((s + 2) / 4) as u8;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builds_levels_and_samples() {
        let (w, h) = (128usize, 100usize);
        let img: std::vec::Vec<u8> = (0..w * h).map(|i| ((i % w) * 2) as u8).collect();
        let view = ImageView::new(&img, w, h).unwrap();
        let mut buf = std::vec![0u8; pyramid_bytes(w, h)];
        build_pyramid(&view, &mut buf).unwrap();
        let lv = levels(&buf, w, h).unwrap();
        assert_eq!((lv[3].width(), lv[3].height()), (16, 12));
        // a horizontal ramp stays a ramp at the level's pixel centres
        let v = lv[1].sample(10.25, 5.0).unwrap();
        let x0 = from_level(10.25, 1);
        assert!((v - 2.0 * x0).abs() < 1e-3, "{v} vs {}", 2.0 * x0);
        let (_, gx, gy) = lv[0].sample_with_gradient(50.5, 20.0).unwrap();
        assert!((gx - 2.0).abs() < 1e-4 && gy.abs() < 1e-4);
        assert!(lv[0].sample(127.5, 3.0).is_none());
        assert!(lv[0].sample(-0.1, 3.0).is_none());
        assert!(lv[0].sample(f32::NAN, 3.0).is_none());
        assert!((to_level(from_level(3.3, 2), 2) - 3.3).abs() < 1e-6);
    }

    #[test]
    fn rejects_bad_sizes() {
        let img = [0u8; 50 * 50];
        let view = ImageView::new(&img, 50, 50).unwrap();
        let mut buf = [0u8; 10000];
        assert_eq!(
            build_pyramid(&view, &mut buf),
            Err(Error::ImageSizeMismatch)
        );
    }
}
