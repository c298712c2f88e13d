//! YUV 4:2:2 (UYVY = ROS `yuv422`, YUYV = ROS `yuv422_yuy2`), BT.601 video range, with OpenCV's
//! fixed-point constants (`ITUR_BT_601_*`, 20 fractional bits) so decoding matches
//! `cvtColor(COLOR_YUV2BGR_UYVY / _YUY2)` bit for bit.

const SHIFT: u32 = 20;
const HALF: i32 = 1 << (SHIFT - 1);
const CY: i32 = 1_220_542;
const CUB: i32 = 2_116_026;
const CUG: i32 = -409_993;
const CVG: i32 = -852_492;
const CVR: i32 = 1_673_527;
const CRY: i32 = 269_484;
const CGY: i32 = 528_482;
const CBY: i32 = 102_760;
const CRU: i32 = -155_188;
const CGU: i32 = -305_135;
const CBU: i32 = 460_324;
const CGV: i32 = -385_875;
const CBV: i32 = -74_448;

/// Byte offsets of Y0, U, Y1, V inside one 4-byte macropixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Packing {
    Uyvy,
    Yuy2,
}

impl Packing {
    #[inline(always)]
    fn offsets(self) -> [usize; 4] {
        match self {
            Packing::Uyvy => [1, 0, 3, 2],
            Packing::Yuy2 => [0, 1, 2, 3],
        }
    }
}

#[inline(always)]
fn sat(v: i32) -> u8 {
    (v >> SHIFT).clamp(0, 255) as u8
}

/// Per-band row buffers, so every loop below is contiguous and vectorizes; a direct
/// 4-to-6-byte loop does not.
struct Scratch {
    y: Vec<u8>,
    u: Vec<u8>,
    v: Vec<u8>,
    b: Vec<u8>,
    g: Vec<u8>,
    r: Vec<u8>,
}

/// One row: split into Y and pixel-repeated U and V planes, convert per pixel, interleave.
#[inline(always)]
fn decode_row<const UYVY: bool>(row: &[u8], s: &mut Scratch, out: &mut [u8]) {
    let [y0i, ui, y1i, vi] = if UYVY {
        Packing::Uyvy.offsets()
    } else {
        Packing::Yuy2.offsets()
    };
    let w = row.len() / 2;
    let (ys, us, vs) = (&mut s.y[..w], &mut s.u[..w], &mut s.v[..w]);
    let yoff = if UYVY { 1 } else { 0 };
    debug_assert_eq!((y0i % 2, y1i), (yoff, y0i + 2));
    for (y, px) in ys.iter_mut().zip(row.chunks_exact(2)) {
        *y = px[yoff];
    }
    // Chroma at half resolution first (a plain strided load), then each sample doubled.
    let (uh, vh) = (&mut s.b[..w / 2], &mut s.g[..w / 2]);
    for ((u, v), m) in uh.iter_mut().zip(vh.iter_mut()).zip(row.chunks_exact(4)) {
        *u = m[ui];
        *v = m[vi];
    }
    double(uh, us);
    double(vh, vs);
    let (b, g, r) = (&mut s.b[..w], &mut s.g[..w], &mut s.r[..w]);
    for x in 0..w {
        let u = us[x] as i32 - 128;
        let v = vs[x] as i32 - 128;
        let y = (ys[x] as i32 - 16).max(0) * CY + HALF;
        b[x] = sat(y + CUB * u);
        g[x] = sat(y + CVG * v + CUG * u);
        r[x] = sat(y + CVR * v);
    }
    let out = &mut out[..w * 3];
    for (x, px) in out.chunks_exact_mut(3).enumerate() {
        px[0] = b[x];
        px[1] = g[x];
        px[2] = r[x];
    }
}

/// `out[2i] = out[2i + 1] = half[i]`.
#[inline(always)]
fn double(half: &[u8], out: &mut [u8]) {
    let n = half.len();
    let out = &mut out[..2 * n];
    for i in 0..n {
        out[2 * i] = half[i];
        out[2 * i + 1] = half[i];
    }
}

