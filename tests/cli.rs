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

    // Against the bag's ground truth, README's example numbers (measured 2026-12-25: balls 8/8,
    // 0.58 mm mean, 0.96 mm max; robots 32/32, 1.73 mm mean, 4.85 mm max). Bounds at 1.5x,
    // counts exact, so a 2x regression of any README example number fails.
    let e = skytrack_eval::evaluate_bag(&out_path, &skytrack_eval::EvalOptions::default()).unwrap();
    assert!(e.false_reports.is_empty(), "{:?}", e.false_reports);
    let balls = e.score(skytrack_eval::ObjectClass::Ball).unwrap();
    let robots = e.score(skytrack_eval::ObjectClass::Robot).unwrap();
    eprintln!(
        "bundled bag: balls recall {:?} 3D mm {:?}; robots recall {:?} 3D mm {:?}",
        balls.recall(),
        balls.error_3d_mm,
        robots.recall(),
        robots.error_3d_mm
    );
    assert_eq!(balls.recall(), Some(1.0), "{balls:?}");
    let err = balls.error_3d_mm.as_ref().unwrap();
    assert!(err.n == 8 && err.mean <= 0.87 && err.max <= 1.45, "{err:?}");
    assert_eq!(robots.recall(), Some(1.0));
    let err = robots.error_3d_mm.as_ref().unwrap();
    assert!(
        err.n == 32 && err.mean <= 2.6 && err.max <= 7.3,
        "{robots:?}"
    );
}

