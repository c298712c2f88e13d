//! Transforms between nalgebra and `geometry_msgs`, named by their frames.

use nalgebra::{Isometry3, Quaternion as NaQuaternion, Translation3, UnitQuaternion};

use crate::builtin_interfaces::Time;
use crate::geometry_msgs::{Point, Pose, Quaternion, Transform, TransformStamped, Vector3};
use crate::std_msgs::Header;

/// The message for `parent_from_child` (a point in `child` mapped into `parent`), stamped.
pub fn transform_stamped(
    stamp: Time,
    parent: &str,
    child: &str,
    parent_from_child: &Isometry3<f64>,
) -> TransformStamped {
    TransformStamped {
        header: Header {
            stamp,
            frame_id: parent.to_owned(),
        },
        child_frame_id: child.to_owned(),
        transform: transform(parent_from_child),
    }
}

/// The message form of an isometry.
pub fn transform(parent_from_child: &Isometry3<f64>) -> Transform {
    let t = parent_from_child.translation.vector;
    let q = parent_from_child.rotation.into_inner();
    Transform {
        translation: Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        rotation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// The isometry of a transform message; the quaternion is normalized (messages carry rounding).
pub fn isometry(transform: &Transform) -> Isometry3<f64> {
    let (t, q) = (&transform.translation, &transform.rotation);
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(NaQuaternion::new(q.w, q.x, q.y, q.z)),
    )
}

/// The pose message of `parent_from_child`: the same numbers as [`transform`], bit for bit.
pub fn pose(parent_from_child: &Isometry3<f64>) -> Pose {
    let Transform {
        translation: t,
        rotation,
    } = transform(parent_from_child);
    Pose {
        position: Point {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: rotation,
    }
}

/// The isometry of a pose, bit for bit: the quaternion is taken as sent (the sender's was unit),
/// so a split pipeline composes exactly what the in-process one does.
pub fn isometry_of_pose(pose: &Pose) -> Isometry3<f64> {
    let q = &pose.orientation;
    Isometry3::from_parts(
        Translation3::new(pose.position.x, pose.position.y, pose.position.z),
        UnitQuaternion::new_unchecked(NaQuaternion::new(q.w, q.x, q.y, q.z)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3 as NaVector3;

    #[test]
    fn isometry_round_trips_through_the_message() {
        let field_from_robot = Isometry3::new(NaVector3::new(1.0, -2.0, 0.5), NaVector3::z() * 0.7);
        let msg = transform_stamped(
            Time { sec: 3, nanosec: 4 },
            "field",
            "robot_1",
            &field_from_robot,
        );
        assert_eq!(msg.header.frame_id, "field");
        assert_eq!(msg.child_frame_id, "robot_1");
        let back = isometry(&msg.transform);
        assert!((back.translation.vector - field_from_robot.translation.vector).norm() < 1e-15);
        assert!(back.rotation.angle_to(&field_from_robot.rotation) < 1e-12);
    }
}
