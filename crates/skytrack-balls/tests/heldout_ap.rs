//! CI guard of README's held-out AP (`bench_balls`: AP@0.5 0.973, AP@0.8 0.885 on the 600
//! held-out tiles of seed 1000): the first TILES of those very tiles (tile `i` depends only on
//! the seed and `i`), rendered here by the benchmark's own tile renderer, detected by the
//! shipped model with the benchmark's loose decoding, scored by the one AP definition
//! (`models/training/ball_metrics.py`, through `tests/python/balls_ap.py`). The bounds allow
//! 1.5x the measured miss (1 - AP), so that twice the misses fail.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test stops with its message

#[path = "support/ball_tiles.rs"]
#[allow(dead_code)]
mod ball_tiles;

use std::fmt::Write as _;

use skytrack_balls::{BallDetector, DecodeOptions, Region, default_model_path};
use skytrack_image::{Target, decode_compressed};
use skytrack_msgs::sensor_msgs::CompressedImage;

const TILES: u32 = 200;
/// Measured 2026-12-25 on these 200 tiles (107 balls at least half seen): AP@0.5 0.9820, AP@0.8
/// 0.9092, equal to `bench_balls`' AP over the same 200 of its 600 tiles. Bounds: 1 - AP at
/// 1.5x the measured.
const MIN_AP_50: f64 = 0.973;
const MIN_AP_80: f64 = 0.864;

#[test]
fn heldout_ap_stays_near_the_benchmarks() {
    let dir = tempfile::tempdir().unwrap();
    let tiles = dir.path().join("heldout");
    ball_tiles::render_tiles(&tiles, TILES, 1000, 160, 1).unwrap();
    let mut detector = BallDetector::load(&default_model_path(), 1).unwrap();
    // bench_balls' decoding for AP (ball_metrics.py AP_SCORE_THRESHOLD, AP_NMS_IOU, ...).
    let loose = DecodeOptions {
        score_threshold: 0.05,
        nms_iou: 0.3,
        max_detections: 20,
    };
    let mut dets = String::from("[");
    for i in 0..TILES {
        let name = format!("tile_{i:06}.png");
        let msg = CompressedImage {
            format: "png".into(),
            data: std::fs::read(tiles.join(&name)).unwrap(),
            ..Default::default()
        };
        let image = decode_compressed(&msg, &name, Target::Bgr).unwrap();
        let found = detector
            .detect(&image, Region::whole(&image, 1), &loose)
            .unwrap();
        let boxes: Vec<String> = found
            .iter()
            .map(|d| {
                let (hw, hh) = (d.width / 2.0, d.height / 2.0);
                format!(
                    "[{:.4},{:.3},{:.3},{:.3},{:.3}]",
                    d.score,
                    d.cx - hw,
                    d.cy - hh,
                    d.cx + hw,
                    d.cy + hh
                )
            })
            .collect();
        let sep = if i > 0 { "," } else { "" };
        write!(dets, "{sep}[{}]", boxes.join(",")).unwrap();
    }
    dets.push(']');
    let dets_path = dir.path().join("dets.json");
    std::fs::write(&dets_path, dets).unwrap();
    let stdout = skytrack_pypeer::run_stdout(
        "balls_ap.py",
        &[tiles.to_str().unwrap(), dets_path.to_str().unwrap()],
    );
    eprintln!("{stdout}");
    let ap = |iou: &str| -> f64 {
        stdout
            .lines()
            .find_map(|l| l.strip_prefix(&format!("AP@{iou}: ")))
            .and_then(|r| r.split(' ').next()?.parse().ok())
            .unwrap_or_else(|| panic!("no AP@{iou} in:\n{stdout}"))
    };
    let (ap50, ap80) = (ap("0.5"), ap("0.8"));
    assert!(ap50 >= MIN_AP_50, "AP@0.5 {ap50} below {MIN_AP_50}");
    assert!(ap80 >= MIN_AP_80, "AP@0.8 {ap80} below {MIN_AP_80}");
}
