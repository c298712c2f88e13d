//! The committed model matches the contract its training script wrote next to it, runs at
//! several input sizes (dynamic height and width) and finds nothing on an empty field.

use std::path::PathBuf;

use skytrack_balls::{BallDetector, DecodeOptions, ModelContract, Region};
use skytrack_image::Image8;

fn model() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/ball.onnx")
}

#[test]
fn committed_model_matches_its_contract() {
    let contract = ModelContract::load(&model().with_extension("json")).unwrap();
    assert_eq!(contract.classes, ["ball"]);
    assert_eq!(contract.input.name, "images");
    assert_eq!(contract.output.name, "heads");
    assert_eq!(contract.output.stride, 4);
    // `load` checks graph names and shapes ([1, 3, H, W] -> [1, 5, H/4, W/4]) against it.
    let mut detector = BallDetector::load(&model(), 1).unwrap();
    let size = std::fs::metadata(model()).unwrap().len();
    assert!(size < 4 << 20, "model is {size} bytes");
    // Uniform green carpet at several sizes, none a multiple of 16: no balls.
    for (w, h) in [(100u32, 60u32), (64, 64), (333, 200)] {
        let mut data = Vec::with_capacity((w * h * 3) as usize);
        for _ in 0..w * h {
            data.extend_from_slice(&[30, 107, 26]);
        }
        let img = Image8::from_vec(w, h, 3, data).unwrap();
        let dets = detector
            .detect(&img, Region::whole(&img, 1), &DecodeOptions::default())
            .unwrap();
        assert!(dets.is_empty(), "{w}x{h}: {dets:?}");
    }
}

#[test]
fn missing_model_is_a_clear_error() {
    let err = BallDetector::load(&PathBuf::from("/nonexistent/ball.onnx"), 1)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("/nonexistent/ball"), "{err}");
}
