//! Two of the goals on short renders: balls at rest are placed to a fraction of a
//! millimetre (bounds near the measured values), and no ball is reported on a flat disc or
//! sticker of a ball's colour lying beside real balls.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use skytrack_balls::{
    BallDetector, BallReport, BallStage, BallStageConfig, DecodeOptions, Region, default_model_path,
};
use skytrack_synth::{DecoyKind, Scene};

/// Per frame: the image, its stamp and the truth balls (position, visible fraction).
type Rendered = Vec<(
    skytrack_image::Image8,
    u64,
    Vec<(nalgebra::Vector3<f64>, f64)>,
)>;
/// Per frame: the truth balls and the reports.
type Frames = Vec<(Vec<(nalgebra::Vector3<f64>, f64)>, Vec<BallReport>)>;

fn render(scene: &Scene) -> Rendered {
    (0..scene.frames)
        .map(|f| {
            let mut render = skytrack_synth::render_frame(scene, 0, f).unwrap();
            let image = scene
                .effects
                .apply(render.width, render.height, &mut render.rgb, f as u64)
                .unwrap();
            let t = scene.frame_time(f);
            let truth = scene
                .balls
                .iter()
                .map(|b| {
                    let vis = render
                        .visibility
                        .iter()
                        .find(|v| v.frame_name == format!("ball_{}", b.number))
                        .map(|v| v.visible_fraction())
                        .unwrap_or(0.0);
                    (b.field_from_ball.at(t).translation.vector, vis)
                })
                .collect();
            (image, scene.frame_stamp_ns(f), truth)
        })
        .collect()
}

fn run(scene: &Scene, rendered: &Rendered, config: BallStageConfig) -> Frames {
    let cam = scene.cameras[0].clone();
    let mut stage = BallStage::new(config, &cam.model, cam.field_from_camera).unwrap();
    rendered
        .iter()
        .map(|(image, stamp, truth)| (truth.clone(), stage.process(image, *stamp).unwrap()))
        .collect()
}

/// (found, visible, errors of found visible balls in m, reports 0.3 m or more from every ball).
fn score(frames: &Frames) -> (usize, usize, Vec<f64>, Vec<BallReport>) {
    let (mut found, mut visible, mut errors, mut false_reports) = (0, 0, Vec::new(), Vec::new());
    for (truth, reports) in frames {
        for (p, vis) in truth {
            if *vis < 0.5 {
                continue;
            }
            visible += 1;
            let d = reports
                .iter()
                .map(|r| (r.position_in_field - p).norm())
                .fold(f64::INFINITY, f64::min);
            if d < 0.3 {
                found += 1;
                errors.push(d);
            }
        }
        for r in reports {
            if truth
                .iter()
                .all(|(p, _)| (r.position_in_field - p).norm() >= 0.3)
            {
                false_reports.push(r.clone());
            }
        }
    }
    (found, visible, errors, false_reports)
}

#[test]
fn balls_at_rest_are_placed_within_half_a_millimetre() {
    let mut scene = skytrack_synth::build_scene("balls_rest", 3, Some(4)).unwrap();
    scene.fps = 36.0;
    assert!(scene.balls.iter().all(|b| !b.field_from_ball.is_moving()));
    let config = BallStageConfig::new(scene.ball_radius, default_model_path());
    let frames = run(&scene, &render(&scene), config);
    let (found, visible, errors, false_reports) = score(&frames);
    let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    let max = errors.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "at rest: {found}/{visible} found, mean error {:.2} mm, max {:.2} mm",
        mean * 1e3,
        max * 1e3
    );
    // Measured on this run: 16/16 found, mean 0.30 mm, max 0.61 mm; bounds at 1.5x so that a
    // 2x regression fails.
    assert!(visible >= 8, "too few visible balls: {visible}");
    assert_eq!(found, visible, "{found}/{visible}");
    assert!(
        mean <= 0.00045,
        "mean error at rest {mean} m (measured 0.30 mm)"
    );
    assert!(
        max <= 0.0009,
        "max error at rest {max} m (measured 0.61 mm)"
    );
    assert!(false_reports.is_empty(), "{false_reports:?}");
}

#[test]
fn no_ball_is_reported_on_a_flat_disc() {
    let mut scene = skytrack_synth::build_scene("balls_discs", 4, Some(5)).unwrap();
    scene.fps = 36.0;
    let discs: Vec<_> = scene
        .decoys
        .iter()
        .filter(|d| matches!(d.kind, DecoyKind::Disc { .. }))
        .collect();
    assert!(discs.len() >= 8, "scene has {} discs", discs.len());
    let rendered = render(&scene);
    let config = BallStageConfig::new(scene.ball_radius, default_model_path());
    let frames = run(&scene, &rendered, config.clone());
    let (found, visible, _, false_reports) = score(&frames);
    eprintln!(
        "discs: {found}/{visible} balls found, {} false reports",
        false_reports.len()
    );
    assert!(visible >= 5, "too few visible balls: {visible}");
    assert_eq!(
        found, visible,
        "every real ball beside the discs (measured 10/10)"
    );
    assert!(
        false_reports.is_empty(),
        "reports away from every ball (on discs?): {false_reports:?}"
    );
    // The scene does test something: the discs are in view, each a patch of its own colour on
    // the carpet (since run 7 of the model card the network scores them below 0.02 even looking
    // straight at them at full resolution, so "no report" no longer needs the flat-disc check,
    // which `stage::tests::shading_tells_a_lit_sphere_from_a_flat_disc` covers on its own).
    let cam = &scene.cameras[0];
    let mut detector = BallDetector::load(&config.model, 1).unwrap();
    let loose = DecodeOptions {
        score_threshold: 0.02,
        ..DecodeOptions::default()
    };
    let image = &rendered[0].0;
    let project = |p: nalgebra::Point3<f64>| {
        let in_camera = cam.field_from_camera.inverse() * p;
        cam.model.project(&in_camera.coords)
    };
    let (w, h) = (image.width() as f64, image.height() as f64);
    let inside = |x: f64, y: f64| x >= 0.0 && y >= 0.0 && x < w && y < h;
    let mut in_view = 0;
    let mut boxed = Vec::new();
    for disc in &discs {
        let DecoyKind::Disc { radius, .. } = disc.kind else {
            continue;
        };
        let centre = nalgebra::Point3::from(disc.field_from_decoy.translation.vector);
        let (Some(px), Some(rim)) = (
            project(centre),
            project(centre + nalgebra::Vector3::new(radius, 0.0, 0.0)),
        ) else {
            continue;
        };
        let r_px = (rim - px).norm();
        let (ox, oy) = (px.x + 2.5 * r_px, px.y);
        if !(inside(px.x, px.y) && inside(ox, oy)) {
            continue;
        }
        let a = image.pixel(px.x as u32, px.y as u32);
        let b = image.pixel(ox as u32, oy as u32);
        let differs: u32 = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y) as u32).sum();
        if differs > 30 {
            in_view += 1;
        }
        let region = Region::around(image, px.x, px.y, config.crop_size);
        if let Some(score) = detector
            .detect(image, region, &loose)
            .unwrap()
            .into_iter()
            .filter(|d| (d.cx - px.x).hypot(d.cy - px.y) <= d.width.max(d.height) / 2.0)
            .map(|d| d.score)
            .reduce(f32::max)
        {
            boxed.push(score);
        }
    }
    eprintln!(
        "{in_view} discs in view, boxes on them at full resolution from score 0.02: {boxed:?}"
    );
    assert!(
        in_view >= 6,
        "only {in_view} discs stand out from the carpet in frame 0: the scene does not test disc rejection"
    );
}
