//! Ball benchmark: detection quality on held-out tiles, placement on the `thesis`, `match`,
//! `balls_rest` (balls lying still) and `balls_discs` (flat discs and stickers of the balls'
//! colours beside real balls) scenes at the thesis camera's 36 frames/s, speed at 2048x1536 with
//! the whole-frame pass on the stage's worker thread and the tag stage running beside the ball
//! stage (as the pipeline runs them: the whole-frame tag stage, the default, and the tag tracker,
//! `tags.tracking.enabled: true`, each beside its own ball stage on the same frames), and two
//! colour-threshold baselines on the same frames, printed side by side
//! (tests/python/balls_bench.py, run from here): the naive HSV filter, one frame at a time, and
//! the same HSV blobs fed through our own [`Tracker`] with the stage's default
//! [`TrackerOptions`] and still-ball averaging ("HSV + tracker"), so that the table shows what
//! the detector adds over a colour filter given the same tracking:
//!
//! `cargo run --release -p skytrack-balls --example bench_balls -- HELDOUT_DIR OUT_DIR [FRAMES]
//! [--model PATH] [--seeds tuning|fresh]`
//!
//! `--model` benches a candidate model (with its `.json` beside it) instead of the bundled one,
//! so that it can be judged before it is shipped.
//! `--seeds` picks the scenes' seed set (issue 18). `tuning` (the default, so that older numbers
//! reproduce) is thesis 21, match 22, balls_rest 23, balls_discs 24, match_3 24: the frames the
//! stage's constants were chosen on (`lost_search_frames`, still-ball averaging, the rim
//! constants, `proposal_score_threshold`), so its numbers are not a fair test of them. `fresh`
//! is thesis 121, match 122, balls_rest 123, balls_discs 124, match_3 126 (the first seed from
//! 125 on whose `match` scene has three balls, chosen by its ball count alone; the count depends
//! on the length too, so with FRAMES the first such seed at that length), written down on
//! 2026-12-25 after all of that tuning and never used to choose anything: report on it.
//! "HSV + tracker" places each blob's enclosing-circle centre with the stage's [`place_ball`]
//! and the stage's pixel sigma for an outline centre, so its measurements join the still
//! windows as the stage's refined ones do (the stage's size and flat-disc checks belong to the
//! detector's side and are not applied to it).
//! FRAMES (optional) sets every scene's length; by default thesis 15, match 30, balls_rest 20,
//! balls_discs 25, match_3 (`match` with three balls) 30. Rendered frames are kept in
//! OUT_DIR/frames/LABEL_seedSEED_FRAMESf/ (PNG, and each frame's ball visibility as JSON), one
//! folder per scene, seed and length, and reused by a later run that asks for the same scene,
//! seed and length, since rendering costs seconds per frame.
//!
//! Files written to OUT_DIR: `heldout_dets.json`, `scenes.json` (truth, the stage's reports,
//! timings, cameras), `hsv_measurements.json` (the naive baseline's blobs per frame, from
//! `balls_bench.py --hsv-measurements OUT_DIR`), `hsv_tracked.json` (those blobs through the
//! tracker), `balls_pr.png`.

use std::ffi::OsStr;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{Point2, Vector2, Vector3};
use skytrack_balls::{
    BallDetector, BallReport, BallStage, BallStageConfig, DecodeOptions, Measurement, Region,
    Tracker, TrackerOptions, default_model_path, place_ball,
};
use skytrack_image::{CompressedFormat, Image8, Target, encode_compressed};
use skytrack_msgs::sensor_msgs::CompressedImage;
use skytrack_synth::{DecoyKind, Scene, SceneCamera};
use skytrack_tags::{GrayView, TagStage, TagTracker, TagsConfig};

/// (label, scene, seed, frames): `match_3` is the `match` scene with a seed that gives it three
/// rolling balls, for the sustained update rate with three balls the ball issue asks for.
type SceneSpec = (&'static str, &'static str, u64, u32);

/// The seeds the stage's constants were chosen on (see the module doc): `--seeds tuning`.
const TUNING_SCENES: [SceneSpec; 5] = [
    ("thesis", "thesis", 21, 15),
    ("match", "match", 22, 30),
    ("balls_rest", "balls_rest", 23, 20),
    ("balls_discs", "balls_discs", 24, 25),
    ("match_3", "match", 24, 30),
];

/// Seeds written down after the tuning and never used to choose anything: `--seeds fresh`.
/// `match_3`'s is the first from [`FRESH_MATCH_3_FROM`] on whose `match` scene has three balls
/// at the length asked for ([`three_ball_seed`]; 126 at the default 30 frames).
const FRESH_SCENES: [SceneSpec; 5] = [
    ("thesis", "thesis", 121, 15),
    ("match", "match", 122, 30),
    ("balls_rest", "balls_rest", 123, 20),
    ("balls_discs", "balls_discs", 124, 25),
    ("match_3", "match", 126, 30),
];

/// Where the fresh `match_3`'s seed search starts.
const FRESH_MATCH_3_FROM: u64 = 125;

