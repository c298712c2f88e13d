//! Bilinear demosaicing of 8-bit Bayer mosaics, bit-exact with OpenCV's `cvtColor` bilinear
//! `COLOR_Bayer*2BGR` (and its scalar `COLOR_Bayer*2GRAY`), borders included: like OpenCV, the
//! outermost rows and columns repeat their inner neighbours. The gray path computes luma straight
//! from the mosaic sums (no colour intermediate), as OpenCV's scalar code does.
//!
//! The row kernels are plain index loops over exact-length slices, planar and branch-free, so
//! that LLVM drops the bounds checks and vectorizes them (`multiversion!` adds an AVX2 build).

/// The four 2x2 Bayer layouts, named as ROS names them (top-left pixel first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BayerPattern {
    /// Top-left block `R G / G B` (`bayer_rggb8`).
    Rggb,
    /// Top-left block `B G / G R` (`bayer_bggr8`).
    Bggr,
    /// Top-left block `G B / R G` (`bayer_gbrg8`).
    Gbrg,
    /// Top-left block `G R / B G` (`bayer_grbg8`).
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

    /// The letters of OpenCV's legacy `COLOR_Bayer??2BGR` code for this layout. They are shifted
    /// by one pixel from ROS names: ROS `bayer_rggb8` is `COLOR_BayerBG2BGR` (which OpenCV 5 also
    /// spells `COLOR_BayerRGGB2BGR`).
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

/// Per-band row buffers: the planar channels of one output row stay in L1 before they are
/// interleaved, which keeps every loop contiguous (vectorizable) and branch-free.
struct Scratch {
    vs: Vec<u16>,
    /// All ones at green sites of rows whose greens sit at even (resp. odd) columns.
    green_even: Vec<u16>,
    green_odd: Vec<u16>,
    c: Vec<u8>,
    g: Vec<u8>,
    o: Vec<u8>,
}

impl Scratch {
    fn new(width: usize) -> Self {
        let green_even: Vec<u16> = (0..width)
            .map(|x| if x % 2 == 0 { u16::MAX } else { 0 })
            .collect();
        let green_odd = green_even.iter().map(|m| !m).collect();
        Self {
            vs: vec![0; width],
            green_even,
            green_odd,
            c: vec![0; width],
            g: vec![0; width],
            o: vec![0; width],
        }
    }
}

/// The three rows around output row `y` (`1 <= y < height - 1`), each exactly `width` long.
#[inline(always)]
fn rows3(src: &[u8], y: usize, width: usize, step: usize) -> (&[u8], &[u8], &[u8]) {
    let row = |r: usize| &src[r * step..r * step + width];
    (row(y - 1), row(y), row(y + 1))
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
    let mut out = crate::frame::alloc(width * height * 3);
    if width < 3 || height < 3 {
        small_to_bgr(src, width, height, step, pattern, &mut out);
        return out;
    }
    let row_out = width * 3;
    bgr_band(
        src,
        width,
        step,
        pattern,
        1,
        &mut out[row_out..row_out * (height - 1)],
    );
    replicate_edge_rows(&mut out, row_out, height);
    out
}

multiversion! {
    /// Interior output rows `first..` of a BGR demosaic into `band`.
    fn bgr_band(src: &[u8], width: usize, step: usize, pattern: BayerPattern, first: usize, band: &mut [u8]) {
        let mut s = Scratch::new(width);
        for (i, out_row) in band.chunks_exact_mut((width * 3).max(1)).enumerate() {
            let y = first + i;
            let (above, cur, below) = rows3(src, y, width, step);
            let k = pattern.row_kind(y);
            let mask = if k.green_even { &s.green_even } else { &s.green_odd };
            planar_row(above, cur, below, mask, &mut s.vs, &mut s.c, &mut s.g, &mut s.o);
            let (b, r) = if k.red { (&s.o, &s.c) } else { (&s.c, &s.o) };
            interleave(b, &s.g, r, out_row);
        }
    }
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
    let mut out = crate::frame::alloc(width * height);
    gray_band(
        src,
        width,
        step,
        pattern,
        1,
        &mut out[width..width * (height - 1)],
    );
    replicate_edge_rows(&mut out, width, height);
    out
}

