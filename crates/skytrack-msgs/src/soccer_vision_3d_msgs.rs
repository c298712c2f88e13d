//! ros-sports `soccer_vision_3d_msgs` (with `soccer_vision_attribute_msgs/Confidence`), so soccer
//! stacks can consume skytrack's balls directly.
use serde::{Deserialize, Serialize};

use crate::geometry_msgs::Point;
use crate::std_msgs::Header;
use crate::{MessageDefinition, RosMessage, dedup, definition_of, with_dependencies};

/// soccer_vision_attribute_msgs/msg/Confidence: 0..1, or `CONFIDENCE_UNKNOWN`.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Confidence {
    pub confidence: f32,
}

impl Confidence {
    /// The .msg's marker for a detector that gives no confidence.
    pub const CONFIDENCE_UNKNOWN: f32 = -1.0;
}

/// soccer_vision_3d_msgs/msg/Ball: the ball's centre in the header's frame.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Ball {
    pub center: Point,
    pub confidence: Confidence,
}

impl Ball {
    /// A ball centred at `[x, y, z]` (metres, in the array's frame).
    pub fn at(center: [f64; 3], confidence: f32) -> Self {
        let [x, y, z] = center;
        Self {
            center: Point { x, y, z },
            confidence: Confidence { confidence },
        }
    }
}

/// soccer_vision_3d_msgs/msg/BallArray.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BallArray {
    pub header: Header,
    pub balls: Vec<Ball>,
}

impl RosMessage for Confidence {
    const TYPE_NAME: &'static str = "soccer_vision_attribute_msgs/msg/Confidence";
    const DEFINITION: &'static str = "float32 CONFIDENCE_UNKNOWN=-1.0\n\nfloat32 confidence\n";
    fn dependencies() -> Vec<MessageDefinition> {
        Vec::new()
    }
}

impl RosMessage for Ball {
    const TYPE_NAME: &'static str = "soccer_vision_3d_msgs/msg/Ball";
    const DEFINITION: &'static str =
        "geometry_msgs/Point center\nsoccer_vision_attribute_msgs/Confidence confidence\n";
    fn dependencies() -> Vec<MessageDefinition> {
        vec![definition_of::<Point>(), definition_of::<Confidence>()]
    }
}

impl RosMessage for BallArray {
    const TYPE_NAME: &'static str = "soccer_vision_3d_msgs/msg/BallArray";
    const DEFINITION: &'static str = "std_msgs/Header header\nsoccer_vision_3d_msgs/Ball[] balls\n";
    fn dependencies() -> Vec<MessageDefinition> {
        let mut d = with_dependencies::<Header>();
        d.extend(with_dependencies::<Ball>());
        dedup(d)
    }
}
