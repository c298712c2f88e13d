//! Ball benchmark: detection quality on held-out tiles, placement on the `thesis`, `match`,
//! `balls_rest` (balls lying still) and `balls_discs` (flat discs and stickers of the balls'
//! colours beside real balls) scenes at the thesis camera's 36 frames/s, speed at 2048x1536 with
//! the whole-frame pass on the stage's worker thread and the tag stage running beside the ball
//! stage (as the pipeline runs them: the whole-frame tag stage, the default, and the tag tracker,
//! `tags.tracking.enabled: true`, each beside its own ball stage on the same frames), and the HSV
//! colour-threshold baseline on the same frames (tests/python/balls_bench.py, run from here so the
//! numbers print side by side):
//!
//! `cargo run --release -p skytrack-balls --example bench_balls -- HELDOUT_DIR OUT_DIR [FRAMES]
//! [--model PATH]`
//!
//! `--model` benches a candidate model (with its `.json` beside it) instead of the bundled one,
//! so that it can be judged before it is shipped.
//! FRAMES (optional) sets every scene's length; by default thesis 15, match 30, balls_rest 20,
//! balls_discs 25, match_3 (`match` with three balls) 30. Rendered frames are kept in
//! OUT_DIR/frames (PNG, and each frame's ball visibility as JSON) and reused by a later run with
//! the same OUT_DIR and lengths, since rendering costs seconds per frame.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use skytrack_balls::{
    BallDetector, BallReport, BallStage, BallStageConfig, DecodeOptions, Region, default_model_path,
};
use skytrack_image::{CompressedFormat, Image8, Target, encode_compressed};
use skytrack_msgs::sensor_msgs::CompressedImage;
use skytrack_synth::{DecoyKind, Scene};
use skytrack_tags::{GrayView, TagStage, TagTracker, TagsConfig};

/// (label, scene, seed, frames): `match_3` is the `match` scene with a seed that gives it three
/// rolling balls, for the sustained update rate with three balls the ball issue asks for.
const SCENES: [(&str, &str, u64, u32); 5] = [
    ("thesis", "thesis", 21, 15),
    ("match", "match", 22, 30),
    ("balls_rest", "balls_rest", 23, 20),
    ("balls_discs", "balls_discs", 24, 25),
    ("match_3", "match", 24, 30),
];

fn read_png(path: &Path) -> Result<Image8, Box<dyn std::error::Error>> {
    let msg = CompressedImage {
        format: "png".into(),
        data: std::fs::read(path)?,
        ..Default::default()
    };
    Ok(skytrack_image::decode_compressed(
        &msg,
        &path.display().to_string(),
        Target::Bgr,
    )?)
}

/// The frame and each ball's visible fraction: from the cache in `dir` or rendered (and cached).
fn frame(
    label: &str,
    scene: &Scene,
    f: u32,
    dir: &Path,
) -> Result<(Image8, Vec<f64>), Box<dyn std::error::Error>> {
    let png = dir.join(format!("{label}_{f:03}.png"));
    let vis = dir.join(format!("{label}_{f:03}.vis.json"));
    if png.is_file() && vis.is_file() {
        let v: Vec<f64> = serde_json::from_str(&std::fs::read_to_string(&vis)?)?;
        if v.len() == scene.balls.len() {
            return Ok((read_png(&png)?, v));
        }
    }
    let mut render = skytrack_synth::render_frame(scene, 0, f)?;
    let image = scene
        .effects
        .apply(render.width, render.height, &mut render.rgb, f as u64)?;
    let visible: Vec<f64> = scene
        .balls
        .iter()
        .map(|b| {
            render
                .visibility
                .iter()
                .find(|v| v.frame_name == format!("ball_{}", b.number))
                .map(|v| v.visible_fraction())
                .unwrap_or(0.0)
        })
        .collect();
    std::fs::write(&png, encode_compressed(&image, CompressedFormat::Png)?.data)?;
    std::fs::write(&vis, serde_json::to_string(&visible)?)?;
    Ok((image, visible))
}

