//! CI guard of README's remap claim ("1.8-3.3x faster than cv2.remap"): our serial AVX2 remap
//! against `cv2.remap` with one thread, same map, same frames, same run, each the fastest of its
//! repetitions (the least disturbed by whatever else the machine runs). A speed ratio measured
//! within one run survives a slower or busier CI machine; a 2x regression of ours does not pass.
//! Its own test binary, so no other test of this crate runs beside it.

#[path = "support/remap_bench_input.rs"]
mod remap_bench_input;

use remap_bench_input::{frame, thesis_camera, time_ours};
use skytrack_undistort::{UndistortMode, Undistorter};

const ITERATIONS: usize = 12;

/// Largest allowed ours/OpenCV time ratio (serial against one thread, fastest runs). Measured
/// 2026-12-25 on the 2-core AMD EPYC VM in four runs (test profile; the crate is built at
/// opt-level 3 without debug assertions, see Cargo.toml): mono8 0.45-0.48, bgr8 0.35-0.41. The
/// bounds sit at 1.5x of the worst run: twice as slow fails.
const MAX_RATIO_MONO8: f64 = 0.72;
const MAX_RATIO_BGR8: f64 = 0.60;

fn opencv_min_ms(output: &str, enc: &str) -> f64 {
    output
        .lines()
        .find(|l| l.starts_with(&format!("opencv {enc} threads=1 ")))
        .and_then(|l| l.split("min_ms=").nth(1)?.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no `opencv {enc} threads=1 ... min_ms=` line in:\n{output}"))
}

#[test]
fn serial_remap_is_faster_than_opencv_by_the_readmes_margin() {
    if skytrack_undistort::kernel_name() != "avx2" {
        eprintln!(
            "SKIPPED: the remap kernel here is {:?}, not avx2; README's ratio is the AVX2 kernel's \
             (the scalar kernel's bit-exactness is tested in opencv_remap.rs)",
            skytrack_undistort::kernel_name()
        );
        return;
    }
    let camera = thesis_camera();
    let (w, h) = (camera.width() as usize, camera.height() as usize);
    let stage = Undistorter::new(UndistortMode::Remap { alpha: 0.0 }, &camera).expect("stage");
    let dir = tempfile::tempdir().expect("temp dir");
    let map = camera.rectify_map(stage.camera());
    let bytes = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
    std::fs::write(dir.path().join("map_x.f32"), bytes(&map.map_x)).expect("map_x");
    std::fs::write(dir.path().join("map_y.f32"), bytes(&map.map_y)).expect("map_y");
    let mut images = Vec::new();
    for (enc, channels) in [("mono8", 1u8), ("bgr8", 3)] {
        let data = frame(w, h, usize::from(channels));
        std::fs::write(dir.path().join(format!("frame_{enc}.u8")), &data).expect("frame");
        let image =
            skytrack_image::Image8::from_vec(camera.width(), camera.height(), channels, data)
                .expect("image");
        images.push((enc, image));
    }
    let opencv = skytrack_pypeer::run_stdout(
        "camera_remap_bench.py",
        &[
            dir.path().to_str().expect("UTF-8 temp path"),
            &w.to_string(),
            &h.to_string(),
            &ITERATIONS.to_string(),
        ],
    );
    for (enc, image) in &images {
        let (times, _) = time_ours(&stage, image, ITERATIONS).expect("remap");
        let ours_min_ms = times.iter().copied().fold(f64::INFINITY, f64::min);
        let theirs = opencv_min_ms(&opencv, enc);
        let ratio = ours_min_ms / theirs;
        let bound = if *enc == "mono8" {
            MAX_RATIO_MONO8
        } else {
            MAX_RATIO_BGR8
        };
        eprintln!(
            "{enc}: ours {ours_min_ms:.3} ms, cv2.remap (1 thread) {theirs:.3} ms: ratio {ratio:.3} \
             (bound {bound}: {:.2}x faster)",
            1.0 / ratio
        );
        assert!(
            ratio <= bound,
            "{enc}: our remap takes {ratio:.3} of cv2.remap's time, above {bound}"
        );
    }
}
