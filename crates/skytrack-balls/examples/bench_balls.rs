//! Ball benchmark: detection quality on held-out tiles, placement on the `thesis` and `match`
//! scenes, speed at 2048x1536, and the HSV colour-threshold baseline on the same frames
//! (tests/python/balls_bench.py, run from here so the numbers print side by side):
//! `cargo run --release -p skytrack-balls --example bench_balls -- HELDOUT_DIR OUT_DIR [FRAMES]`.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use skytrack_balls::{
    BallDetector, BallStage, BallStageConfig, DecodeOptions, Region, default_model_path,
};
use skytrack_image::{CompressedFormat, encode_compressed};
use skytrack_msgs::sensor_msgs::CompressedImage;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, heldout, out, rest @ ..] = args.as_slice() else {
        return Err("usage: bench_balls HELDOUT_DIR OUT_DIR [FRAMES]".into());
    };
    let frames: u32 = rest.first().map(|s| s.parse()).transpose()?.unwrap_or(24);
    let out = PathBuf::from(out);
    std::fs::create_dir_all(out.join("frames"))?;
    let model = default_model_path();

    // 1. Held-out tiles: raw detections (threshold 0.05) for the AP computed in Python.
    let mut detector = BallDetector::load(&model, 1)?;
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
        let png = std::fs::read(PathBuf::from(heldout).join(file))?;
        let msg = CompressedImage {
            format: "png".into(),
            data: png,
            ..Default::default()
        };
        let img = skytrack_image::decode_compressed(&msg, file, skytrack_image::Target::Bgr)?;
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

    // 2. Scenes at the thesis camera's 36 frames/s.
    let mut report = String::from("{");
    for (si, (name, seed)) in [("thesis", 21u64), ("match", 22)].iter().enumerate() {
        let mut scene = skytrack_synth::build_scene(name, *seed, Some(frames))?;
        scene.fps = 36.0;
        let cam = scene.cameras[0].clone();
        let config = BallStageConfig::new(scene.ball_radius, model.clone());
        let mut stage = BallStage::new(config, &cam.model, cam.field_from_camera)?;
        let mut rows = Vec::new();
        let (mut full_ms, mut crop_ms, mut total_ms, mut fulls) = (0.0, 0.0, 0.0, 0);
        for f in 0..scene.frames {
            let mut render = skytrack_synth::render_frame(&scene, 0, f)?;
            let image =
                scene
                    .effects
                    .apply(render.width, render.height, &mut render.rgb, f as u64)?;
            let png = encode_compressed(&image, CompressedFormat::Png)?;
            std::fs::write(
                out.join("frames").join(format!("{name}_{f:03}.png")),
                png.data,
            )?;
            let t = Instant::now();
            let reports = stage.process(&image, scene.frame_stamp_ns(f))?;
            let elapsed = t.elapsed().as_secs_f64() * 1e3;
            let timings = stage.timings();
            total_ms += elapsed;
            crop_ms += timings.crop_ms;
            if let Some(ms) = timings.full_frame_ms {
                full_ms += ms;
                fulls += 1;
            }
            let time = scene.frame_time(f);
            let truth: Vec<String> = scene
                .balls
                .iter()
                .map(|b| {
                    let p = b.field_from_ball.at(time).translation.vector;
                    let speed = (b.field_from_ball.at(time + 0.005).translation.vector - p).norm()
                        / 0.005;
                    let vis = render
                        .visibility
                        .iter()
                        .find(|v| v.frame_name == format!("ball_{}", b.number))
                        .map(|v| v.visible_fraction())
                        .unwrap_or(0.0);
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
        let n = scene.frames as f64;
        if si > 0 {
            report.push(',');
        }
        let (k, d) = (cam.model.k(), cam.model.distortion().coefficients());
        write!(
            report,
            "\"{name}\":{{\"frames\":[{}],\"full_frame_ms\":{:.2},\"crop_ms\":{:.2},\"stage_ms\":{:.2},\
             \"radius\":{},\"camera\":{{\"k\":[{},{},{},{}],\"d\":{:?},\"t\":[{},{},{}],\"q\":[{},{},{},{}]}}}}",
            rows.join(","),
            full_ms / fulls.max(1) as f64,
            crop_ms / n,
            total_ms / n,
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
        eprintln!("{name}: {} frames rendered and processed", scene.frames);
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
