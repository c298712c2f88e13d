//! The command line as other tools use it: `bag info` on a bag written by an independent
//! implementation (Python rosbags), and `replay` failing with a one-line reason and a non-zero exit.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::process::Command;

fn skytrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_skytrack"))
}

fn root() -> std::path::PathBuf {
    skytrack_pypeer::workspace_root()
}

#[test]
fn bag_info_reads_a_bag_written_by_rosbags() {
    let dir = tempfile::tempdir().unwrap();
    let by_rosbags = dir.path().join("rosbags_dir");
    let by_mcap = dir.path().join("mcap_ros2.mcap");
    let src = root().join("bags/thesis_short");
    skytrack_pypeer::run(
        "bag_rewrite.py",
        &[
            src.to_str().unwrap(),
            by_rosbags.to_str().unwrap(),
            by_mcap.to_str().unwrap(),
        ],
    );
    for bag in [&by_rosbags, &by_mcap] {
        let out = skytrack().args(["bag", "info"]).arg(bag).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "bag info {}: {}",
            bag.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        for (topic, ty) in [
            (
                "/camera/image_raw/compressed",
                "sensor_msgs/msg/CompressedImage",
            ),
            ("/camera/camera_info", "sensor_msgs/msg/CameraInfo"),
            ("/ground_truth/tf", "tf2_msgs/msg/TFMessage"),
        ] {
            let line = text
                .lines()
                .find(|l| l.contains(topic))
                .unwrap_or_else(|| panic!("{topic} missing in\n{text}"));
            assert!(line.contains(ty) && line.contains("Count: 8"), "{line}");
        }
        assert!(text.contains("Messages:") && text.contains("32"), "{text}");
    }
}

/// What `skytrack replay ARGS --output DIR/out.mcap` printed, after checking that it failed with
/// one line.
fn failed_replay(args: &[String], dir: &std::path::Path) -> String {
    let out = skytrack()
        .arg("replay")
        .args(args)
        .arg("--output")
        .arg(dir.join("out.mcap"))
        .env("RUST_LOG", "off")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr).trim_end().to_string();
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    err
}

#[test]
fn replay_errors_are_one_line_and_non_zero() {
    let dir = tempfile::tempdir().unwrap();
    let config = root().join("bags/thesis_short/config.yaml");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "--config".into(),
                config.display().to_string(),
                "--input".into(),
                "/nonexistent/bag".into(),
            ],
            "/nonexistent/bag",
        ),
        (
            vec![
                "--config".into(),
                dir.path().join("missing.yaml").display().to_string(),
                "--input".into(),
                root().join("bags/thesis_short").display().to_string(),
            ],
            "missing.yaml",
        ),
    ];
    for (args, needle) in cases {
        let err = failed_replay(&args, dir.path());
        assert!(err.contains(needle), "{needle} not named in: {err}");
    }
}

/// The bundled bag with every compressed image's bytes replaced by something that is no JPEG.
fn bag_with_corrupt_images(dir: &std::path::Path) -> std::path::PathBuf {
    use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage};
    let input = skytrack_bag::BagReader::open(root().join("bags/thesis_short")).unwrap();
    let out = dir.join("corrupt");
    let mut writer =
        skytrack_bag::BagWriter::create(&out, skytrack_bag::WriterOptions::default()).unwrap();
    for m in input.messages(None).unwrap() {
        let m = m.unwrap();
        if m.type_name == "sensor_msgs/msg/CompressedImage" {
            let mut image: CompressedImage = m.decode().unwrap();
            image.data = b"not a jpeg".to_vec();
            writer.write(&m.topic, m.log_time, &image).unwrap();
        } else if m.type_name == "sensor_msgs/msg/CameraInfo" {
            let info: CameraInfo = m.decode().unwrap();
            writer.write(&m.topic, m.log_time, &info).unwrap();
        }
    }
    writer.finish().unwrap();
    out
}

