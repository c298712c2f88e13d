//! The split pipeline (`skytrack node <stage>`, one process per stage) against `skytrack replay`
//! of the same bag, all inside a network namespace the test creates: `skytrack play` sends the
//! bag's images and CameraInfo, the undistort (remap mode), tags, balls and fusion nodes pass
//! them along their topics, and a Cyclone DDS subscriber (an independent implementation)
//! receives `/tf` and `/tf_static`. Same frames, same poses within 1e-6 m as replay, in both
//! undistort modes and with tag tracking.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

#[path = "ros_common.rs"]
mod common;
#[path = "ros_netns.rs"]
mod netns;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::{
    assert_poses_within, bag_tf as replay_tf, json_poses, run_ok, skytrack, spawn_python,
    wait_ready,
};
use netns::{Netns, Proc};
use skytrack_config::{Config, UndistortModeConfig};

const FRAMES: usize = 6;
/// Metres, and the same number for quaternion components.
const TOLERANCE: f64 = 1e-6;

/// A synthetic thesis bag (mono8, so best-effort frames fit the default socket buffers; the
/// thesis camera is distorted, so remap mode really remaps), its config in `mode` with tag
/// tracking on or off, and replay's output for it.
fn bag_and_replay(dir: &Path, mode: &str, tracking: bool) -> (PathBuf, PathBuf, PathBuf) {
    let bag = common::thesis_bag(dir, FRAMES);
    let mut config = Config::load(&bag.join("config.yaml")).expect("synth writes config.yaml");
    assert_eq!(config.camera.undistort.mode, UndistortModeConfig::Points);
    config.camera.undistort.mode = match mode {
        "points" => UndistortModeConfig::Points,
        "remap" => UndistortModeConfig::Remap,
        other => panic!("no undistort mode {other:?}"),
    };
    config.tags.tracking.enabled = tracking;
    if tracking {
        // Whole-frame scans at frames 0 and 3, each seeding tracks one frame later: in six
        // frames the tags node runs windows, periodic scans and lagged seeding as replay does.
        config.tags.tracking.full_frame_interval = 3;
        config.tags.tracking.scan_lag_frames = 1;
    }
    let path = dir.join(format!("{mode}_tracking_{tracking}.yaml"));
    std::fs::write(&path, config.to_yaml()).expect("write config");
    let replayed = dir.join("replay.mcap");
    common::replay_with(&path, &bag, &replayed);
    (bag, path, replayed)
}

