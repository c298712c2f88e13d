//! The geometry_msgs types that trajectory tools read from robots' bags (poses and points with a
//! header, and the twist Odometry carries), kept apart from `geometry_msgs` so the types skytrack
//! itself publishes stay in one short file.

use serde::{Deserialize, Serialize};
use serde_big_array::BigArray;

use crate::geometry_msgs::{Point, Pose, Vector3};
use crate::std_msgs::Header;
use crate::{MessageDefinition, RosMessage, dedup, definition_of, with_dependencies};

/// geometry_msgs/msg/PoseStamped: `pose` expressed in `header.frame_id`.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// geometry_msgs/msg/PointStamped: a position only (e.g. a ball), in `header.frame_id`.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PointStamped {
    pub header: Header,
    pub point: Point,
}

/// geometry_msgs/msg/Twist: linear and angular velocity.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// geometry_msgs/msg/TwistWithCovariance: row-major 6x6 covariance over (vx, vy, vz, wx, wy, wz).
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    #[serde(with = "BigArray")]
    pub covariance: [f64; 36],
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self {
            twist: Twist::default(),
            covariance: [0.0; 36],
        }
    }
}

impl RosMessage for PoseStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseStamped";
    const DEFINITION: &'static str = "std_msgs/Header header\nPose pose\n";
    fn dependencies() -> Vec<MessageDefinition> {
        let mut d = with_dependencies::<Header>();
        d.extend(with_dependencies::<Pose>());
        dedup(d)
    }
}

impl RosMessage for PointStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PointStamped";
    const DEFINITION: &'static str = "std_msgs/Header header\nPoint point\n";
    fn dependencies() -> Vec<MessageDefinition> {
        let mut d = with_dependencies::<Header>();
        d.push(definition_of::<Point>());
        dedup(d)
    }
}

impl RosMessage for Twist {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Twist";
    const DEFINITION: &'static str = "Vector3  linear\nVector3  angular\n";
    fn dependencies() -> Vec<MessageDefinition> {
        vec![definition_of::<Vector3>()]
    }
}

impl RosMessage for TwistWithCovariance {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/TwistWithCovariance";
    const DEFINITION: &'static str = "Twist twist\nfloat64[36] covariance\n";
    fn dependencies() -> Vec<MessageDefinition> {
        with_dependencies::<Twist>()
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::builtin_interfaces::Time;
    use crate::geometry_msgs::Quaternion;
    use crate::{decode, encode};

    fn header() -> impl Strategy<Value = Header> {
        (any::<i32>(), any::<u32>(), ".{0,12}").prop_map(|(sec, nanosec, frame_id)| Header {
            stamp: Time { sec, nanosec },
            frame_id,
        })
    }

    fn round_trip<T: RosMessage + PartialEq + std::fmt::Debug>(value: &T) {
        let bytes = encode(value).expect("encode");
        let back: T = decode(&bytes).expect("decode");
        assert_eq!(&back, value);
    }

    proptest! {
        #[test]
        fn pose_stamped_round_trips(h in header(), p in proptest::array::uniform7(-1e6f64..1e6)) {
            round_trip(&PoseStamped {
                header: h,
                pose: Pose {
                    position: Point { x: p[0], y: p[1], z: p[2] },
                    orientation: Quaternion { x: p[3], y: p[4], z: p[5], w: p[6] },
                },
            })
        }

        #[test]
        fn point_stamped_round_trips(h in header(), p in proptest::array::uniform3(-1e6f64..1e6)) {
            round_trip(&PointStamped { header: h, point: Point { x: p[0], y: p[1], z: p[2] } })
        }

        #[test]
        fn twist_with_covariance_round_trips(v in proptest::array::uniform6(-1e6f64..1e6), c in proptest::collection::vec(-1e6f64..1e6, 36)) {
            let mut covariance = [0.0; 36];
            covariance.copy_from_slice(&c);
            round_trip(&TwistWithCovariance {
                twist: Twist {
                    linear: Vector3 { x: v[0], y: v[1], z: v[2] },
                    angular: Vector3 { x: v[3], y: v[4], z: v[5] },
                },
                covariance,
            })
        }
    }

    /// The schema text rosbag2 stores: the type's own lines, then each dependency once.
    #[test]
    fn pose_stamped_schema_lists_each_dependency_once() {
        let text = PoseStamped::schema_text();
        assert!(text.starts_with("std_msgs/Header header\nPose pose\n"));
        for dep in [
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
            "MSG: geometry_msgs/Pose",
            "MSG: geometry_msgs/Point",
            "MSG: geometry_msgs/Quaternion",
        ] {
            assert_eq!(text.matches(dep).count(), 1, "{dep} in\n{text}");
        }
    }
}
