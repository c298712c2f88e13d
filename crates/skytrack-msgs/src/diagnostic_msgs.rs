//! diagnostic_msgs: the per-stage health reports on `/diagnostics`.

use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;
use crate::{MessageDefinition, RosMessage, dedup, definition_of, with_dependencies};

/// diagnostic_msgs/msg/KeyValue.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// diagnostic_msgs/msg/DiagnosticStatus; `level` is one of the `LEVEL_*` constants.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// The stage runs normally.
    pub const LEVEL_OK: u8 = 0;
    /// Degraded, e.g. a stage dropped frames or its images stopped arriving.
    pub const LEVEL_WARN: u8 = 1;
    /// Not working, e.g. images arrive but no CameraInfo.
    pub const LEVEL_ERROR: u8 = 2;
    /// The information is out of date; skytrack never sends it.
    pub const LEVEL_STALE: u8 = 3;
}

/// diagnostic_msgs/msg/DiagnosticArray: what `/diagnostics` carries.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}

impl RosMessage for KeyValue {
    const TYPE_NAME: &'static str = "diagnostic_msgs/msg/KeyValue";
    const DEFINITION: &'static str = "string key\nstring value\n";
    fn dependencies() -> Vec<MessageDefinition> {
        Vec::new()
    }
}

impl RosMessage for DiagnosticStatus {
    const TYPE_NAME: &'static str = "diagnostic_msgs/msg/DiagnosticStatus";
    const DEFINITION: &'static str = "byte OK=0\n\
byte WARN=1\n\
byte ERROR=2\n\
byte STALE=3\n\
byte level\n\
string name\n\
string message\n\
string hardware_id\n\
KeyValue[] values\n";
    fn dependencies() -> Vec<MessageDefinition> {
        vec![definition_of::<KeyValue>()]
    }
}

impl RosMessage for DiagnosticArray {
    const TYPE_NAME: &'static str = "diagnostic_msgs/msg/DiagnosticArray";
    const DEFINITION: &'static str = "std_msgs/Header header\nDiagnosticStatus[] status\n";
    fn dependencies() -> Vec<MessageDefinition> {
        let mut d = with_dependencies::<Header>();
        d.extend(with_dependencies::<DiagnosticStatus>());
        dedup(d)
    }
}
