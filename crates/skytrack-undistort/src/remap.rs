//! Fixed-point bilinear remapping on plain byte slices.
//!
//! The table is OpenCV's `CV_16SC2` + `CV_16UC1` layout in spirit: per output pixel the
//! integer source position and a 5-bit fraction in x and y (`INTER_BITS = 5`), rounded from
//! the float map the way `cv::convertMaps` rounds (to nearest, ties to even), and the same
//! 10-bit weights, so the output equals `cv2.remap(..., INTER_LINEAR, BORDER_CONSTANT, 0)` on
//! `convertMaps` maps bit for bit (`tests/opencv_remap.rs`). Taps outside the source read 0,
//! as OpenCV's constant border.
//!
//! Two kernels produce the same bytes (unit tests below): the portable scalar one here, and on
//! x86-64 with AVX2 (detected at run time) the vector one in `x86`, which is 2-3x faster than
//! OpenCV's on full frames mostly because it prefetches the source rows that a distorted
//! output row crosses.

use std::ops::Range;

use skytrack_camera::RectifyMap;

use crate::UndistortError;

#[cfg(target_arch = "x86_64")]
mod x86;

/// Which remap kernel runs; chosen once per call from what the CPU offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kernel {
    /// Portable code, and the reference the vector kernels are tested against.
    Scalar,
    /// `x86::row_c1` / `x86::row_c3`; only ever made when the CPU has AVX2.
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Kernel {
    /// The fastest kernel this CPU runs (the detection is cached by std).
    fn best() -> Self {
        #[cfg(target_arch = "x86_64")]
        if x86::available() {
            return Kernel::Avx2;
        }
        Kernel::Scalar
    }

    fn name(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => "avx2",
        }
    }
}

/// The name of the remap kernel this CPU runs (`avx2` or `scalar`), for logs and benchmarks.
pub fn kernel_name() -> &'static str {
    Kernel::best().name()
}

const INTER_BITS: u32 = 5;
const INTER_TAB_SIZE: i32 = 1 << INTER_BITS;
/// The output pixel reads only zeros (its taps are all outside the source, or the map is NaN).
const OUTSIDE: u16 = 1 << 15;
/// Some taps are outside the source: `xy` holds `(x0 + 1, y0 + 1)` and taps are checked.
const PARTIAL: u16 = 1 << 14;
const FRACTION_MASK: u16 = (1 << (2 * INTER_BITS)) - 1;
/// 512 (half of the 1024 weight sum) in each 21-bit lane of the three-channel kernel.
const LANE_ROUNDING: u64 = 512 | 512 << 21 | 512 << 42;

/// Bilinear weights for each 10-bit `(fy << 5) | fx`, summing to 1024.
const WEIGHTS: [[u16; 4]; 1024] = {
    let mut table = [[0u16; 4]; 1024];
    let mut i = 0;
    while i < 1024 {
        let fx = (i & 31) as u16;
        let fy = (i >> 5) as u16;
        table[i] = [
            (32 - fx) * (32 - fy),
            fx * (32 - fy),
            (32 - fx) * fy,
            fx * fy,
        ];
        i += 1;
    }
    table
};

/// A precomputed remap: for every output pixel, where to sample the source.
#[derive(Debug, Clone, PartialEq)]
pub struct RemapTable {
    width: u32,
    height: u32,
    src_width: u32,
    src_height: u32,
    /// Top-left tap `(x0, y0)` (interior pixels) or `(x0 + 1, y0 + 1)` ([`PARTIAL`] pixels).
    xy: Vec<[u16; 2]>,
    /// `(fy << 5) | fx`, or'ed with [`OUTSIDE`] / [`PARTIAL`].
    code: Vec<u16>,
}

