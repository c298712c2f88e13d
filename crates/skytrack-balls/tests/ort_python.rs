//! The same input tensor through ONNX Runtime from Rust (`ort`, as the stage runs it) and from
//! Python (`onnxruntime` in the project venv): the heads agree within 1e-5.

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use skytrack_balls::BallDetector;

#[test]
fn rust_and_python_onnxruntime_agree() {
    let model = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/ball.onnx");
    let (w, h) = (96u32, 64u32);
    // A lit orange sphere on green plus noise, so the head is not flat (a flat disc would not
    // do: the model is trained to give flat discs of a ball's colour a low score).
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let plane = (w * h) as usize;
    let mut input = vec![0f32; 3 * plane];
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as f32 - 40.0, y as f32 - 30.0);
            let r2 = (dx * dx + dy * dy) / 100.0;
            let disc = if r2 < 1.0 { 1.0 } else { 0.0 };
            // Lambertian shading, lit from the camera: darker toward the rim.
            let shade = (1.0 - r2).max(0.0).sqrt() * 0.8 + 0.2;
            let base = [0.12, 0.42, 0.1];
            let ball = [0.05, 0.35, 0.95];
            for c in 0..3 {
                let v =
                    base[c] * (1.0 - disc) + ball[c] * shade * disc + rng.random_range(-0.05..0.05);
                input[c * plane + (y * w + x) as usize] = v;
            }
        }
    }
    let mut detector = BallDetector::load(&model, 1).unwrap();
    let ours = detector.run_tensor(&input, w, h).unwrap();
    assert_eq!(ours.len(), 5 * plane / 16);

    let dir = std::env::temp_dir().join(format!("skytrack-balls-ort-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (inp, out) = (dir.join("input.f32"), dir.join("output.f32"));
    let bytes: Vec<u8> = input.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&inp, bytes).unwrap();
    let (hs, ws) = (h.to_string(), w.to_string());
    skytrack_pypeer::run(
        "balls_ort_peer.py",
        &[
            model.to_str().unwrap(),
            inp.to_str().unwrap(),
            &hs,
            &ws,
            out.to_str().unwrap(),
        ],
    );
    let theirs: Vec<f32> = std::fs::read(&out)
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(theirs.len(), ours.len(), "output sizes differ");
    let max = ours
        .iter()
        .zip(&theirs)
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    eprintln!("max |rust - python| = {max:e}");
    assert!(max <= 1e-5, "max |rust - python| = {max:e}");
    // Not a trivially equal pair: the disc scores well above the empty carpet.
    let score_max = ours[..plane / 16].iter().copied().fold(0f32, f32::max);
    assert!(score_max > 0.3, "no ball score in the head: {score_max}");
}
