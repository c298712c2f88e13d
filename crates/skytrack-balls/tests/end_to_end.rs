//! Renders a synthetic match (rolling balls, walking robots, realistic sensor) frame by frame,
//! runs the ball stage at the camera rate with the whole frame searched only every few frames
//! (on the stage's worker thread), and checks recall, error, that numbers stay with their balls
//! and that a second run gives the same reports.

use std::collections::HashMap;

use skytrack_balls::{BallStage, BallStageConfig, default_model_path, to_tf_message};

#[test]
fn match_scene_recall_error_and_numbering() {
    let mut scene = skytrack_synth::build_scene("match", 11, Some(14)).unwrap();
    scene.fps = 36.0;
    let cam = scene.cameras[0].clone();
    let mut config = BallStageConfig::new(scene.ball_radius, default_model_path());
    config.full_frame_interval = 6;
    let mut stage = BallStage::new(config.clone(), &cam.model, cam.field_from_camera).unwrap();
    // Every frame's reports, for the second run below.
    let mut first_run = Vec::new();
    let mut images = Vec::new();
    let (mut visible, mut found, mut false_reports) = (0, 0, 0);
    let mut errors = Vec::new();
    // ball_<truth> -> reported numbers.
    let mut numbers: HashMap<u32, Vec<u32>> = HashMap::new();
    for f in 0..scene.frames {
        let mut render = skytrack_synth::render_frame(&scene, 0, f).unwrap();
        let image = scene
            .effects
            .apply(render.width, render.height, &mut render.rgb, f as u64)
            .unwrap();
        let stamp = scene.frame_stamp_ns(f);
        let reports = stage.process(&image, stamp).unwrap();
        first_run.push(reports.clone());
        images.push((image, stamp));
        let tf = to_tf_message(&reports, stamp);
        assert_eq!(tf.transforms.len(), reports.len());
        let t = scene.frame_time(f);
        let mut matched = vec![false; reports.len()];
        for ball in &scene.balls {
            let truth = ball.field_from_ball.at(t).translation.vector;
            let vis = render
                .visibility
                .iter()
                .find(|v| v.frame_name == format!("ball_{}", ball.number))
                .map(|v| v.visible_fraction())
                .unwrap_or(0.0);
            let nearest = reports
                .iter()
                .enumerate()
                .map(|(i, r)| (i, (r.position_in_field - truth).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((i, d)) = nearest
                && d < 0.3
            {
                matched[i] = true;
                if vis > 0.5 {
                    errors.push(d);
                    numbers
                        .entry(ball.number)
                        .or_default()
                        .push(reports[i].number);
                }
            }
            if vis > 0.5 {
                visible += 1;
                if nearest.is_some_and(|(_, d)| d < 0.3) {
                    found += 1;
                }
            }
        }
        false_reports += matched.iter().filter(|m| !**m).count();
    }
    assert!(
        visible >= scene.frames as usize / 2,
        "scene shows too few balls: {visible}"
    );
    let recall = found as f64 / visible as f64;
    let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    let max = errors.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "recall {recall:.3} ({found}/{visible}), mean error {:.2} mm, max {:.2} mm, {false_reports} false",
        mean * 1e3,
        max * 1e3
    );
    // Bounds near what this exact run measures (13/13 found, mean 3.08 mm, max 6.83 mm; the
    // README's 1200-frame figures are on other scenes), so a 2x regression fails: every ball
    // found, mean and max within 1.5x.
    assert_eq!(found, visible, "recall {recall} ({found}/{visible})");
    assert!(mean <= 0.0045, "mean error {mean} m (measured 3.08 mm)");
    assert!(max <= 0.010, "max error {max} m (measured 6.83 mm)");
    assert_eq!(false_reports, 0, "reports more than 0.3 m from any ball");
    // Replay is deterministic: the whole-frame pass runs on its own thread, but its proposals
    // are used a fixed number of frames later, so a second run (here with the caller slowed
    // down, so the worker is always done early) gives exactly the same reports.
    let mut again = BallStage::new(config, &cam.model, cam.field_from_camera).unwrap();
    for (f, (image, stamp)) in images.iter().enumerate() {
        if f % 3 == 0 {
            std::thread::sleep(std::time::Duration::from_millis(300));
        }
        let reports = again.process(image, *stamp).unwrap();
        assert_eq!(reports, first_run[f], "frame {f}: second run differs");
    }
    for (ball, ns) in numbers {
        let first = ns[0];
        assert!(
            ns.iter().all(|&n| n == first),
            "ball_{ball} changed number: {ns:?}"
        );
    }
}
