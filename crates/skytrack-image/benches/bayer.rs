//! Bayer demosaic of a full thesis frame (2048x1536 `bayer_rggb8`) through the public decoder:
//! to BGR (for the ball model) and to gray (for the tag detector). `examples/bench_decode.rs`
//! compares every encoding with OpenCV; this one only watches the Bayer kernels for regressions.
//!
//! cargo bench -p skytrack-image --bench bayer

use divan::Bencher;
use divan::counter::BytesCount;
use skytrack_image::{Target, decode_image};
use skytrack_msgs::sensor_msgs::Image;

const WIDTH: u32 = 2048;
const HEIGHT: u32 = 1536;

fn main() {
    divan::main();
}

/// A mosaic with structure (gradients, a checkerboard, hashed noise), so interpolation does
/// real work and no branch sees only one case.
fn mosaic() -> Image {
    let (w, h) = (WIDTH as usize, HEIGHT as usize);
    let data = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let checker = if (x / 48 + y / 48) % 2 == 0 { 150 } else { 50 };
            (checker + (x + 2 * y) % 41 + (x.wrapping_mul(2_654_435_761) >> 7) % 23) as u8
        })
        .collect();
    Image {
        height: HEIGHT,
        width: WIDTH,
        encoding: "bayer_rggb8".into(),
        step: WIDTH,
        data,
        ..Default::default()
    }
}

fn run(bencher: Bencher, target: Target) {
    let msg = mosaic();
    bencher
        .counter(BytesCount::new(msg.data.len()))
        .bench_local(|| decode_image(divan::black_box(&msg), "bench", target));
}

#[divan::bench(sample_count = 30)]
fn to_bgr(bencher: Bencher) {
    run(bencher, Target::Bgr);
}

#[divan::bench(sample_count = 30)]
fn to_gray(bencher: Bencher) {
    run(bencher, Target::Gray);
}
