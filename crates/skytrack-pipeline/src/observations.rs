//! The one place that turns the stages' outputs into fusion's inputs: fusion knows no stage, the
//! stages know no fusion, and the pipeline (which owns both ends) converts.

use nalgebra::Isometry3;
use skytrack_balls::BallReport;
use skytrack_fusion::{BallInput, CameraObservations, PoseInput, field_covariance_from_camera};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::frames::tag_frame_id;
use skytrack_tags::TagFrame;

/// What camera `camera` measured in the image stamped `stamp`, from the tag stage's and the ball
/// stage's output for it; poses and covariances are taken into `field` with `field_from_camera`.
pub fn camera_observations(
    camera: usize,
    stamp: Time,
    tags: &TagFrame,
    balls: &[BallReport],
    field_from_camera: &Isometry3<f64>,
) -> CameraObservations {
    let robots = tags
        .robots
        .iter()
        .map(|r| PoseInput {
            child: r.name.clone(),
            field_from_child: field_from_camera * r.camera_from_robot,
            covariance: field_covariance_from_camera(field_from_camera, &r.covariance),
        })
        .collect();
    let free = tags
        .observations
        .iter()
        .filter(|o| o.robot.is_none())
        .map(|o| PoseInput {
            child: tag_frame_id(o.family.digits(), o.id),
            field_from_child: field_from_camera * o.camera_from_tag,
            covariance: field_covariance_from_camera(field_from_camera, &o.covariance),
        })
        .collect();
    let balls = balls
        .iter()
        .map(|b| BallInput {
            track: b.number,
            position_in_field: b.position_in_field,
            covariance: b.covariance,
            confidence: b.confidence,
        })
        .collect();
    CameraObservations {
        camera,
        stamp,
        robots,
        tags: free,
        balls,
    }
}