/// Pixel standard deviation the stage gives a centre taken from the ball's outline (its
/// `refine` step, `stage/placing.rs`); an HSV blob's enclosing circle is such a centre, so its
/// measurements join the tracks' still windows exactly as the stage's outline centres do.
const OUTLINE_SIGMA_PX: f64 = 0.15;

/// The first seed from `from` on whose `match` scene of `frames` frames has three balls (the
/// ball count depends on the length too: the robots' steering draws from the same generator).
fn three_ball_seed(from: u64, frames: u32) -> Result<u64, Box<dyn std::error::Error>> {
    for seed in from..from + 1000 {
        if skytrack_synth::build_scene("match", seed, Some(frames))?
            .balls
            .len()
            == 3
        {
            return Ok(seed);
        }
    }
    Err(format!("no `match` scene of {frames} frames with three balls from seed {from} on").into())
}

/// One scene's HSV blobs, frame by frame, as `balls_bench.py --hsv-measurements` writes them:
/// (centre x, centre y, radius) in pixels and the blob's fill (0..1) as its score.
#[derive(serde::Deserialize)]
struct HsvScene {
    blobs: Vec<Vec<[f64; 4]>>,
}

/// One "HSV + tracker" report: the track's number and the ball's place in `field`.
type HsvReport = (u32, Vector3<f64>);

/// The HSV blobs through the ball stage's own tracker, as the stage runs its placed boxes
/// after the detector: each blob centre placed on z = radius by [`place_ball`] (the stage's
/// placement), measured with [`OUTLINE_SIGMA_PX`], `Tracker::update` with the stage's
/// `max_balls`, and each numbered measurement reported at its track's smoothed place where the
/// track has one (the still-ball averaging: `stage/report.rs`). Per frame the reports
/// (number, position in `field`), and the time taken in ms.
fn track_blobs(
    blobs: &[Vec<[f64; 4]>],
    stamps: &[u64],
    cam: &SceneCamera,
    config: &BallStageConfig,
) -> (Vec<Vec<HsvReport>>, f64) {
    let t = Instant::now();
    let mut tracker = Tracker::new(config.tracker.clone());
    let mut out = Vec::with_capacity(blobs.len());
    for (frame, &stamp) in blobs.iter().zip(stamps) {
        let placed: Vec<(Vector3<f64>, Measurement)> = frame
            .iter()
            .filter_map(|&[cx, cy, _, fill]| {
                let p = place_ball(
                    &cam.model,
                    &cam.field_from_camera,
                    &Point2::new(cx, cy),
                    config.radius,
                    OUTLINE_SIGMA_PX,
                )?;
                let m = Measurement {
                    position: Vector2::new(p.position_in_field.x, p.position_in_field.y),
                    covariance: p.covariance.fixed_view::<2, 2>(0, 0).into_owned(),
                    score: fill as f32,
                    outline: true,
                };
                Some((p.position_in_field, m))
            })
            .collect();
        let measurements: Vec<Measurement> = placed.iter().map(|(_, m)| *m).collect();
        let numbers = tracker.update(stamp, &measurements, config.max_balls);
        let mut reports: Vec<HsvReport> = placed
            .iter()
            .zip(numbers)
            .filter_map(|((p, _), n)| {
                let number = n?;
                let mut p = *p;
                if let Some((xy, _)) = tracker.track(number).and_then(|t| t.smoothed()) {
                    p.x = xy.x;
                    p.y = xy.y;
                }
                Some((number, p))
            })
            .collect();
        reports.sort_by_key(|r| r.0);
        out.push(reports);
    }
    (out, t.elapsed().as_secs_f64() * 1e3)
}

