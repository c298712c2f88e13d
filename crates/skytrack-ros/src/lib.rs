//! skytrack on ROS 2 over DDS, through `ros2-client` (RustDDS underneath).
//!
//! - [`live::run_live`]: the node behind `skytrack run`. An ingest thread takes images and
//!   CameraInfo from DDS for every configured camera, pairs them by stamp (an image waits
//!   briefly for its calibration) and feeds the threaded [`skytrack_pipeline::Runtime`], whose
//!   entry drops the oldest waiting frame, never the newest, so a slow frame never makes the
//!   node fall behind; the runtime's sink publishes `/tf`, `/detections` and `/balls` with the
//!   image stamp, the node `/tf_static` (transient-local) once and `/diagnostics` once a second
//!   (its counters and the runtime's per-stage statistics).
//!   [`live::run_live_from`] runs the same node on a local [`skytrack_ingest::FrameSource`]
//!   (image files, a V4L2 camera, a bag) instead of DDS input; outputs still go onto DDS.
//! - [`play::play`]: the core of `skytrack play`, like `ros2 bag play`: a bag's CDR payloads
//!   go onto DDS verbatim, at recorded speed times a rate.
//! - [`env::DdsEnv`]: `ROS_DOMAIN_ID`, `ROS_LOCALHOST_ONLY` and `ROS_AUTOMATIC_DISCOVERY_RANGE`,
//!   which `ros2-client` does not read by itself. Localhost-only participants announce and
//!   join multicast on 127.0.0.1 alone.
//!
//! Hand-written on purpose: the raw-payload writer of `play` (a RustDDS `SerializerAdapter`
//! over bytes), because `ros2-client` publishers only take serde types and re-encoding every
//! message of a bag would need every message type compiled in.

#![warn(missing_docs)]

pub mod diagnostics;
pub mod env;
pub mod live;
pub mod play;
pub mod qos;

pub use env::DdsEnv;
pub use live::{LiveInput, LiveOptions, LiveSummary, run_live, run_live_from, run_live_with_sinks};
pub use play::{PlayOptions, PlaySummary, play};
pub use qos::InputQos;
/// The local frame sources `run_live_from` takes, for callers without a dependency of their own.
pub use skytrack_ingest as ingest;

/// DDS-side topic names of the outputs (the contract's, from `skytrack_msgs::frames::topics`).
pub use skytrack_msgs::frames::topics::{
    BALLS as BALLS_TOPIC, DETECTIONS as DETECTIONS_TOPIC, DIAGNOSTICS as DIAGNOSTICS_TOPIC,
    TF as TF_TOPIC, TF_STATIC as TF_STATIC_TOPIC,
};