/// Waits until the process's log holds `needle`; panics with every log otherwise.
fn wait_log(p: &Proc, needle: &str, limit: Duration, logs: &[&Proc]) {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if p.log_text().contains(needle) {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let logs: Vec<String> = logs
        .iter()
        .map(|p| format!("--- {} ---\n{}", p.what, p.log_text()))
        .collect();
    panic!(
        "{}: {needle:?} not logged within {limit:?}\n{}",
        p.what,
        logs.join("\n")
    );
}

fn node(ns: &Netns, dir: &Path, stage: &str, config: &Path) -> Proc {
    // A loaded CI machine may take seconds for a frame; nothing may go out incomplete.
    let args: &[&str] = if stage == "fusion" {
        &["--join-wait-ms", "30000"]
    } else {
        &[]
    };
    node_with(ns, dir, stage, config, args)
}

fn node_with(ns: &Netns, dir: &Path, stage: &str, config: &Path, args: &[&str]) -> Proc {
    let mut cmd = ns.command(skytrack());
    cmd.args(["node", stage, "--config"])
        .arg(config)
        .args(args)
        .env("RUST_LOG", "info");
    Proc::spawn(
        cmd,
        &format!("skytrack node {stage}"),
        &dir.join(format!("{stage}.log")),
    )
}

/// `skytrack play` of `topics` at 1 frame a second (the 20 Hz scenes at rate 0.05): far below
/// what each stage does, so no stage drops one.
fn play_slowly(ns: &Netns, bag: &Path, topics: &str) {
    let mut play = ns.command(skytrack());
    play.arg("play")
        .arg(bag)
        .args(["--rate", "0.05", "--delay", "2", "--topics", topics]);
    run_ok(&mut play, "skytrack play");
}

/// Stops a node with SIGTERM and returns its summary line.
fn stop(p: &mut Proc, out: &std::sync::mpsc::Receiver<String>) -> String {
    common::stop(p, out, |l| l.contains(" ran "))
}

fn split_matches_replay(mode: &str, tracking: bool) {
    let dir = tempfile::tempdir().expect("tempdir");
    let (bag, config, replayed) = bag_and_replay(dir.path(), mode, tracking);
    let want_tf = replay_tf(&replayed, "/tf");
    let want_static = replay_tf(&replayed, "/tf_static");
    assert!(
        want_tf
            .values()
            .any(|p| p.keys().any(|(_, c)| c.starts_with("robot_"))),
        "replay tracks robots in the thesis scene: {want_tf:?}"
    );
    assert!(
        want_tf
            .values()
            .any(|p| p.keys().any(|(_, c)| c.starts_with("ball_"))),
        "replay tracks the ball in the thesis scene: {want_tf:?}"
    );

    let ns = Netns::new("nodes");
    let mut fusion = node(&ns, dir.path(), "fusion", &config);
    let fusion_out = fusion.lines();
    let mut tags = node(&ns, dir.path(), "tags", &config);
    let tags_out = tags.lines();
    let engine = if tracking {
        "tag tracking: windows every frame, a whole-frame scan every 3 frames"
    } else {
        "whole-frame detection"
    };
    wait_log(&tags, engine, Duration::from_secs(60), &[&tags]);
    let mut balls = node(&ns, dir.path(), "balls", &config);
    let balls_out = balls.lines();
    let mut undistort = node(&ns, dir.path(), "undistort", &config);
    let undistort_out = undistort.lines();
    if mode == "points" {
        // Nothing to do: it says so and exits successfully.
        let status = undistort
            .wait_timeout(Duration::from_secs(60))
            .unwrap_or_else(|| panic!("undistort kept running in points mode"));
        assert!(status.success(), "{}", undistort.log_text());
        assert!(
            undistort.log_text().contains("no undistort node is needed"),
            "{}",
            undistort.log_text()
        );
    }

    let (sub, sub_out) = spawn_python(
        &ns,
        dir.path(),
        "ros_sub.py",
        &["--expect", &FRAMES.to_string(), "--timeout", "180"],
    );
    let all = [&fusion, &tags, &balls, &undistort];
    wait_ready(
        &sub_out,
        "the Cyclone subscriber matching fusion's /tf and /tf_static",
        &all,
    );
    // Each stage hears the next before any frame is sent (the observation topics are volatile).
    let limit = Duration::from_secs(60);
    wait_log(
        &tags,
        "/skytrack/camera/tag_observations: matched",
        limit,
        &all,
    );
    wait_log(
        &balls,
        "/skytrack/camera/ball_observations: matched",
        limit,
        &all,
    );
    if mode == "remap" {
        wait_log(&undistort, "/camera/image_rect: matched", limit, &all);
    }

    play_slowly(&ns, &bag, "/camera/image_raw,/camera/camera_info");

    let got = common::wait_report(&sub_out, Duration::from_secs(180), &all);

    for (p, out) in [
        (&mut tags, &tags_out),
        (&mut balls, &balls_out),
        (&mut fusion, &fusion_out),
    ] {
        let summary = stop(p, out);
        assert!(
            summary.contains("dropped 0") && summary.contains("failed 0"),
            "{summary}\n{}",
            p.log_text()
        );
    }
    if mode == "remap" {
        let summary = stop(&mut undistort, &undistort_out);
        assert!(
            summary.contains(&format!("processed {FRAMES}")),
            "{summary}"
        );
    }

    let tf = got["tf"].as_array().expect("tf list");
    assert_eq!(tf.len(), FRAMES, "one /tf per frame\n{}", fusion.log_text());
    let mut seen = Vec::new();
    for msg in tf {
        let (stamp, poses) = json_poses(msg);
        let Some(stamp) = stamp else {
            continue;
        };
        let want = want_tf
            .get(&stamp)
            .unwrap_or_else(|| panic!("/tf at {stamp} ns is not a frame replay reported"));
        assert_poses_within(
            &format!("{mode}, tracking {tracking}: /tf at {stamp}"),
            &poses,
            want,
            TOLERANCE,
        );
        seen.push(stamp);
    }
    assert_eq!(
        seen,
        want_tf.keys().copied().collect::<Vec<_>>(),
        "the frames with poses, in order"
    );

    let (got_static, want_static) = common::tf_static_pair(&got, &want_static);
    assert_poses_within("/tf_static", &got_static, want_static, TOLERANCE);
    assert!(
        !got["diagnostics"]
            .as_array()
            .expect("diagnostics")
            .is_empty(),
        "no /diagnostics"
    );
    drop(sub);
}

#[test]
fn split_nodes_match_replay_in_points_mode() {
    split_matches_replay("points", false);
}

#[test]
fn split_nodes_match_replay_in_remap_mode() {
    split_matches_replay("remap", false);
}

/// The tags node runs `TagTracker` (windows around tracks, whole-frame scans on a second
/// thread), whose output depends on the frames alone, so it still matches replay.
#[test]
fn split_nodes_match_replay_with_tag_tracking() {
    split_matches_replay("points", true);
}

/// Two cameras: a tags and a balls node per camera, one fusion merging them; the same /tf as
/// replay's multi-camera fusion (robots seen by both cameras merged into one transform).
#[test]
fn split_nodes_fuse_two_cameras_as_replay_does() {
    const FRAMES2: usize = 3;
    let dir = tempfile::tempdir().expect("tempdir");
    let (bag, config) = common::fullfield_bag(dir.path(), FRAMES2);
    let replayed = dir.path().join("replay.mcap");
    common::replay_with(&config, &bag, &replayed);
    let want_tf = replay_tf(&replayed, "/tf");
    assert_eq!(want_tf.len(), FRAMES2, "replay: one /tf per moment");

    let ns = Netns::new("nodes2");
    let mut fusion = node(&ns, dir.path(), "fusion", &config);
    let fusion_out = fusion.lines();
    let mut detectors = Vec::new();
    for camera in ["ceiling_camera_left", "ceiling_camera_right"] {
        for stage in ["tags", "balls"] {
            let mut cmd = ns.command(skytrack());
            cmd.args(["node", stage, "--camera", camera, "--config"])
                .arg(&config)
                .env("RUST_LOG", "info");
            let mut p = Proc::spawn(
                cmd,
                &format!("skytrack node {stage} --camera {camera}"),
                &dir.path().join(format!("{stage}_{camera}.log")),
            );
            let out = p.lines();
            detectors.push((p, out, camera, stage));
        }
    }
    let (sub, sub_out) = spawn_python(
        &ns,
        dir.path(),
        "ros_sub.py",
        &["--expect", &FRAMES2.to_string(), "--timeout", "180"],
    );
    {
        let mut all: Vec<&Proc> = detectors.iter().map(|(p, ..)| p).collect();
        all.push(&fusion);
        wait_ready(
            &sub_out,
            "the Cyclone subscriber matching fusion's /tf",
            &all,
        );
        for (p, _, camera, stage) in &detectors {
            let kind = if *stage == "tags" { "tag" } else { "ball" };
            wait_log(
                p,
                &format!("/skytrack/{camera}/{kind}_observations: matched"),
                Duration::from_secs(60),
                &all,
            );
        }
    }
    play_slowly(
        &ns,
        &bag,
        "/camera_left/image_raw,/camera_left/camera_info,/camera_right/image_raw,/camera_right/camera_info",
    );
    let got = {
        let mut all: Vec<&Proc> = detectors.iter().map(|(p, ..)| p).collect();
        all.push(&fusion);
        common::wait_report(&sub_out, Duration::from_secs(180), &all)
    };
    for (p, out, ..) in detectors.iter_mut() {
        let summary = stop(p, out);
        assert!(summary.contains("dropped 0"), "{summary}");
    }
    let summary = stop(&mut fusion, &fusion_out);
    assert!(
        summary.contains(&format!("processed {FRAMES2}")) && summary.contains("dropped 0"),
        "{summary}\n{}",
        fusion.log_text()
    );
    let tf = got["tf"].as_array().expect("tf list");
    assert_eq!(
        tf.len(),
        FRAMES2,
        "one /tf per moment\n{}",
        fusion.log_text()
    );
    for msg in tf {
        let (stamp, poses) = json_poses(msg);
        let stamp = stamp.expect("the fullfield scene always shows robots");
        let want = want_tf
            .get(&stamp)
            .unwrap_or_else(|| panic!("/tf at {stamp} ns is not a moment replay reported"));
        assert_poses_within(
            &format!("two cameras: /tf at {stamp}"),
            &poses,
            want,
            TOLERANCE,
        );
    }
    drop(sub);
}

/// `--startup-wait-s`: with no balls node at all, fusion waits that long (not the default
/// minute) for ball observations, then publishes the robots without them; the subscriber gives up
/// well before a minute, so a fusion that ignored the option would fail here.
#[test]
fn fusion_publishes_without_a_silent_detector_after_the_startup_wait() {
    const FRAMES3: usize = 3;
    let dir = tempfile::tempdir().expect("tempdir");
    let bag = common::thesis_bag(dir.path(), FRAMES3);
    let config = bag.join("config.yaml");
    let replayed = dir.path().join("replay.mcap");
    common::replay(&bag, &replayed);
    let want_tf = replay_tf(&replayed, "/tf");

    let ns = Netns::new("startup");
    let mut fusion = node_with(
        &ns,
        dir.path(),
        "fusion",
        &config,
        &["--startup-wait-s", "2"],
    );
    let fusion_out = fusion.lines();
    let mut tags = node(&ns, dir.path(), "tags", &config);
    let tags_out = tags.lines();
    let (sub, sub_out) = spawn_python(
        &ns,
        dir.path(),
        "ros_sub.py",
        &["--expect", &FRAMES3.to_string(), "--timeout", "45"],
    );
    wait_ready(
        &sub_out,
        "the Cyclone subscriber matching fusion's /tf",
        &[&fusion, &tags],
    );
    wait_log(
        &tags,
        "/skytrack/camera/tag_observations: matched",
        Duration::from_secs(60),
        &[&fusion, &tags],
    );
    play_slowly(&ns, &bag, "/camera/image_raw,/camera/camera_info");
    let got = common::wait_report(&sub_out, Duration::from_secs(60), &[&fusion, &tags, &sub]);
    let summary = stop(&mut tags, &tags_out);
    assert!(
        summary.contains(&format!("processed {FRAMES3}")),
        "{summary}"
    );
    let summary = stop(&mut fusion, &fusion_out);
    // Every stamp went out without balls: the first after the startup wait, the rest after the
    // join wait (1 s by default; a detector given up on at startup gets no second startup wait).
    assert!(
        summary.contains(&format!("processed {FRAMES3}"))
            && summary.contains(&format!("dropped {FRAMES3}")),
        "{summary}\n{}",
        fusion.log_text()
    );
    assert!(
        fusion
            .log_text()
            .contains("published without /skytrack/camera/ball_observations"),
        "{}",
        fusion.log_text()
    );
    let tf = common::received_tf(&got);
    assert_eq!(
        tf.iter().map(|(s, _)| *s).collect::<Vec<_>>(),
        want_tf.keys().copied().collect::<Vec<_>>(),
        "one /tf per frame, well within the subscriber's 45 s\n{}",
        fusion.log_text()
    );
    for (stamp, poses) in &tf {
        assert!(
            !poses.keys().any(|(_, c)| c.starts_with("ball_")),
            "no balls node, yet balls at {stamp}: {poses:?}"
        );
        assert_poses_within(
            &format!("robots at {stamp}"),
            poses,
            &common::robots(&want_tf[stamp]),
            TOLERANCE,
        );
    }
}