/// Packed BGR from 4:2:2 rows (`width` even, `step >= 2 * width`).
pub(crate) fn to_bgr(
    src: &[u8],
    width: usize,
    height: usize,
    step: usize,
    packing: Packing,
) -> Vec<u8> {
    let mut out = crate::frame::alloc(width * height * 3);
    bgr_band(src, width, step, packing, 0, &mut out);
    out
}

multiversion! {
    fn bgr_band(src: &[u8], width: usize, step: usize, packing: Packing, first: usize, band: &mut [u8]) {
        let plane = || vec![0u8; width];
        let mut scratch = Scratch { y: plane(), u: plane(), v: plane(), b: plane(), g: plane(), r: plane() };
        for (i, out_row) in band.chunks_exact_mut((width * 3).max(1)).enumerate() {
            let s = (first + i) * step;
            let row = &src[s..s + width * 2];
            match packing {
                Packing::Uyvy => decode_row::<true>(row, &mut scratch, out_row),
                Packing::Yuy2 => decode_row::<false>(row, &mut scratch, out_row),
            }
        }
    }
}

/// Gray straight from Y: `(Y - 16) * 255 / 219`, the luma of the decoded BGR (the chroma terms
/// cancel in BT.601), so it agrees with decoding to BGR and then `to_gray` within a level except
/// where the BGR clips.
pub(crate) fn to_gray(
    src: &[u8],
    width: usize,
    height: usize,
    step: usize,
    packing: Packing,
) -> Vec<u8> {
    let yi = packing.offsets()[0];
    let mut out = crate::frame::alloc(width * height);
    for (y, out_row) in out.chunks_exact_mut(width.max(1)).enumerate() {
        let row = &src[y * step + yi..y * step + width * 2];
        for (o, &luma) in out_row.iter_mut().zip(row.iter().step_by(2)) {
            *o = sat((luma as i32 - 16).max(0) * CY + HALF);
        }
    }
    out
}

/// 4:2:2 from BGR (`width` even): Y per pixel, U and V from the mean of each pixel pair.
pub(crate) fn from_bgr(img: &crate::Image8, packing: Packing) -> Vec<u8> {
    let w = img.width() as usize;
    let [y0i, ui, y1i, vi] = packing.offsets();
    let mut out = vec![0u8; w * 2 * img.height() as usize];
    let bgr = crate::color::to_bgr(img);
    for (row, out_row) in bgr.rows().zip(out.chunks_exact_mut((w * 2).max(1))) {
        for (p, m) in row.chunks_exact(6).zip(out_row.chunks_exact_mut(4)) {
            let (b0, g0, r0) = (p[0] as i32, p[1] as i32, p[2] as i32);
            let (b1, g1, r1) = (p[3] as i32, p[4] as i32, p[5] as i32);
            let luma = |r: i32, g: i32, b: i32| {
                ((CRY * r + CGY * g + CBY * b + (16 << SHIFT) + HALF) >> SHIFT) as u8
            };
            let (r, g, b) = (r0 + r1, g0 + g1, b0 + b1);
            let chroma = |acc: i32| {
                ((acc + (128 << (SHIFT + 1)) + (1 << SHIFT)) >> (SHIFT + 1)).clamp(0, 255) as u8
            };
            m[y0i] = luma(r0, g0, b0);
            m[y1i] = luma(r1, g1, b1);
            m[ui] = chroma(CRU * r + CGU * g + CBU * b);
            m[vi] = chroma(CBU * r + CGV * g + CBV * b);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_levels_round_trip_through_uyvy() {
        for v in [0u8, 16, 100, 128, 235, 255] {
            let img = crate::Image8::from_vec(2, 1, 3, vec![v; 6]).unwrap();
            let packed = from_bgr(&img, Packing::Uyvy);
            assert_eq!(packed[0], 128);
            assert_eq!(packed[2], 128);
            let back = to_bgr(&packed, 2, 1, 4, Packing::Uyvy);
            assert!(back.iter().all(|&b| b.abs_diff(v) <= 1), "{v}: {back:?}");
            assert!(
                to_gray(&packed, 2, 1, 4, Packing::Uyvy)
                    .iter()
                    .all(|&b| b.abs_diff(v) <= 1)
            );
        }
    }
}
