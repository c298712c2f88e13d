//! AVX2 remap kernels, eight output pixels a step, bit-exact with the scalar kernel.
//!
//! Per pixel the two source rows are fetched with one gather each (4 bytes for gray, 8 bytes
//! for BGR), widened to 16-bit tap pairs, and interpolated in two `pmaddwd` steps: first along
//! x with `(32 - fx, fx)`, then the two row sums along y with `(32 - fy, fy)`. The product is
//! the same integer the scalar kernel forms with its 10-bit weights (`w00 = (32-fx)(32-fy)` and
//! so on; the sums distribute exactly), so the `+ 512 >> 10` rounding gives identical bytes.
//! [`OUTSIDE`] pixels get zero y weights (and read the in-bounds offset 0), [`PARTIAL`] pixels
//! and the few pixels whose gathers would read past the end of the source (bottom right
//! corner) take the scalar path for their block of eight.

use std::arch::x86_64::*;

use super::{OUTSIDE, PARTIAL, RemapTable};

/// Whether this CPU runs the kernels below.
pub(super) fn available() -> bool {
    is_x86_feature_detected!("avx2")
}

/// Everything a block needs besides its table entries, broadcast once per row.
struct Setup<'a> {
    src: &'a [u8],
    stride: usize,
    stride_v: __m256i,
    /// Largest offset whose gathers (top and bottom row) stay inside `src`.
    limit: __m256i,
    /// `src_height - 1`: clamps row numbers so `y * stride` stays within `src.len()`.
    max_row: __m256i,
}

impl<'a> Setup<'a> {
    /// `None` when the source cannot take the vector path at all (a buffer beyond i32
    /// offsets, or smaller than one gather past a stride).
    #[target_feature(enable = "avx2")]
    fn new(table: &RemapTable, src: &'a [u8], stride: usize, read: usize) -> Option<Self> {
        // offsets are at most (src_height - 1) * stride + 3 * u16::MAX < src.len() + 3 * 2^16
        let max = src.len().checked_add(3 << 16)?;
        i32::try_from(max).ok()?;
        let limit = i32::try_from(src.len().checked_sub(stride + read)?).ok()?;
        let max_row = i32::try_from(table.src_height.checked_sub(1)?).ok()?;
        Some(Self {
            src,
            stride,
            stride_v: _mm256_set1_epi32(i32::try_from(stride).ok()?),
            limit: _mm256_set1_epi32(limit),
            max_row: _mm256_set1_epi32(max_row),
        })
    }
}

/// The parts of eight table entries both kernels share.
struct Entries {
    /// Byte offset of the top-left tap, for pixels of `channels` bytes.
    offset: __m256i,
    /// `(32 - fx) | fx << 16`: the x weights as an i16 pair.
    wx: __m256i,
    /// `(32 - fy) | fy << 16`, or 0 for [`OUTSIDE`] pixels.
    wy: __m256i,
}

/// Decodes eight entries; `None` when one is [`PARTIAL`] or its gathers would leave `src`.
#[inline]
#[target_feature(enable = "avx2")]
fn entries<const C: usize>(s: &Setup, xy: &[[u16; 2]; 8], code: &[u16; 8]) -> Option<Entries> {
    // SAFETY: `xy` is 8 * 4 = 32 bytes and `code` 8 * 2 = 16 bytes; unaligned loads.
    let (xy, code) = unsafe {
        (
            _mm256_loadu_si256(xy.as_ptr().cast()),
            _mm256_cvtepu16_epi32(_mm_loadu_si128(code.as_ptr().cast())),
        )
    };
    if _mm256_testz_si256(code, _mm256_set1_epi32(i32::from(PARTIAL))) == 0 {
        return None;
    }
    let x = _mm256_and_si256(xy, _mm256_set1_epi32(0xFFFF));
    let y = _mm256_min_epu32(_mm256_srli_epi32::<16>(xy), s.max_row);
    let x_bytes = if C == 3 {
        _mm256_add_epi32(x, _mm256_slli_epi32::<1>(x))
    } else {
        x
    };
    let offset = _mm256_add_epi32(_mm256_mullo_epi32(y, s.stride_v), x_bytes);
    if _mm256_movemask_epi8(_mm256_cmpgt_epi32(offset, s.limit)) != 0 {
        return None;
    }
    let m31 = _mm256_set1_epi32(31);
    let c32 = _mm256_set1_epi32(32);
    let fx = _mm256_and_si256(code, m31);
    let fy = _mm256_and_si256(_mm256_srli_epi32::<5>(code), m31);
    let wx = _mm256_sub_epi32(_mm256_or_si256(_mm256_slli_epi32::<16>(fx), c32), fx);
    let wy = _mm256_sub_epi32(_mm256_or_si256(_mm256_slli_epi32::<16>(fy), c32), fy);
    let outside = _mm256_cmpgt_epi32(code, _mm256_set1_epi32(i32::from(OUTSIDE) - 1));
    Some(Entries {
        offset,
        wx,
        wy: _mm256_andnot_si256(outside, wy),
    })
}

