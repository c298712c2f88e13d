//! Channel shuffles and BT.601 luma, with OpenCV's fixed-point weights so `to_gray` agrees with
//! `cvtColor(COLOR_BGR2GRAY)`.

use crate::Image8;

/// OpenCV's 15-bit BT.601 weights of `BGR2GRAY` for 8 bits (sum 2^15; its Bayer path uses 14).
const R2Y15: u32 = 9798;
const G2Y15: u32 = 19235;
const B2Y15: u32 = 3735;

#[inline(always)]
fn luma(b: u8, g: u8, r: u8) -> u8 {
    ((b as u32 * B2Y15 + g as u32 * G2Y15 + r as u32 * R2Y15 + (1 << 14)) >> 15) as u8
}

/// Gray from BGR with `(b*3735 + g*19235 + r*9798 + 2^14) >> 15`, as OpenCV's `BGR2GRAY` for 8 bits.
/// A gray image comes back as a cheap clone.
pub fn to_gray(img: &Image8) -> Image8 {
    if img.channels() == 1 {
        return img.clone();
    }
    let (w, h) = (img.width() as usize, img.height() as usize);
    Image8::from_packed(
        img.width(),
        img.height(),
        1,
        gray_from_rows(img.data(), w, h, img.stride(), 3, 0, 2),
    )
}

/// BGR from gray by replication; a BGR image comes back as a cheap clone.
pub fn to_bgr(img: &Image8) -> Image8 {
    if img.channels() == 3 {
        return img.clone();
    }
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut out = crate::frame::alloc(w * h * 3);
    for (row, out_row) in img.rows().zip(out.chunks_exact_mut((w * 3).max(1))) {
        for (&g, px) in row.iter().zip(out_row.chunks_exact_mut(3)) {
            px.copy_from_slice(&[g, g, g]);
        }
    }
    Image8::from_packed(img.width(), img.height(), 3, out)
}

/// Packed BGR bytes to packed gray.
pub(crate) fn bgr_to_gray_packed(bgr: &[u8], width: usize, height: usize) -> Vec<u8> {
    gray_from_rows(bgr, width, height, width * 3, 3, 0, 2)
}

/// Gray from rows of 3- or 4-byte pixels whose red byte is at `r` and blue at `b` (green at 1).
pub(crate) fn gray_from_rows(
    src: &[u8],
    width: usize,
    height: usize,
    step: usize,
    bpp: usize,
    b: usize,
    r: usize,
) -> Vec<u8> {
    debug_assert!(matches!((bpp, b, r), (3 | 4, 0, 2) | (3 | 4, 2, 0)));
    let mut out = crate::frame::alloc(width * height);
    gray_band(src, width, step, bpp, b == 0, 0, &mut out);
    out
}

multiversion! {
    fn gray_band(src: &[u8], width: usize, step: usize, bpp: usize, bgr: bool, first: usize, band: &mut [u8]) {
        match (bpp, bgr) {
            (3, true) => gray_rows_as::<3, 0, 2>(src, width, step, first, band),
            (3, false) => gray_rows_as::<3, 2, 0>(src, width, step, first, band),
            (_, true) => gray_rows_as::<4, 0, 2>(src, width, step, first, band),
            (_, false) => gray_rows_as::<4, 2, 0>(src, width, step, first, band),
        }
    }
}

/// Monomorphized per layout so the pixel loop has constant offsets and vectorizes.
#[inline(always)]
fn gray_rows_as<const BPP: usize, const B: usize, const R: usize>(
    src: &[u8],
    width: usize,
    step: usize,
    first: usize,
    band: &mut [u8],
) {
    for (i, out_row) in band.chunks_exact_mut(width.max(1)).enumerate() {
        let s = (first + i) * step;
        let row = &src[s..s + width * BPP];
        for (px, g) in row.chunks_exact(BPP).zip(out_row.iter_mut()) {
            *g = luma(px[B], px[1], px[R]);
        }
    }
}

