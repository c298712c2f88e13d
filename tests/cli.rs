//! The command line as other tools use it: `bag info` on a bag written by an independent
//! implementation (Python rosbags), and `replay` failing with a one-line reason and a non-zero exit.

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
        let out = skytrack()
            .arg("replay")
            .args(&args)
            .arg("--output")
            .arg(dir.path().join("out.mcap"))
            .env("RUST_LOG", "off")
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
        assert!(err.contains(needle), "{needle} not named in: {err}");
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
    for topic in ["/tf ", "/tf_static", "/detections", "/ground_truth/tf"] {
        assert!(info.contains(topic), "{topic} missing in\n{info}");
    }
}
