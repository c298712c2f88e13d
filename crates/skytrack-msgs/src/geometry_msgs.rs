//! The geometry_msgs types skytrack publishes (transforms) and its observation messages use.

use serde::{Deserialize, Serialize};
use serde_big_array::BigArray;

use crate::std_msgs::Header;
use crate::{MessageDefinition, RosMessage, dedup, definition_of, with_dependencies};

/// geometry_msgs/msg/Vector3.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/msg/Point.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/msg/Quaternion (x, y, z, w; identity by default as in the .msg).
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// geometry_msgs/msg/Pose.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// geometry_msgs/msg/Transform.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// geometry_msgs/msg/TransformStamped: `header.frame_id` is the parent, `child_frame_id` the child.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// geometry_msgs/msg/PoseWithCovariance: row-major 6x6 covariance over (x, y, z, rot x, rot y, rot z).
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    #[serde(with = "BigArray")]
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}

/// geometry_msgs/msg/PoseWithCovarianceStamped.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    pub header: Header,
    pub pose: PoseWithCovariance,
}

impl RosMessage for Vector3 {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Vector3";
    const DEFINITION: &'static str = "float64 x\nfloat64 y\nfloat64 z\n";
    fn dependencies() -> Vec<MessageDefinition> {
        Vec::new()
    }
}

impl RosMessage for Point {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Point";
    const DEFINITION: &'static str = "float64 x\nfloat64 y\nfloat64 z\n";
    fn dependencies() -> Vec<MessageDefinition> {
        Vec::new()
    }
}

impl RosMessage for Quaternion {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Quaternion";
    const DEFINITION: &'static str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
    fn dependencies() -> Vec<MessageDefinition> {
        Vec::new()
    }
}

impl RosMessage for Pose {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Pose";
    const DEFINITION: &'static str = "Point position\nQuaternion orientation\n";
    fn dependencies() -> Vec<MessageDefinition> {
        vec![definition_of::<Point>(), definition_of::<Quaternion>()]
    }
}

impl RosMessage for Transform {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Transform";
    const DEFINITION: &'static str = "Vector3 translation\nQuaternion rotation\n";
    fn dependencies() -> Vec<MessageDefinition> {
        vec![definition_of::<Vector3>(), definition_of::<Quaternion>()]
    }
}

impl RosMessage for TransformStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/TransformStamped";
    const DEFINITION: &'static str =
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n";
    fn dependencies() -> Vec<MessageDefinition> {
        let mut d = with_dependencies::<Header>();
        d.extend(with_dependencies::<Transform>());
        dedup(d)
    }
}

impl RosMessage for PoseWithCovariance {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseWithCovariance";
    const DEFINITION: &'static str = "Pose pose\nfloat64[36] covariance\n";
    fn dependencies() -> Vec<MessageDefinition> {
        with_dependencies::<Pose>()
    }
}

impl RosMessage for PoseWithCovarianceStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseWithCovarianceStamped";
    const DEFINITION: &'static str = "std_msgs/Header header\nPoseWithCovariance pose\n";
    fn dependencies() -> Vec<MessageDefinition> {
        let mut d = with_dependencies::<Header>();
        d.extend(with_dependencies::<PoseWithCovariance>());
        dedup(d)
    }
}
