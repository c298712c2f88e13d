//! Our conversions against OpenCV's `cvtColor` (tests/python/image_opencv.py), on random and
//! structured images. Tolerances, and why:
//! - Bayer -> BGR: exact, borders included (we follow OpenCV's bilinear kernel and its border rule:
//!   the outer rows and columns repeat their inner neighbours).
//! - Bayer -> gray: exact, borders included (we compute OpenCV's `Bayer2Gray` fixed-point sum).
//! - BGR -> gray, UYVY/YUY2 -> BGR: exact (same fixed-point constants).
//! - UYVY/YUY2 -> gray: we read luma from Y directly; within 1 level of OpenCV's BGR then gray where
//!   the BGR does not clip (smooth in-gamut content).
//! - BGR -> UYVY/YUY2 (encoding): within 1 level, under 5% of bytes off. Both average each pixel
//!   pair's chroma; we use 20-bit fixed point, OpenCV's SIMD `BGR2YUV_UYVY` rounds Y, U and V a
//!   little differently (about 1% of Y bytes and 1-8% of U/V bytes differ by 1).
//! - JPEG decode: different decoders (zune-jpeg vs libjpeg-turbo) may round the IDCT and chroma
//!   upsampling differently: mean difference under 1 level, maximum under 12.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use skytrack_image::{
    BayerPattern, CompressedFormat, Image8, Target, decode_compressed, decode_image, encode_image,
};

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u8 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 32) as u8
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next()).collect()
    }
}

/// Smooth gradients with a few hard edges: a scene-like image with no clipping in 4:2:2.
fn structured_bgr(w: u32, h: u32) -> Image8 {
    let mut data = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        for x in 0..w {
            let edge = if (x / 16 + y / 16) % 2 == 0 { 40 } else { 0 };
            data.push((60 + (x * 120 / w.max(1)) + edge) as u8);
            data.push((50 + (y * 130 / h.max(1)) + edge) as u8);
            data.push((70 + ((x + y) * 100 / (w + h)) + edge) as u8);
        }
    }
    Image8::from_vec(w, h, 3, data).unwrap()
}

/// Runs every `(op, width, height, input)` through the OpenCV peer; returns the outputs in order.
fn opencv(cases: &[(String, u32, u32, Vec<u8>)]) -> Vec<Vec<u8>> {
    let dir = tempfile::tempdir().unwrap();
    let mut manifest = String::new();
    for (i, (op, w, h, input)) in cases.iter().enumerate() {
        let src = dir.path().join(format!("{i}.in"));
        let dst = dir.path().join(format!("{i}.out"));
        std::fs::write(&src, input).unwrap();
        manifest.push_str(&format!(
            "{op} {w} {h} {} {}\n",
            src.display(),
            dst.display()
        ));
    }
    let path = dir.path().join("manifest.txt");
    std::fs::write(&path, manifest).unwrap();
    let stdout = skytrack_pypeer::run_stdout("image_opencv.py", &[path.to_str().unwrap()]);
    assert!(
        stdout.starts_with("opencv "),
        "unexpected peer output {stdout:?}"
    );
    (0..cases.len())
        .map(|i| std::fs::read(dir.path().join(format!("{i}.out"))).unwrap())
        .collect()
}

/// Maximum absolute difference and the count of differing bytes.
fn diff(ours: &[u8], theirs: &[u8], what: &str) -> (u8, usize) {
    assert_eq!(ours.len(), theirs.len(), "{what}: output sizes differ");
    let max = ours
        .iter()
        .zip(theirs)
        .map(|(a, b)| a.abs_diff(*b))
        .max()
        .unwrap_or(0);
    let n = ours.iter().zip(theirs).filter(|(a, b)| a != b).count();
    (max, n)
}

fn raw(encoding: &str, w: u32, h: u32, data: Vec<u8>) -> skytrack_msgs::sensor_msgs::Image {
    let bpp = if encoding.starts_with("bayer") { 1 } else { 2 };
    skytrack_msgs::sensor_msgs::Image {
        width: w,
        height: h,
        encoding: encoding.into(),
        step: w * bpp,
        data,
        ..Default::default()
    }
}

const PATTERNS: [BayerPattern; 4] = [
    BayerPattern::Rggb,
    BayerPattern::Bggr,
    BayerPattern::Gbrg,
    BayerPattern::Grbg,
];

