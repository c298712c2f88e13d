//! A ball the shrunk whole-frame pass scores below `score_threshold` is still found when a
//! full-resolution crop scores it above (`proposal_score_threshold`), and it is the crop's score
//! that decides: with proposals only from `score_threshold` (the old rule) the same ball is lost
//! until a later pass. This is how run 4 of the model card lost a ball for 16 frames of the
//! match bag (whole-frame score 0.346 against the threshold 0.35).

use nalgebra::Point2;
use skytrack_balls::{
    BallDetector, BallStage, BallStageConfig, DecodeOptions, Region, default_model_path,
};

/// The best score of a box within `gate` px of `p` among `found`.
fn score_near(found: &[skytrack_balls::Detection], p: Point2<f64>, gate: f64) -> Option<f32> {
    found
        .iter()
        .filter(|d| (Point2::new(d.cx, d.cy) - p).norm() <= gate)
        .map(|d| d.score)
        .reduce(f32::max)
}

#[test]
fn a_proposal_below_the_threshold_is_confirmed_at_full_resolution() {
    let mut scene = skytrack_synth::build_scene("match", 11, Some(8)).unwrap();
    scene.fps = 36.0;
    let cam = scene.cameras[0].clone();
    let base = BallStageConfig::new(scene.ball_radius, default_model_path());
    let mut detector = BallDetector::load(&base.model, 1).unwrap();
    let low = DecodeOptions {
        score_threshold: 0.05,
        ..DecodeOptions::default()
    };
    let probe = BallStage::new(base.clone(), &cam.model, cam.field_from_camera).unwrap();
    // The (frame, ball) whose crop score beats its whole-frame score by the most.
    let mut best: Option<(u32, Point2<f64>, f32, f32)> = None;
    let mut images = Vec::new();
    for f in 0..scene.frames {
        let mut render = skytrack_synth::render_frame(&scene, 0, f).unwrap();
        let image = scene
            .effects
            .apply(render.width, render.height, &mut render.rgb, f as u64)
            .unwrap();
        let whole = detector
            .detect(&image, Region::whole(&image, base.full_frame_shrink), &low)
            .unwrap();
        for ball in &scene.balls {
            let vis = render
                .visibility
                .iter()
                .find(|v| v.frame_name == format!("ball_{}", ball.number))
                .map(|v| v.visible_fraction())
                .unwrap_or(0.0);
            let p = ball
                .field_from_ball
                .at(scene.frame_time(f))
                .translation
                .vector;
            let Some(b) = probe.expected_box(&p) else {
                continue;
            };
            if vis < 0.9 {
                continue;
            }
            let c = Point2::new((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0);
            let gate = (b[2] - b[0]) / 2.0;
            let crop = detector
                .detect(
                    &image,
                    Region::around(&image, c.x, c.y, base.crop_size),
                    &low,
                )
                .unwrap();
            let (Some(sw), Some(sc)) = (score_near(&whole, c, gate), score_near(&crop, c, gate))
            else {
                continue;
            };
            if best.is_none_or(|(_, _, w, c)| sc - sw > c - w) {
                best = Some((f, c, sw, sc));
            }
        }
        images.push((image, scene.frame_stamp_ns(f)));
    }
    let (f, c, whole_score, crop_score) =
        best.expect("no fully visible ball scored in both the whole frame and a crop");
    eprintln!("frame {f}: ball at {c:?}, whole-frame score {whole_score:.3}, crop {crop_score:.3}");
    assert!(
        crop_score - whole_score >= 0.08,
        "no ball scores clearly lower in the shrunk whole frame than in a full-resolution crop \
         (best: frame {f}, {whole_score:.3} vs {crop_score:.3}); this scene no longer tests the rule"
    );
    // A threshold between the two scores, proposals from below the whole-frame score.
    let mut config = base.clone();
    config.score_threshold = (whole_score + crop_score) / 2.0;
    config.proposal_score_threshold = whole_score - 0.03;
    config.full_frame_interval = 1000;
    let found = |config: BallStageConfig| {
        let mut stage = BallStage::new(config, &cam.model, cam.field_from_camera).unwrap();
        let (image, stamp) = &images[f as usize];
        // The stage's first frame is searched whole and used at once.
        let reports = stage.process(image, *stamp).unwrap();
        reports.iter().any(|r| {
            (Point2::new(r.detection.cx, r.detection.cy) - c).norm() <= r.detection.width / 2.0
        })
    };
    assert!(found(config.clone()), "weak proposal not confirmed");
    let mut old_rule = config;
    old_rule.proposal_score_threshold = old_rule.score_threshold;
    assert!(
        !found(old_rule),
        "found without the weak proposal: the scene does not test the rule"
    );
}
