//! End to end: `skytrack synth` -> `skytrack replay` -> `skytrack-eval`, on short versions of
//! the accuracy benchmark's scenes, asserting the accuracy the benchmark measured
//! (docs/bench/tags-accuracy.md). Each bound is 1.5x what this exact run measures (printed by
//! the test; 2026-12-25: grid 0.338 / 1.447 mm, 0.058 / 0.432 deg; tilt 0.664 / 3.623 mm,
//! 0.325 / 3.359 deg; thesis 1.650 / 5.815 mm, 0.109 / 0.294 deg; remap 0.314 / 1.115 mm,
//! 0.093 / 0.436 deg, as mean / max), so a 2x regression of any of them fails.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::path::{Path, PathBuf};

#[path = "cli_common.rs"]
mod cli_common;
use cli_common::skytrack;
use skytrack_eval::{ClassScore, EvalOptions, Evaluation, ObjectClass, evaluate_bag};

/// `skytrack synth` of `frames` frames of `scene` (seed 1) into `bag`.
fn synth(scene: &str, frames: u32, bag: &str) {
    skytrack(&[
        "synth",
        "--scene",
        scene,
        "--frames",
        &frames.to_string(),
        "--seed",
        "1",
        "--out",
        bag,
    ]);
}

/// `skytrack replay` of `bag` with `config` into `out`.
fn replay(config: &Path, bag: &str, out: &str) {
    skytrack(&[
        "replay",
        "--config",
        config.to_str().unwrap(),
        "--input",
        bag,
        "--output",
        out,
    ]);
}

/// Renders `scene` with `frames` frames, replays it with the config synth wrote, and scores it.
fn synth_replay_eval(dir: &Path, scene: &str, frames: u32) -> (PathBuf, Evaluation) {
    let bag = dir.join(scene);
    let out = dir.join(format!("{scene}.mcap"));
    let (bag_s, out_s) = (bag.to_str().unwrap(), out.to_str().unwrap());
    synth(scene, frames, bag_s);
    replay(&bag.join("config.yaml"), bag_s, out_s);
    let e = evaluate_bag(&out, &EvalOptions::default()).unwrap();
    assert_eq!(e.stamps, frames as usize, "{scene}: ground-truth stamps");
    assert!(e.false_reports.is_empty(), "{scene}: {:?}", e.false_reports);
    assert_eq!(e.flips(), 0, "{scene}: flipped poses");
    (out, e)
}

/// The score's 3D error (mean, max) in mm and orientation error (mean, max) in degrees are
/// within the bounds.
fn assert_errors_within(s: &ClassScore, scene: &str, mm: (f64, f64), deg: (f64, f64)) {
    let (p, o) = (s.error_3d_mm.unwrap(), s.orientation_error_deg.unwrap());
    eprintln!(
        "{scene}: 3D mean {:.3} max {:.3} mm, orientation mean {:.4} max {:.4} deg",
        p.mean, p.max, o.mean, o.max
    );
    assert!(p.mean <= mm.0 && p.max <= mm.1, "{scene} 3D error {p:?}");
    assert!(
        o.mean <= deg.0 && o.max <= deg.1,
        "{scene} orientation error {o:?}"
    );
}

