use serde::{Deserialize, Serialize};

use crate::geometry_msgs::TransformStamped;
use crate::{MessageDefinition, RosMessage, with_dependencies};

/// tf2_msgs/msg/TFMessage: what `/tf` and `/tf_static` carry.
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