impl RemapTable {
    /// Converts a float map (raw pixel per output pixel, NaN where there is none) for a source
    /// image of `src_width` x `src_height`.
    pub fn from_map(
        map: &RectifyMap,
        src_width: u32,
        src_height: u32,
    ) -> Result<Self, UndistortError> {
        let n = map.width as usize * map.height as usize;
        if map.map_x.len() != n || map.map_y.len() != n {
            return Err(UndistortError::MapSize {
                width: map.width,
                height: map.height,
                x: map.map_x.len(),
                y: map.map_y.len(),
            });
        }
        // positions are stored as u16 (plus one for partial pixels)
        for (what, value) in [
            ("source width", src_width),
            ("source height", src_height),
            ("width", map.width),
            ("height", map.height),
        ] {
            if value == 0 || value >= u32::from(u16::MAX) {
                return Err(UndistortError::Size { what, value });
            }
        }
        let (sw, sh) = (src_width as i32, src_height as i32);
        let mut xy = Vec::with_capacity(n);
        let mut code = Vec::with_capacity(n);
        for (&mx, &my) in map.map_x.iter().zip(&map.map_y) {
            // cv::convertMaps: saturate_cast<int>(m * INTER_TAB_SIZE), i.e. round half to even
            let (ix, iy) = (fixed(mx), fixed(my));
            let (Some(ix), Some(iy)) = (ix, iy) else {
                xy.push([0, 0]);
                code.push(OUTSIDE);
                continue;
            };
            let (x0, y0) = (ix >> INTER_BITS, iy >> INTER_BITS);
            let fraction =
                (((iy & (INTER_TAB_SIZE - 1)) << INTER_BITS) | (ix & (INTER_TAB_SIZE - 1))) as u16;
            if x0 >= 0 && y0 >= 0 && x0 < sw - 1 && y0 < sh - 1 {
                xy.push([x0 as u16, y0 as u16]);
                code.push(fraction);
            } else if x0 >= sw || x0 + 1 < 0 || y0 >= sh || y0 + 1 < 0 {
                xy.push([0, 0]);
                code.push(OUTSIDE);
            } else {
                xy.push([(x0 + 1) as u16, (y0 + 1) as u16]);
                code.push(fraction | PARTIAL);
            }
        }
        Ok(Self {
            width: map.width,
            height: map.height,
            src_width,
            src_height,
            xy,
            code,
        })
    }

    /// Output width.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Output height.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The source size the table was built for.
    pub fn source_size(&self) -> (u32, u32) {
        (self.src_width, self.src_height)
    }

    /// Whether the table maps every pixel onto itself (an undistorted camera), so remapping
    /// would only copy.
    pub fn is_identity(&self) -> bool {
        self.width == self.src_width
            && self.height == self.src_height
            && self.code.iter().enumerate().all(|(i, &c)| {
                let (x, y) = (i % self.width as usize, i / self.width as usize);
                let [sx, sy] = self.xy[i];
                if c == 0 {
                    usize::from(sx) == x && usize::from(sy) == y
                } else {
                    // the last row and column are partial with a zero fraction
                    c == PARTIAL && usize::from(sx) == x + 1 && usize::from(sy) == y + 1
                }
            })
    }

    fn check(
        &self,
        src: &[u8],
        src_stride: usize,
        channels: usize,
        dst: &[u8],
        dst_stride: usize,
    ) -> Result<(), UndistortError> {
        if channels != 1 && channels != 3 {
            return Err(UndistortError::Channels { channels });
        }
        let (sw, sh) = (self.src_width as usize, self.src_height as usize);
        let (w, h) = (self.width as usize, self.height as usize);
        let src_needed = (sh - 1) * src_stride + sw * channels;
        if src_stride < sw * channels || src.len() < src_needed {
            return Err(UndistortError::Buffer {
                what: "source",
                stride: src_stride,
                len: src.len(),
                needed: src_needed.max(sw * channels),
            });
        }
        let dst_needed = (h - 1) * dst_stride + w * channels;
        if dst_stride < w * channels || dst.len() < dst_needed {
            return Err(UndistortError::Buffer {
                what: "destination",
                stride: dst_stride,
                len: dst.len(),
                needed: dst_needed.max(w * channels),
            });
        }
        Ok(())
    }

