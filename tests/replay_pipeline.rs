//! `skytrack replay` on the threaded runtime: deterministic output, and multi-camera fusion on
//! the `fullfield` scene (two ceiling cameras) scored against `/ground_truth/tf`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

#[path = "cli_common.rs"]
mod cli_common;
use cli_common::skytrack;
use skytrack_bag::BagReader;
use skytrack_config::Config;
use skytrack_eval::{EvalOptions, ObjectClass, evaluate_bag};
use skytrack_msgs::apriltag_msgs::AprilTagDetectionArray;
use skytrack_msgs::tf2_msgs::TFMessage;

fn replay(config: &Path, input: &Path, output: &Path) -> String {
    skytrack(&[
        "replay",
        "--config",
        config.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--output",
        output.to_str().unwrap(),
    ])
}

fn bundled() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../bags/thesis_short")
}

#[test]
fn replay_output_is_byte_identical_run_to_run_in_both_tag_modes() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::load(&bundled().join("config.yaml")).unwrap();
    for tracking in [false, true] {
        config.tags.tracking.enabled = tracking;
        let cfg = dir.path().join(format!("c{tracking}.yaml"));
        std::fs::write(&cfg, config.to_yaml()).unwrap();
        let (a, b) = (
            dir.path().join(format!("a{tracking}.mcap")),
            dir.path().join(format!("b{tracking}.mcap")),
        );
        let summary = replay(&cfg, &bundled(), &a);
        assert!(summary.contains("dropped 0"), "{summary}");
        replay(&cfg, &bundled(), &b);
        let (x, y) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert!(x.len() > 1000);
        assert!(x == y, "tracking {tracking}: two replays differ");
    }
}

fn read<T: skytrack_msgs::RosMessage>(bag: &Path, topic: &str) -> Vec<T> {
    let reader = BagReader::open(bag).unwrap();
    reader
        .messages(Some(&[topic]))
        .unwrap()
        .map(|m| m.unwrap().decode::<T>().unwrap())
        .collect()
}

/// Replays the `cameras:` config synth writes for the scene as it is, scored against ground truth.
#[test]
fn fullfield_two_cameras_merge_robots_and_number_balls_once() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("fullfield");
    let frames = 4;
    skytrack(&[
        "synth",
        "--scene",
        "fullfield",
        "--frames",
        &frames.to_string(),
        "--seed",
        "1",
        "--out",
        bag.to_str().unwrap(),
    ]);
    let cfg = bag.join(skytrack_synth::MULTI_CAMERA_CONFIG);
    let config = Config::load(&cfg).unwrap();
    let names: Vec<&str> = config.camera_list().iter().map(|c| c.name).collect();
    assert_eq!(names, ["ceiling_camera_left", "ceiling_camera_right"]);
    let out = dir.path().join("out.mcap");
    let summary = replay(&cfg, &bag, &out);
    assert!(
        summary.contains(&format!("replayed {} frames", 2 * frames)),
        "{summary}"
    );

    // Accuracy against ground truth, measured on this 4-frame run: robots recall 0.9375 (30/32),
    // 3D 1.86 mm mean, 5.67 mm max; balls recall 1.0 (8/8), 1.20 mm mean, 2.31 mm max. Bounds
    // at 1.5x (recall: as measured), so a 2x regression fails. A robot reported once per camera
    // would be a duplicate, i.e. a false report.
    let e = evaluate_bag(&out, &EvalOptions::default()).unwrap();
    assert_eq!(e.stamps, frames as usize);
    assert!(e.false_reports.is_empty(), "{:?}", e.false_reports);
    assert_eq!(e.flips(), 0);
    let robots = e.score(ObjectClass::Robot).unwrap();
    let balls = e.score(ObjectClass::Ball).unwrap();
    eprintln!(
        "robots: recall {:?}, 3D mm {:?}; balls: recall {:?}, 3D mm {:?}",
        robots.recall(),
        robots.error_3d_mm,
        balls.recall(),
        balls.error_3d_mm
    );
    assert!(robots.recall().unwrap() >= 0.93, "{robots:?}");
    let p = robots.error_3d_mm.as_ref().unwrap();
    assert!(p.mean <= 2.8 && p.max <= 8.5, "robot 3D error {p:?}");
    assert_eq!(balls.recall(), Some(1.0), "{balls:?}");
    let b = balls.error_3d_mm.as_ref().unwrap();
    assert!(b.mean <= 1.8 && b.max <= 3.5, "ball 3D error {b:?}");

    // Robots seen by both cameras: the same tag in both cameras' /detections at one stamp, and
    // one transform for its robot on /tf.
    let id_to_robot: BTreeMap<i32, String> = config
        .robots
        .iter()
        .filter_map(|r| r.tag_id.map(|id| (id as i32, r.name.clone())))
        .collect();
    let mut seen: BTreeMap<(u64, i32), BTreeSet<String>> = BTreeMap::new();
    for d in read::<AprilTagDetectionArray>(&out, "/detections") {
        for t in &d.detections {
            seen.entry((d.header.stamp.as_nanos(), t.id))
                .or_default()
                .insert(d.header.frame_id.clone());
        }
    }
    let both: Vec<(u64, i32)> = seen
        .iter()
        .filter(|(_, cams)| cams.len() == 2)
        .map(|(k, _)| *k)
        .collect();
    assert!(
        !both.is_empty(),
        "no robot in the overlap of the two cameras"
    );
    let tf = read::<TFMessage>(&out, "/tf");
    let mut merged = 0;
    for (stamp, id) in both {
        let Some(name) = id_to_robot.get(&id) else {
            continue;
        };
        let msg = tf
            .iter()
            .find(|m| {
                m.transforms
                    .first()
                    .is_some_and(|t| t.header.stamp.as_nanos() == stamp)
            })
            .expect("a /tf message per stamp");
        let n = msg
            .transforms
            .iter()
            .filter(|t| &t.child_frame_id == name)
            .count();
        assert_eq!(n, 1, "{name} at {stamp}: {n} transforms");
        merged += 1;
    }
    assert!(merged > 0);

    // Balls: the scene has two; each keeps one ball_<n> across both cameras.
    let mut ball_names = BTreeSet::new();
    for m in &tf {
        let here: Vec<&str> = m
            .transforms
            .iter()
            .filter(|t| t.child_frame_id.starts_with("ball_"))
            .map(|t| t.child_frame_id.as_str())
            .collect();
        assert!(here.len() <= 2, "{here:?}");
        ball_names.extend(here.into_iter().map(str::to_owned));
    }
    assert_eq!(ball_names.len(), 2, "{ball_names:?}");

    // Two cameras joined by stamp are deterministic too.
    let again = dir.path().join("again.mcap");
    replay(&cfg, &bag, &again);
    assert!(std::fs::read(&out).unwrap() == std::fs::read(&again).unwrap());
}