/// Packed BGR from rows of 3- or 4-byte pixels whose red byte is at `r` and blue at `b`.
pub(crate) fn bgr_from_rows(
    src: &[u8],
    width: usize,
    height: usize,
    step: usize,
    bpp: usize,
    b: usize,
    r: usize,
) -> Vec<u8> {
    debug_assert!(matches!((bpp, b, r), (3 | 4, 0, 2) | (3 | 4, 2, 0)));
    let mut out = crate::frame::alloc(width * height * 3);
    bgr_band(src, width, step, bpp, b == 0, 0, &mut out);
    out
}

multiversion! {
    fn bgr_band(src: &[u8], width: usize, step: usize, bpp: usize, bgr: bool, first: usize, band: &mut [u8]) {
        match (bpp, bgr) {
            (3, true) => bgr_rows_as::<3, 0, 2>(src, width, step, first, band),
            (3, false) => bgr_rows_as::<3, 2, 0>(src, width, step, first, band),
            (_, true) => bgr_rows_as::<4, 0, 2>(src, width, step, first, band),
            (_, false) => bgr_rows_as::<4, 2, 0>(src, width, step, first, band),
        }
    }
}

#[inline(always)]
fn bgr_rows_as<const BPP: usize, const B: usize, const R: usize>(
    src: &[u8],
    width: usize,
    step: usize,
    first: usize,
    band: &mut [u8],
) {
    for (i, out_row) in band.chunks_exact_mut((width * 3).max(1)).enumerate() {
        let s = (first + i) * step;
        let row = &src[s..s + width * BPP];
        if BPP == 3 && B == 0 {
            out_row.copy_from_slice(row);
            continue;
        }
        for (px, o) in row.chunks_exact(BPP).zip(out_row.chunks_exact_mut(3)) {
            o[0] = px[B];
            o[1] = px[1];
            o[2] = px[R];
        }
    }
}

/// Rows of `width` bytes at `step` packed together.
pub(crate) fn pack_rows(src: &[u8], row_bytes: usize, height: usize, step: usize) -> Vec<u8> {
    if step == row_bytes {
        return src[..row_bytes * height].to_vec();
    }
    let mut out = Vec::with_capacity(row_bytes * height);
    for y in 0..height {
        out.extend_from_slice(&src[y * step..y * step + row_bytes]);
    }
    out
}

/// 16-bit gray to 8 bits as `round(v / 257)`, so full scale maps to full scale and the 8-bit
/// values encoded as `v * 257` come back exactly.
pub(crate) fn mono16_to_gray(
    src: &[u8],
    width: usize,
    height: usize,
    step: usize,
    big_endian: bool,
) -> Vec<u8> {
    let mut out = crate::frame::alloc(width * height);
    for (y, out_row) in out.chunks_exact_mut(width.max(1)).enumerate() {
        let row = &src[y * step..y * step + width * 2];
        for (px, o) in row.chunks_exact(2).zip(out_row.iter_mut()) {
            let v = if big_endian {
                u16::from_be_bytes([px[0], px[1]])
            } else {
                u16::from_le_bytes([px[0], px[1]])
            };
            *o = ((v as u32 + 128) / 257) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gray_weights_are_opencvs() {
        let img = Image8::from_vec(
            4,
            1,
            3,
            vec![255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255],
        )
        .unwrap();
        // 255*3735/32768 = 29.07, 255*19235/32768 = 149.69, 255*9798/32768 = 76.25.
        assert_eq!(to_gray(&img).data(), &[29, 150, 76, 255]);
    }

    #[test]
    fn mono16_scaling_round_trips_8_bit_values() {
        for v in 0..=255u16 {
            let x = v * 257;
            assert_eq!(
                mono16_to_gray(&x.to_le_bytes(), 1, 1, 2, false),
                vec![v as u8]
            );
            assert_eq!(
                mono16_to_gray(&x.to_be_bytes(), 1, 1, 2, true),
                vec![v as u8]
            );
        }
        assert_eq!(mono16_to_gray(&[0xff, 0xff], 1, 1, 2, false), vec![255]);
    }
}