    /// Remaps `src` (`channels` 1 or 3, rows every `src_stride` bytes) into `dst`.
    pub fn remap(
        &self,
        src: &[u8],
        src_stride: usize,
        channels: usize,
        dst: &mut [u8],
        dst_stride: usize,
    ) -> Result<(), UndistortError> {
        self.remap_with(Kernel::best(), src, src_stride, channels, dst, dst_stride)
    }

    /// [`RemapTable::remap`] over row bands on the rayon thread pool.
    pub fn remap_parallel(
        &self,
        src: &[u8],
        src_stride: usize,
        channels: usize,
        dst: &mut [u8],
        dst_stride: usize,
    ) -> Result<(), UndistortError> {
        self.remap_parallel_with(Kernel::best(), src, src_stride, channels, dst, dst_stride)
    }

    fn remap_with(
        &self,
        kernel: Kernel,
        src: &[u8],
        src_stride: usize,
        channels: usize,
        dst: &mut [u8],
        dst_stride: usize,
    ) -> Result<(), UndistortError> {
        self.check(src, src_stride, channels, dst, dst_stride)?;
        let rows = 0..self.height as usize;
        match channels {
            1 => self.remap_rows::<1>(kernel, src, src_stride, dst, dst_stride, rows),
            _ => self.remap_rows::<3>(kernel, src, src_stride, dst, dst_stride, rows),
        }
        Ok(())
    }

    fn remap_parallel_with(
        &self,
        kernel: Kernel,
        src: &[u8],
        src_stride: usize,
        channels: usize,
        dst: &mut [u8],
        dst_stride: usize,
    ) -> Result<(), UndistortError> {
        use rayon::prelude::*;
        self.check(src, src_stride, channels, dst, dst_stride)?;
        const BAND: usize = 32;
        let band_bytes = BAND * dst_stride;
        let h = self.height as usize;
        dst.par_chunks_mut(band_bytes)
            .enumerate()
            .for_each(|(band, chunk)| {
                let start = band * BAND;
                let rows = start..(start + BAND).min(h);
                match channels {
                    1 => self.remap_rows::<1>(kernel, src, src_stride, chunk, dst_stride, rows),
                    _ => self.remap_rows::<3>(kernel, src, src_stride, chunk, dst_stride, rows),
                }
            });
        Ok(())
    }

    /// Output rows `rows` into `dst`, whose first row is `rows.start`, with `kernel`. Callers
    /// have checked the buffer sizes.
    fn remap_rows<const C: usize>(
        &self,
        kernel: Kernel,
        src: &[u8],
        src_stride: usize,
        dst: &mut [u8],
        dst_stride: usize,
        rows: Range<usize>,
    ) {
        let w = self.width as usize;
        for (i, y) in rows.enumerate() {
            let (Some(out), Some(xy), Some(code)) = (
                dst.get_mut(i * dst_stride..i * dst_stride + w * C),
                self.xy.get(y * w..(y + 1) * w),
                self.code.get(y * w..(y + 1) * w),
            ) else {
                return;
            };
            match kernel {
                Kernel::Scalar => self.row_scalar::<C>(src, src_stride, xy, code, out),
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `Kernel::Avx2` is only made after `x86::available()` said yes.
                Kernel::Avx2 => unsafe {
                    if C == 3 {
                        x86::row_c3(self, src, src_stride, xy, code, out)
                    } else {
                        x86::row_c1(self, src, src_stride, xy, code, out)
                    }
                },
            }
        }
    }