/// Runs `tests/python/balls_bench.py` with `args`.
fn balls_bench_py(args: &[&OsStr]) -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let status = std::process::Command::new(root.join(".venv/bin/python"))
        .arg(root.join("tests/python/balls_bench.py"))
        .args(args)
        .status()?;
    if !status.success() {
        return Err(format!("balls_bench.py {args:?} failed: {status}").into());
    }
    Ok(())
}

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
    scene: &Scene,
    f: u32,
    dir: &Path,
) -> Result<(Image8, Vec<f64>), Box<dyn std::error::Error>> {
    let png = dir.join(format!("{f:03}.png"));
    let vis = dir.join(format!("{f:03}.vis.json"));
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
    let usage = "usage: bench_balls HELDOUT_DIR OUT_DIR [FRAMES] [--model PATH] \
                 [--seeds tuning|fresh]";
    let model_at = args.iter().position(|a| a == "--model");
    let seeds_at = args.iter().position(|a| a == "--seeds");
    let model = match model_at {
        Some(i) => PathBuf::from(args.get(i + 1).ok_or("--model needs a path")?),
        None => default_model_path(),
    };
    let seed_set = match seeds_at {
        Some(i) => args
            .get(i + 1)
            .ok_or("--seeds needs tuning or fresh")?
            .as_str(),
        None => "tuning",
    };
    let scene_specs = match seed_set {
        "tuning" => TUNING_SCENES,
        "fresh" => FRESH_SCENES,
        other => return Err(format!("--seeds {other}: tuning or fresh").into()),
    };
    let flags: Vec<usize> = [model_at, seeds_at].into_iter().flatten().collect();
    let positional: Vec<&String> = args
        .iter()
        .enumerate()
        .filter(|(i, _)| flags.iter().all(|f| i != f && *i != f + 1))
        .map(|(_, a)| a)
        .collect();
    let [_, heldout, out, rest @ ..] = positional.as_slice() else {
        return Err(usage.into());
    };
    if rest.len() > 1 {
        return Err(usage.into());
    }
    let frames_all: Option<u32> = rest.first().map(|s| s.parse()).transpose()?;
    let out = PathBuf::from(out);
    let frames_root = out.join("frames");
    std::fs::create_dir_all(&frames_root)?;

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
    println!("seed set {seed_set}");
    let mut report = String::from("{");
    // Per scene, what the HSV + tracker baseline needs after the Python side found the blobs.
    let mut hsv_inputs: Vec<(&str, SceneCamera, BallStageConfig, Vec<u64>)> = Vec::new();
    for (si, &(name, scene_name, seed, default_frames)) in scene_specs.iter().enumerate() {
        let frames = frames_all.unwrap_or(default_frames);
        let seed = if seed_set == "fresh" && name == "match_3" {
            let found = three_ball_seed(FRESH_MATCH_3_FROM, frames)?;
            if frames == default_frames && found != seed {
                return Err(format!(
                    "match_3: the first three-ball seed from {FRESH_MATCH_3_FROM} is now {found}, \
                     not {seed}: the scene generator changed, and so did the fresh set"
                )
                .into());
            }
            found
        } else {
            seed
        };
        let mut scene = skytrack_synth::build_scene(scene_name, seed, Some(frames))?;
        scene.fps = 36.0;
        let frames_name = format!("{name}_seed{seed}_{frames}f");
        let frames_dir = frames_root.join(&frames_name);
        std::fs::create_dir_all(&frames_dir)?;
        let cam = scene.cameras[0].clone();
        let config = BallStageConfig::new(scene.ball_radius, model.clone());
        let (interval, lag) = (config.full_frame_interval, config.full_frame_lag);
        // The stage's default tracking, which the HSV + tracker column runs with too.
        assert_eq!(config.tracker, TrackerOptions::default());
        hsv_inputs.push((
            name,
            cam.clone(),
            config.clone(),
            (0..scene.frames).map(|f| scene.frame_stamp_ns(f)).collect(),
        ));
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
            let (image, visible) = frame(&scene, f, &frames_dir)?;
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
            "\"{name}\":{{\"seed\":{seed},\"balls\":{},\"frames_dir\":\"frames/{frames_name}\",\
             \"frames\":[{}],\"timings\":[{}],\"discs\":[{}],\"interval\":{interval},\
             \"lag\":{lag},\"radius\":{},\"camera\":{{\"k\":[{},{},{},{}],\"d\":{:?},\"t\":[{},{},{}],\
             \"q\":[{},{},{},{}]}}}}",
            scene.balls.len(),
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
        eprintln!(
            "{name}: seed {seed}, {} balls, {} frames processed",
            scene.balls.len(),
            scene.frames
        );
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

    // 3. The HSV blobs (Python, OpenCV) through the stage's tracker, for the third column.
    balls_bench_py(&[OsStr::new("--hsv-measurements"), out.as_os_str()])?;
    let hsv: std::collections::HashMap<String, HsvScene> =
        serde_json::from_str(&std::fs::read_to_string(out.join("hsv_measurements.json"))?)?;
    let mut tracked = format!("{{\"seed_set\":\"{seed_set}\",\"scenes\":{{");
    for (si, (name, cam, config, stamps)) in hsv_inputs.iter().enumerate() {
        let scene = hsv
            .get(*name)
            .ok_or_else(|| format!("hsv_measurements.json: no scene {name}"))?;
        if scene.blobs.len() != stamps.len() {
            return Err(format!(
                "hsv_measurements.json: {name} has {} frames, not {}",
                scene.blobs.len(),
                stamps.len()
            )
            .into());
        }
        let (reports, ms) = track_blobs(&scene.blobs, stamps, cam, config);
        let frames: Vec<String> = reports
            .iter()
            .map(|reps| {
                let reps: Vec<String> = reps
                    .iter()
                    .map(|(n, p)| format!("{{\"n\":{n},\"p\":[{:.5},{:.5},{:.5}]}}", p.x, p.y, p.z))
                    .collect();
                format!("[{}]", reps.join(","))
            })
            .collect();
        if si > 0 {
            tracked.push(',');
        }
        write!(
            tracked,
            "\"{name}\":{{\"ms\":{ms:.3},\"reports\":[{}]}}",
            frames.join(",")
        )?;
    }
    tracked.push_str("}}");
    std::fs::write(out.join("hsv_tracked.json"), tracked)?;

    // 4. The Python side: AP and PR curve from the detections, the three columns.
    balls_bench_py(&[OsStr::new(heldout.as_str()), out.as_os_str()])
}
