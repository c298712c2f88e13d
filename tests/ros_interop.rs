//! `skytrack run` against an independent DDS implementation (Cyclone DDS, from Python), all
//! inside a network namespace the test creates: a Cyclone publisher sends a synthetic bag's
//! sensor_msgs/Image and CameraInfo as a best-effort camera would; a Cyclone subscriber receives
//! /tf, /tf_static and /diagnostics; the poses must be the ones `skytrack replay` computes for
//! the same frames.

#[path = "ros_common.rs"]
mod common;
#[path = "ros_netns.rs"]
mod netns;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use common::{
    Live, LiveResult, assert_same_poses, bag_tf as replay_tf, json_poses, replay, run_ok,
    run_summary, spawn_run, stop, tf_static_pair, thesis_bag,
};
use netns::Netns;
use serde_json::Value;

const FRAMES: usize = 10;

/// A synthetic thesis bag and replay's output for it. mono8: a 2048x1536 bgr8 frame (9 MB) in
/// best-effort fragments overflows the default socket buffers; a camera that big needs
/// net.core.rmem_max raised (as with any DDS).
fn bag_and_replay(dir: &Path) -> (PathBuf, PathBuf) {
    let bag = thesis_bag(dir, FRAMES);
    let replayed = dir.join("replay.mcap");
    replay(&bag, &replayed);
    (bag, replayed)
}

#[test]
fn live_node_matches_replay_against_cyclone_dds() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (bag, replayed) = bag_and_replay(dir.path());
    let want_tf = replay_tf(&replayed, "/tf");
    let want_static = replay_tf(&replayed, "/tf_static");
    assert_eq!(want_tf.len(), FRAMES, "replay gives one /tf per frame");
    assert!(
        want_tf
            .values()
            .any(|p| p.keys().any(|(_, c)| c.starts_with("robot_"))),
        "replay tracks robots in the thesis scene: {want_tf:?}"
    );

    let ns = Netns::new("interop");
    let live = Live::start(
        &ns,
        dir.path(),
        &bag.join("config.yaml"),
        &[],
        &["--expect", &FRAMES.to_string(), "--timeout", "120"],
    );
    let mut pub_cmd = ns.python("ros_pub.py");
    pub_cmd
        .arg(&bag)
        .args(["--rate", "3", "--reliability", "best_effort"]);
    let published = run_ok(&mut pub_cmd, "ros_pub.py (Cyclone camera publisher)");
    let published: Value = serde_json::from_str(published.trim()).expect("publisher JSON");
    let published: Vec<u64> = published["published"]
        .as_array()
        .expect("published list")
        .iter()
        .map(|v| v.as_u64().expect("stamp"))
        .collect();
    assert_eq!(published.len(), FRAMES);
    let LiveResult {
        report: got,
        summary,
        log,
    } = live.finish();

    // Every frame was processed (3 Hz is far below what the node can do), none dropped.
    let tf = got["tf"].as_array().expect("tf list");
    assert!(
        summary.contains(&format!("received {FRAMES} images and {FRAMES} CameraInfo"))
            && summary.contains(&format!("processed {FRAMES} frames"))
            && summary.contains("dropped 0")
            && summary.contains(" 0 without an exact CameraInfo"),
        "{summary}\n{log}"
    );
    assert_eq!(tf.len(), FRAMES, "one /tf per frame\n{log}");
    let mut seen = Vec::new();
    for msg in tf {
        let (stamp, poses) = json_poses(msg);
        let Some(stamp) = stamp else {
            // An empty TFMessage carries no stamp; replay must then have had nothing either.
            assert!(
                want_tf.values().any(BTreeMap::is_empty),
                "empty /tf but replay had poses"
            );
            continue;
        };
        let want = want_tf
            .get(&stamp)
            .unwrap_or_else(|| panic!("/tf at {stamp} ns is not a frame of the bag"));
        assert_same_poses(&format!("/tf at {stamp}"), &poses, want);
        seen.push(stamp);
    }
    let nonempty: Vec<u64> = want_tf
        .iter()
        .filter(|(_, p)| !p.is_empty())
        .map(|(s, _)| *s)
        .collect();
    assert_eq!(seen, nonempty, "the frames with poses, in order");
    assert!(published.iter().all(|s| want_tf.contains_key(s)));

    // /tf_static: the camera's pose, as replay writes it (the stamp is the node's start time).
    let (got_static, want_static) = tf_static_pair(&got, &want_static);
    assert_same_poses("/tf_static", &got_static, want_static);

    // /diagnostics: counters as the summary says.
    let diags = got["diagnostics"].as_array().expect("diagnostics");
    assert!(!diags.is_empty(), "no /diagnostics");
    let last = &diags[diags.len() - 1][0];
    assert_eq!(last["name"], "skytrack: skytrack");
    assert_eq!(last["values"]["frames processed"], FRAMES.to_string());
    assert_eq!(last["values"]["frames dropped (back-pressure)"], "0");
    assert_eq!(last["values"]["images received"], FRAMES.to_string());
}

#[test]
fn a_reliable_reader_reports_a_best_effort_camera_as_incompatible() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bag = thesis_bag(dir.path(), 2);
    let ns = Netns::new("qos");
    let (mut node, _node_out) = spawn_run(
        &ns,
        dir.path(),
        &bag.join("config.yaml"),
        &["--qos", "reliable"],
    );
    let out = ns
        .python("ros_pub.py")
        .arg(&bag)
        .args(["--reliability", "best_effort", "--match-timeout", "6"])
        .output()
        .expect("ros_pub.py runs");
    assert_eq!(
        out.status.code(),
        Some(2),
        "a best-effort writer must not match a reliable reader: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    node.terminate();
    assert!(
        node.wait_timeout(Duration::from_secs(20)).is_some(),
        "skytrack run ignored SIGTERM"
    );
    let log = node.log_text();
    assert!(
        log.contains("incompatible QoS")
            && log.contains("/camera/image_raw")
            && log.contains("BEST_EFFORT")
            && log.contains("--qos sensor-data"),
        "no clear QoS warning:\n{log}"
    );
}

#[test]
fn images_without_a_camera_info_of_their_stamp_are_warned_about_and_still_processed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bag = thesis_bag(dir.path(), 2);
    let ns = Netns::new("pairing");
    let (mut node, node_out) = spawn_run(
        &ns,
        dir.path(),
        &bag.join("config.yaml"),
        &["--info-wait-ms", "50"],
    );
    run_ok(
        ns.python("ros_pub.py")
            .arg(&bag)
            .args(["--rate", "2", "--info-offset-ns", "1000"]),
        "ros_pub.py with shifted CameraInfo stamps",
    );
    let summary = stop(&mut node, &node_out, run_summary);
    assert!(
        summary.contains("processed 2 frames") && summary.contains("2 without an exact CameraInfo"),
        "{summary}"
    );
    let log = node.log_text();
    // The first image: its stamp, both topics and the CameraInfo stamp used instead.
    assert!(
        log.contains("image on /camera/image_raw at 1700000000.000000000 s has no CameraInfo on /camera/camera_info with the same stamp")
            && log.contains("using the newest CameraInfo (1700000000.000001000 s)"),
        "no clear pairing warning:\n{log}"
    );
}
