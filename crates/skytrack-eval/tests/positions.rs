//! `skytrack eval --truth`'s library: hand-measured positions against estimates in bags written
//! by skytrack-bag with known answers (averaging, spread, circular yaw, chains through
//! /tf_static, relative windows, missing entries) and the truth-file errors that name the file,
//! entry and key.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3 as NaVector3};
use skytrack_bag::{BagWriter, WriterOptions};
use skytrack_eval::positions::{Missing, TimeBase, TruthPositions, evaluate_positions_files};
use skytrack_eval::{EvalError, TruthError};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::geometry_msgs::TransformStamped;
use skytrack_msgs::tf::transform_stamped;
use skytrack_msgs::tf2_msgs::TFMessage;

const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;

/// A transform rotated by `yaw_deg` about z.
fn tf(stamp_ns: u64, parent: &str, child: &str, xyz: [f64; 3], yaw_deg: f64) -> TransformStamped {
    let parent_from_child = Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_axis_angle(&NaVector3::z_axis(), yaw_deg.to_radians()),
    );
    transform_stamped(
        Time::from_nanos(stamp_ns),
        parent,
        child,
        &parent_from_child,
    )
}

/// robot_1 stands at (1, 2, 0.5) for 10 detections 0..450 ms, x alternating +-3 mm and yaw
/// alternating 179 / -179 deg (circular mean 180); then at (-1, 0) from 1 s via a camera frame
/// that /tf_static places in the field (rotated 90 deg), with a static marker child.
fn write_bag(path: &Path) {
    let mut w = BagWriter::create(path, WriterOptions::default()).unwrap();
    let statics = TFMessage {
        transforms: vec![
            tf(T0, "field", "camera", [0.0, 0.0, 3.0], 90.0),
            tf(T0, "robot_2", "robot_2_marker", [0.1, 0.0, 0.0], 0.0),
        ],
    };
    w.write("/tf_static", T0, &statics).unwrap();
    for k in 0..10u64 {
        let s = T0 + k * 50 * MS;
        let dx = if k % 2 == 0 { 0.003 } else { -0.003 };
        let yaw = if k % 2 == 0 { 179.0 } else { -179.0 };
        let m = TFMessage {
            transforms: vec![tf(s, "field", "robot_1", [1.0 + dx, 2.0, 0.5], yaw)],
        };
        w.write("/tf", s, &m).unwrap();
    }
    for k in 0..4u64 {
        let s = T0 + 1000 * MS + k * 50 * MS;
        // camera -> robot_2 with the camera turned 90 deg: (0, 1, -3) in the camera is (-1, 0, 0)
        // in the field; yaw 0 in the camera is 90 in the field.
        let m = TFMessage {
            transforms: vec![tf(s, "camera", "robot_2", [0.0, 1.0, -3.0], 0.0)],
        };
        w.write("/tf", s, &m).unwrap();
    }
    w.finish().unwrap();
}

fn truth_file(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn averages_each_window_and_reports_the_missing() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("est.mcap");
    write_bag(&bag);
    let truth = truth_file(
        dir.path(),
        "positions.yaml",
        "# measured by hand\n\
         - {object: robot_1, position: [1.0, 2.0, 0.5], yaw_deg: -178, from: 1700000000.0, to: 1700000000.45}\n\
         - {object: robot_1, position: [1.05, 2.0], from: 1700000000.0, to: 1700000000.45}\n\
         - {object: robot_2, position: [-1.0, 0.0, 0.0], yaw_deg: 90, from: 1700000001.0, to: 1700000001.2}\n\
         - {object: robot_2_marker, position: [-1.0, 0.1, 0.0], from: 1700000001.0, to: 1700000001.2}\n\
         - {object: robot_1, position: [1.0, 2.0], from: 1700000005.0, to: 1700000006.0}\n\
         - {object: robot_9, position: [0.0, 0.0], from: 1700000000.0, to: 1700000002.0}\n\
         - {object: camera, position: [0.0, 0.0], from: 1700000000.0, to: 1700000002.0}\n",
    );
    let e = evaluate_positions_files(&truth, &bag, "/tf").unwrap();
    let p = &e.positions;
    assert_eq!(p.len(), 7);
    let near = |a: Option<f64>, b: f64, what: &str| {
        let a = a.unwrap_or_else(|| panic!("{what}: none"));
        assert!((a - b).abs() < 1e-6, "{what}: {a} != {b}");
    };
    // Entry 1: the mean is exact; each detection is 3 mm off; the yaws' circular mean is 180,
    // 2 deg clockwise of the measured -178 (wrapped: -2, not 358).
    assert_eq!(p[0].detections, 10);
    near(p[0].error_2d_mm, 0.0, "error of the mean");
    near(p[0].error_3d_mm, 0.0, "3D error of the mean");
    near(p[0].mean_detection_error_2d_mm, 3.0, "per-detection error");
    near(p[0].std_2d_mm, 3.0, "spread");
    near(p[0].yaw_error_deg.map(f64::abs), 2.0, "yaw error");
    assert!(
        p[0].yaw_error_deg.unwrap() < 0.0,
        "{:?}",
        p[0].yaw_error_deg
    );
    // Entry 2: a measurement 5 cm off shows as 50 mm; no z, so no 3D error.
    near(p[1].error_2d_mm, 50.0, "perturbed");
    assert_eq!(p[1].error_3d_mm, None);
    assert_eq!(p[1].yaw_error_deg, None);
    // Entries 3 and 4: through /tf_static, before and after the dynamic transform.
    assert_eq!(p[2].detections, 4);
    near(p[2].error_3d_mm, 0.0, "chain through a static parent");
    near(p[2].yaw_error_deg, 0.0, "yaw through the chain");
    assert_eq!(p[3].detections, 4);
    near(p[3].error_3d_mm, 0.0, "static child");
    // Entries 5 to 7 are missing: an empty window, a frame never on /tf, a static-only frame.
    assert_eq!(
        p[4].missing,
        Some(Missing::NoDetectionInWindow {
            detections_elsewhere: 10
        })
    );
    assert_eq!(p[5].missing, Some(Missing::NeverOnTopic));
    assert_eq!(p[6].missing, Some(Missing::NeverOnTopic));
    let o = &e.overall;
    assert_eq!((o.positions, o.detected, o.missing), (7, 4, 3));
    assert_eq!(o.detections, 28);
    near(o.max_error_2d_mm, 50.0, "max");
    assert_eq!(o.max_error_2d_index, Some(2));
    near(o.mean_error_2d_mm, 12.5, "mean over positions");
    near(o.mean_abs_yaw_error_deg, 1.0, "mean yaw error");
    let table = skytrack_eval::positions::table("t", &e);
    assert!(table.contains("entry 6: `robot_9` never on /tf"), "{table}");
    assert!(table.contains("3 missing"), "{table}");
}

