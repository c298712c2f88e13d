//! CI guard of README's ball-stage cost ("ms of ball work per frame, crops and whole-frame
//! passes counted"): the stage's sustained work per frame on a rendered match (rolling balls,
//! realistic sensor; the caller's time per frame plus the whole-frame pass's share, as
//! `bench_balls` computes it), against Python `onnxruntime` running the same model on one
//! whole-frame input (1024x768, the stage's half-size pass) with one thread, in the same run.
//! A ratio within one run survives a slower or busier CI machine; twice the work per frame does
//! not pass. Its own test binary, so no other test of this crate runs beside it.

use std::path::PathBuf;

use skytrack_balls::{BallStage, BallStageConfig, default_model_path};

/// Largest allowed (stage ms per frame) / (onnxruntime ms per whole-frame run). Measured
/// 2026-12-25 on the 2-core AMD EPYC VM (test profile), three runs: 0.29-0.35 (12.2-13.8 ms
/// against 39-42 ms). The bound sits at 1.5x of the worst run. (The stage's own whole-frame
/// pass, 83-96 ms, costs twice the bare network run: preprocessing, decoding and placing.)
const MAX_RATIO: f64 = 0.52;

#[test]
fn ball_work_per_frame_keeps_its_share_of_one_network_run() {
    let mut scene = skytrack_synth::build_scene("match", 11, Some(17)).unwrap();
    scene.fps = 36.0;
    let cam = scene.cameras[0].clone();
    let config = BallStageConfig::new(scene.ball_radius, default_model_path());
    let interval = f64::from(config.full_frame_interval);
    let mut stage = BallStage::new(config, &cam.model, cam.field_from_camera).unwrap();
    let (mut caller_ms, mut pass_ms) = (Vec::new(), Vec::new());
    for f in 0..scene.frames {
        let mut render = skytrack_synth::render_frame(&scene, 0, f).unwrap();
        let image = scene
            .effects
            .apply(render.width, render.height, &mut render.rgb, f as u64)
            .unwrap();
        stage.process(&image, scene.frame_stamp_ns(f)).unwrap();
        let t = stage.timings();
        // Frame 0 waits for its own whole-frame pass: start-up, left out as bench_balls does.
        if f > 0 {
            caller_ms.push(t.total_ms);
        }
        pass_ms.extend(t.full_frame_ms);
    }
    assert!(!pass_ms.is_empty(), "no whole-frame pass was used");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let ours = mean(&caller_ms) + mean(&pass_ms) / interval;

    let (w, h) = (1024u32, 768u32);
    let mut state = 0x2545_f491u32;
    let mut input = Vec::with_capacity((3 * w * h * 4) as usize);
    for _ in 0..3 * w * h {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        input.extend_from_slice(&((state % 1000) as f32 / 1000.0).to_le_bytes());
    }
    let dir = tempfile::tempdir().unwrap();
    let input_path = dir.path().join("input.f32");
    std::fs::write(&input_path, input).unwrap();
    let model: PathBuf = default_model_path();
    let stdout = skytrack_pypeer::run_stdout(
        "balls_ort_peer.py",
        &[
            model.to_str().unwrap(),
            input_path.to_str().unwrap(),
            &h.to_string(),
            &w.to_string(),
            dir.path().join("out.f32").to_str().unwrap(),
            "5",
        ],
    );
    let reference: f64 = stdout
        .split("min_ms=")
        .nth(1)
        .and_then(|r| r.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no min_ms= in:\n{stdout}"));
    let ratio = ours / reference;
    eprintln!(
        "ball stage {ours:.2} ms/frame (caller {:.2} + pass {:.1} / {interval}), onnxruntime whole \
         frame {reference:.2} ms: ratio {ratio:.3} (bound {MAX_RATIO})",
        mean(&caller_ms),
        mean(&pass_ms)
    );
    assert!(
        ratio <= MAX_RATIO,
        "the ball stage costs {ratio:.3} whole-frame network runs per frame, above {MAX_RATIO}"
    );
}
