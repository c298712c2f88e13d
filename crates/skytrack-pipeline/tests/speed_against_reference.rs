//! CI guard of README's pipeline speed against the Python reference tag pipeline
//! (`tests/python/eval_reference.py`: pupil_apriltags + OpenCV), measured within one run on the
//! bundled bag, so that the ratio survives a slower or busier CI machine while a 2x regression
//! of ours does not pass. Its own test binary, so no other test of this crate runs beside it.
//!
//! Like for like: both sides search every frame whole (ours in full-frame mode, the default, and
//! in tracking mode against the same reference), both run the same number of passes and the
//! fastest counts. Ours is the whole `replay` (bag reading, decode, the tag and ball stages,
//! fusion, writing the output bag); the reference is its own detection + pose time per frame
//! (interpreter start-up and bag I/O excluded), so the ratio leans against us. The test profile
//! builds our crates at a lower optimisation level than a release build, so the ratio is larger
//! than BENCHMARKS.md's release ratio; it guards against regressions, it is not the headline.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test stops with its message

use std::path::PathBuf;
use std::time::Instant;

use skytrack_config::Config;
use skytrack_pipeline::{ReplayOptions, replay};

const PASSES: usize = 3;

/// Largest allowed (ours ms/frame) / (reference detection + pose ms/frame), fastest passes.
/// Measured 2026-12-25 on the 2-core AMD EPYC VM (test profile), seven runs: full frame
/// 0.92-1.44, tracking 0.27-0.49 (the reference's own time moves by 1.5x between runs). The
/// bounds sit at 1.4x of the worst run, so that twice the typical time fails.
const MAX_RATIO_FULL_FRAME: f64 = 2.0;
const MAX_RATIO_TRACKING: f64 = 0.70;

fn bag() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bags/thesis_short")
}

/// The reference's "reference: N frames ... X ms/frame" summary: X.
fn reference_ms_per_frame(stdout: &str) -> f64 {
    stdout
        .lines()
        .rev()
        .find(|l| l.starts_with("reference:"))
        .and_then(|l| {
            l.split(" ms/frame")
                .next()?
                .rsplit(' ')
                .next()?
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("no `reference: ... ms/frame` line in:\n{stdout}"))
}

#[test]
fn replay_keeps_its_lead_over_the_python_reference() {
    let config_path = bag().join("config.yaml");
    let base = Config::load(&config_path).unwrap();
    let dir = tempfile::tempdir().unwrap();

    let mut reference_ms = f64::INFINITY;
    for pass in 0..PASSES {
        let out = dir.path().join(format!("reference-{pass}"));
        let stdout = skytrack_pypeer::run_stdout(
            "eval_reference.py",
            &[
                bag().to_str().unwrap(),
                config_path.to_str().unwrap(),
                out.to_str().unwrap(),
            ],
        );
        reference_ms = reference_ms.min(reference_ms_per_frame(&stdout));
    }

    for (mode, tracking, bound) in [
        ("full frame", false, MAX_RATIO_FULL_FRAME),
        ("tracking", true, MAX_RATIO_TRACKING),
    ] {
        let mut config = base.clone();
        config.tags.tracking.enabled = tracking;
        let mut ours_ms = f64::INFINITY;
        let mut frames = 0;
        for pass in 0..PASSES {
            let options = ReplayOptions {
                input: bag(),
                output: dir.path().join(format!("ours-{tracking}-{pass}.mcap")),
                keep: Vec::new(),
            };
            let t0 = Instant::now();
            let summary = replay(&config, &options, |_| {}).unwrap();
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            frames = summary.frames;
            ours_ms = ours_ms.min(ms / summary.frames.max(1) as f64);
        }
        assert_eq!(frames, 8, "{mode}: frames of the bundled bag");
        let ratio = ours_ms / reference_ms;
        eprintln!(
            "{mode}: ours {ours_ms:.1} ms/frame (whole replay), reference {reference_ms:.1} \
             ms/frame (detection + pose): ratio {ratio:.3} (bound {bound})"
        );
        assert!(
            ratio <= bound,
            "{mode}: our replay takes {ratio:.3} of the reference's time per frame, above {bound}"
        );
    }
}
