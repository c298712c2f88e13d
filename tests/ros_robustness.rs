//! `skytrack run` against a camera that misbehaves (tests/python/ros_camera.py, Cyclone DDS),
//! every participant inside a network namespace the test creates: a camera faster than the
//! node (the newest frames are processed, drops counted and reported, memory flat), a camera
//! that stops and restarts, corrupt images, CameraInfo missing or changing mid-stream, and two
//! cameras of one `cameras:` config, each on its own topics, fused as replay fuses them.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

#[path = "ros_common.rs"]
mod common;
#[path = "ros_netns.rs"]
mod netns;

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use common::{
    Live, Poses, assert_same_poses, bag_tf, last_diagnostic, received_tf, robots, run_ok,
    tf_static_pair,
};
use netns::Netns;
use serde_json::Value;

struct Run {
    camera: Value,
    sub: Value,
    summary: String,
    log: String,
}

/// The node, a subscriber and `ros_camera.py BAG CAMERA_ARGS` in `ns`; `watch` is called with
/// the node's pid while the camera plays.
fn run(
    ns: &Netns,
    dir: &Path,
    bag: &Path,
    node_args: &[&str],
    camera_args: &[&str],
    watch: impl FnOnce(u32, &AtomicBool) + Send,
) -> Run {
    run_with(
        ns,
        dir,
        bag,
        &bag.join("config.yaml"),
        node_args,
        camera_args,
        watch,
    )
}

/// [`run`] with the node on `config`.
fn run_with(
    ns: &Netns,
    dir: &Path,
    bag: &Path,
    config: &Path,
    node_args: &[&str],
    camera_args: &[&str],
    watch: impl FnOnce(u32, &AtomicBool) + Send,
) -> Run {
    let live = Live::start(
        ns,
        dir,
        config,
        node_args,
        &["--expect", "100000", "--timeout", "300", "--idle", "12"],
    );
    let pid = live.node.child.id();
    let done = AtomicBool::new(false);
    let camera = std::thread::scope(|s| {
        let watcher = s.spawn(|| watch(pid, &done));
        let out = run_ok(
            ns.python("ros_camera.py").arg(bag).args(camera_args),
            "ros_camera.py",
        );
        done.store(true, Ordering::SeqCst);
        watcher.join().expect("watcher");
        out
    });
    let camera: Value = serde_json::from_str(camera.trim()).expect("camera JSON");
    let r = live.finish();
    Run {
        camera,
        sub: r.report,
        summary: r.summary,
        log: r.log,
    }
}

fn no_watch(_: u32, _: &AtomicBool) {}

/// /tf stamp -> poses, as received.
fn received(sub: &Value) -> BTreeMap<u64, Poses> {
    received_tf(sub).into_iter().collect()
}

fn published(camera: &Value) -> Vec<(u64, usize)> {
    camera["published"]
        .as_array()
        .expect("published")
        .iter()
        .map(|p| {
            (
                p[0].as_u64().expect("stamp"),
                p[1].as_u64().expect("index") as usize,
            )
        })
        .collect()
}

/// A number in the summary line just before `word` (`processed 5 frames` -> 5 for "frames").
fn summary_count(summary: &str, before: &str) -> u64 {
    let words: Vec<&str> = summary
        .split([' ', ',', ';'])
        .filter(|w| !w.is_empty())
        .collect();
    words
        .windows(2)
        .find(|w| w[0] == before)
        .and_then(|w| w[1].parse().ok())
        .unwrap_or_else(|| panic!("no count after {before:?} in {summary}"))
}