    /// The portable kernel: output pixels `out` (`C` bytes each) for the table entries `xy`,
    /// `code`. Interior entries have all four taps inside the source by construction, so the
    /// indexing below cannot go out of bounds.
    fn row_scalar<const C: usize>(
        &self,
        src: &[u8],
        src_stride: usize,
        xy: &[[u16; 2]],
        code: &[u16],
        out: &mut [u8],
    ) {
        for ((px, &[sx, sy]), &c) in out.chunks_exact_mut(C).zip(xy).zip(code) {
            if c & (OUTSIDE | PARTIAL) == 0 {
                let [w00, w01, w10, w11] = WEIGHTS[usize::from(c & FRACTION_MASK)];
                let o = usize::from(sy) * src_stride + usize::from(sx) * C;
                if C == 3 {
                    // the three channels in 21-bit lanes of one u64: four multiplies per
                    // pixel instead of twelve (a lane peaks at 1024 * 255 + 512 < 2^21)
                    let lanes = |x: u64| (x & 0xFF) | (x & 0xFF00) << 13 | (x & 0xFF_0000) << 26;
                    let (t, b) = match (
                        src.get(o..o + 8),
                        src.get(o + src_stride..o + src_stride + 8),
                    ) {
                        (Some(t), Some(b)) => (le_u64(t), le_u64(b)),
                        _ => (
                            le_u48(&src[o..o + 6]),
                            le_u48(&src[o + src_stride..o + src_stride + 6]),
                        ),
                    };
                    let v = u64::from(w00) * lanes(t)
                        + u64::from(w01) * lanes(t >> 24)
                        + u64::from(w10) * lanes(b)
                        + u64::from(w11) * lanes(b >> 24)
                        + LANE_ROUNDING;
                    px[0] = (v >> 10) as u8;
                    px[1] = (v >> 31) as u8;
                    px[2] = (v >> 52) as u8;
                } else {
                    let top = &src[o..o + 2 * C];
                    let bottom = &src[o + src_stride..o + src_stride + 2 * C];
                    let (w00, w01, w10, w11) = (
                        u32::from(w00),
                        u32::from(w01),
                        u32::from(w10),
                        u32::from(w11),
                    );
                    for k in 0..C {
                        let v = w00 * u32::from(top[k])
                            + w01 * u32::from(top[C + k])
                            + w10 * u32::from(bottom[k])
                            + w11 * u32::from(bottom[C + k]);
                        px[k] = ((v + 512) >> 10) as u8;
                    }
                }
            } else if c & OUTSIDE != 0 {
                px.fill(0);
            } else {
                self.partial::<C>(src, src_stride, px, sx, sy, c);
            }
        }
    }

    /// A pixel at the source border: each tap outside reads 0 (OpenCV's BORDER_CONSTANT).
    #[cold]
    fn partial<const C: usize>(
        &self,
        src: &[u8],
        src_stride: usize,
        px: &mut [u8],
        sx: u16,
        sy: u16,
        c: u16,
    ) {
        let weights = WEIGHTS[usize::from(c & FRACTION_MASK)];
        let (x0, y0) = (i64::from(sx) - 1, i64::from(sy) - 1);
        let (sw, sh) = (i64::from(self.src_width), i64::from(self.src_height));
        for (k, out) in px.iter_mut().enumerate() {
            let mut v = 0u32;
            for (t, (dx, dy)) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
                let (x, y) = (x0 + dx, y0 + dy);
                if x >= 0 && y >= 0 && x < sw && y < sh {
                    let o = y as usize * src_stride + x as usize * C + k;
                    v += u32::from(weights[t]) * u32::from(src.get(o).copied().unwrap_or(0));
                }
            }
            *out = ((v + 512) >> 10) as u8;
        }
    }
}

fn le_u64(bytes: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&bytes[..8]);
    u64::from_le_bytes(a)
}

/// The first six bytes (two BGR pixels) of `bytes`, for the last pixels of a buffer.
fn le_u48(bytes: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a[..6].copy_from_slice(&bytes[..6]);
    u64::from_le_bytes(a)
}

/// `saturate_cast<int>(m * 32)` on a float map value; `None` for NaN, and values far outside
/// any image saturate as in OpenCV (they end up [`OUTSIDE`]).
fn fixed(m: f32) -> Option<i32> {
    if m.is_nan() {
        return None;
    }
    let scaled = (m * INTER_TAB_SIZE as f32).round_ties_even();
    Some(scaled.clamp(i32::MIN as f32, i32::MAX as f32) as i32)
}

#[cfg(test)]
#[path = "../tests/support/splitmix.rs"]
mod splitmix;

