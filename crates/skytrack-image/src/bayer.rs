//! Bilinear demosaicing of 8-bit Bayer mosaics, bit-exact with OpenCV's `cvtColor` bilinear
//! `COLOR_Bayer*2BGR` (and its scalar `COLOR_Bayer*2GRAY`), borders included: like OpenCV, the
//! outermost rows and columns repeat their inner neighbours. The gray path computes luma straight
//! from the mosaic sums (no colour intermediate), as OpenCV's scalar code does.
//!
//! The row kernels are plain index loops over exact-length slices so that LLVM drops the bounds
//! checks and vectorizes them; [`dispatch`] compiles them a second time with AVX2 enabled and picks
//! that copy at run time where the CPU has it.

/// The four 2x2 Bayer layouts, named as ROS names them (top-left pixel first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BayerPattern {
    Rggb,
    Bggr,
    Gbrg,
    Grbg,
}

/// OpenCV's fixed-point BT.601 luma weights (`R2Y`, `G2Y`, `B2Y`, sum 2^14).
pub(crate) const R2Y: u32 = 4899;
pub(crate) const G2Y: u32 = 9617;
pub(crate) const B2Y: u32 = 1868;

/// One mosaic row: which non-green colour it carries and where its greens are.
#[derive(Debug, Clone, Copy)]
struct RowKind {
    red: bool,
    green_even: bool,
}

impl BayerPattern {
    /// The ROS encoding name, e.g. `bayer_rggb8`.
    pub fn encoding(self) -> &'static str {
        match self {
            BayerPattern::Rggb => "bayer_rggb8",
            BayerPattern::Bggr => "bayer_bggr8",
            BayerPattern::Gbrg => "bayer_gbrg8",
            BayerPattern::Grbg => "bayer_grbg8",
        }
    }

    /// The pattern of a ROS encoding name, if it is an 8-bit Bayer one.
    pub fn from_encoding(encoding: &str) -> Option<Self> {
        match encoding {
            "bayer_rggb8" => Some(BayerPattern::Rggb),
            "bayer_bggr8" => Some(BayerPattern::Bggr),
            "bayer_gbrg8" => Some(BayerPattern::Gbrg),
            "bayer_grbg8" => Some(BayerPattern::Grbg),
            _ => None,
        }
    }

    /// The OpenCV 5 `cvtColor` code suffix for this layout. OpenCV's older names are shifted by one
    /// pixel: ROS `bayer_rggb8` is `COLOR_BayerBG2BGR` (= `COLOR_BayerRGGB2BGR` in OpenCV >= 5).
    pub fn opencv_legacy_name(self) -> &'static str {
        match self {
            BayerPattern::Rggb => "BG",
            BayerPattern::Bggr => "RG",
            BayerPattern::Gbrg => "GR",
            BayerPattern::Grbg => "GB",
        }
    }

    fn row_kind(self, y: usize) -> RowKind {
        let (red0, green_even0) = match self {
            BayerPattern::Rggb => (true, false),
            BayerPattern::Bggr => (false, false),
            BayerPattern::Gbrg => (false, true),
            BayerPattern::Grbg => (true, true),
        };
        if y.is_multiple_of(2) {
            RowKind {
                red: red0,
                green_even: green_even0,
            }
        } else {
            RowKind {
                red: !red0,
                green_even: !green_even0,
            }
        }
    }

    /// The BGR channel index (0 = B, 1 = G, 2 = R) sampled at pixel (x, y).
    pub fn channel_at(self, x: usize, y: usize) -> usize {
        let k = self.row_kind(y);
        if x.is_multiple_of(2) == k.green_even {
            1
        } else if k.red {
            2
        } else {
            0
        }
    }
}

/// Runs `f` compiled with AVX2 where the CPU has it, else the baseline build of the same code.
#[inline(always)]
pub(crate) fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU was just checked to support AVX2.
            return unsafe { with_avx2(f) };
        }
    }
    f()
}

/// Demosaics a `width x height` mosaic whose rows start every `step` bytes into packed BGR.
/// The caller guarantees `src.len() >= step * (height - 1) + width` and `step >= width`.
pub(crate) fn to_bgr(
    src: &[u8],
    width: usize,
    height: usize,
    step: usize,
    pattern: BayerPattern,
) -> Vec<u8> {
    let mut out = vec![0u8; width * height * 3];
    if width < 3 || height < 3 {
        small_to_bgr(src, width, height, step, pattern, &mut out);
        return out;
    }
    let row_out = width * 3;
    crate::par::for_each_band(
        &mut out[row_out..row_out * (height - 1)],
        row_out,
        |y0, band| {
            dispatch(|| {
                let mut vs = vec![0u16; width];
                for (i, out_row) in band.chunks_exact_mut(row_out).enumerate() {
                    let y = y0 + 1 + i;
                    let above = &src[(y - 1) * step..(y - 1) * step + width];
                    let cur = &src[y * step..y * step + width];
                    let below = &src[(y + 1) * step..(y + 1) * step + width];
                    let k = pattern.row_kind(y);
                    match (k.red, k.green_even) {
                        (true, true) => bgr_row::<true, true>(above, cur, below, &mut vs, out_row),
                        (true, false) => {
                            bgr_row::<true, false>(above, cur, below, &mut vs, out_row)
                        }
                        (false, true) => {
                            bgr_row::<false, true>(above, cur, below, &mut vs, out_row)
                        }
                        (false, false) => {
                            bgr_row::<false, false>(above, cur, below, &mut vs, out_row)
                        }
                    }
                }
            })
        },
    );
    replicate_edge_rows(&mut out, row_out, height);
    out
}

