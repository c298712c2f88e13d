//! The renderer checked against independent implementations: OpenCV's projectPoints on the
//! ground-truth tag corners, and the AprilTag C library (pupil_apriltags) on rendered frames.

use nalgebra::{Point2, Point3};
use skytrack_camera::Distortion;
use skytrack_image::{CompressedFormat, encode_compressed};

/// Ground-truth corners in the C library's order: bottom-left, bottom-right, top-right, top-left
/// (tag frame, y toward the tag's top).
fn corners_in_tag(size: f64) -> [Point3<f64>; 4] {
    let h = size / 2.0;
    [
        Point3::new(-h, -h, 0.0),
        Point3::new(h, -h, 0.0),
        Point3::new(h, h, 0.0),
        Point3::new(-h, h, 0.0),
    ]
}

#[test]
fn grid_scene_matches_opencv_and_the_apriltag_library() {
    let scene = skytrack_synth::build_scene("grid", 3, None).unwrap();
    let cam = &scene.cameras[0];
    let dir = tempfile::tempdir().unwrap();
    let frames_to_check = [0u32, 4, 7, 10, 14];
    let mut frames_json = Vec::new();
    let mut truth = Vec::new();
    for &frame in &frames_to_check {
        let mut render = skytrack_synth::render_frame(&scene, 0, frame).unwrap();
        let image = scene
            .effects
            .apply(render.width, render.height, &mut render.rgb, 1)
            .unwrap();
        let png = dir.path().join(format!("f{frame}.png"));
        std::fs::write(
            &png,
            encode_compressed(&image, CompressedFormat::Png)
                .unwrap()
                .data,
        )
        .unwrap();
        let t = scene.frame_time(frame);
        let mut tags_json = Vec::new();
        for tag in &scene.tags {
            let camera_from_tag = cam.field_from_camera.inverse() * tag.field_from_tag.at(t);
            let pts: Vec<Point3<f64>> = corners_in_tag(tag.size)
                .iter()
                .map(|p| camera_from_tag * p)
                .collect();
            let px: Vec<Point2<f64>> = pts
                .iter()
                .map(|p| cam.model.project(&p.coords).unwrap())
                .collect();
            truth.push((frame, tag.id, px));
            let pts_json: Vec<String> = pts
                .iter()
                .map(|p| format!("[{},{},{}]", p.x, p.y, p.z))
                .collect();
            tags_json.push(format!(
                "{{\"id\":{},\"points_in_camera\":[{}]}}",
                tag.id,
                pts_json.join(",")
            ));
        }
        frames_json.push(format!(
            "{{\"png\":{:?},\"tags\":[{}]}}",
            png.display().to_string(),
            tags_json.join(",")
        ));
    }
    let k = cam.model.k();
    let d = match cam.model.distortion() {
        Distortion::PlumbBob(d) => d.to_vec(),
        other => panic!("grid uses plumb_bob, got {other:?}"),
    };
    let spec = format!(
        "{{\"family\":\"{}\",\"K\":[{}],\"D\":{:?},\"frames\":[{}]}}",
        scene.family.name(),
        (0..9)
            .map(|i| k[(i / 3, i % 3)].to_string())
            .collect::<Vec<_>>()
            .join(","),
        d,
        frames_json.join(",")
    );
    let inp = dir.path().join("in.json");
    let out = dir.path().join("out.json");
    std::fs::write(&inp, spec).unwrap();
    skytrack_pypeer::run(
        "synth_peer.py",
        &[inp.to_str().unwrap(), out.to_str().unwrap()],
    );
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();

    let mut max_projection = 0f64;
    let mut max_detection = 0f64;
    for (i, frame) in result["frames"].as_array().unwrap().iter().enumerate() {
        let tags = frame["tags"].as_array().unwrap();
        for (j, tag) in tags.iter().enumerate() {
            let (f, id, ours) = &truth[i * tags.len() + j];
            let projected = tag["projected"].as_array().unwrap();
            let detected = tag["detected"]
                .as_array()
                .unwrap_or_else(|| panic!("frame {f}: tag {id} not detected by the C library"));
            for c in 0..4 {
                let p = |v: &serde_json::Value| {
                    Point2::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
                };
                max_projection = max_projection.max((p(&projected[c]) - ours[c]).norm());
                max_detection = max_detection.max((p(&detected[c]) - ours[c]).norm());
            }
        }
        assert_eq!(
            frame["detected_ids"].as_array().unwrap().len(),
            tags.len(),
            "frame {i}: unexpected detections {:?}",
            frame["detected_ids"]
        );
    }
    println!(
        "max |ours - cv2.projectPoints| = {max_projection:.2e} px; max |truth - C library corners| = {max_detection:.3} px"
    );
    assert!(
        max_projection < 1e-3,
        "projection differs from OpenCV by {max_projection} px"
    );
    assert!(
        max_detection < 0.3,
        "rendered corners differ from the C library's by {max_detection} px"
    );
}
