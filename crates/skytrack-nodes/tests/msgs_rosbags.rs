//! The observation messages as an independent reader sees them: written to an MCAP bag with
//! their `.msg` schemas, read back by Python `rosbags` (which builds the types from the stored
//! definitions), field for field.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use skytrack_bag::{BagWriter, WriterOptions};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::geometry_msgs::{Point, Pose, PoseWithCovariance, Quaternion};
use skytrack_msgs::skytrack_msgs::{
    BallObservation, BallObservations, RobotObservation, TagObservation, TagObservations,
};
use skytrack_msgs::std_msgs::Header;

fn tags() -> TagObservations {
    let mut covariance = [0.0; 36];
    for (i, c) in covariance.iter_mut().enumerate() {
        *c = i as f64 * 0.25 - 3.0;
    }
    TagObservations {
        header: Header {
            stamp: Time {
                sec: 1_700_000_000,
                nanosec: 50_000_000,
            },
            frame_id: "ceiling_camera_optical".into(),
        },
        camera: "camera".into(),
        field_from_camera: Pose {
            position: Point {
                x: 0.5,
                y: -0.25,
                z: 3.37,
            },
            orientation: Quaternion {
                x: 1.0,
                y: 0.0,
                z: 0.0,
                w: 0.0,
            },
        },
        full_scan: true,
        tags: vec![TagObservation {
            family: "tag25h9".into(),
            id: 7,
            hamming: 1,
            decision_margin: 42.5,
            size: 0.1369,
            corners: [10.5, 20.25, 30.0, 20.0, 30.5, 40.0, 10.0, 40.75],
            robot: "robot_1".into(),
            ambiguity_ratio: 0.125,
            camera_from_tag: PoseWithCovariance {
                pose: Pose {
                    position: Point {
                        x: 0.1,
                        y: 0.2,
                        z: 3.0,
                    },
                    orientation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.6,
                        w: 0.8,
                    },
                },
                covariance,
            },
        }],
        robots: vec![RobotObservation {
            name: "robot_1".into(),
            tag_ids: vec![7, 9],
            reprojection_rms_px: 0.0625,
            camera_from_robot: PoseWithCovariance::default(),
        }],
    }
}

fn balls() -> BallObservations {
    BallObservations {
        header: Header {
            stamp: Time {
                sec: 1_700_000_000,
                nanosec: 50_000_000,
            },
            frame_id: "field".into(),
        },
        camera: "camera".into(),
        balls: vec![BallObservation {
            number: 3,
            position: Point {
                x: 1.5,
                y: -0.5,
                z: 0.07,
            },
            covariance: [1e-4, 0.0, 0.0, 0.0, 2e-4, 0.0, 0.0, 0.0, 3e-4],
            confidence: 0.875,
            score: 0.75,
            box_center_x: 100.5,
            box_center_y: 200.25,
            box_width: 12.0,
            box_height: 11.5,
        }],
    }
}

fn read(bag: &str, topic: &str) -> serde_json::Value {
    let out = skytrack_pypeer::run_stdout("read_topic.py", &[bag, topic]);
    let v: serde_json::Value = serde_json::from_str(&out).expect("read_topic.py JSON");
    let list = v.as_array().expect("a list of messages");
    assert_eq!(list.len(), 1, "{v}");
    list[0].clone()
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn rosbags_reads_the_observation_messages_from_their_definitions() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("obs.mcap");
    let mut w = BagWriter::create(&path, WriterOptions::default()).expect("bag");
    let (t, b) = (tags(), balls());
    w.write("/skytrack/camera/tag_observations", 1, &t)
        .expect("write tags");
    w.write("/skytrack/camera/ball_observations", 2, &b)
        .expect("write balls");
    w.finish().expect("finish");
    let bag = path.to_str().expect("utf-8 path");

    let got = read(bag, "/skytrack/camera/tag_observations");
    assert_eq!(got["type"], "skytrack_msgs/msg/TagObservations");
    let m = &got["msg"];
    assert_eq!(m["header"]["stamp"]["sec"], 1_700_000_000);
    assert_eq!(m["header"]["stamp"]["nanosec"], 50_000_000);
    assert_eq!(m["header"]["frame_id"], "ceiling_camera_optical");
    assert_eq!(m["camera"], "camera");
    assert_eq!(f(&m["field_from_camera"]["position"]["z"]), 3.37);
    assert_eq!(f(&m["field_from_camera"]["orientation"]["x"]), 1.0);
    assert_eq!(m["full_scan"], true);
    let tag = &m["tags"][0];
    assert_eq!(tag["family"], "tag25h9");
    assert_eq!(tag["id"], 7);
    assert_eq!(tag["hamming"], 1);
    assert_eq!(f(&tag["decision_margin"]), 42.5);
    assert_eq!(f(&tag["size"]), 0.1369);
    let corners: Vec<f64> = tag["corners"]
        .as_array()
        .expect("corners")
        .iter()
        .map(f)
        .collect();
    assert_eq!(corners, t.tags[0].corners.to_vec());
    assert_eq!(tag["robot"], "robot_1");
    assert_eq!(f(&tag["ambiguity_ratio"]), 0.125);
    let pose = &tag["camera_from_tag"];
    assert_eq!(f(&pose["pose"]["orientation"]["z"]), 0.6);
    assert_eq!(f(&pose["pose"]["orientation"]["w"]), 0.8);
    let cov: Vec<f64> = pose["covariance"]
        .as_array()
        .expect("covariance")
        .iter()
        .map(f)
        .collect();
    assert_eq!(cov, t.tags[0].camera_from_tag.covariance.to_vec());
    let robot = &m["robots"][0];
    assert_eq!(robot["name"], "robot_1");
    assert_eq!(robot["tag_ids"], serde_json::json!([7, 9]));
    assert_eq!(f(&robot["reprojection_rms_px"]), 0.0625);

    let got = read(bag, "/skytrack/camera/ball_observations");
    assert_eq!(got["type"], "skytrack_msgs/msg/BallObservations");
    let ball = &got["msg"]["balls"][0];
    assert_eq!(got["msg"]["header"]["frame_id"], "field");
    assert_eq!(ball["number"], 3);
    assert_eq!(f(&ball["position"]["x"]), 1.5);
    assert_eq!(f(&ball["position"]["z"]), 0.07);
    let cov: Vec<f64> = ball["covariance"]
        .as_array()
        .expect("covariance")
        .iter()
        .map(f)
        .collect();
    assert_eq!(cov, b.balls[0].covariance.to_vec());
    assert_eq!(f(&ball["confidence"]), 0.875);
    assert_eq!(f(&ball["score"]), 0.75);
    assert_eq!(f(&ball["box_center_x"]), 100.5);
    assert_eq!(f(&ball["box_center_y"]), 200.25);
    assert_eq!(f(&ball["box_width"]), 12.0);
    assert_eq!(f(&ball["box_height"]), 11.5);
}