#[cfg(test)]
mod tests {
    use super::*;

    fn map(width: u32, height: u32, f: impl Fn(u32, u32) -> (f32, f32)) -> RectifyMap {
        let mut map_x = Vec::new();
        let mut map_y = Vec::new();
        for y in 0..height {
            for x in 0..width {
                let (mx, my) = f(x, y);
                map_x.push(mx);
                map_y.push(my);
            }
        }
        RectifyMap {
            width,
            height,
            map_x,
            map_y,
        }
    }

    /// Plain float bilinear with the same quantization, as an independent reference.
    fn reference(src: &[u8], sw: usize, sh: usize, c: usize, mx: f32, my: f32) -> Vec<u8> {
        let (ix, iy) = (
            (mx * 32.0).round_ties_even() as i64,
            (my * 32.0).round_ties_even() as i64,
        );
        let (x0, y0) = (ix.div_euclid(32), iy.div_euclid(32));
        let (fx, fy) = (
            (ix.rem_euclid(32)) as f64 / 32.0,
            (iy.rem_euclid(32)) as f64 / 32.0,
        );
        let tap = |x: i64, y: i64, k: usize| {
            if x >= 0 && y >= 0 && (x as usize) < sw && (y as usize) < sh {
                f64::from(src[(y as usize * sw + x as usize) * c + k])
            } else {
                0.0
            }
        };
        (0..c)
            .map(|k| {
                let v = (1.0 - fx) * (1.0 - fy) * tap(x0, y0, k)
                    + fx * (1.0 - fy) * tap(x0 + 1, y0, k)
                    + (1.0 - fx) * fy * tap(x0, y0 + 1, k)
                    + fx * fy * tap(x0 + 1, y0 + 1, k);
                (v + 0.5).floor().min(255.0) as u8
            })
            .collect()
    }

    #[test]
    fn matches_float_bilinear_including_borders() {
        let (sw, sh) = (37usize, 23usize);
        for c in [1usize, 3] {
            let src: Vec<u8> = (0..sw * sh * c).map(|i| ((i * 7919) % 251) as u8).collect();
            let m = map(41, 29, |x, y| {
                (
                    x as f32 * 0.93 - 1.7 + (y as f32 * 0.37).sin(),
                    y as f32 * 0.87 - 1.3 + (x as f32 * 0.21).cos(),
                )
            });
            let table = RemapTable::from_map(&m, sw as u32, sh as u32).expect("table");
            let mut dst = vec![0u8; 41 * 29 * c];
            table
                .remap(&src, sw * c, c, &mut dst, 41 * c)
                .expect("remap");
            let mut parallel = vec![0u8; 41 * 29 * c];
            table
                .remap_parallel(&src, sw * c, c, &mut parallel, 41 * c)
                .expect("remap");
            assert_eq!(dst, parallel);
            for y in 0..29 {
                for x in 0..41 {
                    let i = y * 41 + x;
                    let expected = reference(&src, sw, sh, c, m.map_x[i], m.map_y[i]);
                    assert_eq!(
                        &dst[i * c..(i + 1) * c],
                        &expected[..],
                        "pixel ({x}, {y}) map ({}, {})",
                        m.map_x[i],
                        m.map_y[i]
                    );
                }
            }
        }
    }

    #[test]
    fn nan_and_far_entries_are_black_and_identity_is_detected() {
        let m = map(4, 3, |x, y| {
            if x == 0 {
                (f32::NAN, 0.0)
            } else if x == 1 {
                (1e30, 5.0)
            } else {
                (x as f32, y as f32)
            }
        });
        let table = RemapTable::from_map(&m, 4, 3).expect("table");
        assert!(!table.is_identity());
        let src = vec![200u8; 12];
        let mut dst = vec![1u8; 12];
        table.remap(&src, 4, 1, &mut dst, 4).expect("remap");
        assert_eq!(dst, vec![0, 0, 200, 200, 0, 0, 200, 200, 0, 0, 200, 200]);
        let identity =
            RemapTable::from_map(&map(4, 3, |x, y| (x as f32, y as f32)), 4, 3).expect("table");
        assert!(identity.is_identity());
    }

