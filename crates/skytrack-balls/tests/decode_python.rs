//! The Rust stage's head decoder (peaks, ties, NMS, count limit, valid area) against
//! models/training/ball_metrics.py's, which the training script and the benchmark use for the
//! held-out AP: on the same random head both keep the same boxes, so the AP the training script
//! prints is the AP of what the stage would detect.

use rand::{Rng, SeedableRng};
use skytrack_balls::DecodeOptions;
use skytrack_balls::detector::decode;

#[test]
fn rust_and_python_decoders_keep_the_same_boxes() {
    let (gw, gh, stride) = (40usize, 30usize, 4u32);
    let plane = gw * gh;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut head = vec![0f32; 5 * plane];
    for v in &mut head[..plane] {
        *v = rng.random_range(0.0..0.2);
    }
    // Blobs, some overlapping (NMS has work), some on the border and the last row/column
    // (the valid-area test), and plateaus of equal scores (the tie rule).
    for k in 0..60 {
        let (x, y) = (rng.random_range(0..gw), rng.random_range(0..gh));
        let peak: f32 = rng.random_range(0.05..1.0);
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx < 0 || ny < 0 || nx >= gw as i64 || ny >= gh as i64 {
                    continue;
                }
                let i = ny as usize * gw + nx as usize;
                let v = if k % 5 == 0 { peak } else { peak * 0.8 };
                head[i] = head[i].max(v);
            }
        }
        head[y * gw + x] = head[y * gw + x].max(peak);
    }
    for i in 0..plane {
        head[plane + i] = rng.random_range(-0.2..1.2);
        head[2 * plane + i] = rng.random_range(-0.2..1.2);
        head[3 * plane + i] = rng.random_range(4.0..40.0);
        head[4 * plane + i] = rng.random_range(4.0..40.0);
    }
    // Confident peaks in the last column and row whose centres fall past the last pixel centre
    // (dropped: in a padded input that is padding) or just before it (kept).
    for (x, y, offset) in [
        (gw - 1, 5, 0.95f32),
        (gw - 1, 15, 0.3),
        (8, gh - 1, 0.9),
        (20, gh - 1, 0.1),
    ] {
        head[y * gw + x] = 0.99;
        head[plane + y * gw + x] = offset;
        head[2 * plane + y * gw + x] = offset;
    }
    // Two confident peaks two cells apart with 30 px boxes (IoU 0.58): NMS keeps one.
    for (x, score) in [(10, 0.97f32), (12, 0.96)] {
        head[10 * gw + x] = score;
        head[3 * plane + 10 * gw + x] = 30.0;
        head[4 * plane + 10 * gw + x] = 30.0;
    }
    head[10 * gw + 11] = 0.5;
    let options = DecodeOptions {
        score_threshold: 0.05,
        nms_iou: 0.3,
        max_detections: 20,
    };
    let valid = (
        (gw as u32 * stride) as f64 - 0.5,
        (gh as u32 * stride) as f64 - 0.5,
    );
    let ours = decode(&head, gw, gh, stride, &options, valid);
    assert_eq!(ours.len(), 20, "the count limit is not exercised");
    let border = ours.iter().filter(|d| d.score == 0.99).count();
    assert_eq!(border, 2, "the valid-area test is not exercised");
    assert!(
        ours.iter().any(|d| d.score == 0.97) && !ours.iter().any(|d| d.score == 0.96),
        "the NMS is not exercised"
    );

    let dir = std::env::temp_dir().join(format!("skytrack-balls-decode-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (inp, out) = (dir.join("head.f32"), dir.join("dets.json"));
    let bytes: Vec<u8> = head.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&inp, bytes).unwrap();
    let args = [
        inp.to_str().unwrap().to_string(),
        gh.to_string(),
        gw.to_string(),
        stride.to_string(),
        options.score_threshold.to_string(),
        options.nms_iou.to_string(),
        options.max_detections.to_string(),
        out.to_str().unwrap().to_string(),
    ];
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    skytrack_pypeer::run("balls_decode_peer.py", &args);
    let theirs: Vec<[f64; 5]> =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(theirs.len(), ours.len(), "detection counts differ");
    for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
        let mine = [
            a.score as f64,
            a.cx - a.width / 2.0,
            a.cy - a.height / 2.0,
            a.cx + a.width / 2.0,
            a.cy + a.height / 2.0,
        ];
        for (m, t) in mine.iter().zip(b) {
            assert!(
                (m - t).abs() < 1e-9,
                "detection {k}: rust {mine:?}, python {b:?}"
            );
        }
    }
}
