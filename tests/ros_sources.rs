//! `skytrack run` on local sources (`--images`, `--bag`, `--v4l2`), publishing onto DDS inside
//! a network namespace the test creates; a Cyclone DDS subscriber receives /tf, and the poses
//! must be the ones `skytrack replay` computes for the same frames.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

#[path = "ros_common.rs"]
mod common;
#[path = "ros_netns.rs"]
mod netns;

use std::path::{Path, PathBuf};
use std::time::Duration;

use common::{
    Poses, assert_same_poses, last_diagnostic, received_tf, run_summary, skytrack, spawn_python,
    spawn_run, wait_ready, wait_report,
};
use netns::{Netns, wait_line};
use serde_json::Value;
use skytrack_msgs::sensor_msgs::{CameraInfo, Image};

const FRAMES: usize = 6;

/// The bag's frames as binary PGM files and its calibration as a camera_calibration YAML.
fn bag_to_files(bag: &Path, dir: &Path) -> (PathBuf, PathBuf) {
    let frames = dir.join("frames");
    std::fs::create_dir(&frames).expect("frames dir");
    let reader = skytrack_bag::BagReader::open(bag).expect("bag opens");
    let mut calibration = None;
    let mut n = 0;
    for m in reader
        .messages(Some(&["/camera/image_raw", "/camera/camera_info"]))
        .expect("messages")
    {
        let m = m.expect("message");
        if m.topic == "/camera/camera_info" {
            let info: CameraInfo = m.decode().expect("CameraInfo");
            calibration.get_or_insert(info);
            continue;
        }
        let img: Image = m.decode().expect("Image");
        assert_eq!(img.encoding, "mono8");
        let mut pgm = format!("P5\n{} {}\n255\n", img.width, img.height).into_bytes();
        for row in img.data.chunks(img.step as usize) {
            pgm.extend_from_slice(&row[..img.width as usize]);
        }
        std::fs::write(frames.join(format!("frame_{n:03}.pgm")), pgm).expect("pgm written");
        n += 1;
    }
    assert_eq!(n, FRAMES);
    let info = calibration.expect("the bag has CameraInfo");
    let model = skytrack_camera::CameraModel::from_camera_info(&info).expect("calibration");
    let yaml = dir.join("camera.yaml");
    std::fs::write(&yaml, model.to_calibration_yaml("ceiling_camera")).expect("yaml written");
    (frames, yaml)
}

/// Runs `skytrack run ARGS` (a local source, so it ends by itself) with a Cyclone subscriber;
/// returns the subscriber's JSON and the node's summary line.
fn run_local(ns: &Netns, dir: &Path, config: &Path, args: &[&str]) -> (Value, String) {
    let (sub, sub_out) = spawn_python(
        ns,
        dir,
        "ros_sub.py",
        &["--expect", &FRAMES.to_string(), "--timeout", "180"],
    );
    // --delay: long enough for the subscriber to match the node's writers before the first frame.
    let args = [args, &["--delay", "5"]].concat();
    let (mut node, node_out) = spawn_run(ns, dir, config, &args);
    wait_ready(
        &sub_out,
        "the Cyclone subscriber matching skytrack's /tf",
        &[&node, &sub],
    );
    let status = node
        .wait_timeout(Duration::from_secs(180))
        .unwrap_or_else(|| {
            panic!(
                "skytrack run did not end with its source\n{}",
                node.log_text()
            )
        });
    assert!(
        status.success(),
        "skytrack run: {status}\n{}",
        node.log_text()
    );
    let summary = wait_line(
        &node_out,
        Duration::from_secs(5),
        "summary",
        &[&node],
        run_summary,
    );
    let report = wait_report(&sub_out, Duration::from_secs(60), &[&node, &sub]);
    (report, summary)
}

fn assert_every_frame_processed(summary: &str, got: &Value, log: &str) {
    assert!(
        summary.contains(&format!("received {FRAMES} images and {FRAMES} CameraInfo"))
            && summary.contains(&format!("processed {FRAMES} frames"))
            && summary.contains("dropped 0"),
        "{summary}\n{log}"
    );
    assert_eq!(last_diagnostic(got, "frames processed"), FRAMES.to_string());
    assert_eq!(last_diagnostic(got, "frames dropped (back-pressure)"), "0");
}

