//! AVX2 remap kernels, eight output pixels a step, bit-exact with the scalar kernel.
//!
//! Per pixel the taps of the two source rows are read with scalar loads (2 bytes a row for
//! gray, 8 for BGR) and assembled into vectors: `vpgatherdd` does the same in one instruction
//! but measured several times slower on AMD Zen 4. The taps are widened to 16 bits and
//! interpolated in two `pmaddwd` steps: first along x with `(32 - fx, fx)`, then the two row
//! sums along y with `(32 - fy, fy)`. The result is the same integer the scalar kernel forms
//! with its 10-bit weights (`w00 = (32-fx)(32-fy)` and so on; the sums distribute exactly), so
//! the `+ 512 >> 10` rounding gives identical bytes. [`OUTSIDE`] pixels get zero y weights (and
//! read the in-bounds offset 0); [`PARTIAL`] pixels, and the few pixels whose 8-byte loads
//! would read past the end of the source (its bottom right corner), take the scalar path for
//! their block of eight. Each block also prefetches the source a few rows ahead
//! ([`PREFETCH_ROWS`]), which is what makes full frames fast.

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
    /// Largest offset whose loads (top and bottom row) stay inside `src`.
    limit: __m256i,
    /// `src_height - 1`: clamps row numbers so that offsets stay within i32 (see `new`).
    max_row: __m256i,
}

