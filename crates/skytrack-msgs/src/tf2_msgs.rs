//! tf2_msgs: the message of `/tf` and `/tf_static`.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::TransformStamped;
use crate::{MessageDefinition, RosMessage, with_dependencies};

/// tf2_msgs/msg/TFMessage: what `/tf` and `/tf_static` carry.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    pub transforms: Vec<TransformStamped>,
}

impl RosMessage for TFMessage {
    const TYPE_NAME: &'static str = "tf2_msgs/msg/TFMessage";
    const DEFINITION: &'static str = "geometry_msgs/TransformStamped[] transforms\n";
    fn dependencies() -> Vec<MessageDefinition> {
        with_dependencies::<TransformStamped>()
    }
}
