use std::sync::{Arc, Mutex};

use crate::ImageError;

/// Buffers at least this large go back to the pool when their last frame is dropped. A fresh
/// 9 MiB allocation costs ~2300 page faults (1-3 ms, more than the demosaic itself), so at camera
/// rate the decoders reuse the buffers of frames the pipeline is done with.
const POOL_MIN_BYTES: usize = 1 << 20;
/// Upper bound on the bytes the pool keeps idle.
const POOL_MAX_BYTES: usize = 96 << 20;

static POOL: Mutex<Vec<Vec<u8>>> = Mutex::new(Vec::new());

/// A zeroed buffer of `len` bytes, recycled from the pool when one fits.
pub(crate) fn alloc(len: usize) -> Vec<u8> {
    if len >= POOL_MIN_BYTES {
        let recycled = POOL.lock().ok().and_then(|mut pool| {
            let i = pool
                .iter()
                .position(|b| b.capacity() >= len && b.capacity() <= len.saturating_mul(2))?;
            Some(pool.swap_remove(i))
        });
        if let Some(mut buf) = recycled {
            buf.clear();
            buf.resize(len, 0);
            return buf;
        }
    }
    vec![0; len]
}

/// Pixel storage that hands its buffer back to the pool on drop.
struct Pixels(Vec<u8>);

impl Drop for Pixels {
    fn drop(&mut self) {
        if self.0.capacity() < POOL_MIN_BYTES {
            return;
        }
        if let Ok(mut pool) = POOL.lock() {
            let held: usize = pool.iter().map(Vec::capacity).sum();
            if held + self.0.capacity() <= POOL_MAX_BYTES {
                pool.push(std::mem::take(&mut self.0));
            }
        }
    }
}

/// An 8-bit image with shared pixels: clones are cheap (`Arc`), so stages pass frames without
/// copying. One channel is gray, three are BGR (OpenCV's order, which the detectors expect).
/// Rows may be padded: row `y` starts at `y * stride`.
#[derive(Clone)]
pub struct Image8 {
    width: u32,
    height: u32,
    channels: u8,
    stride: usize,
    data: Arc<Pixels>,
}

impl PartialEq for Image8 {
    /// Same size and channels and the same pixels; padding is not compared.
    fn eq(&self, other: &Self) -> bool {
        (self.width, self.height, self.channels) == (other.width, other.height, other.channels)
            && self.rows().eq(other.rows())
    }
}

impl Eq for Image8 {}

impl std::fmt::Debug for Image8 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Image8")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("channels", &self.channels)
            .field("stride", &self.stride)
            .field("bytes", &self.data.0.len())
            .finish()
    }
}

/// Bytes a buffer needs for `height` rows of `row_bytes` at `stride` (the last row unpadded).
pub(crate) fn needed_len(height: u32, stride: usize, row_bytes: usize) -> Option<usize> {
    if height == 0 {
        return Some(0);
    }
    stride
        .checked_mul(height as usize - 1)?
        .checked_add(row_bytes)
}

impl Image8 {
    /// A tightly packed image (`stride = width * channels`).
    pub fn from_vec(
        width: u32,
        height: u32,
        channels: u8,
        data: Vec<u8>,
    ) -> Result<Self, ImageError> {
        let stride = (width as usize).saturating_mul(channels as usize);
        Self::from_vec_with_stride(width, height, channels, stride, data)
    }