impl<'a> Setup<'a> {
    /// `None` when the source cannot take the vector path at all (offsets beyond i32, or a
    /// buffer smaller than one `read` past a stride).
    #[target_feature(enable = "avx2")]
    fn new(table: &RemapTable, src: &'a [u8], stride: usize, read: usize) -> Option<Self> {
        // with rows clamped to `max_row`, an offset is at most this, whatever the table holds,
        // so the i32 lane arithmetic neither wraps nor goes negative
        let max_offset = (table.src_height.checked_sub(1)? as usize)
            .checked_mul(stride)?
            .checked_add(3 * usize::from(u16::MAX))?;
        i32::try_from(max_offset).ok()?;
        let limit = i32::try_from(src.len().checked_sub(stride.checked_add(read)?)?).ok()?;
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
    /// Byte offset of the top-left tap in `src`, for pixels of `C` bytes.
    offset: __m256i,
    /// `(32 - fx) | fx << 16`: the x weights as an i16 pair.
    wx: __m256i,
    /// `(32 - fy) | fy << 16`, or 0 for [`OUTSIDE`] pixels.
    wy: __m256i,
}

/// Decodes eight entries; `None` when one is [`PARTIAL`] or its loads would leave `src`.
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

/// The offsets of a block as an array, for the scalar tap loads.
#[inline]
#[target_feature(enable = "avx2")]
fn offsets(e: &Entries) -> [u32; 8] {
    let mut offsets = [0u32; 8];
    // SAFETY: a 32-byte unaligned store into an array of 8 u32.
    unsafe { _mm256_storeu_si256(offsets.as_mut_ptr().cast(), e.offset) };
    offsets
}

/// Source rows ahead of the taps that are fetched into L2 while a row is sampled.
///
/// A distorted output row follows a curve through the source, crossing source rows, so the
/// hardware prefetchers (which follow linear streams) leave most source lines to demand misses
/// once the frame no longer fits the cache; with this the 2048x1536 frames run 2-3x faster.
/// Rows of the next output rows lie a few source rows further down; anything from 3 to 12
/// measured the same.
const PREFETCH_ROWS: usize = 4;

/// Asks for the source line `PREFETCH_ROWS` rows below the top-left tap at `offset`.
#[inline]
#[target_feature(enable = "avx2")]
fn prefetch(s: &Setup, offset: u32) {
    // a prefetch never faults, so an address past the end of `src` is harmless
    let ahead = offset as usize + PREFETCH_ROWS * s.stride;
    _mm_prefetch::<_MM_HINT_T1>(s.src.as_ptr().wrapping_add(ahead).cast());
}

/// The loop both kernels share: the row in blocks of eight pixels (`BLOCK = 8 * C` bytes out),
/// each block's entries decoded, its source prefetched and handed to `block` with its offsets.
/// The scalar kernel takes the blocks [`entries`] refuses, the pixels after the last block, and
/// the whole row when [`Setup::new`] refuses the source (`read`: bytes a tap load reads).
///
/// `inline(always)` rather than `target_feature`, which cannot be combined with it: inlined
/// into the AVX2 kernels, it and `block` compile as their own code.
///
/// # Safety
/// The CPU must have AVX2 ([`available`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn for_each_block<const C: usize, const BLOCK: usize>(
    table: &RemapTable,
    src: &[u8],
    src_stride: usize,
    read: usize,
    xy: &[[u16; 2]],
    code: &[u16],
    out: &mut [u8],
    mut block: impl FnMut(&Setup, &Entries, &[u32; 8], &mut [u8; BLOCK]),
) {
    const { assert!(BLOCK == 8 * C) };
    // SAFETY: `Setup::new` is a safe fn that only needs AVX2, which this fn's caller guarantees.
    let Some(s) = (unsafe { Setup::new(table, src, src_stride, read) }) else {
        table.row_scalar::<C>(src, src_stride, xy, code, out);
        return;
    };
    let (blocks_out, rest_out) = out.as_chunks_mut::<BLOCK>();
    let (blocks_xy, rest_xy) = xy.as_chunks::<8>();
    let (blocks_code, rest_code) = code.as_chunks::<8>();
    for ((px, xy), code) in blocks_out.iter_mut().zip(blocks_xy).zip(blocks_code) {
        // SAFETY: `entries` is a safe fn that only needs AVX2, which this fn's caller guarantees.
        let Some(e) = (unsafe { entries::<C>(&s, xy, code) }) else {
            table.row_scalar::<C>(s.src, s.stride, xy, code, px);
            continue;
        };
        // SAFETY: `offsets` is a safe fn that only needs AVX2, which this fn's caller guarantees.
        let offsets = unsafe { offsets(&e) };
        // SAFETY: as above for `prefetch` (AVX2 only; a prefetch of any address never faults).
        unsafe { prefetch(&s, offsets[0]) };
        block(&s, &e, &offsets, px);
    }
    // the pixels after the last whole block (`remap_rows` passes `w` entries and pixels)
    table.row_scalar::<C>(s.src, s.stride, rest_xy, rest_code, rest_out);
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
    // byte 0 of each dword to the first dword of its lane
    let narrow = _mm256_setr_epi8(
        0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, //
        0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1,
    );
    let first_dwords = _mm256_setr_epi32(0, 4, 0, 0, 0, 0, 0, 0);
    let zero = _mm256_setzero_si256();
    let block = |s: &Setup, e: &Entries, offsets: &[u32; 8], px: &mut [u8; 8]| {
        // The four taps of a pixel as the bytes of one u32, two pixels to a u64. Scalar loads
        // rather than `vpgatherdd`, which is several times slower on AMD Zen.
        let taps = |k: usize| {
            let o = offsets[k] as usize;
            // SAFETY: every offset is in 0..=limit and limit + stride + 2 <= src.len(), so
            // both 2-byte reads (at offset and offset + stride) are inside `src`.
            let (top, bottom) = unsafe {
                let p = s.src.as_ptr().add(o);
                (
                    p.cast::<u16>().read_unaligned(),
                    p.add(s.stride).cast::<u16>().read_unaligned(),
                )
            };
            u64::from(top) | u64::from(bottom) << 16
        };
        let pair = |k: usize| (taps(k) | taps(k + 1) << 32) as i64;
        let taps = _mm256_setr_epi64x(pair(0), pair(2), pair(4), pair(6));
        // pixels (0, 1 | 4, 5) and (2, 3 | 6, 7) as (p00, p01, p10, p11) i16; the row sums
        // along x come out as (top, bottom) i32 pairs and pack back to pixel order
        let rows_lo = _mm256_madd_epi16(
            _mm256_unpacklo_epi8(taps, zero),
            _mm256_unpacklo_epi32(e.wx, e.wx),
        );
        let rows_hi = _mm256_madd_epi16(
            _mm256_unpackhi_epi8(taps, zero),
            _mm256_unpackhi_epi32(e.wx, e.wx),
        );
        // a row sum is at most 255 * 32 = 8160, well inside i16
        let v = _mm256_madd_epi16(_mm256_packs_epi32(rows_lo, rows_hi), e.wy);
        let v = _mm256_srli_epi32::<10>(_mm256_add_epi32(v, _mm256_set1_epi32(512)));
        let bytes = _mm256_permutevar8x32_epi32(_mm256_shuffle_epi8(v, narrow), first_dwords);
        // SAFETY: `px` is a chunk of exactly 8 bytes; unaligned 8-byte store.
        unsafe { _mm_storel_epi64(px.as_mut_ptr().cast(), _mm256_castsi256_si128(bytes)) };
    };
    // SAFETY: this fn runs with AVX2.
    unsafe { for_each_block::<1, 8>(table, src, src_stride, 2, xy, code, out, block) };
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
    let block = |s: &Setup, e: &Entries, offsets: &[u32; 8], px: &mut [u8; 24]| {
        // Two BGR pixels from each row per tap, 8-byte scalar loads (see `row_c1`), in the
        // order (0, 1, 4, 5) and (2, 3, 6, 7), so that pixel j of a lane pairs with the in-lane
        // broadcast of its weights (lane 0 holds pixels 0..4, lane 1 pixels 4..8).
        let load = |k: usize, row: usize| {
            let o = offsets[k] as usize + row;
            // SAFETY: every offset is in 0..=limit and limit + stride + 8 <= src.len(), so
            // the 8-byte reads at offset and at offset + stride (`row` is 0 or stride) are
            // inside `src`.
            unsafe { s.src.as_ptr().add(o).cast::<i64>().read_unaligned() }
        };
        let quad = |a: usize, b: usize, row: usize| {
            _mm256_setr_epi64x(
                load(a, row),
                load(a + 1, row),
                load(b, row),
                load(b + 1, row),
            )
        };
        let (top_lo, top_hi, bottom_lo, bottom_hi) = (
            quad(0, 4, 0),
            quad(2, 6, 0),
            quad(0, 4, s.stride),
            quad(2, 6, s.stride),
        );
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
    };
    // SAFETY: this fn runs with AVX2.
    unsafe { for_each_block::<3, 24>(table, src, src_stride, 8, xy, code, out, block) };
}
