//! A borrowed 8-bit gray image view, so the detector can look at a frame or a window of it
//! without copying.

use crate::TagError;

/// Rows of `width` bytes, `stride` bytes apart, `data` holding at least the last row's bytes.
#[derive(Debug, Clone, Copy)]
pub struct GrayView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> GrayView<'a> {
    /// Views `data` as `height` rows of `width` bytes starting `stride` bytes apart;
    /// [`TagError::ImageBuffer`] when `data` is too short or `stride < width`.
    pub fn new(
        data: &'a [u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, TagError> {
        let needed = if height == 0 {
            Some(0)
        } else {
            (height - 1)
                .checked_mul(stride)
                .and_then(|n| n.checked_add(width))
        };
        match needed {
            Some(n) if stride >= width && data.len() >= n => Ok(Self {
                data,
                width,
                height,
                stride,
            }),
            _ => Err(TagError::ImageBuffer {
                width,
                height,
                stride,
                len: data.len(),
            }),
        }
    }

    /// A view of a one-channel [`skytrack_image::Image8`]; colour frames must be converted first.
    pub fn from_image8(image: &'a skytrack_image::Image8) -> Result<Self, TagError> {
        if image.channels() != 1 {
            return Err(TagError::NotGray {
                channels: image.channels(),
            });
        }
        Self::new(
            image.data(),
            image.width() as usize,
            image.height() as usize,
            image.stride(),
        )
    }

    /// Columns, px.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows, px.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Bytes from the start of one row to the next (at least `width`).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The viewed bytes, from the top-left pixel on; the padding after each row included.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }

    /// Pixel at column `x`, row `y`; `None` outside.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        if x < self.width && y < self.height {
            self.data.get(y * self.stride + x).copied()
        } else {
            None
        }
    }

    /// The window `[x0, x0 + w) x [y0, y0 + h)` clipped to the image, sharing the pixels; with
    /// its top-left corner, which is what its pixel coordinates are relative to.
    pub fn window(
        &self,
        x0: usize,
        y0: usize,
        w: usize,
        h: usize,
    ) -> (GrayView<'a>, (usize, usize)) {
        let x0 = x0.min(self.width);
        let y0 = y0.min(self.height);
        let w = w.min(self.width - x0);
        let h = h.min(self.height - y0);
        let start = y0 * self.stride + x0;
        let data = if h == 0 || w == 0 {
            &self.data[0..0]
        } else {
            &self.data[start..]
        };
        (
            GrayView {
                data,
                width: w,
                height: h,
                stride: self.stride,
            },
            (x0, y0),
        )
    }

    /// The pixels packed row after row (stride = width).
    pub fn to_packed(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.width * self.height);
        for y in 0..self.height {
            out.extend_from_slice(&self.data[y * self.stride..y * self.stride + self.width]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_short_buffers_and_small_strides() {
        assert!(GrayView::new(&[0; 11], 4, 3, 4).is_err());
        assert!(GrayView::new(&[0; 12], 4, 3, 3).is_err());
        // The last row needs only `width` bytes, not a full stride.
        assert!(GrayView::new(&[0; 14], 4, 3, 5).is_ok());
        assert!(GrayView::new(&[], 0, 0, 0).is_ok());
    }

    #[test]
    fn window_shares_pixels_and_clips() {
        let data: Vec<u8> = (0..100).collect();
        let img = GrayView::new(&data, 10, 10, 10).unwrap();
        let (win, origin) = img.window(7, 8, 5, 5);
        assert_eq!(origin, (7, 8));
        assert_eq!((win.width(), win.height()), (3, 2));
        assert_eq!(win.get(0, 0), Some(87));
        assert_eq!(win.get(2, 1), Some(99));
        assert_eq!(win.get(3, 0), None);
        assert_eq!(win.to_packed(), vec![87, 88, 89, 97, 98, 99]);
        let (empty, _) = img.window(20, 20, 5, 5);
        assert_eq!((empty.width(), empty.height()), (0, 0));
    }
}