/// Like [`to_bgr`], straight to BT.601 gray with OpenCV's `Bayer2Gray` fixed-point weights.
pub(crate) fn to_gray(
    src: &[u8],
    width: usize,
    height: usize,
    step: usize,
    pattern: BayerPattern,
) -> Vec<u8> {
    if width < 3 || height < 3 {
        let mut bgr = vec![0u8; width * height * 3];
        small_to_bgr(src, width, height, step, pattern, &mut bgr);
        return crate::color::bgr_to_gray_packed(&bgr, width, height);
    }
    let mut out = vec![0u8; width * height];
    crate::par::for_each_band(&mut out[width..width * (height - 1)], width, |y0, band| {
        dispatch(|| {
            let mut vs = vec![0u16; width];
            for (i, out_row) in band.chunks_exact_mut(width).enumerate() {
                let y = y0 + 1 + i;
                let above = &src[(y - 1) * step..(y - 1) * step + width];
                let cur = &src[y * step..y * step + width];
                let below = &src[(y + 1) * step..(y + 1) * step + width];
                let k = pattern.row_kind(y);
                match (k.red, k.green_even) {
                    (true, true) => gray_row::<true, true>(above, cur, below, &mut vs, out_row),
                    (true, false) => gray_row::<true, false>(above, cur, below, &mut vs, out_row),
                    (false, true) => gray_row::<false, true>(above, cur, below, &mut vs, out_row),
                    (false, false) => gray_row::<false, false>(above, cur, below, &mut vs, out_row),
                }
            }
        })
    });
    replicate_edge_rows(&mut out, width, height);
    out
}

fn replicate_edge_rows(out: &mut [u8], row: usize, height: usize) {
    out.copy_within(row..2 * row, 0);
    out.copy_within((height - 2) * row..(height - 1) * row, (height - 1) * row);
}

/// One interior output row (columns 1..w-1 computed, the two end pixels copied inwards).
/// `RED`: this row's non-green colour is red; `GREEN_EVEN`: greens sit at even columns.
#[inline(always)]
fn bgr_row<const RED: bool, const GREEN_EVEN: bool>(
    above: &[u8],
    cur: &[u8],
    below: &[u8],
    vs: &mut [u16],
    out: &mut [u8],
) {
    let w = cur.len();
    let (above, below, vs, out) = (&above[..w], &below[..w], &mut vs[..w], &mut out[..w * 3]);
    for x in 0..w {
        vs[x] = above[x] as u16 + below[x] as u16;
    }
    let (ci, oi) = if RED { (2, 0) } else { (0, 2) };
    for x in 1..w - 1 {
        let own = cur[x] as u16;
        let hs = cur[x - 1] as u16 + cur[x + 1] as u16;
        let v = vs[x];
        let ds = vs[x - 1] + vs[x + 1];
        let green = ((x & 1) == 0) == GREEN_EVEN;
        // Green site: its row colour from the horizontal pair, the other from the vertical pair.
        // Colour site: green from the four edge neighbours, the other colour from the diagonals.
        let (c, g, o) = if green {
            (((hs + 1) >> 1) as u8, own as u8, ((v + 1) >> 1) as u8)
        } else {
            (own as u8, ((hs + v + 2) >> 2) as u8, ((ds + 2) >> 2) as u8)
        };
        let px = &mut out[x * 3..x * 3 + 3];
        px[ci] = c;
        px[1] = g;
        px[oi] = o;
    }
    out.copy_within(3..6, 0);
    out.copy_within((w - 2) * 3..(w - 1) * 3, (w - 1) * 3);
}

