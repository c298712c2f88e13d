//! The remap benchmark's input, shared by `examples/bench_remap.rs` and the speed test
//! `tests/speed_against_opencv.rs`, so the CI guard times exactly what BENCHMARKS.md reports.

use nalgebra::Matrix3;
use skytrack_camera::{CameraModel, Distortion};

/// The thesis camera (2048x1536, plumb_bob).
pub fn thesis_camera() -> CameraModel {
    let k = Matrix3::new(1160.57, 0.0, 1053.60, 0.0, 1161.45, 754.44, 0.0, 0.0, 1.0);
    CameraModel::new(
        2048,
        1536,
        k,
        Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0]),
    )
}

/// A deterministic textured frame: checkerboard, gradients and hashed noise, so that
/// interpolation differences would show.
pub fn frame(width: usize, height: usize, channels: usize) -> Vec<u8> {
    let mut data = vec![0u8; width * height * channels];
    for y in 0..height {
        for x in 0..width {
            let checker = if ((x / 64) + (y / 64)) % 2 == 0 {
                160u32
            } else {
                40
            };
            for k in 0..channels {
                let hash = ((x as u32).wrapping_mul(73_856_093)
                    ^ (y as u32).wrapping_mul(19_349_663)
                    ^ (k as u32 * 83_492_791))
                    % 61;
                let v = checker + hash + ((x + 2 * y + 50 * k) % 37) as u32;
                data[(y * width + x) * channels + k] = v.min(255) as u8;
            }
        }
    }
    data
}

/// Our side's timing loop, ms per frame: each output is kept until the next one is made (as a
/// pipeline keeps its last frame), so that freeing it cannot hand the pages back to the system
/// and charge the next frame with page faults. Returns the last output for the pixel check.
pub fn time_ours(
    stage: &skytrack_undistort::Undistorter,
    image: &skytrack_image::Image8,
    iterations: usize,
) -> Result<(Vec<f64>, Option<skytrack_image::Image8>), skytrack_undistort::UndistortError> {
    let mut times = Vec::with_capacity(iterations);
    let mut out = None;
    for _ in 0..iterations {
        let t = std::time::Instant::now();
        let (o, _) = stage.process(image)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        out = Some(o);
    }
    Ok((times, out))
}
