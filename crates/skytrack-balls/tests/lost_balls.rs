//! A ball hidden for longer than the tracker tolerates (a robot standing on it) is found again
//! the frame it re-emerges, because the stage keeps searching its last place
//! (`BallStageConfig::lost_search_frames`), instead of at the next whole-frame pass; nothing is
//! reported while it is hidden. With the memory off, the same ball stays lost.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use skytrack_balls::{BallStage, BallStageConfig, default_model_path};
use skytrack_image::Image8;

const HIDDEN: std::ops::RangeInclusive<u32> = 3..=12;
const FRAMES: u32 = 24;

/// Paints the box (grown by 3 px) with the median colour of the ring around it: the ball is
/// gone and a flat patch of carpet is left.
fn hide(image: &Image8, b: [f64; 4]) -> Image8 {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let (x0, y0) = ((b[0] - 3.0).floor() as i64, (b[1] - 3.0).floor() as i64);
    let (x1, y1) = ((b[2] + 3.0).ceil() as i64, (b[3] + 3.0).ceil() as i64);
    let mut data = image.to_packed().data().to_vec();
    let mut ring: [Vec<u8>; 3] = Default::default();
    for y in (y0 - 6).max(0)..(y1 + 6).min(h) {
        for x in (x0 - 6).max(0)..(x1 + 6).min(w) {
            if x < x0 || x >= x1 || y < y0 || y >= y1 {
                for (c, v) in ring.iter_mut().enumerate() {
                    v.push(data[((y * w + x) * 3) as usize + c]);
                }
            }
        }
    }
    let median: Vec<u8> = ring
        .iter_mut()
        .map(|v| {
            v.sort_unstable();
            v[v.len() / 2]
        })
        .collect();
    for y in y0.max(0)..y1.min(h) {
        for x in x0.max(0)..x1.min(w) {
            for c in 0..3 {
                data[((y * w + x) * 3) as usize + c] = median[c];
            }
        }
    }
    Image8::from_vec(image.width(), image.height(), 3, data).unwrap()
}

/// Frames (index) in which a ball is reported within 10 cm of `p`.
fn reported_near(
    config: BallStageConfig,
    camera: &skytrack_camera::CameraModel,
    field_from_camera: nalgebra::Isometry3<f64>,
    frames: &[Image8],
    p: nalgebra::Vector3<f64>,
) -> Vec<u32> {
    let mut stage = BallStage::new(config, camera, field_from_camera).unwrap();
    let mut seen = Vec::new();
    for (f, image) in frames.iter().enumerate() {
        let stamp = 1_000_000_000 + f as u64 * 27_777_778;
        let reports = stage.process(image, stamp).unwrap();
        if reports
            .iter()
            .any(|r| (r.position_in_field - p).norm() < 0.1)
        {
            seen.push(f as u32);
        }
    }
    seen
}

#[test]
fn a_ball_hidden_for_ten_frames_is_found_again_when_it_re_emerges() {
    let scene = skytrack_synth::build_scene("balls_rest", 23, Some(1)).unwrap();
    let cam = scene.cameras[0].clone();
    let mut render = skytrack_synth::render_frame(&scene, 0, 0).unwrap();
    let image = scene
        .effects
        .apply(render.width, render.height, &mut render.rgb, 0)
        .unwrap();
    let mut config = BallStageConfig::new(scene.ball_radius, default_model_path());
    // One whole-frame pass only (frame 0's): whatever is found later is found by crops.
    config.full_frame_interval = 1000;
    let probe = BallStage::new(config.clone(), &cam.model, cam.field_from_camera).unwrap();
    // The first fully visible ball.
    let (p, b) = scene
        .balls
        .iter()
        .find_map(|ball| {
            let vis = render
                .visibility
                .iter()
                .find(|v| v.frame_name == format!("ball_{}", ball.number))?
                .visible_fraction();
            let p = ball
                .field_from_ball
                .at(scene.frame_time(0))
                .translation
                .vector;
            (vis > 0.99).then_some((p, probe.expected_box(&p)?))
        })
        .expect("a fully visible ball in balls_rest frame 0");
    drop(probe);
    let hidden = hide(&image, b);
    let frames: Vec<Image8> = (0..FRAMES)
        .map(|f| {
            if HIDDEN.contains(&f) {
                hidden.clone()
            } else {
                image.clone()
            }
        })
        .collect();
    assert!(
        config.tracker.max_missed < HIDDEN.count() as u32,
        "the ball must be hidden for longer than the tracker keeps a track"
    );

    let with_memory = reported_near(
        config.clone(),
        &cam.model,
        cam.field_from_camera,
        &frames,
        p,
    );
    eprintln!("with the memory: reported in frames {with_memory:?}");
    let expected: Vec<u32> = (0..FRAMES).filter(|f| !HIDDEN.contains(f)).collect();
    assert_eq!(
        with_memory, expected,
        "reported in the frames it is seen, and only those"
    );

    let mut off = config;
    off.lost_search_frames = 0;
    let without = reported_near(off, &cam.model, cam.field_from_camera, &frames, p);
    eprintln!("without: reported in frames {without:?}");
    assert_eq!(
        without,
        vec![0, 1, 2],
        "without the memory the ball waits for the next pass"
    );
}