#[test]
fn grid_tilt_and_thesis_reach_the_benchmark_accuracy() {
    let dir = tempfile::tempdir().unwrap();

    // grid: one flat tag at 15 places across the image, clean sensor. Benchmark: mean 0.34 mm,
    // max 1.45 mm, orientation mean 0.058 deg, max 0.43 deg; bounds at 1.5x.
    let (out, e) = synth_replay_eval(dir.path(), "grid", 15);
    let s = e.score(ObjectClass::FreeTag).unwrap();
    assert_eq!(s.recall(), Some(1.0), "grid recall {s:?}");
    assert_errors_within(s, "grid", (0.5, 2.2), (0.087, 0.65));

    // README's "beats the reference": the Python reference pipeline (pupil_apriltags,
    // cv2.undistortPoints, cv2.solvePnP IPPE_SQUARE, the same filters) on the same bag, scored
    // by the same code. Measured 2026-12-25: reference 2.626 mm / 0.4264 deg mean, ours 7.8x /
    // 7.4x better; the bounds (5.2x / 4.9x) sit at 1.5x below, so that losing half our lead, or
    // a reference that stops detecting, fails.
    let bag = dir.path().join("grid");
    let ref_out = dir.path().join("grid_reference");
    skytrack_pypeer::run(
        "eval_reference.py",
        &[
            bag.to_str().unwrap(),
            bag.join("config.yaml").to_str().unwrap(),
            ref_out.to_str().unwrap(),
        ],
    );
    let reference = evaluate_bag(&ref_out, &EvalOptions::default()).unwrap();
    let r = reference.score(ObjectClass::FreeTag).unwrap();
    assert_eq!(r.recall(), Some(1.0), "reference grid recall {r:?}");
    let lead = |ours: f64, theirs: f64| theirs / ours;
    let (mm, deg) = (
        lead(s.error_3d_mm.unwrap().mean, r.error_3d_mm.unwrap().mean),
        lead(
            s.orientation_error_deg.unwrap().mean,
            r.orientation_error_deg.unwrap().mean,
        ),
    );
    eprintln!("grid: reference's mean 3D / orientation error is {mm:.2}x / {deg:.2}x ours");
    assert!(
        mm >= 5.2 && deg >= 4.9,
        "grid lead over the reference {mm:.2}x / {deg:.2}x"
    );

    // The CLI prints the same numbers.
    let text = skytrack(&["eval", "--input", out.to_str().unwrap()]);
    assert!(
        text.contains("free tags: recall of visible") && text.contains("100.0 % (15)"),
        "{text}"
    );

    // tilt: the centre tag from 0 to 70 degrees in 2.5-degree steps (the corner tag turns away
    // from the camera beyond about 25 degrees). Every centre frame is detected. Benchmark: mean
    // 0.66 mm, max 3.6 mm, orientation mean 0.33 deg, max 3.4 deg (frontal views).
    let (_, e) = synth_replay_eval(dir.path(), "tilt", 29);
    let centre: Vec<_> = e.records.iter().filter(|r| r.name == "tag25h9:0").collect();
    assert_eq!(centre.len(), 29);
    for r in &centre {
        assert!(
            r.estimate.is_some(),
            "centre tag at tilt {:.1} deg not detected",
            r.tilt_deg
        );
    }
    let max_tilt = centre.iter().map(|r| r.tilt_deg).fold(0.0, f64::max);
    assert!((max_tilt - 70.0).abs() < 1e-6, "{max_tilt}");
    let s = e.score(ObjectClass::FreeTag).unwrap();
    assert_errors_within(s, "tilt", (1.0, 5.4), (0.49, 5.0));

    // thesis: 4 walking robots, realistic sensor, 4 frames. Benchmark (40 frames): mean 1.41 mm,
    // max 6.5 mm, orientation mean 0.088 deg, max 0.51 deg.
    let (_, e) = synth_replay_eval(dir.path(), "thesis", 4);
    let s = e.score(ObjectClass::Robot).unwrap();
    assert_eq!(s.recall(), Some(1.0), "thesis recall {s:?}");
    assert_errors_within(s, "thesis", (2.5, 8.7), (0.16, 0.44));
}

/// The same `grid` frames through the `remap` undistort mode (detection on rectified images):
/// measured 0.31 mm mean / 1.1 mm max, 0.093 deg mean; bounds at 1.5x.
#[test]
fn grid_in_remap_mode_reaches_the_goals() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("grid");
    let bag_s = bag.to_str().unwrap();
    synth("grid", 15, bag_s);
    let text = std::fs::read_to_string(bag.join("config.yaml")).unwrap();
    assert!(text.contains("mode: points"), "{text}");
    let config = dir.path().join("remap.yaml");
    std::fs::write(&config, text.replace("mode: points", "mode: remap")).unwrap();
    let out = dir.path().join("remap.mcap");
    replay(&config, bag_s, out.to_str().unwrap());
    let e = evaluate_bag(&out, &EvalOptions::default()).unwrap();
    assert!(e.false_reports.is_empty(), "{:?}", e.false_reports);
    let s = e.score(ObjectClass::FreeTag).unwrap();
    assert_eq!(s.recall(), Some(1.0), "remap recall {s:?}");
    assert_errors_within(s, "remap", (0.47, 1.7), (0.14, 0.65));
}