#[test]
fn image_files_with_a_calibration_give_replays_poses() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (bag, want_by_stamp) = common::bag_and_replay(dir.path(), FRAMES);
    // Ball tracks use the time between frames, so the files play at the bag's own rate.
    let stamps: Vec<u64> = want_by_stamp.keys().copied().collect();
    assert!(
        stamps.windows(2).all(|w| w[1] - w[0] == 50_000_000),
        "the thesis scene runs at 20 Hz: {stamps:?}"
    );
    let want: Vec<Poses> = want_by_stamp.into_values().collect();
    assert_eq!(want.len(), FRAMES);
    let (frames, yaml) = bag_to_files(&bag, dir.path());

    let ns = Netns::new("images");
    let (got, summary) = run_local(
        &ns,
        dir.path(),
        &bag.join("config.yaml"),
        &[
            "--images",
            &frames.display().to_string(),
            "--calibration",
            &yaml.display().to_string(),
            "--rate",
            "20",
            "--fast",
        ],
    );
    assert_every_frame_processed(&summary, &got, "");
    // Stamps from --rate 20: 50 ms apart; poses as replay's frame by frame.
    let tf = received_tf(&got);
    let want_nonempty: Vec<&Poses> = want.iter().filter(|p| !p.is_empty()).collect();
    assert_eq!(tf.len(), want_nonempty.len(), "{got}");
    for (i, ((stamp, poses), want)) in tf.iter().zip(&want_nonempty).enumerate() {
        assert_same_poses(&format!("frame {i} at {stamp}"), poses, want);
    }
    for w in tf.windows(2) {
        let gap = w[1].0 - w[0].0;
        assert_eq!(gap % 50_000_000, 0, "stamps 50 ms apart: {gap}");
    }
}

#[test]
fn a_bag_gives_replays_poses_with_its_own_stamps() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (bag, want) = common::bag_and_replay(dir.path(), FRAMES);

    let ns = Netns::new("bag");
    let (got, summary) = run_local(
        &ns,
        dir.path(),
        &bag.join("config.yaml"),
        &["--bag", &bag.display().to_string(), "--fast"],
    );
    assert_every_frame_processed(&summary, &got, "");
    let tf = received_tf(&got);
    let nonempty = want.values().filter(|p| !p.is_empty()).count();
    assert_eq!(tf.len(), nonempty, "{got}");
    for (stamp, poses) in &tf {
        let want = want
            .get(stamp)
            .unwrap_or_else(|| panic!("/tf at {stamp} is not a frame of the bag"));
        assert_same_poses(&format!("/tf at {stamp}"), poses, want);
    }
}

#[test]
fn a_missing_camera_or_no_files_are_clear_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bag = common::thesis_bag(dir.path(), 1);
    let files = dir.path().join("files");
    std::fs::create_dir(&files).expect("dir");
    let yaml = bag_to_files_one(&bag, &files);
    let yaml_s = yaml.to_str().expect("utf-8 path");
    let ns = Netns::new("v4l2");
    let err = failed_run(
        &ns,
        &bag,
        &[
            "--v4l2",
            "/dev/video-skytrack-missing",
            "--calibration",
            yaml_s,
        ],
    );
    assert!(
        err.contains("/dev/video-skytrack-missing") && err.contains("no such device"),
        "{err}"
    );
    let pattern = format!("{}/none/*.png", dir.path().display());
    let err = failed_run(&ns, &bag, &["--images", &pattern, "--calibration", yaml_s]);
    assert!(
        err.contains(&pattern) && err.contains("no image files"),
        "{err}"
    );
    // --images without any calibration names the option to add.
    let out = ns
        .command(skytrack())
        .arg("run")
        .arg("--config")
        .arg(bag.join("config.yaml"))
        .args(["--images", &pattern])
        .output()
        .expect("skytrack run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--calibration"),
        "{err}"
    );
}

/// `skytrack run` with the bag's config and `args` in `ns`, which must fail: its stderr.
fn failed_run(ns: &Netns, bag: &Path, args: &[&str]) -> String {
    let out = ns
        .command(skytrack())
        .arg("run")
        .arg("--config")
        .arg(bag.join("config.yaml"))
        .args(args)
        .output()
        .expect("skytrack run");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{err}");
    err
}

/// The calibration YAML of a one-frame bag.
fn bag_to_files_one(bag: &Path, dir: &Path) -> PathBuf {
    let reader = skytrack_bag::BagReader::open(bag).expect("bag opens");
    let m = reader
        .messages(Some(&["/camera/camera_info"]))
        .expect("messages")
        .next()
        .expect("a CameraInfo")
        .expect("message");
    let info: CameraInfo = m.decode().expect("CameraInfo");
    let model = skytrack_camera::CameraModel::from_camera_info(&info).expect("calibration");
    let yaml = dir.join("camera.yaml");
    std::fs::write(&yaml, model.to_calibration_yaml("ceiling_camera")).expect("yaml written");
    yaml
}
