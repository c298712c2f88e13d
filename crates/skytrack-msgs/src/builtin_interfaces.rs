//! builtin_interfaces: the stamp type every header carries.

use serde::{Deserialize, Serialize};

use crate::{MessageDefinition, RosMessage};

/// builtin_interfaces/msg/Time: seconds and nanoseconds since the epoch (or sim time).
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// The stamp `nanos` ns after the epoch; `sec` wraps past 2038 (i32 seconds).
    pub fn from_nanos(nanos: u64) -> Self {
        Self {
            sec: (nanos / 1_000_000_000) as i32,
            nanosec: (nanos % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the epoch; negative times (before 1970) clamp to zero.
    pub fn as_nanos(&self) -> u64 {
        if self.sec < 0 {
            0
        } else {
            self.sec as u64 * 1_000_000_000 + self.nanosec as u64
        }
    }

    /// Seconds since the epoch; loses sub-microsecond precision for present-day stamps.
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }

    /// The wall clock as a stamp (live sources stamp frames when they arrive).
    pub fn now() -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        Self::from_nanos(u64::try_from(nanos).unwrap_or(u64::MAX))
    }
}

/// `sec.nanosec`, exactly: an f64 of seconds since 1970 cannot hold nanoseconds, and stamps that
/// differ by less than a microsecond must still read differently in a message.
impl std::fmt::Display for Time {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{:09}", self.sec, self.nanosec)
    }
}

impl RosMessage for Time {
    const TYPE_NAME: &'static str = "builtin_interfaces/msg/Time";
    const DEFINITION: &'static str = "int32 sec\nuint32 nanosec\n";
    fn dependencies() -> Vec<MessageDefinition> {
        Vec::new()
    }
}