    use super::splitmix::Rng;

    /// Every kernel this CPU runs; on x86-64 that must include AVX2, so the vector kernel
    /// cannot go untested unnoticed.
    fn kernels() -> Vec<Kernel> {
        #[cfg(target_arch = "x86_64")]
        {
            assert!(
                x86::available(),
                "this x86-64 CPU has no AVX2: the vector remap kernel is not tested"
            );
            vec![Kernel::Scalar, Kernel::Avx2]
        }
        #[cfg(not(target_arch = "x86_64"))]
        vec![Kernel::Scalar]
    }

    /// Runs every kernel, serial and parallel, on one case and checks them against the scalar
    /// kernel, including that row padding in `dst` is left alone.
    #[allow(clippy::too_many_arguments)]
    fn agree(
        table: &RemapTable,
        src: &[u8],
        src_stride: usize,
        c: usize,
        dst_stride: usize,
        case: &str,
    ) {
        let (w, h) = (table.width() as usize, table.height() as usize);
        let len = (h - 1) * dst_stride + w * c;
        let mut expected = vec![0xA5u8; len];
        table
            .remap_with(
                Kernel::Scalar,
                src,
                src_stride,
                c,
                &mut expected,
                dst_stride,
            )
            .expect("scalar remap");
        for kernel in kernels() {
            let mut serial = vec![0xA5u8; len];
            table
                .remap_with(kernel, src, src_stride, c, &mut serial, dst_stride)
                .expect("remap");
            let mut parallel = vec![0xA5u8; len];
            table
                .remap_parallel_with(kernel, src, src_stride, c, &mut parallel, dst_stride)
                .expect("remap");
            for (label, got) in [("serial", &serial), ("parallel", &parallel)] {
                if let Some(i) = (0..len).find(|&i| got[i] != expected[i]) {
                    let (y, x) = (i / dst_stride, (i % dst_stride) / c);
                    panic!(
                        "{case}: {} {label} differs from scalar at pixel ({x}, {y}) channel {}: \
                         {} vs {}",
                        kernel.name(),
                        (i % dst_stride) % c,
                        got[i],
                        expected[i]
                    );
                }
            }
        }
    }

    #[test]
    fn vector_and_scalar_kernels_agree_on_random_maps() {
        let mut rng = Rng(0x5EED_0003);
        for case in 0..400 {
            let c = if case % 2 == 0 { 1 } else { 3 };
            let sw = 2 + rng.below(40) as u32;
            let sh = 2 + rng.below(30) as u32;
            // odd widths and widths around the 8-pixel block
            let w = 1 + rng.below(45) as u32;
            let h = 1 + rng.below(12) as u32;
            let src_stride = sw as usize * c + rng.below(3) as usize * rng.below(9) as usize;
            // the source buffer ends right after its last pixel, so gathers near the bottom
            // right corner must take the bounded path
            let src_len = (sh as usize - 1) * src_stride + sw as usize * c;
            let src: Vec<u8> = (0..src_len).map(|_| rng.next() as u8).collect();
            let dst_stride = w as usize * c + rng.below(2) as usize * 5;
            let margin = rng.float(0.0, 4.0);
            // mostly inside the source or near its border, some NaN, far away or integral
            let value = |rng: &mut Rng, size: u32| match rng.below(40) {
                0 => f32::NAN,
                1 => 1e30,
                2 => -1e30,
                3 => rng.below(u64::from(size) + 1) as f32,
                _ => rng.float(-margin, size as f32 + margin),
            };
            let mut map_x = Vec::new();
            let mut map_y = Vec::new();
            for _ in 0..w * h {
                map_x.push(value(&mut rng, sw));
                map_y.push(value(&mut rng, sh));
            }
            let m = RectifyMap {
                width: w,
                height: h,
                map_x,
                map_y,
            };
            let table = RemapTable::from_map(&m, sw, sh).expect("table");
            agree(
                &table,
                &src,
                src_stride,
                c,
                dst_stride,
                &format!(
                    "case {case}: {c} channels, source {sw}x{sh} stride {src_stride}, output {w}x{h}"
                ),
            );
        }
    }

