//! `read_bag` / `evaluate_bag` on bags written by skytrack-bag: topics, parents, visibility
//! and the errors that name what is wrong.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use skytrack_bag::{BagWriter, WriterOptions};
use skytrack_eval::{EvalOptions, ObjectClass, evaluate_bag};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use skytrack_msgs::geometry_msgs::{Quaternion, Transform, TransformStamped, Vector3};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;

fn tf(stamp_ns: u64, parent: &str, child: &str, x: f64, q: [f64; 4]) -> TransformStamped {
    TransformStamped {
        header: Header {
            stamp: Time::from_nanos(stamp_ns),
            frame_id: parent.into(),
        },
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 { x, y: 0.0, z: 0.6 },
            rotation: Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
        },
    }
}

fn visibility(stamp_ns: u64, name: &str, fraction: &str) -> DiagnosticArray {
    DiagnosticArray {
        header: Header {
            stamp: Time::from_nanos(stamp_ns),
            frame_id: "field".into(),
        },
        status: vec![DiagnosticStatus {
            level: DiagnosticStatus::LEVEL_OK,
            name: name.into(),
            message: String::new(),
            hardware_id: "ceiling_camera".into(),
            values: vec![KeyValue {
                key: "visible_fraction".into(),
                value: fraction.into(),
            }],
        }],
    }
}

const ID: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

fn write(path: &std::path::Path, fraction: &str, with_estimates: bool) {
    let mut w = BagWriter::create(path, WriterOptions::default()).unwrap();
    for stamp in [1_000_000_000u64, 1_050_000_000] {
        let truth = TFMessage {
            transforms: vec![tf(stamp, "field", "tag25h9:0", 1.0, ID)],
        };
        w.write("/ground_truth/tf", stamp, &truth).unwrap();
        w.write(
            "/ground_truth/visibility",
            stamp,
            &visibility(stamp, "tag25h9:0", fraction),
        )
        .unwrap();
        if with_estimates {
            let est = TFMessage {
                transforms: vec![
                    tf(stamp, "field", "tag25h9:0", 1.002, ID),
                    // Not relative to the field: not scored.
                    tf(stamp, "ceiling_camera_optical", "tag25h9:0", 0.0, ID),
                    // A zero quaternion is invalid: not scored.
                    tf(stamp, "field", "tag25h9:1", 0.0, [0.0; 4]),
                ],
            };
            w.write("/estimates", stamp, &est).unwrap();
        }
    }
    w.finish().unwrap();
}

#[test]
fn scores_an_estimate_topic_and_skips_foreign_parents() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("out.mcap");
    write(&bag, "1.000000", true);
    let options = EvalOptions {
        estimate_topic: "/estimates".into(),
        ..EvalOptions::default()
    };
    let e = evaluate_bag(&bag, &options).unwrap();
    assert_eq!(e.stamps, 2);
    assert_eq!(e.foreign_parent, 4);
    let t = e.score(ObjectClass::FreeTag).unwrap();
    assert_eq!((t.visible, t.visible_detected, t.false_reports), (2, 2, 0));
    let err = t.error_3d_mm.unwrap();
    assert!((err.mean - 2.0).abs() < 1e-6 && (err.max - 2.0).abs() < 1e-6);

    // The ground truth scored against itself: zero error.
    let options = EvalOptions {
        estimate_topic: "/ground_truth/tf".into(),
        ..EvalOptions::default()
    };
    let e = evaluate_bag(&bag, &options).unwrap();
    let t = e.score(ObjectClass::FreeTag).unwrap();
    assert_eq!(t.error_3d_mm.unwrap().max, 0.0);
    assert_eq!(t.orientation_error_deg.unwrap().max, 0.0);
}

#[test]
fn errors_name_the_bag_topic_and_value() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("no_estimates.mcap");
    write(&bag, "1.0", false);
    let e = evaluate_bag(&bag, &EvalOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no topic /tf") && e.contains("no_estimates.mcap"),
        "{e}"
    );

    let bag = dir.path().join("bad_visibility.mcap");
    write(&bag, "lots", true);
    let options = EvalOptions {
        estimate_topic: "/estimates".into(),
        ..EvalOptions::default()
    };
    let e = evaluate_bag(&bag, &options).unwrap_err().to_string();
    assert!(
        e.contains("/ground_truth/visibility") && e.contains("tag25h9:0") && e.contains("\"lots\""),
        "{e}"
    );

    let e = evaluate_bag(&dir.path().join("missing.mcap"), &options)
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.mcap"), "{e}");
}
