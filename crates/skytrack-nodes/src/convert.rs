//! Stage outputs to the observation messages and back. Poses travel as f64 exactly, and fusion
//! composes `field_from_camera * camera_from_x` with the same operations as the composed run
//! (`skytrack_tags::ros::to_tf_message`), so a split run's `/tf` equals the composed one's.

use nalgebra::{Isometry3, Matrix3, Matrix6, Quaternion, Translation3, UnitQuaternion, Vector3};
use skytrack_balls::{BallReport, Detection};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::geometry_msgs::{self, Point, Pose, PoseWithCovariance};
use skytrack_msgs::skytrack_msgs::{
    BallObservation, BallObservations, RobotObservation, TagObservation, TagObservations,
};
use skytrack_msgs::soccer_vision_3d_msgs::{Ball, BallArray, Confidence};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;
use skytrack_tags::TagFrame;
use skytrack_tags::ros::{tag_frame_id, transform_stamped};
use tracing::warn;

pub(crate) fn pose_of(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.into_inner();
    Pose {
        position: Point {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: geometry_msgs::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// The isometry of a pose, bit for bit: the quaternion is taken as sent (the sender's was unit).
pub(crate) fn isometry_of(p: &Pose) -> Isometry3<f64> {
    let q = &p.orientation;
    Isometry3::from_parts(
        Translation3::new(p.position.x, p.position.y, p.position.z),
        UnitQuaternion::new_unchecked(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

fn with_covariance(iso: &Isometry3<f64>, cov: &Matrix6<f64>) -> PoseWithCovariance {
    let mut covariance = [0.0; 36];
    for r in 0..6 {
        for c in 0..6 {
            covariance[r * 6 + c] = cov[(r, c)];
        }
    }
    PoseWithCovariance {
        pose: pose_of(iso),
        covariance,
    }
}

/// What the tag stage found in one image, for `/skytrack/<camera>/tag_observations`.
pub fn tag_observations(
    frame: &TagFrame,
    stamp: Time,
    camera: &str,
    camera_frame: &str,
    field_from_camera: &Isometry3<f64>,
) -> TagObservations {
    TagObservations {
        header: Header {
            stamp,
            frame_id: camera_frame.to_owned(),
        },
        camera: camera.to_owned(),
        field_from_camera: pose_of(field_from_camera),
        full_scan: frame.full_scan,
        tags: frame
            .observations
            .iter()
            .map(|o| {
                let mut corners = [0.0; 8];
                for (i, c) in o.corners.iter().enumerate() {
                    corners[2 * i] = c.x;
                    corners[2 * i + 1] = c.y;
                }
                TagObservation {
                    family: o.family.name().to_owned(),
                    id: o.id,
                    hamming: o.hamming,
                    decision_margin: o.decision_margin,
                    size: o.size,
                    corners,
                    robot: o.robot.clone().unwrap_or_default(),
                    ambiguity_ratio: o.ambiguity_ratio,
                    camera_from_tag: with_covariance(&o.camera_from_tag, &o.covariance),
                }
            })
            .collect(),
        robots: frame
            .robots
            .iter()
            .map(|r| RobotObservation {
                name: r.name.clone(),
                tag_ids: r.tag_ids.clone(),
                reprojection_rms_px: r.reprojection_rms_px,
                camera_from_robot: with_covariance(&r.camera_from_robot, &r.covariance),
            })
            .collect(),
    }
}

/// The ball stage's reports of one image, for `/skytrack/<camera>/ball_observations`.
pub fn ball_observations(reports: &[BallReport], stamp: Time, camera: &str) -> BallObservations {
    BallObservations {
        header: Header {
            stamp,
            frame_id: "field".into(),
        },
        camera: camera.to_owned(),
        balls: reports
            .iter()
            .map(|r| {
                let mut covariance = [0.0; 9];
                for row in 0..3 {
                    for col in 0..3 {
                        covariance[row * 3 + col] = r.covariance[(row, col)];
                    }
                }
                BallObservation {
                    number: r.number,
                    position: Point {
                        x: r.position_in_field.x,
                        y: r.position_in_field.y,
                        z: r.position_in_field.z,
                    },
                    covariance,
                    confidence: r.confidence,
                    score: r.detection.score,
                    box_center_x: r.detection.cx,
                    box_center_y: r.detection.cy,
                    box_width: r.detection.width,
                    box_height: r.detection.height,
                }
            })
            .collect(),
    }
}

/// The ball stage's reports back from a message.
pub fn ball_reports(msg: &BallObservations) -> Vec<BallReport> {
    msg.balls
        .iter()
        .map(|b| BallReport {
            number: b.number,
            position_in_field: Vector3::new(b.position.x, b.position.y, b.position.z),
            covariance: Matrix3::from_row_slice(&b.covariance),
            confidence: b.confidence,
            detection: Detection {
                score: b.score,
                cx: b.box_center_x,
                cy: b.box_center_y,
                width: b.box_width,
                height: b.box_height,
            },
        })
        .collect()
}

/// `/tf` for one stamp of one camera, as the composed run publishes it: robots, then free tags
/// (`tag<digits>:<id>`), then balls, all relative to `field`.
pub fn tf_from_observations(
    tags: Option<&TagObservations>,
    balls: Option<&BallObservations>,
    stamp: Time,
) -> TFMessage {
    let mut transforms = Vec::new();
    if let Some(t) = tags {
        let field_from_camera = isometry_of(&t.field_from_camera);
        for r in &t.robots {
            let camera_from_robot = isometry_of(&r.camera_from_robot.pose);
            transforms.push(transform_stamped(
                stamp,
                "field",
                &r.name,
                &(field_from_camera * camera_from_robot),
            ));
        }
        for o in t.tags.iter().filter(|o| o.robot.is_empty()) {
            let child = match skytrack_tags::TagFamily::from_name(&o.family) {
                Ok(family) => tag_frame_id(family, o.id),
                Err(e) => {
                    warn!(
                        "tag observation of camera {} at {}.{:09}: {e}; tag {} left out of /tf",
                        t.camera, stamp.sec, stamp.nanosec, o.id
                    );
                    continue;
                }
            };
            let camera_from_tag = isometry_of(&o.camera_from_tag.pose);
            transforms.push(transform_stamped(
                stamp,
                "field",
                &child,
                &(field_from_camera * camera_from_tag),
            ));
        }
    }
    if let Some(b) = balls {
        transforms.extend(skytrack_balls::to_transforms(
            &ball_reports(b),
            stamp.as_nanos(),
            "field",
        ));
    }
    TFMessage { transforms }
}

/// `/balls` for one stamp (soccer_vision_3d_msgs/BallArray in `field`), as the composed run.
pub(crate) fn ball_array(balls: Option<&BallObservations>, stamp: Time) -> BallArray {
    BallArray {
        header: Header {
            stamp,
            frame_id: "field".into(),
        },
        balls: balls
            .map(|b| {
                b.balls
                    .iter()
                    .map(|o| Ball {
                        center: o.position,
                        confidence: Confidence {
                            confidence: o.confidence,
                        },
                    })
                    .collect()
            })
            .unwrap_or_default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skytrack_tags::RobotObservation as StageRobot;

    fn iso(x: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::new(Vector3::new(x, 0.25, 2.5), Vector3::new(0.1, -0.2, yaw))
    }

    #[test]
    fn poses_survive_the_message_bit_for_bit() {
        for a in [iso(0.3, 0.7), iso(-1.25, 3.0), Isometry3::identity()] {
            let back = isometry_of(&pose_of(&a));
            assert_eq!(back, a);
        }
    }

    #[test]
    fn tf_matches_the_composed_conversion() {
        let field_from_camera = Isometry3::new(
            Vector3::new(0.1, -0.2, 3.0),
            Vector3::new(std::f64::consts::PI, 0.0, 0.01),
        );
        let mut frame = TagFrame::default();
        let mut cov = Matrix6::identity();
        cov[(0, 5)] = 0.5;
        frame.robots.push(StageRobot {
            name: "robot_1".into(),
            tag_ids: vec![3],
            camera_from_robot: iso(0.5, 1.0),
            reprojection_rms_px: 0.2,
            covariance: cov,
            candidates: Vec::new(),
            choice: skytrack_tags::stage::Choice {
                index: 0,
                reason: skytrack_tags::stage::ChoiceReason::Unambiguous,
                margin: 0.0,
                costs: Vec::new(),
            },
        });
        let stamp = Time { sec: 5, nanosec: 7 };
        let msg = tag_observations(&frame, stamp, "camera", "optical", &field_from_camera);
        assert_eq!(msg.robots[0].camera_from_robot.covariance[5], 0.5);
        assert_eq!(msg.field_from_camera, pose_of(&field_from_camera));
        let want = skytrack_tags::ros::to_tf_message(&frame, stamp, &field_from_camera);
        let got = tf_from_observations(Some(&msg), None, stamp);
        assert_eq!(got, want);
    }

    #[test]
    fn balls_round_trip_and_give_the_composed_transforms() {
        let reports = vec![BallReport {
            number: 4,
            position_in_field: Vector3::new(1.0, -2.0, 0.07),
            covariance: Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0),
            confidence: 0.75,
            detection: Detection {
                score: 0.8,
                cx: 100.5,
                cy: 200.25,
                width: 12.0,
                height: 11.0,
            },
        }];
        let stamp = Time { sec: 1, nanosec: 2 };
        let msg = ball_observations(&reports, stamp, "camera");
        assert_eq!(msg.balls[0].covariance[1], 2.0);
        assert_eq!(ball_reports(&msg), reports);
        let tf = tf_from_observations(None, Some(&msg), stamp);
        assert_eq!(
            tf.transforms,
            skytrack_balls::to_transforms(&reports, stamp.as_nanos(), "field")
        );
        let array = ball_array(Some(&msg), stamp);
        assert_eq!(array.balls[0].confidence.confidence, 0.75);
        assert_eq!(array.header.frame_id, "field");
    }
}