/// Interpolates tap pairs (i16, i16 per 32-bit lane) of the top and bottom row.
#[inline]
#[target_feature(enable = "avx2")]
fn bilinear(top: __m256i, bottom: __m256i, wx: __m256i, wy: __m256i) -> __m256i {
    // a row sum is at most 255 * 32 = 8160, so both fit the i16 halves of the second madd
    let t = _mm256_madd_epi16(top, wx);
    let b = _mm256_madd_epi16(bottom, wx);
    let v = _mm256_madd_epi16(_mm256_or_si256(t, _mm256_slli_epi32::<16>(b)), wy);
    _mm256_srli_epi32::<10>(_mm256_add_epi32(v, _mm256_set1_epi32(512)))
}

/// One gray output row.
#[target_feature(enable = "avx2")]
pub(super) fn row_c1(
    table: &RemapTable,
    src: &[u8],
    src_stride: usize,
    xy: &[[u16; 2]],
    code: &[u16],
    out: &mut [u8],
) {
    let Some(s) = Setup::new(table, src, src_stride, 4) else {
        table.row_scalar::<1>(src, src_stride, xy, code, out);
        return;
    };
    // the low two bytes of each gathered dword as an i16 pair
    let widen = _mm256_setr_epi8(
        0, -1, 1, -1, 4, -1, 5, -1, 8, -1, 9, -1, 12, -1, 13, -1, //
        0, -1, 1, -1, 4, -1, 5, -1, 8, -1, 9, -1, 12, -1, 13, -1,
    );
    // byte 0 of each dword to the first dword of its lane
    let narrow = _mm256_setr_epi8(
        0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, //
        0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1,
    );
    let gather_lanes = _mm256_setr_epi32(0, 4, 0, 0, 0, 0, 0, 0);
    let mut blocks_out = out.chunks_exact_mut(8);
    let mut blocks_xy = xy.chunks_exact(8);
    let mut blocks_code = code.chunks_exact(8);
    for ((px, xy), code) in (&mut blocks_out).zip(&mut blocks_xy).zip(&mut blocks_code) {
        let (Ok(xy8), Ok(code8)) = (<&[[u16; 2]; 8]>::try_from(xy), <&[u16; 8]>::try_from(code))
        else {
            continue;
        };
        let Some(e) = entries::<1>(&s, xy8, code8) else {
            table.row_scalar::<1>(s.src, s.stride, xy, code, px);
            continue;
        };
        // SAFETY: every offset is in 0..=limit, and limit + stride + 4 <= src.len(), so both
        // 4-byte gathers (at offset and at offset + stride) read inside `src`.
        let (top, bottom) = unsafe {
            let base = s.src.as_ptr();
            (
                _mm256_i32gather_epi32::<1>(base.cast(), e.offset),
                _mm256_i32gather_epi32::<1>(base.add(s.stride).cast(), e.offset),
            )
        };
        let v = bilinear(
            _mm256_shuffle_epi8(top, widen),
            _mm256_shuffle_epi8(bottom, widen),
            e.wx,
            e.wy,
        );
        let bytes = _mm256_permutevar8x32_epi32(_mm256_shuffle_epi8(v, narrow), gather_lanes);
        // SAFETY: `px` is a chunk of exactly 8 bytes; unaligned 8-byte store.
        unsafe { _mm_storel_epi64(px.as_mut_ptr().cast(), _mm256_castsi256_si128(bytes)) };
    }
    table.row_scalar::<1>(
        s.src,
        s.stride,
        blocks_xy.remainder(),
        blocks_code.remainder(),
        blocks_out.into_remainder(),
    );
}