/// Why the node or `play` could not start or had to stop.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// A ROS environment variable has a value ROS 2 would not accept (or skytrack does not
    /// support, such as `ROS_AUTOMATIC_DISCOVERY_RANGE=OFF`).
    #[error("environment variable {name}={value:?}: {reason}")]
    Env {
        /// The variable, e.g. `ROS_DOMAIN_ID`.
        name: &'static str,
        /// Its value as set.
        value: String,
        /// What it must be instead.
        reason: String,
    },
    /// RustDDS refused to create the domain participant, its `ros2-client` context or a
    /// publisher on it.
    #[error("cannot create the DDS participant on domain {domain_id}: {reason}")]
    Participant {
        /// The DDS domain (`ROS_DOMAIN_ID`).
        domain_id: u16,
        /// RustDDS's error, debug-printed.
        reason: String,
    },
    /// The node name is no valid ROS name, or `ros2-client` could not create the node.
    #[error("cannot create the ROS node {name}: {reason}")]
    Node {
        /// The node name as given (without namespace; the node lives in `/`).
        name: String,
        /// `ros2-client`'s error, debug-printed.
        reason: String,
    },
    /// A configured topic is no valid fully-qualified ROS name.
    #[error("invalid ROS topic name {topic:?}: {reason}")]
    TopicName {
        /// The topic as configured.
        topic: String,
        /// `ros2-client`'s parse error, debug-printed.
        reason: String,
    },
    /// DDS refused the topic, subscription, publisher or writer of a topic.
    #[error("cannot create {what} on topic {topic} ({type_name}): {reason}")]
    Endpoint {
        /// `"subscription"`, `"publisher"` or `"writer"` (a raw `play` writer).
        what: &'static str,
        /// The ROS topic name.
        topic: String,
        /// The message type, `package/msg/Type`.
        type_name: String,
        /// The DDS error, debug-printed.
        reason: String,
    },
    /// A message type name (from a bag or a message struct) is not `package/msg/Type`.
    #[error(
        "invalid ROS message type name {type_name:?} on topic {topic}: expected package/msg/Type"
    )]
    TypeName {
        /// The topic the type belongs to.
        topic: String,
        /// The malformed type name.
        type_name: String,
    },
    /// The pipeline runtime could not start, or stopped (a failed stage).
    #[error("pipeline: {0}")]
    Pipeline(#[from] skytrack_pipeline::PipelineError),
    /// `play` could not open the bag or read a message of it.
    #[error("bag {path}: {source}")]
    Bag {
        /// The bag as given.
        path: String,
        /// What the bag reader found.
        source: skytrack_bag::BagError,
    },
    /// `play` met a payload that is not little-endian CDR, which it cannot send verbatim.
    #[error(
        "bag {path}: message on {topic} at log time {log_time} ns is not little-endian CDR (encapsulation {header:02x?}); only CDR_LE payloads can be played"
    )]
    Encapsulation {
        /// The bag as given.
        path: String,
        /// The message's topic.
        topic: String,
        /// The message's log (recording) time, ns.
        log_time: u64,
        /// The payload's first bytes (at most 4: the encapsulation header).
        header: Vec<u8>,
    },
    /// A DDS write failed; `play` and the live node's `/tf_static` stop on it, the live node's
    /// other outputs only log it.
    #[error("cannot publish on {topic}: {reason}")]
    Publish {
        /// The ROS topic name.
        topic: String,
        /// The DDS error.
        reason: String,
    },
    /// [`PlayOptions::rate`] is not finite and above 0.
    #[error("invalid play rate {0}: must be a finite number above 0")]
    Rate(f64),
    /// The OS refused to start a thread.
    #[error("cannot start the {what} thread: {source}")]
    Thread {
        /// Which thread, e.g. `"ingest"`.
        what: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// A thread of the node panicked.
    #[error("{what} thread panicked")]
    ThreadPanicked {
        /// Which thread, e.g. `"ingest"`.
        what: &'static str,
    },
    /// The ingest thread could not create, register or wait on its mio poll of the readers.
    #[error("cannot poll the DDS readers: {0}")]
    Poll(std::io::Error),
    /// A local frame source ([`ingest::FrameSource`]) failed.
    #[error("{source_name}: {reason}")]
    Ingest {
        /// The source's own description, e.g. `V4L2 /dev/video0`.
        source_name: String,
        /// Its [`ingest::IngestError`], as text.
        reason: String,
    },
}

/// `package/msg/Type` (as in bags and `RosMessage::TYPE_NAME`) to `ros2-client`'s type name.
pub fn message_type_name(
    topic: &str,
    type_name: &str,
) -> Result<ros2_client::MessageTypeName, RosError> {
    let bad = || RosError::TypeName {
        topic: topic.to_string(),
        type_name: type_name.to_string(),
    };
    let mut parts = type_name.split('/');
    let (Some(package), Some(kind), Some(name), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(bad());
    };
    if package.is_empty() || name.is_empty() || kind != "msg" {
        return Err(bad());
    }
    Ok(ros2_client::MessageTypeName::new(package, name))
}

/// A fully-qualified ROS topic name (`/camera/image_raw`) as `ros2-client` wants it.
pub fn topic_name(topic: &str) -> Result<ros2_client::Name, RosError> {
    ros2_client::Name::parse(topic).map_err(|e| RosError::TopicName {
        topic: topic.to_string(),
        reason: format!("{e:?}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_map_to_dds_names() {
        let t = message_type_name("/camera/image_raw", "sensor_msgs/msg/Image").unwrap();
        assert_eq!(t.dds_msg_type(), "sensor_msgs::msg::dds_::Image_");
        let t = message_type_name("/tf", "tf2_msgs/msg/TFMessage").unwrap();
        assert_eq!(t.dds_msg_type(), "tf2_msgs::msg::dds_::TFMessage_");
    }

    #[test]
    fn malformed_type_names_are_refused_with_the_topic() {
        for bad in [
            "sensor_msgs/Image",
            "",
            "a/srv/B",
            "/msg/X",
            "a/msg/",
            "a/msg/B/c",
        ] {
            let e = message_type_name("/x", bad).unwrap_err().to_string();
            assert!(e.contains("/x") && e.contains(bad), "{e}");
        }
    }

    #[test]
    fn topic_names_become_rt_dds_names() {
        let n = topic_name("/camera/image_raw").unwrap();
        let node = ros2_client::NodeName::new("/", "skytrack").unwrap();
        assert_eq!(n.to_dds_name("rt", &node, ""), "rt/camera/image_raw");
        assert!(topic_name("//bad").is_err());
    }
}
