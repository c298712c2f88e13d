//! ROS 2 message types as plain Rust structs, serialized as ROS 2 CDR.
//!
//! The structs mirror the `.msg` files field for field, so the byte layout produced by
//! [`cdr-encoding`](https://crates.io/crates/cdr-encoding) (the serializer `ros2-client` uses) is
//! the one every ROS 2 middleware produces. Each type also carries its full `.msg` definition, with
//! its dependencies concatenated the way rosbag2 writes MCAP `ros2msg` schemas, so bags we write are
//! self-describing for `ros2 bag`, Python `rosbags` and Foxglove.

#![warn(missing_docs)]

pub mod apriltag_msgs;
pub mod builtin_interfaces;
mod cdr;
mod definition;
pub mod diagnostic_msgs;
pub mod frames;
pub mod geometry_msgs;
pub mod geometry_stamped;
pub mod nav_msgs;
pub mod sensor_msgs;
pub mod skytrack_msgs;
pub mod soccer_vision_3d_msgs;
pub mod std_msgs;
pub mod tf;
pub mod tf2_msgs;

pub use cdr::{
    CdrError, ENCAPSULATION_CDR_BE, ENCAPSULATION_CDR_LE, decode, decode_payload, encode,
    encode_into,
};
pub use definition::{MessageDefinition, full_definition};

/// A ROS 2 message type: its name, its `.msg` text and the message types it depends on.
pub trait RosMessage: serde::Serialize + serde::de::DeserializeOwned {
    /// The ROS 2 type name as rosbag2 records it, e.g. `sensor_msgs/msg/Image`.
    const TYPE_NAME: &'static str;
    /// The `.msg` text of this type alone.
    const DEFINITION: &'static str;
    /// The definitions of the types this one uses, directly or not.
    fn dependencies() -> Vec<MessageDefinition>;

    /// The full `ros2msg` schema text: this definition followed by every dependency.
    fn schema_text() -> String {
        full_definition(Self::DEFINITION, &Self::dependencies())
    }
}

/// The definition of `T` as a dependency entry of another type.
pub fn definition_of<T: RosMessage>() -> MessageDefinition {
    MessageDefinition {
        type_name: T::TYPE_NAME,
        text: T::DEFINITION,
    }
}

/// Collects `T` and everything it depends on, without duplicates, in first-use order.
pub fn with_dependencies<T: RosMessage>() -> Vec<MessageDefinition> {
    let mut all = vec![definition_of::<T>()];
    all.extend(T::dependencies());
    all
}

pub(crate) fn dedup(defs: Vec<MessageDefinition>) -> Vec<MessageDefinition> {
    let mut out: Vec<MessageDefinition> = Vec::with_capacity(defs.len());
    for d in defs {
        if !out.iter().any(|o| o.type_name == d.type_name) {
            out.push(d);
        }
    }
    out
}

#[cfg(test)]
mod tests;

/// The rosbag2 schema text of every message type this crate defines, by ROS 2 type name.
pub fn known_schema(type_name: &str) -> Option<String> {
    macro_rules! table {
        ($($t:ty),* $(,)?) => {
            $(if type_name == <$t as RosMessage>::TYPE_NAME { return Some(<$t>::schema_text()); })*
        };
    }
    table!(
        builtin_interfaces::Time,
        std_msgs::Header,
        geometry_msgs::Vector3,
        geometry_msgs::Point,
        geometry_msgs::Quaternion,
        geometry_msgs::Pose,
        geometry_msgs::Transform,
        geometry_msgs::TransformStamped,
        geometry_msgs::PoseWithCovariance,
        geometry_msgs::PoseWithCovarianceStamped,
        sensor_msgs::Image,
        sensor_msgs::CompressedImage,
        sensor_msgs::CameraInfo,
        sensor_msgs::RegionOfInterest,
        tf2_msgs::TFMessage,
        apriltag_msgs::AprilTagDetection,
        apriltag_msgs::AprilTagDetectionArray,
        diagnostic_msgs::KeyValue,
        diagnostic_msgs::DiagnosticStatus,
        diagnostic_msgs::DiagnosticArray,
        soccer_vision_3d_msgs::Confidence,
        soccer_vision_3d_msgs::Ball,
        soccer_vision_3d_msgs::BallArray,
        skytrack_msgs::TagObservation,
        skytrack_msgs::RobotObservation,
        skytrack_msgs::TagObservations,
        skytrack_msgs::BallObservation,
        skytrack_msgs::BallObservations,
    );
    None
}