#[test]
fn each_cause_of_an_error_is_printed_once() {
    let dir = tempfile::tempdir().unwrap();
    let config = root().join("bags/thesis_short/config.yaml");
    let bad_key = dir.path().join("bad_key.yaml");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(&bad_key, text.replace("quad_decimate:", "quad_decimat:")).unwrap();
    let bundled = root().join("bags/thesis_short").display().to_string();
    let cases = [
        (
            config.clone(),
            "/nonexistent/bag".to_string(),
            "no such bag",
        ),
        (bad_key, bundled, "`quad_decimat`"),
        (
            config,
            bag_with_corrupt_images(dir.path()).display().to_string(),
            "no usable image",
        ),
    ];
    for (config, input, needle) in cases {
        let args = [
            "--config".to_string(),
            config.display().to_string(),
            "--input".to_string(),
            input,
        ];
        let err = failed_replay(&args, dir.path());
        assert!(err.contains(needle), "{needle} not in: {err}");
        // No cause twice: every ": "-separated part of the line at most once.
        let parts: Vec<&str> = err.split(": ").collect();
        for (k, part) in parts.iter().enumerate() {
            let again = parts[k + 1..].iter().filter(|p| *p == part).count();
            assert!(part.len() < 8 || again == 0, "{part:?} repeated in: {err}");
        }
        assert_eq!(
            err.matches(needle).count(),
            1,
            "{needle} printed more than once: {err}"
        );
    }
}

#[test]
fn replay_of_the_bundled_bag_tracks_every_robot() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("out.mcap");
    let out = skytrack()
        .arg("replay")
        .arg("--config")
        .arg(root().join("bags/thesis_short/config.yaml"))
        .arg("--input")
        .arg(root().join("bags/thesis_short"))
        .arg("--output")
        .arg(&out_path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("replayed 8 frames"), "{text}");
    assert!(
        text.contains("robot_1, robot_2, robot_3, robot_4"),
        "{text}"
    );
    let info = skytrack()
        .args(["bag", "info"])
        .arg(&out_path)
        .output()
        .unwrap();
    let info = String::from_utf8_lossy(&info.stdout);
    for topic in [
        "/tf ",
        "/tf_static",
        "/detections",
        "/balls",
        "/ground_truth/tf",
    ] {
        assert!(info.contains(topic), "{topic} missing in\n{info}");
    }
    // An independent reader (rosbags) decodes /balls as soccer_vision_3d_msgs/BallArray from the
    // definitions we stored, and its balls are the ball_<n> frames of /tf.
    let out_s = out_path.to_str().unwrap();
    let balls: serde_json::Value = serde_json::from_str(&skytrack_pypeer::run_stdout(
        "read_topic.py",
        &[out_s, "/balls"],
    ))
    .unwrap();
    let tf: serde_json::Value = serde_json::from_str(&skytrack_pypeer::run_stdout(
        "read_topic.py",
        &[out_s, "/tf"],
    ))
    .unwrap();
    let (balls, tf) = (balls.as_array().unwrap(), tf.as_array().unwrap());
    assert_eq!(balls.len(), 8);
    let mut seen = 0;
    for (b, t) in balls.iter().zip(tf) {
        assert_eq!(b["type"], "soccer_vision_3d_msgs/msg/BallArray");
        assert_eq!(b["msg"]["header"]["frame_id"], "field");
        assert_eq!(
            b["msg"]["header"]["stamp"],
            t["msg"]["transforms"][0]["header"]["stamp"]
        );
        let frames: Vec<&serde_json::Value> = t["msg"]["transforms"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|x| x["child_frame_id"].as_str().unwrap().starts_with("ball_"))
            .collect();
        let listed = b["msg"]["balls"].as_array().unwrap();
        assert_eq!(listed.len(), frames.len());
        for (ball, frame) in listed.iter().zip(frames) {
            for axis in ["x", "y", "z"] {
                assert_eq!(
                    ball["center"][axis],
                    frame["transform"]["translation"][axis]
                );
            }
            let c = ball["confidence"]["confidence"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&c), "{c}");
            seen += 1;
        }
    }
    assert!(seen >= 6, "balls reported in only {seen} of 8 frames");

    // Against the bag's ground truth (measured: 8/8 ball-frames, 6.6 mm mean, 10.4 mm max;
    // robots 1.7 mm mean): the issues' goals are 99 % recall (not reached by the current model on
    // harder scenes, see docs/bench/balls.md) and <= 25 mm rolling; this scene's ball rolls.
    let e = skytrack_eval::evaluate_bag(&out_path, &skytrack_eval::EvalOptions::default()).unwrap();
    assert!(e.false_reports.is_empty(), "{:?}", e.false_reports);
    let balls = e.score(skytrack_eval::ObjectClass::Ball).unwrap();
    assert!(balls.recall().unwrap() >= 7.0 / 8.0, "{balls:?}");
    let err = balls.error_3d_mm.as_ref().unwrap();
    assert!(err.mean <= 10.0 && err.max <= 25.0, "{err:?}");
    let robots = e.score(skytrack_eval::ObjectClass::Robot).unwrap();
    assert_eq!(robots.recall(), Some(1.0));
    assert!(
        robots.error_3d_mm.as_ref().unwrap().mean <= 2.5,
        "{robots:?}"
    );
}