multiversion! {
    /// Interior output rows `first..` of a gray demosaic into `band`.
    fn gray_band(src: &[u8], width: usize, step: usize, pattern: BayerPattern, first: usize, band: &mut [u8]) {
        let mut vs = vec![0u16; width];
        let green_even: Vec<u32> = (0..width).map(|x| if x % 2 == 0 { u32::MAX } else { 0 }).collect();
        let green_odd: Vec<u32> = green_even.iter().map(|m| !m).collect();
        for (i, out_row) in band.chunks_exact_mut(width.max(1)).enumerate() {
            let y = first + i;
            let (above, cur, below) = rows3(src, y, width, step);
            let k = pattern.row_kind(y);
            let mask = if k.green_even { &green_even } else { &green_odd };
            let (wc, wo) = if k.red { (R2Y, B2Y) } else { (B2Y, R2Y) };
            gray_row(above, cur, below, mask, wc, wo, &mut vs, out_row);
        }
    }
}

fn replicate_edge_rows(out: &mut [u8], row: usize, height: usize) {
    out.copy_within(row..2 * row, 0);
    out.copy_within((height - 2) * row..(height - 1) * row, (height - 1) * row);
}

/// One interior row as planes: `c` this row's non-green colour, `g` green, `o` the other colour.
/// Columns 1..w-1 follow the bilinear kernel; the end columns repeat their inner neighbours.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn planar_row(
    above: &[u8],
    cur: &[u8],
    below: &[u8],
    green: &[u16],
    vs: &mut [u16],
    c: &mut [u8],
    g: &mut [u8],
    o: &mut [u8],
) {
    let w = cur.len();
    let (above, below, green, vs) = (&above[..w], &below[..w], &green[..w], &mut vs[..w]);
    let (c, g, o) = (&mut c[..w], &mut g[..w], &mut o[..w]);
    for x in 0..w {
        vs[x] = above[x] as u16 + below[x] as u16;
    }
    for x in 1..w - 1 {
        let m = green[x];
        let own = cur[x] as u16;
        let hs = cur[x - 1] as u16 + cur[x + 1] as u16;
        let v = vs[x];
        let ds = vs[x - 1] + vs[x + 1];
        // Green site: its row colour from the horizontal pair, the other from the vertical pair.
        // Colour site: green from the four edge neighbours, the other colour from the diagonals.
        let (c_green, o_green) = ((hs + 1) >> 1, (v + 1) >> 1);
        let (g_colour, o_colour) = ((hs + v + 2) >> 2, (ds + 2) >> 2);
        c[x] = ((c_green & m) | (own & !m)) as u8;
        g[x] = ((own & m) | (g_colour & !m)) as u8;
        o[x] = ((o_green & m) | (o_colour & !m)) as u8;
    }
    for p in [&mut *c, &mut *g, &mut *o] {
        p[0] = p[1];
        p[w - 1] = p[w - 2];
    }
}

#[inline(always)]
fn interleave(b: &[u8], g: &[u8], r: &[u8], out: &mut [u8]) {
    let w = b.len();
    let (g, r, out) = (&g[..w], &r[..w], &mut out[..w * 3]);
    for (x, px) in out.chunks_exact_mut(3).enumerate() {
        px[0] = b[x];
        px[1] = g[x];
        px[2] = r[x];
    }
}

/// One interior gray row; `wc`/`wo` weigh this row's colour and the other one.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gray_row(
    above: &[u8],
    cur: &[u8],
    below: &[u8],
    green: &[u32],
    wc: u32,
    wo: u32,
    vs: &mut [u16],
    out: &mut [u8],
) {
    let w = cur.len();
    let (above, below, green, vs, out) = (
        &above[..w],
        &below[..w],
        &green[..w],
        &mut vs[..w],
        &mut out[..w],
    );
    for x in 0..w {
        vs[x] = above[x] as u16 + below[x] as u16;
    }
    for x in 1..w - 1 {
        let m = green[x];
        let own = cur[x] as u32;
        let hs = cur[x - 1] as u32 + cur[x + 1] as u32;
        let v = vs[x] as u32;
        let ds = vs[x - 1] as u32 + vs[x + 1] as u32;
        // Luma of the bilinear colours before their rounding, scaled by 2^16 for both site kinds.
        let at_green = hs * (2 * wc) + v * (2 * wo) + own * (4 * G2Y);
        let at_colour = own * (4 * wc) + (hs + v) * G2Y + ds * wo;
        let acc = (at_green & m) | (at_colour & !m);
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
