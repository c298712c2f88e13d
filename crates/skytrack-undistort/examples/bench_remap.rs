//! Remap speed against OpenCV, side by side in one run, on the thesis camera (2048x1536,
//! plumb_bob): our fixed-point table versus `cv2.remap` (INTER_LINEAR) on `cv2.convertMaps`
//! fixed-point maps made from the same float map, for mono8 and bgr8 frames. Prints ms/frame
//! (median of N, and the minimum), the ratios, and the largest pixel difference between the
//! two outputs.
//!
//! cargo run --release -p skytrack-undistort --example bench_remap [-- ITERATIONS]

use std::time::Instant;

use skytrack_undistort::{UndistortMode, Undistorter};

#[path = "../tests/support/remap_bench_input.rs"]
mod remap_bench_input;
use remap_bench_input::{frame, thesis_camera, time_ours};

/// Median and minimum: the median is the headline, the minimum shows the undisturbed speed
/// when other processes share the machine.
fn median_min(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[0])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let iterations: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(30);
    let camera = thesis_camera();
    let (w, h) = (camera.width() as usize, camera.height() as usize);

    let t0 = Instant::now();
    let stage = Undistorter::new(UndistortMode::Remap { alpha: 0.0 }, &camera)?;
    let build_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut parallel = stage.clone();
    parallel.set_parallel(true);

    // OpenCV gets the very float map our table was converted from
    let dir = tempfile::tempdir()?;
    let map = camera.rectify_map(stage.camera());
    let bytes = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
    std::fs::write(dir.path().join("map_x.f32"), bytes(&map.map_x))?;
    std::fs::write(dir.path().join("map_y.f32"), bytes(&map.map_y))?;
    let mut images = Vec::new();
    for (enc, channels) in [("mono8", 1u8), ("bgr8", 3)] {
        let data = frame(w, h, usize::from(channels));
        std::fs::write(dir.path().join(format!("frame_{enc}.u8")), &data)?;
        images.push((
            enc,
            skytrack_image::Image8::from_vec(camera.width(), camera.height(), channels, data)?,
        ));
    }
    let opencv = skytrack_pypeer::run_stdout(
        "camera_remap_bench.py",
        &[
            dir.path().to_str().ok_or("temp path is not UTF-8")?,
            &w.to_string(),
            &h.to_string(),
            &iterations.to_string(),
        ],
    );

    println!(
        "remap 2048x1536, thesis camera, alpha 0; table built in {build_ms:.1} ms; median of {iterations} frames"
    );
    println!(
        "kernel: {}; rayon threads: {}",
        skytrack_undistort::kernel_name(),
        rayon::current_num_threads()
    );
    for (enc, image) in &images {
        let mut results = Vec::new();
        for (label, s) in [("serial", &stage), ("rayon", &parallel)] {
            let (times, out) = time_ours(s, image, iterations)?;
            results.push((label, median_min(times), out.ok_or("no iterations")?));
        }
        let theirs = std::fs::read(dir.path().join(format!("out_{enc}.u8")))?;
        let ours = results[0].2.data();
        let max_diff = ours
            .iter()
            .zip(&theirs)
            .map(|(a, b)| a.abs_diff(*b))
            .max()
            .unwrap_or(0);
        let differing = ours.iter().zip(&theirs).filter(|(a, b)| a != b).count();
        assert_eq!(ours.len(), theirs.len(), "{enc}: output sizes differ");
        let cv_line = |threads_one: bool| {
            opencv
                .lines()
                .filter(|l| l.starts_with(&format!("opencv {enc} ")))
                .nth(usize::from(!threads_one))
                .and_then(|l| {
                    let field = |name: &str| -> Option<f64> {
                        l.split(name).nth(1)?.split(' ').next()?.parse().ok()
                    };
                    let threads = l.split("threads=").nth(1)?.split(' ').next()?.to_owned();
                    Some((threads, (field("median_ms=")?, field("min_ms=")?)))
                })
        };
        let (Some((_, cv1)), Some((cvn_threads, cvn))) = (cv_line(true), cv_line(false)) else {
            return Err(format!("unexpected OpenCV output:\n{opencv}").into());
        };
        let (ours_serial, ours_rayon) = (results[0].1, results[1].1);
        println!(
            "{enc:5}  ours serial {:7.3} ms  OpenCV 1 thread  {:7.3} ms  ratio ours/OpenCV {:.2}  (min {:.3} vs {:.3}: {:.2})",
            ours_serial.0,
            cv1.0,
            ours_serial.0 / cv1.0,
            ours_serial.1,
            cv1.1,
            ours_serial.1 / cv1.1
        );
        println!(
            "{enc:5}  ours rayon  {:7.3} ms  OpenCV {cvn_threads} threads {:7.3} ms  ratio ours/OpenCV {:.2}  (min {:.3} vs {:.3}: {:.2})",
            ours_rayon.0,
            cvn.0,
            ours_rayon.0 / cvn.0,
            ours_rayon.1,
            cvn.1,
            ours_rayon.1 / cvn.1
        );
        println!(
            "{enc:5}  max |ours - OpenCV| = {max_diff} (differing bytes: {differing} of {})",
            ours.len()
        );
    }
    if let Some(version) = opencv.lines().find(|l| l.starts_with("opencv version")) {
        println!("{version}");
    }
    Ok(())
}
