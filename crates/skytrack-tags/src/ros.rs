//! Conversion of a [`TagFrame`] to the contract's ROS outputs: `/tf` transforms relative to
//! `field` and an `apriltag_msgs/AprilTagDetectionArray` for `/detections`.

use nalgebra::Isometry3;
use skytrack_msgs::apriltag_msgs::{AprilTagDetection, AprilTagDetectionArray, Point};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::frames::{FIELD_FRAME, tag_frame_id};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf::transform_stamped;
use skytrack_msgs::tf2_msgs::TFMessage;

use crate::TagFrame;

/// `/tf` for one frame: each robot under its name, each non-robot tag as `tag<digits>:<id>`,
/// all relative to `field`, stamped with the image's stamp.
pub fn to_tf_message(
    frame: &TagFrame,
    stamp: Time,
    field_from_camera: &Isometry3<f64>,
) -> TFMessage {
    let mut transforms = Vec::new();
    for r in &frame.robots {
        transforms.push(transform_stamped(
            stamp,
            FIELD_FRAME,
            &r.name,
            &(field_from_camera * r.camera_from_robot),
        ));
    }
    for o in frame.observations.iter().filter(|o| o.robot.is_none()) {
        transforms.push(transform_stamped(
            stamp,
            FIELD_FRAME,
            &tag_frame_id(o.family.digits(), o.id),
            &(field_from_camera * o.camera_from_tag),
        ));
    }
    TFMessage { transforms }
}

/// `/detections`: pixel corners in the OpenCV convention of the image the tags were found in;
/// `camera_frame` is that image's optical frame.
pub fn to_detection_array(
    frame: &TagFrame,
    stamp: Time,
    camera_frame: &str,
) -> AprilTagDetectionArray {
    let pt = |p: &nalgebra::Point2<f64>| Point { x: p.x, y: p.y };
    AprilTagDetectionArray {
        header: Header {
            stamp,
            frame_id: camera_frame.to_owned(),
        },
        detections: frame
            .observations
            .iter()
            .map(|o| {
                let mut homography = [0.0; 9];
                for r in 0..3 {
                    for c in 0..3 {
                        homography[r * 3 + c] = o.homography[(r, c)];
                    }
                }
                AprilTagDetection {
                    family: o.family.name().to_owned(),
                    id: o.id as i32,
                    hamming: o.hamming as i32,
                    goodness: 0.0,
                    decision_margin: o.decision_margin,
                    centre: pt(&o.centre),
                    corners: o.corners.each_ref().map(pt),
                    homography,
                }
            })
            .collect(),
    }
}