#[test]
fn bayer_matches_opencv() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut cases = Vec::new();
    let mut inputs = Vec::new();
    for pattern in PATTERNS {
        let p = &pattern.encoding()[6..10];
        for (w, h) in [(640u32, 480u32), (37, 23), (3, 3), (6, 5), (128, 4)] {
            let structured = encode_image(&structured_bgr(w, h), pattern.encoding())
                .unwrap()
                .data;
            for (kind, mosaic) in [
                ("random", rng.bytes((w * h) as usize)),
                ("structured", structured),
            ] {
                cases.push((format!("bayer_bgr:{p}"), w, h, mosaic.clone()));
                cases.push((format!("bayer_gray:{p}"), w, h, mosaic.clone()));
                inputs.push((pattern, kind, w, h, mosaic));
            }
        }
    }
    // The legacy OpenCV names documented by `opencv_legacy_name` select the same kernels.
    let base = cases.len();
    let legacy: Vec<_> = PATTERNS
        .iter()
        .map(|p| {
            let mosaic = rng.bytes(64 * 48);
            cases.push((
                format!("bayer_bgr:{}", p.opencv_legacy_name()),
                64,
                48,
                mosaic.clone(),
            ));
            (*p, mosaic)
        })
        .collect();
    let theirs = opencv(&cases);
    for (j, (pattern, mosaic)) in legacy.into_iter().enumerate() {
        let ours = decode_image(
            &raw(pattern.encoding(), 64, 48, mosaic),
            "/test",
            Target::Bgr,
        )
        .unwrap();
        let name = pattern.opencv_legacy_name();
        assert_eq!(
            ours.data(),
            &theirs[base + j][..],
            "{pattern:?} vs COLOR_Bayer{name}2BGR"
        );
    }
    for (i, (pattern, kind, w, h, mosaic)) in inputs.into_iter().enumerate() {
        let msg = raw(pattern.encoding(), w, h, mosaic);
        let what = format!("{pattern:?} {kind} {w}x{h}");
        let bgr = decode_image(&msg, "/test", Target::Bgr).unwrap();
        let (max, n) = diff(bgr.data(), &theirs[2 * i], &format!("{what} to BGR"));
        assert_eq!(
            (max, n),
            (0, 0),
            "{what} to BGR: max difference {max}, {n} bytes differ"
        );
        let gray = decode_image(&msg, "/test", Target::Gray).unwrap();
        let (max, n) = diff(gray.data(), &theirs[2 * i + 1], &format!("{what} to gray"));
        assert_eq!(
            (max, n),
            (0, 0),
            "{what} to gray: max difference {max}, {n} pixels differ"
        );
    }
}

#[test]
fn bgr_to_gray_matches_opencv() {
    let mut rng = Rng(7);
    let images = [
        Image8::from_vec(641, 479, 3, rng.bytes(641 * 479 * 3)).unwrap(),
        structured_bgr(320, 240),
    ];
    let cases: Vec<_> = images
        .iter()
        .map(|i| {
            (
                "bgr2gray".to_string(),
                i.width(),
                i.height(),
                i.data().to_vec(),
            )
        })
        .collect();
    let theirs = opencv(&cases);
    for (img, theirs) in images.iter().zip(&theirs) {
        let (max, n) = diff(skytrack_image::to_gray(img).data(), theirs, "bgr to gray");
        assert_eq!(
            (max, n),
            (0, 0),
            "bgr to gray {}x{}",
            img.width(),
            img.height()
        );
    }
}

#[test]
fn yuv422_matches_opencv() {
    let mut rng = Rng(11);
    let (w, h) = (640u32, 480u32);
    let mut cases = Vec::new();
    let mut checks = Vec::new();
    for (enc, arg) in [("yuv422", "uyvy"), ("yuv422_yuy2", "yuy2")] {
        let random = rng.bytes((w * h * 2) as usize);
        let smooth = encode_image(&structured_bgr(w, h), enc).unwrap().data;
        cases.push((format!("yuv2bgr:{arg}"), w, h, random.clone()));
        cases.push((format!("yuv2bgr:{arg}"), w, h, smooth.clone()));
        cases.push((format!("yuv2bgr2gray:{arg}"), w, h, smooth.clone()));
        let src = structured_bgr(w, h);
        cases.push((format!("bgr2yuv:{arg}"), w, h, src.data().to_vec()));
        checks.push((enc, random, smooth, src));
    }
    let theirs = opencv(&cases);
    for (i, (enc, random, smooth, src)) in checks.into_iter().enumerate() {
        let t = &theirs[4 * i..4 * i + 4];
        for (kind, data, theirs) in [("random", random, &t[0]), ("smooth", smooth.clone(), &t[1])] {
            let ours = decode_image(&raw(enc, w, h, data), "/test", Target::Bgr).unwrap();
            let (max, n) = diff(ours.data(), theirs, enc);
            assert_eq!((max, n), (0, 0), "{enc} {kind} to BGR");
        }
        let gray = decode_image(&raw(enc, w, h, smooth), "/test", Target::Gray).unwrap();
        let (max, n) = diff(gray.data(), &t[2], enc);
        assert!(
            max <= 1,
            "{enc} to gray vs OpenCV BGR then gray: max {max}, {n} differ"
        );
        let ours = encode_image(&src, enc).unwrap().data;
        let (max, n) = diff(&ours, &t[3], enc);
        assert!(
            max <= 1 && n < ours.len() / 20,
            "{enc} encoding: max {max}, {n} of {} bytes differ",
            ours.len()
        );
    }
}

#[test]
fn jpeg_decode_close_to_opencv() {
    let img = structured_bgr(640, 480);
    let jpeg =
        skytrack_image::encode_compressed(&img, CompressedFormat::Jpeg { quality: 90 }).unwrap();
    let theirs = opencv(&[("jpeg_decode".to_string(), 640, 480, jpeg.data.clone())]);
    let ours = decode_compressed(&jpeg, "/test/compressed", Target::Bgr).unwrap();
    let (max, _) = diff(ours.data(), &theirs[0], "jpeg");
    let mean = ours
        .data()
        .iter()
        .zip(&theirs[0])
        .map(|(a, b)| a.abs_diff(*b) as f64)
        .sum::<f64>()
        / ours.data().len() as f64;
    assert!(
        mean < 1.0 && max < 12,
        "jpeg decode vs OpenCV: mean {mean:.3}, max {max}"
    );
    // And the decoded frame is the picture we compressed, within JPEG's loss.
    let (max, _) = diff(ours.data(), img.data(), "jpeg vs original");
    assert!(max < 40, "jpeg round trip max difference {max}");
}
