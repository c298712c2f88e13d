//! The whole-frame pass's schedule: started every `interval` frames on the worker thread, its
//! proposals used exactly `lag` frames later (never earlier, whatever the load), the first frame
//! waiting for its own pass. And bad input is an error.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion};
use skytrack_balls::{BallStage, BallStageConfig, FullFrameTiming, default_model_path};
use skytrack_camera::{CameraModel, Distortion};
use skytrack_image::Image8;

fn camera() -> (CameraModel, Isometry3<f64>) {
    let k = Matrix3::new(400.0, 0.0, 160.0, 0.0, 400.0, 120.0, 0.0, 0.0, 1.0);
    let model = CameraModel::new(320, 240, k, Distortion::None);
    // 3 m above the centre, looking down.
    let pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 3.0),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.0, 1.0, 0.0, 0.0)),
    );
    (model, pose)
}

/// Green carpet, no ball.
fn carpet() -> Image8 {
    let mut data = Vec::with_capacity(320 * 240 * 3);
    for _ in 0..320 * 240 {
        data.extend_from_slice(&[30, 107, 26]);
    }
    Image8::from_vec(320, 240, 3, data).unwrap()
}

#[test]
fn whole_frame_results_arrive_a_fixed_lag_later() {
    let (model, pose) = camera();
    let mut config = BallStageConfig::new(0.07, default_model_path());
    config.full_frame_interval = 4;
    config.full_frame_lag = 3;
    let mut stage = BallStage::new(config, &model, pose).unwrap();
    let carpet = carpet();
    let mut used = Vec::new();
    for f in 0..14u64 {
        if f % 2 == 1 {
            // A slow caller on some frames, a fast one on others: the schedule must not care.
            std::thread::sleep(std::time::Duration::from_millis(30));
        }
        let reports = stage.process(&carpet, f * 27_777_778).unwrap();
        assert!(reports.is_empty(), "frame {f}: {reports:?}");
        if stage.timings().full_frame_ms.is_some() {
            used.push(f);
        }
    }
    // Started at 0 (used at once), 4, 8, 12; used at 0, 7, 11 (12's is due at 15).
    assert_eq!(used, vec![0, 7, 11]);
}

#[test]
fn a_wrong_image_is_an_error_not_a_panic() {
    let (model, pose) = camera();
    let config = BallStageConfig::new(0.07, default_model_path());
    let mut stage = BallStage::new(config, &model, pose).unwrap();
    let small = Image8::filled(100, 80, 3, 0).unwrap();
    let err = stage.process(&small, 0).unwrap_err().to_string();
    assert!(err.contains("100x80"), "{err}");
    let gray = Image8::filled(320, 240, 1, 0).unwrap();
    let err = stage.process(&gray, 0).unwrap_err().to_string();
    assert!(err.contains("3-channel"), "{err}");
}

#[test]
fn when_ready_waits_only_in_the_first_frame_and_starts_passes_at_most_every_interval() {
    let (model, pose) = camera();
    let mut config = BallStageConfig::new(0.07, default_model_path());
    config.full_frame_interval = 4;
    config.full_frame_timing = FullFrameTiming::WhenReady;
    let mut stage = BallStage::new(config, &model, pose).unwrap();
    let carpet = carpet();
    let mut used = Vec::new();
    for f in 0..20u64 {
        let reports = stage.process(&carpet, f * 27_777_778).unwrap();
        assert!(reports.is_empty(), "frame {f}: {reports:?}");
        let t = stage.timings();
        if f > 0 {
            assert_eq!(t.full_frame_wait_ms, 0.0, "frame {f} waited for a pass");
        }
        if t.full_frame_ms.is_some() {
            used.push(f);
        }
        // A 320x240 pass takes a few ms: done well within the next frame.
        std::thread::sleep(std::time::Duration::from_millis(40));
    }
    // Frame 0 uses its own pass; later passes start at least 4 frames after the last start
    // once the last is used, each used in the first frame after it is done (here the next one).
    assert_eq!(used.first(), Some(&0), "{used:?}");
    assert!(used.len() >= 4, "{used:?}");
    for w in used.windows(2) {
        assert!(w[1] - w[0] >= 4, "{used:?}");
    }
}
