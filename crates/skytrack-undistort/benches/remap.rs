//! The remap kernel on full thesis frames (2048x1536, plumb_bob, alpha 0): the table lookup and
//! bilinear blend alone, into a buffer reused across iterations, for mono8 and bgr8. The
//! kernel the CPU runs (`avx2` or `scalar`) is printed first; a regression in either shows here.
//! The side-by-side comparison with OpenCV stays in `examples/bench_remap.rs`.
//!
//! cargo bench -p skytrack-undistort --bench remap

use divan::Bencher;
use divan::counter::BytesCount;
use nalgebra::Matrix3;
use skytrack_camera::{CameraModel, Distortion};
use skytrack_undistort::{RemapTable, UndistortMode, Undistorter};

const WIDTH: u32 = 2048;
const HEIGHT: u32 = 1536;

fn main() {
    println!("remap kernel: {}", skytrack_undistort::kernel_name());
    divan::main();
}

/// The thesis camera's table, as the stage builds it.
fn table() -> Result<RemapTable, Box<dyn std::error::Error>> {
    let k = Matrix3::new(1160.57, 0.0, 1053.60, 0.0, 1161.45, 754.44, 0.0, 0.0, 1.0);
    let camera = CameraModel::new(
        WIDTH,
        HEIGHT,
        k,
        Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0]),
    );
    let stage = Undistorter::new(UndistortMode::Remap { alpha: 0.0 }, &camera)?;
    Ok(stage
        .table()
        .ok_or("a distorted camera should get a remap table")?
        .clone())
}

/// A textured frame (checkerboard plus hashed noise), so every tap reads varied bytes.
fn frame(channels: usize) -> Vec<u8> {
    let (w, h) = (WIDTH as usize, HEIGHT as usize);
    (0..w * h * channels)
        .map(|i| {
            let (x, y) = ((i / channels) % w, (i / channels) / w);
            let checker = if (x / 64 + y / 64) % 2 == 0 { 160 } else { 40 };
            (checker + (x.wrapping_mul(73_856_093) ^ y.wrapping_mul(19_349_663)) % 61) as u8
        })
        .collect()
}

fn run(bencher: Bencher, channels: usize) {
    let table = match table() {
        Ok(table) => table,
        Err(e) => panic!("bench set-up failed: {e}"),
    };
    let src = frame(channels);
    let stride = WIDTH as usize * channels;
    let mut dst = vec![0u8; table.width() as usize * table.height() as usize * channels];
    let dst_stride = table.width() as usize * channels;
    bencher.counter(BytesCount::new(dst.len())).bench_local(|| {
        let result = table.remap(
            divan::black_box(&src),
            stride,
            channels,
            &mut dst,
            dst_stride,
        );
        divan::black_box(&dst);
        result
    });
}

/// mono8: what the tag detector gets.
#[divan::bench(sample_count = 30)]
fn gray(bencher: Bencher) {
    run(bencher, 1);
}

/// bgr8: what the ball model gets.
#[divan::bench(sample_count = 30)]
fn bgr(bencher: Bencher) {
    run(bencher, 3);
}
