//! Borrowed greyscale images.

use crate::error::Error;

/// A borrowed 8-bit greyscale image, row-major with a row stride.
#[derive(Clone, Copy, Debug)]
pub struct ImageView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> ImageView<'a> {
    /// A tightly packed image (`stride == width`).
    pub fn new(data: &'a [u8], width: usize, height: usize) -> Result<Self, Error> {
        Self::with_stride(data, width, height, width)
    }

    /// An image with rows `stride` bytes apart.
    pub fn with_stride(
        data: &'a [u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, Error> {
        if width == 0 || height == 0 || stride < width {
            return Err(Error::InvalidImage);
        }
        let needed = stride
            .checked_mul(height - 1)
            .and_then(|v| v.checked_add(width))
            .ok_or(Error::InvalidImage)?;
        if data.len() < needed {
            return Err(Error::InvalidImage);
        }
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row stride in bytes.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The pixel at `(x, y)`, or `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.data.get(y * self.stride + x).copied()
    }

    /// Row `y` (exactly `width` bytes), or `None` outside the image.
    pub fn row(&self, y: usize) -> Option<&'a [u8]> {
        if y >= self.height {
            return None;
        }
        let start = y * self.stride;
        self.data.get(start..start + self.width)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validates_size() {
        let buf = [0u8; 12];
        assert!(ImageView::new(&buf, 4, 3).is_ok());
        assert_eq!(ImageView::new(&buf, 4, 4).unwrap_err(), Error::InvalidImage);
        assert_eq!(ImageView::new(&buf, 0, 3).unwrap_err(), Error::InvalidImage);
        assert!(ImageView::with_stride(&buf, 3, 3, 4).is_ok());
        assert!(ImageView::with_stride(&buf, 5, 2, 4).is_err());
    }

    #[test]
    fn access() {
        let buf: [u8; 6] = [1, 2, 3, 4, 5, 6];
        let im = ImageView::new(&buf, 3, 2).unwrap();
        assert_eq!(im.get(2, 1), Some(6));
        assert_eq!(im.get(3, 0), None);
        assert_eq!(im.row(1), Some(&buf[3..6]));
        assert_eq!(im.row(2), None);
    }
}