fn rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn statuses(sub: &Value) -> Vec<(i64, String)> {
    sub["diagnostics"]
        .as_array()
        .expect("diagnostics")
        .iter()
        .flat_map(|a| a.as_array().cloned().unwrap_or_default())
        .map(|s| {
            (
                s["level"].as_i64().unwrap_or(-1),
                s["message"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect()
}

#[test]
fn a_camera_at_three_times_the_processing_rate_keeps_the_newest_frames_and_memory_flat() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Compressed frames: the camera's own writes stay fast enough to outrun the node.
    let bag = common::synth_thesis(dir.path(), 10, &["--compressed", "jpeg:90"]);
    // Long enough for the node's memory to reach its plateau well before the last quarter:
    // glibc's per-thread arenas keep freed frame buffers, so RSS rises for the first ~8 s of
    // the overload here (to ~330 MB) and then stays within 2 MB however long it goes on
    // (measured with 600 frames); with 200 frames the last quarter still fell in that rise
    // on a slower machine (CI: +47 MB) though nothing leaked.
    const FRAMES: u64 = 600;
    let ns = Netns::new("overload");
    let rss = Arc::new(std::sync::Mutex::new(Vec::new()));
    let samples = Arc::clone(&rss);
    let r = run(
        &ns,
        dir.path(),
        &bag,
        &[],
        &["--frames", &FRAMES.to_string(), "--overload", "3"],
        move |pid, done| {
            while !done.load(Ordering::SeqCst) {
                if let Some(kib) = rss_kib(pid) {
                    samples.lock().expect("samples").push(kib);
                }
                std::thread::sleep(Duration::from_millis(200));
            }
        },
    );
    let sent = published(&r.camera);
    assert_eq!(sent.len() as u64, FRAMES);
    let rate = r.camera["rate"].as_f64().expect("rate");
    let dropped = summary_count(&r.summary, "dropped");
    let processed = summary_count(&r.summary, "processed");
    assert_eq!(
        summary_count(&r.summary, "received"),
        FRAMES,
        "{}\n{}",
        r.summary,
        r.log
    );
    assert!(
        dropped >= 10,
        "at {rate:.1} Hz, 3x the node's rate, frames must drop: {}",
        r.summary
    );
    assert_eq!(
        processed + dropped,
        FRAMES,
        "every frame processed or dropped: {}",
        r.summary
    );
    // /diagnostics reported the drops and said why.
    assert_eq!(
        last_diagnostic(&r.sub, "frames dropped (back-pressure)"),
        dropped.to_string()
    );
    assert!(
        statuses(&r.sub)
            .iter()
            .any(|(level, m)| *level == 1 && m.contains("processing slower than input")),
        "{:?}",
        statuses(&r.sub)
    );
    // The newest frame is never dropped, and what was processed came in order.
    let tf = received(&r.sub);
    let last = sent.last().expect("sent").0;
    assert!(
        tf.contains_key(&last),
        "the last frame ({last}) was processed: {:?}",
        tf.keys()
    );
    assert_eq!(tf.len() as u64, processed, "one /tf per processed frame");
    // Memory stays bounded: after the warm-up (allocator arenas, DDS caches, the ball model)
    // RSS is flat while the backlog keeps coming; a queue that grew with it would add ~0.5 MB
    // per dropped frame, ~70 MB over the last quarter.
    let rss = rss.lock().expect("samples").clone();
    assert!(rss.len() >= 40, "RSS sampled: {rss:?}");
    let n = rss.len();
    let mid = rss[n / 2..n * 3 / 4].iter().max().copied().unwrap_or(0);
    let end = rss[n * 3 / 4..].iter().max().copied().unwrap_or(0);
    assert!(
        end <= mid + 32 * 1024,
        "RSS grew from {mid} KiB to {end} KiB in the last quarter of the overload: {rss:?}"
    );
}

#[test]
fn a_camera_that_stops_and_restarts_and_a_corrupt_image() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (bag, want) = common::bag_and_replay(dir.path(), 6);
    let ns = Netns::new("restart");
    let r = run(
        &ns,
        dir.path(),
        &bag,
        &[],
        &[
            "--rate",
            "2",
            "--pause-after",
            "2",
            "--pause",
            "4",
            "--corrupt",
            "4",
        ],
        no_watch,
    );
    let sent = published(&r.camera);
    assert_eq!(sent.len(), 6);
    assert!(
        r.summary.contains("processed 5 frames") && r.summary.contains("skipped 1"),
        "{}\n{}",
        r.summary,
        r.log
    );
    // The corrupt frame: skipped with its topic, stamp and reason.
    let (bad, _) = sent[4];
    let bad_stamp = format!("{}.{:09}", bad / 1_000_000_000, bad % 1_000_000_000);
    assert!(
        r.log.contains(&format!(
            "skipped the image on /camera/image_raw at {bad_stamp} s"
        )),
        "no skip reason naming topic and stamp {bad_stamp}:\n{}",
        r.log
    );
    // During the pause /diagnostics said no images came; after it, frames are as replay's.
    assert!(
        statuses(&r.sub)
            .iter()
            .any(|(level, m)| *level == 1 && m.contains("no images on /camera/image_raw")),
        "{:?}",
        statuses(&r.sub)
    );
    let tf = received(&r.sub);
    for (i, (stamp, _)) in sent.iter().enumerate() {
        let want = &want[stamp];
        match tf.get(stamp) {
            Some(got) => assert_same_poses(&format!("frame {i}"), &robots(got), &robots(want)),
            None => assert!(
                i == 4 || want.is_empty(),
                "frame {i} at {stamp} not on /tf: {:?}",
                tf.keys()
            ),
        }
    }
    assert!(!tf.contains_key(&bad), "nothing for the corrupt frame");
}

#[test]
fn camera_info_missing_then_changing_mid_stream() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (bag, want) = common::bag_and_replay(dir.path(), 6);
    let ns = Netns::new("info");
    let r = run(
        &ns,
        dir.path(),
        &bag,
        &["--info-wait-ms", "50"],
        &[
            "--rate",
            "2",
            "--no-info",
            "0:2",
            // A gap after the second info-less frame, so that frame 2's CameraInfo cannot
            // arrive within the info wait of frame 1 even when the camera's writes are slow
            // on a loaded machine (the node would then rightly use it for frame 1).
            "--pause-after",
            "1",
            "--pause",
            "2",
            "--scale-fx-from",
            "4",
            "--scale",
            "1.1",
        ],
        no_watch,
    );
    let sent = published(&r.camera);
    assert_eq!(sent.len(), 6);
    assert!(
        r.summary.contains("processed 4 frames") && r.summary.contains("skipped 2"),
        "{}\n{}",
        r.summary,
        r.log
    );
    // Frames without any CameraInfo: a warning naming both topics; nothing published.
    let (first, _) = sent[0];
    let first_stamp = format!("{}.{:09}", first / 1_000_000_000, first % 1_000_000_000);
    assert!(
        r.log.contains(&format!(
            "image on /camera/image_raw at {first_stamp} s: no CameraInfo received on /camera/camera_info yet"
        )),
        "no clear warning for a missing CameraInfo:\n{}",
        r.log
    );
    let tf = received(&r.sub);
    assert!(
        !tf.contains_key(&sent[0].0) && !tf.contains_key(&sent[1].0),
        "{:?}",
        tf.keys()
    );
    // Frames 2 and 3 with the bag's calibration: replay's poses.
    for (stamp, _) in &sent[2..4] {
        assert_same_poses(
            &format!("/tf at {stamp}"),
            &robots(&tf[stamp]),
            &robots(&want[stamp]),
        );
    }
    // From frame 4's stamp on, fx and fy are 10% larger: every tag seems 10% farther from the
    // camera (3.37 m up, looking down) at the same x and y, so robots sit about 0.3 m lower in
    // the field than replay has them.
    assert!(r.log.contains("camera calibration changed"), "{}", r.log);
    for (stamp, _) in &sent[4..] {
        let (got, want) = (robots(&tf[stamp]), robots(&want[stamp]));
        assert!(!want.is_empty(), "replay has robots at {stamp}");
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            want.keys().collect::<Vec<_>>()
        );
        for (k, (t, _)) in &got {
            let (wt, _) = &want[k];
            assert!(
                t[2] < wt[2] - 0.2 && (t[0] - wt[0]).abs() < 0.05 && (t[1] - wt[1]).abs() < 0.05,
                "{k:?} at {stamp}: {t:?} with the new calibration, {wt:?} with the old one"
            );
        }
    }
}