#[inline(always)]
fn gray_row<const RED: bool, const GREEN_EVEN: bool>(
    above: &[u8],
    cur: &[u8],
    below: &[u8],
    vs: &mut [u16],
    out: &mut [u8],
) {
    let w = cur.len();
    let (above, below, vs, out) = (&above[..w], &below[..w], &mut vs[..w], &mut out[..w]);
    for x in 0..w {
        vs[x] = above[x] as u16 + below[x] as u16;
    }
    let (wc, wo) = if RED { (R2Y, B2Y) } else { (B2Y, R2Y) };
    for x in 1..w - 1 {
        let own = cur[x] as u32;
        let hs = cur[x - 1] as u32 + cur[x + 1] as u32;
        let v = vs[x] as u32;
        let ds = vs[x - 1] as u32 + vs[x + 1] as u32;
        let green = ((x & 1) == 0) == GREEN_EVEN;
        // Luma of the bilinear colours before their rounding, scaled by 2^16 for both site kinds.
        let acc = if green {
            hs * (2 * wc) + v * (2 * wo) + own * (4 * G2Y)
        } else {
            own * (4 * wc) + (hs + v) * G2Y + ds * wo
        };
        out[x] = ((acc + (1 << 15)) >> 16) as u8;
    }
    out[0] = out[1];
    out[w - 1] = out[w - 2];
}

/// Mosaics narrower or shorter than 3 pixels have no interior; each channel there is the mean of
/// the samples of that colour in the clipped 3x3 neighbourhood (0 where there is none).
fn small_to_bgr(
    src: &[u8],
    width: usize,
    height: usize,
    step: usize,
    pattern: BayerPattern,
    out: &mut [u8],
) {
    for y in 0..height {
        for x in 0..width {
            let mut sum = [0u32; 3];
            let mut n = [0u32; 3];
            for ny in y.saturating_sub(1)..(y + 2).min(height) {
                for nx in x.saturating_sub(1)..(x + 2).min(width) {
                    let ch = pattern.channel_at(nx, ny);
                    sum[ch] += src[ny * step + nx] as u32;
                    n[ch] += 1;
                }
            }
            let own = pattern.channel_at(x, y);
            for ch in 0..3 {
                out[(y * width + x) * 3 + ch] = if ch == own {
                    src[y * step + x]
                } else {
                    (sum[ch] + n[ch] / 2).checked_div(n[ch]).unwrap_or(0) as u8
                };
            }
        }
    }
}

/// Samples packed BGR (or gray, replicated) into a mosaic of `pattern`.
pub(crate) fn mosaic(img: &crate::Image8, pattern: BayerPattern) -> Vec<u8> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut out = vec![0u8; w * h];
    for (y, (row, out_row)) in img.rows().zip(out.chunks_exact_mut(w.max(1))).enumerate() {
        if img.channels() == 1 {
            out_row.copy_from_slice(row);
            continue;
        }
        let (c0, c1) = (pattern.channel_at(0, y), pattern.channel_at(1, y));
        for (pair, px) in out_row.chunks_mut(2).zip(row.chunks(6)) {
            pair[0] = px[c0];
            if let (Some(o), Some(p)) = (pair.get_mut(1), px.get(3 + c1)) {
                *o = *p;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_layouts_follow_ros_names() {
        let rgb = |p: BayerPattern| {
            [
                p.channel_at(0, 0),
                p.channel_at(1, 0),
                p.channel_at(0, 1),
                p.channel_at(1, 1),
            ]
        };
        assert_eq!(rgb(BayerPattern::Rggb), [2, 1, 1, 0]);
        assert_eq!(rgb(BayerPattern::Bggr), [0, 1, 1, 2]);
        assert_eq!(rgb(BayerPattern::Gbrg), [1, 0, 2, 1]);
        assert_eq!(rgb(BayerPattern::Grbg), [1, 2, 0, 1]);
    }

    #[test]
    fn flat_colour_survives_mosaic_and_demosaic() {
        for pattern in [
            BayerPattern::Rggb,
            BayerPattern::Bggr,
            BayerPattern::Gbrg,
            BayerPattern::Grbg,
        ] {
            for (w, h) in [(1, 1), (2, 5), (7, 3), (8, 6)] {
                let px = [30u8, 140, 220];
                let bgr: Vec<u8> = (0..w * h).flat_map(|_| px).collect();
                let img = crate::Image8::from_vec(w as u32, h as u32, 3, bgr).unwrap();
                let m = mosaic(&img, pattern);
                let back = to_bgr(&m, w, h, w, pattern);
                for (i, p) in back.chunks_exact(3).enumerate() {
                    // Tiny images lack some colours near the corners; only check where all exist.
                    if w >= 3 && h >= 3 {
                        assert_eq!(p, px, "{pattern:?} {w}x{h} pixel {i}");
                    }
                }
                if w >= 3 && h >= 3 {
                    let gray = to_gray(&m, w, h, w, pattern);
                    let want = crate::color::bgr_to_gray_packed(&px, 1, 1)[0];
                    assert!(
                        gray.iter().all(|&g| g.abs_diff(want) <= 1),
                        "{pattern:?} {gray:?} vs {want}"
                    );
                }
            }
        }
    }
}