    /// An image whose rows start every `stride` bytes; the last row may lack its padding.
    pub fn from_vec_with_stride(
        width: u32,
        height: u32,
        channels: u8,
        stride: usize,
        data: Vec<u8>,
    ) -> Result<Self, ImageError> {
        if channels != 1 && channels != 3 {
            return Err(ImageError::Channels { channels });
        }
        let row_bytes = width as u64 * channels as u64;
        if (stride as u64) < row_bytes {
            return Err(ImageError::StrideTooSmall {
                width,
                height,
                stride,
                row_bytes,
            });
        }
        let expected = needed_len(height, stride, row_bytes as usize);
        if expected.is_none_or(|e| data.len() < e) {
            let expected = if height == 0 {
                0
            } else {
                (stride as u64)
                    .saturating_mul(height as u64 - 1)
                    .saturating_add(row_bytes)
            };
            return Err(ImageError::BufferSize {
                width,
                height,
                channels,
                stride,
                expected,
                actual: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            channels,
            stride,
            data: Arc::new(Pixels(data)),
        })
    }

    /// A packed image filled with `value`.
    pub fn filled(width: u32, height: u32, channels: u8, value: u8) -> Result<Self, ImageError> {
        let len = (width as usize)
            .checked_mul(height as usize)
            .and_then(|n| n.checked_mul(channels as usize))
            .ok_or(ImageError::TooLarge {
                width,
                height,
                what: "pixel count",
            })?;
        Self::from_vec(width, height, channels, vec![value; len])
    }

    /// Built by the decoders, whose buffers are packed by construction.
    pub(crate) fn from_packed(width: u32, height: u32, channels: u8, data: Vec<u8>) -> Self {
        debug_assert_eq!(
            data.len(),
            width as usize * height as usize * channels as usize
        );
        Self {
            width,
            height,
            channels,
            stride: width as usize * channels as usize,
            data: Arc::new(Pixels(data)),
        }
    }

    /// Pixels per row.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// 1 (gray) or 3 (BGR).
    pub fn channels(&self) -> u8 {
        self.channels
    }

    /// Bytes from the start of one row to the start of the next.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Bytes of one row's pixels, without padding.
    pub fn row_bytes(&self) -> usize {
        self.width as usize * self.channels as usize
    }

    /// The whole buffer, padding included.
    pub fn data(&self) -> &[u8] {
        &self.data.0
    }

    /// Whether rows follow each other without padding, so `data()` is exactly the pixels.
    pub fn is_packed(&self) -> bool {
        self.stride == self.row_bytes()
    }

    /// Row `y` without padding. Panics if `y >= height`, like slice indexing.
    pub fn row(&self, y: u32) -> &[u8] {
        self.get_row(y).unwrap_or_else(|| {
            panic!(
                "row {y} out of range for an image of height {}",
                self.height
            )
        })
    }

    /// Row `y`, or `None` outside the image.
    pub fn get_row(&self, y: u32) -> Option<&[u8]> {
        if y >= self.height {
            return None;
        }
        let start = y as usize * self.stride;
        self.data.0.get(start..start + self.row_bytes())
    }

    /// Rows top to bottom, without padding.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = &[u8]> + '_ {
        (0..self.height).map(move |y| {
            let start = y as usize * self.stride;
            &self.data.0[start..start + self.row_bytes()]
        })
    }

    /// The `channels()` bytes of pixel (x, y). Panics outside the image, like slice indexing.
    pub fn pixel(&self, x: u32, y: u32) -> &[u8] {
        assert!(
            x < self.width,
            "column {x} out of range for an image of width {}",
            self.width
        );
        let c = self.channels as usize;
        &self.row(y)[x as usize * c..x as usize * c + c]
    }

    /// The pixels packed row after row, without copying when they already are and no other
    /// clone shares them.
    pub fn into_packed_vec(self) -> Vec<u8> {
        if self.is_packed() && self.data.0.len() == self.row_bytes() * self.height as usize {
            return match Arc::try_unwrap(self.data) {
                Ok(mut pixels) => std::mem::take(&mut pixels.0),
                Err(shared) => shared.0.clone(),
            };
        }
        let mut out = Vec::with_capacity(self.row_bytes() * self.height as usize);
        for row in self.rows() {
            out.extend_from_slice(row);
        }
        out
    }

    /// The same pixels packed (a cheap clone when they already are).
    pub fn to_packed(&self) -> Image8 {
        if self.is_packed() {
            return self.clone();
        }
        let (w, h, c) = (self.width, self.height, self.channels);
        Image8::from_packed(w, h, c, self.clone().into_packed_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_and_pixels_honour_stride() {
        let data: Vec<u8> = (0..2 * 8).map(|v| v as u8).collect();
        let img = Image8::from_vec_with_stride(2, 2, 3, 8, data).unwrap();
        assert_eq!(img.row(0), &[0, 1, 2, 3, 4, 5]);
        assert_eq!(img.row(1), &[8, 9, 10, 11, 12, 13]);
        assert_eq!(img.pixel(1, 1), &[11, 12, 13]);
        assert!(img.get_row(2).is_none());
        assert_eq!(
            img.to_packed().data(),
            &[0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 12, 13]
        );
    }

    #[test]
    fn last_row_may_lack_padding() {
        assert!(Image8::from_vec_with_stride(2, 2, 1, 4, vec![0; 6]).is_ok());
        assert!(matches!(
            Image8::from_vec_with_stride(2, 2, 1, 4, vec![0; 5]),
            Err(ImageError::BufferSize {
                expected: 6,
                actual: 5,
                ..
            })
        ));
    }

    #[test]
    fn rejects_bad_shapes() {
        assert!(matches!(
            Image8::from_vec(2, 2, 2, vec![0; 8]),
            Err(ImageError::Channels { channels: 2 })
        ));
        assert!(matches!(
            Image8::from_vec(2, 2, 3, vec![0; 11]),
            Err(ImageError::BufferSize { .. })
        ));
        assert!(matches!(
            Image8::from_vec_with_stride(4, 1, 3, 11, vec![0; 12]),
            Err(ImageError::StrideTooSmall { .. })
        ));
        assert!(Image8::from_vec_with_stride(u32::MAX, u32::MAX, 3, usize::MAX, vec![]).is_err());
    }

    #[test]
    fn clones_share_pixels() {
        let a = Image8::filled(4, 4, 3, 7).unwrap();
        let b = a.clone();
        assert!(std::ptr::eq(a.data().as_ptr(), b.data().as_ptr()));
    }
}