#[test]
fn two_cameras_each_on_their_own_topics_fuse_as_replay_does() {
    const FRAMES: usize = 4;
    let dir = tempfile::tempdir().expect("tempdir");
    let (bag, config) = common::fullfield_bag(dir.path(), FRAMES);
    let replayed = dir.path().join("replay.mcap");
    common::replay_with(&config, &bag, &replayed);
    let want = bag_tf(&replayed, "/tf");
    let want_static = bag_tf(&replayed, "/tf_static");
    assert_eq!(want.len(), FRAMES, "replay: one /tf per moment");

    let ns = Netns::new("twocam");
    let r = run_with(
        &ns,
        dir.path(),
        &bag,
        &config,
        &[],
        &[
            "--rate",
            "2",
            "--image-topic",
            "/camera_left/image_raw,/camera_right/image_raw",
            "--info-topic",
            "/camera_left/camera_info,/camera_right/camera_info",
        ],
        no_watch,
    );
    let sent = published(&r.camera);
    assert_eq!(sent.len(), FRAMES);
    // Both cameras' images went in, each paired with its own CameraInfo, none dropped.
    let both = 2 * FRAMES;
    assert!(
        r.summary.contains(&format!(
            "received {both} images and {both} CameraInfo; processed "
        )) && r.summary.contains("skipped 0, failed 0, dropped 0")
            && r.summary.contains(" 0 without an exact CameraInfo"),
        "{}\n{}",
        r.summary,
        r.log
    );
    // Every moment has both cameras: a camera not heard from yet is waited for (up to
    // `fusion.camera_timeout_s` of stamps), not counted as timed out from stamp 0.
    let processed = summary_count(&r.summary, "processed");
    assert_eq!(processed, both as u64, "{}\n{}", r.summary, r.log);
    // /tf_static: field -> both cameras, as replay has it.
    let (got_static, want_static) = tf_static_pair(&r.sub, &want_static);
    assert_eq!(got_static.len(), 2, "{got_static:?}");
    assert_same_poses("/tf_static", &got_static, want_static);
    // One /tf per moment, the robots merged over both cameras exactly as replay merges them.
    let tf = received(&r.sub);
    assert_eq!(
        tf.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "one /tf per moment, at the images' stamps"
    );
    for (stamp, want) in &want {
        assert!(!robots(want).is_empty(), "replay has robots at {stamp}");
        assert_same_poses(
            &format!("/tf at {stamp}"),
            &robots(&tf[stamp]),
            &robots(want),
        );
    }
}