/// One BGR output row.
#[target_feature(enable = "avx2")]
pub(super) fn row_c3(
    table: &RemapTable,
    src: &[u8],
    src_stride: usize,
    xy: &[[u16; 2]],
    code: &[u16],
    out: &mut [u8],
) {
    let Some(s) = Setup::new(table, src, src_stride, 8) else {
        table.row_scalar::<3>(src, src_stride, xy, code, out);
        return;
    };
    // the two pixels of an 8-byte gather as (b0, b1), (g0, g1), (r0, r1), (0, 0) i16 pairs:
    // `first` for the pixel in the low qword of a lane, `second` for the high one
    let first = _mm256_setr_epi8(
        0, -1, 3, -1, 1, -1, 4, -1, 2, -1, 5, -1, -1, -1, -1, -1, //
        0, -1, 3, -1, 1, -1, 4, -1, 2, -1, 5, -1, -1, -1, -1, -1,
    );
    let second = _mm256_setr_epi8(
        8, -1, 11, -1, 9, -1, 12, -1, 10, -1, 13, -1, -1, -1, -1, -1, //
        8, -1, 11, -1, 9, -1, 12, -1, 10, -1, 13, -1, -1, -1, -1, -1,
    );
    // four BGR0 pixels of a lane to 12 packed bytes
    let narrow = _mm256_setr_epi8(
        0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1, //
        0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1,
    );
    let mut blocks_out = out.chunks_exact_mut(24);
    let mut blocks_xy = xy.chunks_exact(8);
    let mut blocks_code = code.chunks_exact(8);
    for ((px, xy), code) in (&mut blocks_out).zip(&mut blocks_xy).zip(&mut blocks_code) {
        let (Ok(xy8), Ok(code8)) = (<&[[u16; 2]; 8]>::try_from(xy), <&[u16; 8]>::try_from(code))
        else {
            continue;
        };
        let Some(e) = entries::<3>(&s, xy8, code8) else {
            table.row_scalar::<3>(s.src, s.stride, xy, code, px);
            continue;
        };
        // gathers in the order (0, 1, 4, 5) and (2, 3, 6, 7), so that pixel j of a lane
        // pairs with the in-lane broadcast of its weights (lane 0: pixels 0..4, lane 1: 4..8)
        let order = _mm256_permute4x64_epi64::<0b11_01_10_00>(e.offset);
        let (lo, hi) = (
            _mm256_castsi256_si128(order),
            _mm256_extracti128_si256::<1>(order),
        );
        // SAFETY: every offset is in 0..=limit, and limit + stride + 8 <= src.len(), so all
        // 8-byte gathers (at offset and at offset + stride) read inside `src`.
        let (top_lo, top_hi, bottom_lo, bottom_hi) = unsafe {
            let base = s.src.as_ptr();
            let below = base.add(s.stride);
            (
                _mm256_i32gather_epi64::<1>(base.cast(), lo),
                _mm256_i32gather_epi64::<1>(base.cast(), hi),
                _mm256_i32gather_epi64::<1>(below.cast(), lo),
                _mm256_i32gather_epi64::<1>(below.cast(), hi),
            )
        };
        // pixel pairs (0, 4), (1, 5), (2, 6), (3, 7), one per lane
        let p04 = bilinear(
            _mm256_shuffle_epi8(top_lo, first),
            _mm256_shuffle_epi8(bottom_lo, first),
            _mm256_shuffle_epi32::<0x00>(e.wx),
            _mm256_shuffle_epi32::<0x00>(e.wy),
        );
        let p15 = bilinear(
            _mm256_shuffle_epi8(top_lo, second),
            _mm256_shuffle_epi8(bottom_lo, second),
            _mm256_shuffle_epi32::<0x55>(e.wx),
            _mm256_shuffle_epi32::<0x55>(e.wy),
        );
        let p26 = bilinear(
            _mm256_shuffle_epi8(top_hi, first),
            _mm256_shuffle_epi8(bottom_hi, first),
            _mm256_shuffle_epi32::<0xAA>(e.wx),
            _mm256_shuffle_epi32::<0xAA>(e.wy),
        );
        let p37 = bilinear(
            _mm256_shuffle_epi8(top_hi, second),
            _mm256_shuffle_epi8(bottom_hi, second),
            _mm256_shuffle_epi32::<0xFF>(e.wx),
            _mm256_shuffle_epi32::<0xFF>(e.wy),
        );
        // lane 0: pixels 0, 1, 2, 3 as BGR0; lane 1: pixels 4, 5, 6, 7
        let bytes =
            _mm256_packus_epi16(_mm256_packus_epi32(p04, p15), _mm256_packus_epi32(p26, p37));
        let packed = _mm256_shuffle_epi8(bytes, narrow);
        let (first_half, second_half) = (
            _mm256_castsi256_si128(packed),
            _mm256_extracti128_si256::<1>(packed),
        );
        // SAFETY: `px` is a chunk of exactly 24 bytes: 16 bytes at 0 (the last 4 are
        // overwritten next), 8 at 12 and 4 at 20, all unaligned stores inside it.
        unsafe {
            let p = px.as_mut_ptr();
            _mm_storeu_si128(p.cast(), first_half);
            _mm_storel_epi64(p.add(12).cast(), second_half);
            p.add(20)
                .cast::<i32>()
                .write_unaligned(_mm_extract_epi32::<2>(second_half));
        }
    }
    table.row_scalar::<3>(
        s.src,
        s.stride,
        blocks_xy.remainder(),
        blocks_code.remainder(),
        blocks_out.into_remainder(),
    );
}
