//! Stage outputs to the observation messages, and the messages to fusion's input. Poses travel
//! as f64 exactly and are composed with `field_from_camera` by the same operations as
//! [`skytrack_pipeline::camera_observations`] in the composed run, so a split run's `/tf` equals the
//! composed one's.

use nalgebra::{Isometry3, Matrix3, Matrix6, Vector3};
use skytrack_balls::{BallReport, Detection};
use skytrack_fusion::{BallInput, CameraObservations, PoseInput, field_covariance_from_camera};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::frames::tag_frame_id;
use skytrack_msgs::geometry_msgs::{Point, PoseWithCovariance};
use skytrack_msgs::skytrack_msgs::{
    BallObservation, BallObservations, RobotObservation, TagObservation, TagObservations,
};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf;
use skytrack_tags::TagFrame;
use tracing::warn;

fn with_covariance(iso: &Isometry3<f64>, cov: &Matrix6<f64>) -> PoseWithCovariance {
    let mut covariance = [0.0; 36];
    for r in 0..6 {
        for c in 0..6 {
            covariance[r * 6 + c] = cov[(r, c)];
        }
    }
    PoseWithCovariance {
        pose: tf::pose(iso),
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
        field_from_camera: tf::pose(field_from_camera),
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
            frame_id: skytrack_msgs::frames::FIELD_FRAME.into(),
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

fn matrix6(c: &[f64; 36]) -> Matrix6<f64> {
    Matrix6::from_row_slice(c)
}

/// Fusion's input for one image of camera `camera` (its index in the fusion's camera list) from
/// the observation messages of that stamp; equal to [`skytrack_pipeline::camera_observations`] on the
/// stage outputs the messages were made from.
pub fn camera_observations(
    camera: usize,
    stamp: Time,
    tags: Option<&TagObservations>,
    balls: Option<&BallObservations>,
) -> CameraObservations {
    let mut out = CameraObservations::empty(camera, stamp);
    if let Some(t) = tags {
        let field_from_camera = tf::isometry_of_pose(&t.field_from_camera);
        let pose = |child: String, p: &PoseWithCovariance| PoseInput {
            child,
            field_from_child: field_from_camera * tf::isometry_of_pose(&p.pose),
            covariance: field_covariance_from_camera(&field_from_camera, &matrix6(&p.covariance)),
        };
        out.robots = t
            .robots
            .iter()
            .map(|r| pose(r.name.clone(), &r.camera_from_robot))
            .collect();
        for o in t.tags.iter().filter(|o| o.robot.is_empty()) {
            match skytrack_tags::TagFamily::from_name(&o.family) {
                Ok(family) => out.tags.push(pose(
                    tag_frame_id(family.digits(), o.id),
                    &o.camera_from_tag,
                )),
                Err(e) => warn!(
                    "tag observation of camera {} at {}.{:09}: {e}; tag {} left out",
                    t.camera, stamp.sec, stamp.nanosec, o.id
                ),
            }
        }
    }
    if let Some(b) = balls {
        out.balls = b
            .balls
            .iter()
            .map(|o| BallInput {
                track: o.number,
                position_in_field: Vector3::new(o.position.x, o.position.y, o.position.z),
                covariance: Matrix3::from_row_slice(&o.covariance),
                confidence: o.confidence,
            })
            .collect();
    }
    out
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
            let back = tf::isometry_of_pose(&tf::pose(&a));
            assert_eq!(back, a);
        }
    }

    fn robot(name: &str, camera_from_robot: Isometry3<f64>) -> StageRobot {
        let mut covariance = Matrix6::identity();
        covariance[(0, 5)] = 0.5;
        covariance[(5, 0)] = 0.5;
        StageRobot {
            name: name.into(),
            tag_ids: vec![3],
            camera_from_robot,
            reprojection_rms_px: 0.2,
            covariance,
            candidates: Vec::new(),
            choice: skytrack_tags::stage::Choice {
                index: 0,
                reason: skytrack_tags::stage::ChoiceReason::Unambiguous,
                margin: 0.0,
                costs: Vec::new(),
            },
        }
    }

    fn balls() -> Vec<BallReport> {
        vec![BallReport {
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
        }]
    }

    #[test]
    fn messages_give_fusion_what_the_composed_run_gives_it() {
        let field_from_camera = Isometry3::new(
            Vector3::new(0.1, -0.2, 3.0),
            Vector3::new(std::f64::consts::PI, 0.0, 0.01),
        );
        let mut frame = TagFrame::default();
        frame.robots.push(robot("robot_1", iso(0.5, 1.0)));
        frame.robots.push(robot("robot_2", iso(-0.5, -2.0)));
        let stamp = Time { sec: 5, nanosec: 7 };
        let reports = balls();
        let tags = tag_observations(&frame, stamp, "camera", "optical", &field_from_camera);
        assert_eq!(tags.robots[0].camera_from_robot.covariance[5], 0.5);
        let balls = ball_observations(&reports, stamp, "camera");
        let got = camera_observations(2, stamp, Some(&tags), Some(&balls));
        let want =
            skytrack_pipeline::camera_observations(2, stamp, &frame, &reports, &field_from_camera);
        assert_eq!(got, want);
        let tags_only = camera_observations(0, stamp, Some(&tags), None);
        assert!(tags_only.balls.is_empty());
        assert_eq!(tags_only.robots, want.robots);
    }

    #[test]
    fn balls_round_trip() {
        let reports = balls();
        let msg = ball_observations(&reports, Time::default(), "camera");
        assert_eq!(msg.balls[0].covariance[1], 2.0);
        assert_eq!(msg.header.frame_id, "field");
        assert_eq!(ball_reports(&msg), reports);
    }
}
