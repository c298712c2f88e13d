//! std_msgs: the header that stamps and frames every message.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::{MessageDefinition, RosMessage, definition_of};

/// std_msgs/msg/Header.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

impl RosMessage for Header {
    const TYPE_NAME: &'static str = "std_msgs/msg/Header";
    const DEFINITION: &'static str = "builtin_interfaces/Time stamp\nstring frame_id\n";
    fn dependencies() -> Vec<MessageDefinition> {
        vec![definition_of::<Time>()]
    }
}