/// As the pipeline runs them: the ball stage on a scoped thread, `tags` (returning how many tags
/// it found) on this one; the reports, the tag count and the wall time of both in ms.
fn side_by_side(
    stage: &mut BallStage,
    image: &Image8,
    stamp: u64,
    tags: impl FnOnce() -> Result<usize, String>,
) -> Result<(Vec<BallReport>, usize, f64), String> {
    let t = Instant::now();
    let (balls, tag_count) = std::thread::scope(|s| {
        let balls = s.spawn(|| stage.process(image, stamp));
        let tag_count = tags();
        let balls = balls
            .join()
            .map_err(|_| "ball stage panicked".to_string())
            .and_then(|r| r.map_err(|e| e.to_string()));
        (balls, tag_count)
    });
    let ms = t.elapsed().as_secs_f64() * 1e3;
    Ok((balls?, tag_count?, ms))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let model_at = args.iter().position(|a| a == "--model");
    let model = match model_at {
        Some(i) => PathBuf::from(args.get(i + 1).ok_or("--model needs a path")?),
        None => default_model_path(),
    };
    let positional: Vec<&String> = args
        .iter()
        .enumerate()
        .filter(|(i, _)| model_at.is_none_or(|m| *i != m && *i != m + 1))
        .map(|(_, a)| a)
        .collect();
    let [_, heldout, out, rest @ ..] = positional.as_slice() else {
        return Err("usage: bench_balls HELDOUT_DIR OUT_DIR [FRAMES] [--model PATH]".into());
    };
    let frames_all: Option<u32> = rest.first().map(|s| s.parse()).transpose()?;
    let out = PathBuf::from(out);
    let frames_dir = out.join("frames");
    std::fs::create_dir_all(&frames_dir)?;

    // 1. Held-out tiles: raw detections (threshold 0.05) for the AP computed in Python.
    let mut detector = BallDetector::load(&model, 1)?;
    println!("model {}", model.display());
    let labels = std::fs::read_to_string(PathBuf::from(heldout).join("labels.jsonl"))?;
    let mut dets_json = String::from("[");
    let loose = DecodeOptions {
        score_threshold: 0.05,
        nms_iou: 0.3,
        max_detections: 20,
    };
    for (i, line) in labels.lines().enumerate() {
        let v: serde_json::Value = serde_json::from_str(line)?;
        let file = v["file"].as_str().ok_or("labels: no file")?;
        let img = read_png(&PathBuf::from(heldout).join(file))?;
        let dets = detector.detect(&img, Region::whole(&img, 1), &loose)?;
        if i > 0 {
            dets_json.push(',');
        }
        dets_json.push('[');
        for (k, d) in dets.iter().enumerate() {
            if k > 0 {
                dets_json.push(',');
            }
            write!(
                dets_json,
                "[{:.4},{:.3},{:.3},{:.3},{:.3}]",
                d.score,
                d.cx - d.width / 2.0,
                d.cy - d.height / 2.0,
                d.cx + d.width / 2.0,
                d.cy + d.height / 2.0
            )?;
        }
        dets_json.push(']');
    }
    dets_json.push(']');
    std::fs::write(out.join("heldout_dets.json"), dets_json)?;
    drop(detector);

    // 2. Scenes at the thesis camera's 36 frames/s, ball stage and tag stage side by side.
    let mut report = String::from("{");
    for (si, (name, scene_name, seed, default_frames)) in SCENES.iter().enumerate() {
        let frames = frames_all.unwrap_or(*default_frames);
        let mut scene = skytrack_synth::build_scene(scene_name, *seed, Some(frames))?;
        scene.fps = 36.0;
        let cam = scene.cameras[0].clone();
        let config = BallStageConfig::new(scene.ball_radius, model.clone());
        let (interval, lag) = (config.full_frame_interval, config.full_frame_lag);
        let mut stage = BallStage::new(config.clone(), &cam.model, cam.field_from_camera)?;
        let tags_config = TagsConfig {
            family: scene.family,
            size: scene.default_tag_size,
            ..Default::default()
        };
        let mut tags = TagStage::new(tags_config.clone(), &[], cam.field_from_camera)?;
        // The same frames again as tracking mode runs them: windows around tracked tags on this
        // thread, whole-frame scans on the tracker's scanner thread. Its own ball stage (the
        // same configuration, so the same reports) keeps the two timings apart.
        let mut tracked_stage = BallStage::new(config, &cam.model, cam.field_from_camera)?;
        let mut tracking_config = tags_config;
        tracking_config.tracking.enabled = true;
        let mut tracker = TagTracker::new(tracking_config, &[], cam.field_from_camera)?;
        let mut reports_differ = 0usize;
        let mut rows = Vec::new();
        let mut timing_rows = Vec::new();
        for f in 0..scene.frames {
            let (image, visible) = frame(name, &scene, f, &frames_dir)?;
            let gray = skytrack_image::to_gray(&image);
            let stamp = scene.frame_stamp_ns(f);
            let (reports, tag_count, frame_ms) = side_by_side(&mut stage, &image, stamp, || {
                let view = GrayView::from_image8(&gray).map_err(|e| e.to_string())?;
                let frame = tags.process(&view, &cam.model).map_err(|e| e.to_string())?;
                Ok(frame.observations.len())
            })?;
            let (tracked_reports, tracked_tags, tracking_frame_ms) =
                side_by_side(&mut tracked_stage, &image, stamp, || {
                    let frame = tracker
                        .process(&gray, &cam.model)
                        .map_err(|e| e.to_string())?;
                    Ok(frame.tags.observations.len())
                })?;
            if tracked_reports != reports {
                reports_differ += 1;
            }
            let timings = stage.timings();
            timing_rows.push(format!(
                "{{\"frame_ms\":{frame_ms:.3},\"tracking_frame_ms\":{tracking_frame_ms:.3},\
                 \"ball_ms\":{:.3},\"crop_ms\":{:.3},\"crops\":{},\
                 \"catch_up\":{},\"full_ms\":{},\"wait_ms\":{:.3},\"tags\":{tag_count},\
                 \"tracked_tags\":{tracked_tags}}}",
                timings.total_ms,
                timings.crop_ms,
                timings.crops,
                timings.catch_up_crops,
                timings
                    .full_frame_ms
                    .map(|m| format!("{m:.3}"))
                    .unwrap_or_else(|| "null".into()),
                timings.full_frame_wait_ms,
            ));
            let time = scene.frame_time(f);
            let truth: Vec<String> = scene
                .balls
                .iter()
                .zip(&visible)
                .map(|(b, vis)| {
                    let p = b.field_from_ball.at(time).translation.vector;
                    let speed = (b.field_from_ball.at(time + 0.005).translation.vector - p).norm()
                        / 0.005;
                    let px = stage
                        .expected_box(&p)
                        .map(|b| format!("[{:.2},{:.2},{:.2},{:.2}]", b[0], b[1], b[2], b[3]))
                        .unwrap_or_else(|| "null".into());
                    format!(
                        "{{\"p\":[{:.5},{:.5},{:.5}],\"speed\":{speed:.3},\"visible\":{vis:.3},\"box\":{px}}}",
                        p.x, p.y, p.z
                    )
                })
                .collect();
            let reps: Vec<String> = reports
                .iter()
                .map(|r| {
                    format!(
                        "{{\"n\":{},\"p\":[{:.5},{:.5},{:.5}]}}",
                        r.number,
                        r.position_in_field.x,
                        r.position_in_field.y,
                        r.position_in_field.z
                    )
                })
                .collect();
            rows.push(format!(
                "{{\"truth\":[{}],\"reports\":[{}]}}",
                truth.join(","),
                reps.join(",")
            ));
        }
        let discs: Vec<String> = scene
            .decoys
            .iter()
            .filter_map(|d| match d.kind {
                DecoyKind::Disc { radius, .. } => {
                    let t = d.field_from_decoy.translation;
                    Some(format!("[{:.4},{:.4},{:.4}]", t.x, t.y, radius))
                }
                _ => None,
            })
            .collect();
        if si > 0 {
            report.push(',');
        }
        let (k, d) = (cam.model.k(), cam.model.distortion().coefficients());
        write!(
            report,
            "\"{name}\":{{\"frames\":[{}],\"timings\":[{}],\"discs\":[{}],\"interval\":{interval},\
             \"lag\":{lag},\"radius\":{},\"camera\":{{\"k\":[{},{},{},{}],\"d\":{:?},\"t\":[{},{},{}],\
             \"q\":[{},{},{},{}]}}}}",
            rows.join(","),
            timing_rows.join(","),
            discs.join(","),
            scene.ball_radius,
            k[(0, 0)],
            k[(1, 1)],
            k[(0, 2)],
            k[(1, 2)],
            d,
            cam.field_from_camera.translation.x,
            cam.field_from_camera.translation.y,
            cam.field_from_camera.translation.z,
            cam.field_from_camera.rotation.i,
            cam.field_from_camera.rotation.j,
            cam.field_from_camera.rotation.k,
            cam.field_from_camera.rotation.w,
        )?;
        eprintln!("{name}: {} frames processed", scene.frames);
        if reports_differ > 0 {
            return Err(format!(
                "{name}: the second ball stage (beside the tag tracker) reported differently in \
                 {reports_differ} frames: the stage is not deterministic"
            )
            .into());
        }
    }
    report.push('}');
    std::fs::write(out.join("scenes.json"), report)?;

    // 3. The Python side: AP and PR curve from the detections, the HSV baseline, the table.
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let status = std::process::Command::new(root.join(".venv/bin/python"))
        .arg(root.join("tests/python/balls_bench.py"))
        .arg(heldout)
        .arg(&out)
        .status()?;
    if !status.success() {
        return Err(format!("balls_bench.py failed: {status}").into());
    }
    Ok(())
}
