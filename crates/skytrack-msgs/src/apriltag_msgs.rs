//! The christianrauch/apriltag_msgs layout, as published by apriltag_ros on ROS 2.
use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;
use crate::{MessageDefinition, RosMessage, dedup, definition_of, with_dependencies};

/// apriltag_msgs/msg/Point: an image point in pixels.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

/// apriltag_msgs/msg/AprilTagDetection; skytrack leaves `goodness` 0.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AprilTagDetection {
    pub family: String,
    pub id: i32,
    pub hamming: i32,
    pub goodness: f32,
    pub decision_margin: f32,
    pub centre: Point,
    pub corners: [Point; 4],
    pub homography: [f64; 9],
}

/// apriltag_msgs/msg/AprilTagDetectionArray.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AprilTagDetectionArray {
    pub header: Header,
    pub detections: Vec<AprilTagDetection>,
}

impl RosMessage for Point {
    const TYPE_NAME: &'static str = "apriltag_msgs/msg/Point";
    const DEFINITION: &'static str = "float64 x\nfloat64 y\n";
    fn dependencies() -> Vec<MessageDefinition> {
        Vec::new()
    }
}

impl RosMessage for AprilTagDetection {
    const TYPE_NAME: &'static str = "apriltag_msgs/msg/AprilTagDetection";
    const DEFINITION: &'static str = "string family\n\
int32 id\n\
int32 hamming\n\
float32 goodness\n\
float32 decision_margin\n\
Point centre                 # centre in (x,y) pixel coordinates\n\
Point[4] corners             # corners of tag ((x1,y1),(x2,y2),...)\n\
float64[9] homography        # 3x3 row-major homography matrix\n";
    fn dependencies() -> Vec<MessageDefinition> {
        vec![definition_of::<Point>()]
    }
}

impl RosMessage for AprilTagDetectionArray {
    const TYPE_NAME: &'static str = "apriltag_msgs/msg/AprilTagDetectionArray";
    const DEFINITION: &'static str = "std_msgs/Header header\nAprilTagDetection[] detections\n";
    fn dependencies() -> Vec<MessageDefinition> {
        let mut d = with_dependencies::<Header>();
        d.extend(with_dependencies::<AprilTagDetection>());
        dedup(d)
    }
}