#[test]
fn relative_windows_start_at_the_bags_first_message() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("est.mcap");
    write_bag(&bag);
    let truth = truth_file(
        dir.path(),
        "relative.yaml",
        "times: relative\npositions:\n  \
         - {object: robot_1, position: [1.0, 2.0], from: 0.0, to: 0.12}\n  \
         - {object: robot_2, position: [-1.0, 0.0], from: 0.99, to: 1.5}\n",
    );
    let e = evaluate_positions_files(&truth, &bag, "/tf").unwrap();
    assert_eq!(e.times, TimeBase::Relative);
    assert_eq!(e.positions[0].detections, 3);
    assert_eq!(e.positions[1].detections, 4);
}

#[test]
fn truth_file_errors_name_the_file_entry_and_key() {
    let entry = "{object: robot_1, position: [1, 2], from: 1, to: 2}";
    let cases = [
        (
            format!("- {entry}\n- {{objct: robot_1, position: [1, 2], from: 1, to: 2}}\n"),
            "entry 2: unknown field `objct`",
        ),
        (
            format!("- {entry}\n- {{object: robot_1, position: [1, 2], from: 1}}\n"),
            "entry 2: missing field `to`",
        ),
        (
            "- {object: robot_1, position: [1, 2], from: soon, to: 2}\n".into(),
            "entry 1, key `from`: invalid type",
        ),
        (
            "- {object: robot_1, position: [1, 2, 3, 4], from: 1, to: 2}\n".into(),
            "entry 1, key `position`: expected [x, y] or [x, y, z], got 4",
        ),
        (
            "- {object: robot_1, position: [1, 2], from: 3, to: 2}\n".into(),
            "entry 1, key `to`: window ends (2) before it starts (3)",
        ),
        (
            "- {object: robot_1, position: [1, 2], yaw_deg: .nan, from: 1, to: 2}\n".into(),
            "entry 1, key `yaw_deg`: NaN is not a finite number",
        ),
        (
            format!("times: later\npositions: [{entry}]\n"),
            "unknown variant `later`",
        ),
        (
            format!("time: relative\npositions: [{entry}]\n"),
            "unknown field `time`",
        ),
        ("[]\n".into(), "no positions"),
        ("- [unclosed\n".into(), "truth file p.yaml: "),
    ];
    for (text, needle) in cases {
        let err = TruthPositions::parse(&text, "p.yaml")
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("truth file p.yaml: "), "{err}");
        assert!(err.contains(needle), "{needle:?} not in {err:?}");
    }
    let missing = Path::new("/nonexistent/positions.yaml");
    let err = TruthPositions::load(missing).unwrap_err();
    assert!(matches!(err, TruthError::Read { .. }), "{err:?}");
    assert!(
        err.to_string().contains("/nonexistent/positions.yaml"),
        "{err}"
    );
}

#[test]
fn a_bag_without_the_estimate_topic_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("est.mcap");
    write_bag(&bag);
    let truth = truth_file(
        dir.path(),
        "p.yaml",
        "- {object: robot_1, position: [1, 2], from: 1, to: 2}\n",
    );
    let err = evaluate_positions_files(&truth, &bag, "/robot_tf").unwrap_err();
    assert!(matches!(err, EvalError::MissingTopic { .. }), "{err:?}");
    assert!(err.to_string().contains("/robot_tf"), "{err}");
}
