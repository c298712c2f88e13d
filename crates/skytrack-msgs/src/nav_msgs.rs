//! nav_msgs: Odometry, the message most robots publish their own localization as.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::PoseWithCovariance;
use crate::geometry_stamped::TwistWithCovariance;
use crate::std_msgs::Header;
use crate::{MessageDefinition, RosMessage, dedup, with_dependencies};

/// nav_msgs/msg/Odometry: `pose` in `header.frame_id`, `twist` in `child_frame_id`.
// reason: mirrors a ROS .msg field for field; fields mean what its `DEFINITION` (below) says.
#[allow(missing_docs)]
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

impl RosMessage for Odometry {
    const TYPE_NAME: &'static str = "nav_msgs/msg/Odometry";
    const DEFINITION: &'static str = "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n";
    fn dependencies() -> Vec<MessageDefinition> {
        let mut d = with_dependencies::<Header>();
        d.extend(with_dependencies::<PoseWithCovariance>());
        d.extend(with_dependencies::<TwistWithCovariance>());
        dedup(d)
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::builtin_interfaces::Time;
    use crate::geometry_msgs::{Point, Pose, Quaternion, Vector3};
    use crate::geometry_stamped::Twist;
    use crate::{decode, encode};

    proptest! {
        #[test]
        fn odometry_round_trips(
            sec in any::<i32>(), nanosec in any::<u32>(), frame in ".{0,10}", child in ".{0,10}",
            p in proptest::array::uniform7(-1e6f64..1e6),
            v in proptest::array::uniform6(-1e6f64..1e6),
            c in proptest::collection::vec(-1e6f64..1e6, 72),
        ) {
            let mut pose_cov = [0.0; 36];
            pose_cov.copy_from_slice(&c[..36]);
            let mut twist_cov = [0.0; 36];
            twist_cov.copy_from_slice(&c[36..]);
            let odom = Odometry {
                header: Header { stamp: Time { sec, nanosec }, frame_id: frame },
                child_frame_id: child,
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Point { x: p[0], y: p[1], z: p[2] },
                        orientation: Quaternion { x: p[3], y: p[4], z: p[5], w: p[6] },
                    },
                    covariance: pose_cov,
                },
                twist: TwistWithCovariance {
                    twist: Twist {
                        linear: Vector3 { x: v[0], y: v[1], z: v[2] },
                        angular: Vector3 { x: v[3], y: v[4], z: v[5] },
                    },
                    covariance: twist_cov,
                },
            };
            let bytes = encode(&odom).expect("encode");
            let back: Odometry = decode(&bytes).expect("decode");
            prop_assert_eq!(back, odom);
        }
    }
}