/// `skytrack eval --truth POSITIONS.yaml --estimate OUT.mcap` on the `grid` scene (one flat tag
/// at 15 places): the positions file is written from the bag's ground truth, plus the 5th
/// position moved by 5 cm, a window without detections and an object never on /tf. Bad truth
/// files fail with one line naming the file, entry and key.
#[test]
fn eval_against_measured_positions_of_the_grid_scene() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("grid");
    let out_mcap = dir.path().join("grid.mcap");
    let run = |args: &[&std::ffi::OsStr]| {
        let out = skytrack()
            .args(args)
            .env("RUST_LOG", "off")
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).trim_end().to_string(),
        )
    };
    let os = |s: &str| std::ffi::OsString::from(s);
    let (ok, _, err) = run(&[
        &os("synth"),
        &os("--scene"),
        &os("grid"),
        &os("--frames"),
        &os("15"),
        &os("--seed"),
        &os("1"),
        &os("--out"),
        bag.as_os_str(),
    ]);
    assert!(ok, "synth: {err}");
    let (ok, _, err) = run(&[
        &os("replay"),
        &os("--config"),
        bag.join("config.yaml").as_os_str(),
        &os("--input"),
        bag.as_os_str(),
        &os("--output"),
        out_mcap.as_os_str(),
    ]);
    assert!(ok, "replay: {err}");

    let inputs =
        skytrack_eval::read_bag(&out_mcap, &skytrack_eval::EvalOptions::default()).unwrap();
    assert_eq!(inputs.truth.len(), 15);
    let entry = |t: &skytrack_eval::StampedPose, dx: f64| {
        let p = t.field_from_object.translation.vector;
        let yaw = t.field_from_object.rotation.euler_angles().2;
        let s = t.stamp_ns as f64 / 1e9;
        format!(
            "- {{object: \"{}\", position: [{}, {}, {}], yaw_deg: {}, from: {:.3}, to: {:.3}}}\n",
            t.name,
            p.x + dx,
            p.y,
            p.z,
            yaw.to_degrees(),
            s - 0.01,
            s + 0.01
        )
    };
    let mut yaml = String::from("# the grid scene's ground truth as measured positions\n");
    for t in &inputs.truth {
        yaml += &entry(t, 0.0);
    }
    yaml += &entry(&inputs.truth[4], 0.05);
    yaml += "- {object: \"tag25h9:0\", position: [0, 0], from: 1600000000, to: 1600000001}\n";
    yaml += "- {object: robot_9, position: [0, 0], from: 0, to: 2000000000}\n";
    let truth = dir.path().join("positions.yaml");
    std::fs::write(&truth, &yaml).unwrap();
    let json = dir.path().join("positions.json");
    let report = dir.path().join("report");
    let (ok, text, err) = run(&[
        &os("eval"),
        &os("--truth"),
        truth.as_os_str(),
        &os("--estimate"),
        out_mcap.as_os_str(),
        &os("--json"),
        json.as_os_str(),
        &os("--report"),
        report.as_os_str(),
        &os("--config"),
        bag.join("config.yaml").as_os_str(),
    ]);
    assert!(ok, "eval --truth: {err}");
    println!("{text}");
    // --report: the page holds every entry and the moved one's error, and shows the charts.
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    assert_eq!(
        html.matches("<tr><td>").count(),
        1 + 18,
        "overall + 18 entries"
    );
    assert!(html.contains("<td>robot_9</td>") && html.contains("missing"));
    for chart in [
        "positions.png",
        "error_2d_per_position.png",
        "error_2d_histogram.png",
    ] {
        assert!(html.contains(&format!("<img src=\"{chart}\"")), "{chart}");
        let png = std::fs::read(report.join(chart)).unwrap();
        assert!(png.starts_with(b"\x89PNG"), "{chart}");
    }
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let positions = e["positions"].as_array().unwrap();
    assert_eq!(positions.len(), 18);
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    // Measured: 2D error of the mean 0.01..0.90 mm (mean 0.19), 3D at most 1.45 mm, yaw at
    // most 0.05 deg; one detection per position. Bounds as tests/replay_tags.rs' for grid.
    for p in &positions[..15] {
        assert_eq!(p["detections"], 1, "{p}");
        assert!(f(&p["error_2d_mm"]) <= 1.5, "{p}");
        assert!(f(&p["error_3d_mm"]) <= 2.0, "{p}");
        assert!(f(&p["yaw_error_deg"]).abs() <= 0.3, "{p}");
        assert_eq!(f(&p["std_2d_mm"]), 0.0, "{p}");
    }
    let moved = f(&positions[15]["error_2d_mm"]);
    assert!((moved - 50.0).abs() <= 1.5, "moved by 5 cm: {moved} mm");
    assert_eq!(
        positions[16]["missing"]["no_detection_in_window"]["detections_elsewhere"],
        15
    );
    assert_eq!(positions[17]["missing"], "never_on_topic");
    assert_eq!(positions[17]["object"], "robot_9");
    let o = &e["overall"];
    assert_eq!(
        (o["positions"].as_u64(), o["missing"].as_u64()),
        (Some(18), Some(2))
    );
    assert_eq!(o["max_error_2d_index"], 16);
    assert!(f(&o["mean_error_2d_mm"]) <= 4.0, "{o}");
    assert!(
        text.contains("16 detected (16 detections), 2 missing")
            && text.contains("entry 18: `robot_9` never on /tf")
            && text.contains("entry 17: `tag25h9:0` not detected in"),
        "{text}"
    );

    // Bad truth files and a missing one: one line naming file, entry and key; non-zero exit.
    let bad = dir.path().join("bad.yaml");
    let mut lines: Vec<String> = yaml.lines().map(str::to_owned).collect();
    lines[3] = lines[3].replace("{object:", "{objct:");
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let wrong_type = dir.path().join("wrong_type.yaml");
    std::fs::write(
        &wrong_type,
        "- {object: a, position: [1, 2], from: 1, to: noon}\n",
    )
    .unwrap();
    for (file, needles) in [
        (&bad, vec!["bad.yaml", "entry 3", "unknown field `objct`"]),
        (&wrong_type, vec!["wrong_type.yaml", "entry 1, key `to`"]),
        (
            &dir.path().join("absent.yaml"),
            vec!["absent.yaml", "cannot read"],
        ),
    ] {
        let (ok, _, err) = run(&[
            &os("eval"),
            &os("--truth"),
            file.as_os_str(),
            &os("--estimate"),
            out_mcap.as_os_str(),
        ]);
        assert!(!ok, "{} accepted", file.display());
        assert_eq!(err.lines().count(), 1, "not one line: {err}");
        for n in needles {
            assert!(err.contains(n), "{n:?} not in {err}");
        }
    }
}