    /// Blocks of eight without border pixels take the vector path: with black (NaN, far)
    /// pixels among them, and at the bottom right source pixel, where the gathers of a
    /// tight source buffer would overrun and the block must fall back.
    #[test]
    fn vector_blocks_with_black_pixels_and_at_the_source_end() {
        let (sw, sh) = (9u32, 5u32);
        let m = map(16, 3, |x, y| match y {
            0 if x % 3 == 1 => (f32::NAN, 1.0),
            0 if x % 5 == 2 => (-1e30, 2.0),
            0 => (0.25 + x as f32 * 0.4, 1.6),
            1 => (sw as f32 - 2.0 + x as f32 / 17.0, sh as f32 - 1.97),
            _ => (6.5 - x as f32 * 0.3, 3.0 - x as f32 * 0.15),
        });
        let table = RemapTable::from_map(&m, sw, sh).expect("table");
        assert!(
            table.code.iter().all(|&c| c & PARTIAL == 0),
            "test map must have no border pixels"
        );
        for c in [1usize, 3] {
            let src: Vec<u8> = (0..(sw * sh) as usize * c)
                .map(|i| (37 + i * 101 % 211) as u8)
                .collect();
            agree(
                &table,
                &src,
                sw as usize * c,
                c,
                16 * c,
                "black and end pixels",
            );
            let mut dst = vec![0u8; 16 * 3 * c];
            table
                .remap(&src, sw as usize * c, c, &mut dst, 16 * c)
                .expect("remap");
            for i in 0..16 * 3 {
                // (NaN has no float reference: it is black)
                let expected = if m.map_x[i].is_nan() {
                    vec![0; c]
                } else {
                    reference(&src, sw as usize, sh as usize, c, m.map_x[i], m.map_y[i])
                };
                assert_eq!(
                    &dst[i * c..(i + 1) * c],
                    &expected[..],
                    "{c} channels, pixel {i}"
                );
            }
        }
    }

    /// A smooth, mostly interior map like a real rectification, wide enough for many blocks.
    #[test]
    fn vector_and_scalar_kernels_agree_on_a_lens_like_map() {
        let (sw, sh) = (203u32, 77u32);
        for c in [1usize, 3] {
            let src: Vec<u8> = (0..sw as usize * sh as usize * c)
                .map(|i| (i.wrapping_mul(2_654_435_761) >> 7) as u8)
                .collect();
            let m = map(211, 81, |x, y| {
                let (u, v) = (x as f32 / 105.0 - 1.0, y as f32 / 40.0 - 1.0);
                let r2 = u * u + v * v;
                let s = 1.0 - 0.12 * r2;
                (101.0 + 104.0 * u * s, 38.0 + 41.0 * v * s)
            });
            let table = RemapTable::from_map(&m, sw, sh).expect("table");
            agree(&table, &src, sw as usize * c, c, 211 * c, "lens-like map");
        }
    }

    #[test]
    fn bad_buffers_are_errors() {
        let table =
            RemapTable::from_map(&map(4, 3, |x, y| (x as f32, y as f32)), 4, 3).expect("table");
        let mut dst = vec![0u8; 12];
        assert!(table.remap(&[0u8; 11], 4, 1, &mut dst, 4).is_err());
        assert!(table.remap(&[0u8; 12], 3, 1, &mut dst, 4).is_err());
        assert!(table.remap(&[0u8; 12], 4, 2, &mut dst, 4).is_err());
        assert!(table.remap(&[0u8; 12], 4, 1, &mut dst[..10], 4).is_err());
        let short = RectifyMap {
            width: 2,
            height: 2,
            map_x: vec![0.0; 3],
            map_y: vec![0.0; 4],
        };
        assert!(RemapTable::from_map(&short, 4, 3).is_err());
    }
}
