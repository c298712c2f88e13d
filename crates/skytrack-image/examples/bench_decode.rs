//! Decoding speed on a 2048x1536 frame, ours next to OpenCV's (timed by
//! tests/python/image_bench_opencv.py in the same run on the same frames).
//!
//! `cargo run --release -p skytrack-image --example bench_decode [-- ITERATIONS]`
//!
//! Ours is single-threaded; OpenCV is timed with `setNumThreads(1)` ("1t") and with its default
//! thread count ("all").
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::time::Instant;

use skytrack_image::{
    CompressedFormat, Image8, Target, decode_compressed, decode_image, encode_compressed,
    encode_image,
};
use skytrack_msgs::sensor_msgs::{CompressedImage, Image};

const W: u32 = 2048;
const H: u32 = 1536;

/// A scene-like frame: gradients, hard-edged squares and some noise (so JPEG has work to do).
fn scene() -> Image8 {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut data = Vec::with_capacity((W * H * 3) as usize);
    for y in 0..H {
        for x in 0..W {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let noise = (state >> 60) as u32;
            let edge = if (x / 64 + y / 64) % 2 == 0 { 60 } else { 0 };
            data.push((40 + x * 100 / W + edge + noise) as u8);
            data.push((30 + y * 120 / H + edge + noise) as u8);
            data.push((50 + (x + y) * 90 / (W + H) + edge + noise) as u8);
        }
    }
    Image8::from_vec(W, H, 3, data).expect("frame size is consistent")
}

/// The fastest of `iterations` runs: on a shared machine the minimum is what is reproducible
/// (other processes only ever add time); the Python side reports the same statistic.
fn min_ms(iterations: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..3 {
        f();
    }
    let times: Vec<f64> = (0..iterations)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.into_iter().fold(f64::INFINITY, f64::min)
}

enum Case {
    Raw(Image, Target),
    Compressed(CompressedImage),
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let iterations: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(50);
    let frame = scene();
    let bayer = encode_image(&frame, "bayer_rggb8")?;
    let bgr = encode_image(&frame, "bgr8")?;
    let uyvy = encode_image(&frame, "yuv422")?;
    let jpeg = encode_compressed(&frame, CompressedFormat::Jpeg { quality: 90 })?;

    let dir = tempfile::tempdir()?;
    std::fs::write(dir.path().join("bayer_rggb8.bin"), &bayer.data)?;
    std::fs::write(dir.path().join("bgr8.bin"), &bgr.data)?;
    std::fs::write(dir.path().join("yuv422.bin"), &uyvy.data)?;
    std::fs::write(dir.path().join("frame.jpg"), &jpeg.data)?;

    let cases = [
        ("bayer_rggb8->bgr8", Case::Raw(bayer.clone(), Target::Bgr)),
        ("bayer_rggb8->mono8", Case::Raw(bayer, Target::Gray)),
        ("bgr8->mono8", Case::Raw(bgr, Target::Gray)),
        ("yuv422->bgr8", Case::Raw(uyvy, Target::Bgr)),
        ("jpeg->bgr8", Case::Compressed(jpeg)),
    ];
    let mut ours = Vec::new();
    for (name, case) in &cases {
        let mut run = || {
            let out = match case {
                Case::Raw(msg, target) => decode_image(msg, "/bench", *target),
                Case::Compressed(msg) => decode_compressed(msg, "/bench", Target::Bgr),
            };
            std::hint::black_box(out.expect("bench frames decode"));
        };
        ours.push((name, min_ms(iterations, &mut run)));
    }

    let out = std::process::Command::new(skytrack_pypeer::python())
        .arg(skytrack_pypeer::script("image_bench_opencv.py"))
        .args([
            dir.path().to_str().ok_or("temp dir path is not UTF-8")?,
            &W.to_string(),
            &H.to_string(),
        ])
        .arg(iterations.to_string())
        .output()?;
    if !out.status.success() {
        return Err(format!(
            "OpenCV bench failed: {}",
            String::from_utf8_lossy(&out.stderr)
        )
        .into());
    }
    let text = String::from_utf8(out.stdout)?;
    let mut lines = text.lines();
    let header = lines.next().ok_or("OpenCV bench printed nothing")?;
    let theirs: Vec<(String, f64, f64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            match f.as_slice() {
                [n, a, b] => Ok((n.to_string(), a.parse()?, b.parse()?)),
                _ => Err(format!("bad OpenCV bench line {l:?}").into()),
            }
        })
        .collect::<Result<_, Box<dyn std::error::Error>>>()?;

    println!("{W}x{H}, fastest of {iterations} frames, ms/frame; ours single-threaded; {header}");
    println!(
        "{:<20} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "case", "ours", "opencv 1t", "ratio 1t", "opencv all", "ratio all"
    );
    for (name, t) in ours {
        let Some((_, t1, ta)) = theirs.iter().find(|(n, _, _)| n == *name) else {
            return Err(format!("OpenCV bench has no {name}").into());
        };
        println!(
            "{name:<20} {t:>10.3} {t1:>10.3} {:>10.2} {ta:>10.3} {:>10.2}",
            t / t1,
            t / ta
        );
    }
    Ok(())
}
