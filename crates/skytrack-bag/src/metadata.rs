//! rosbag2 `metadata.yaml` (format version 9, as ROS 2 Jazzy and Python `rosbags` write it).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::BagError;

/// The format version we write. Readers back to Humble (version 5+) only need the fields below.
pub const METADATA_VERSION: u32 = 9;

#[derive(Debug, Clone, Serialize, Deserialize)]
struct MetadataFile {
    rosbag2_bagfile_information: BagMetadata,
}

/// `rosbag2_bagfile_information`: the fields `rosbags` and `ros2 bag` require.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagMetadata {
    /// Format version; 9 when we write, newer ones are read with a warning.
    pub version: u32,
    /// Storage plugin; only `mcap` is read.
    pub storage_identifier: String,
    /// The bag's `.mcap` files in play order; only each entry's file name counts.
    pub relative_file_paths: Vec<String>,
    /// Log time from the first message to the last.
    #[serde(default)]
    pub duration: Nanoseconds,
    /// Log time of the first message.
    #[serde(default)]
    pub starting_time: NanosecondsSinceEpoch,
    /// Messages over all files.
    #[serde(default)]
    pub message_count: u64,
    /// Each topic's name, type, QoS and message count.
    #[serde(default)]
    pub topics_with_message_count: Vec<TopicWithCount>,
    /// Format of whole-file or per-message compression; empty in bags we write, whose
    /// compression is inside the MCAP chunks.
    #[serde(default)]
    pub compression_format: String,
    /// Whole-file or per-message compression (`FILE`, `MESSAGE`) is refused at read; only
    /// empty or `none` (any case) is read.
    #[serde(default)]
    pub compression_mode: String,
    /// Per file: its start, duration and message count.
    #[serde(default)]
    pub files: Vec<FileMetadata>,
    /// Free key-value pairs of the recorder; we write none.
    #[serde(default)]
    pub custom_data: Option<std::collections::BTreeMap<String, String>>,
    /// The ROS distribution that recorded the bag (e.g. `jazzy`); empty when not known.
    #[serde(default)]
    pub ros_distro: String,
}

/// A duration as `metadata.yaml` nests it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Nanoseconds {
    /// The duration, ns.
    pub nanoseconds: u64,
}

/// A time as `metadata.yaml` nests it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NanosecondsSinceEpoch {
    /// The time, ns since the Unix epoch.
    pub nanoseconds_since_epoch: u64,
}

/// One entry of `topics_with_message_count`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicWithCount {
    /// Messages on the topic over all files.
    pub message_count: u64,
    /// The topic's name, type and QoS.
    pub topic_metadata: TopicMetadata,
}

/// One topic as `metadata.yaml` describes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    /// ROS topic name.
    pub name: String,
    /// Message type, `package/msg/Type` (the YAML key is `type`).
    #[serde(rename = "type")]
    pub type_name: String,
    /// Message encoding; `cdr` for every topic we write.
    pub serialization_format: String,
    /// A list in version 9, a YAML string in older versions; kept as written.
    #[serde(default)]
    pub offered_qos_profiles: serde_yaml::Value,
    /// The type's description hash (`RIHS01_...`, from Jazzy on); empty in bags we write.
    #[serde(default)]
    pub type_description_hash: String,
}

/// One `.mcap` file of the bag as `metadata.yaml` describes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileMetadata {
    /// File name, relative to the bag directory.
    pub path: String,
    /// Log time of the file's first message.
    pub starting_time: NanosecondsSinceEpoch,
    /// Log time from the file's first message to its last.
    pub duration: Nanoseconds,
    /// Messages in the file.
    pub message_count: u64,
}

/// A QoS profile as version 9 writes it (names, not enum numbers).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Qos {
    /// `keep_last` or `keep_all`.
    pub history: String,
    /// Queue depth for `keep_last`.
    pub depth: u32,
    /// `reliable` or `best_effort`.
    pub reliability: String,
    /// `volatile` or `transient_local`.
    pub durability: String,
    /// Infinite in the profiles we write: 2147483647 s, 4294967295 ns, as rosbag2 writes it.
    pub deadline: QosTime,
    /// As `deadline`.
    pub lifespan: QosTime,
    /// `automatic` in the profiles we write.
    pub liveliness: String,
    /// As `deadline`.
    pub liveliness_lease_duration: QosTime,
    /// Whether the topic name bypasses the `rt/` DDS prefix; `false` for ROS topics.
    pub avoid_ros_namespace_conventions: bool,
}

/// A QoS duration as rosbag2 writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosTime {
    /// Whole seconds.
    pub sec: i64,
    /// Nanoseconds on top of `sec`.
    pub nsec: i64,
}

impl Qos {
    /// What `ros2 bag record` stores for a default publisher; `transient_local` for latched
    /// topics such as `/tf_static`, so `ros2 bag play` re-offers them to late subscribers.
    pub fn for_topic(topic: &str) -> Self {
        // rosbag2 writes "infinite" durations as the max signed 32-bit seconds and u32 nsec.
        let infinite = QosTime {
            sec: 2_147_483_647,
            nsec: 4_294_967_295,
        };
        let latched = topic == "/tf_static";
        Self {
            history: "keep_last".into(),
            depth: if latched { 1 } else { 10 },
            reliability: "reliable".into(),
            durability: if latched {
                "transient_local".into()
            } else {
                "volatile".into()
            },
            deadline: infinite,
            lifespan: infinite,
            liveliness: "automatic".into(),
            liveliness_lease_duration: infinite,
            avoid_ros_namespace_conventions: false,
        }
    }
}

impl BagMetadata {
    /// Reads `dir/metadata.yaml`; `Ok(None)` when the file does not exist.
    pub fn read(dir: &Path) -> Result<Option<Self>, BagError> {
        let path = dir.join("metadata.yaml");
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(BagError::io(path, e)),
        };
        let file: MetadataFile = serde_yaml::from_str(&text).map_err(|e| BagError::Metadata {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        let meta = file.rosbag2_bagfile_information;
        if meta.storage_identifier != "mcap" {
            return Err(BagError::Metadata {
                path,
                reason: format!(
                    "storage_identifier is {:?}; only \"mcap\" is supported",
                    meta.storage_identifier
                ),
            });
        }
        let mode = meta.compression_mode.to_ascii_lowercase();
        if !(mode.is_empty() || mode == "none") {
            return Err(BagError::Metadata {
                path,
                reason: format!(
                    "compression_mode {:?} (whole-file or per-message compression) is not supported",
                    meta.compression_mode
                ),
            });
        }
        if meta.version > METADATA_VERSION {
            tracing::warn!(path = %path.display(), version = meta.version, "rosbag2 metadata version is newer than 9; reading the fields we know");
        }
        Ok(Some(meta))
    }

    /// Writes `dir/metadata.yaml` atomically (temporary file, then rename), so a reader or a
    /// crash never sees half a file.
    pub fn write(&self, dir: &Path) -> Result<(), BagError> {
        let path = dir.join("metadata.yaml");
        let tmp = dir.join("metadata.yaml.tmp");
        let text = serde_yaml::to_string(&MetadataFile {
            rosbag2_bagfile_information: self.clone(),
        })
        .map_err(|e| BagError::Metadata {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        std::fs::write(&tmp, text).map_err(|e| BagError::io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| BagError::io(&path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_rejects_other_storage() {
        let dir = tempfile::tempdir().expect("tempdir");
        assert!(
            BagMetadata::read(dir.path())
                .expect("no file is not an error")
                .is_none()
        );
        let meta = BagMetadata {
            version: 9,
            storage_identifier: "mcap".into(),
            relative_file_paths: vec!["a_0.mcap".into()],
            duration: Nanoseconds { nanoseconds: 5 },
            starting_time: NanosecondsSinceEpoch {
                nanoseconds_since_epoch: 7,
            },
            message_count: 1,
            topics_with_message_count: vec![TopicWithCount {
                message_count: 1,
                topic_metadata: TopicMetadata {
                    name: "/tf".into(),
                    type_name: "tf2_msgs/msg/TFMessage".into(),
                    serialization_format: "cdr".into(),
                    offered_qos_profiles: serde_yaml::to_value(vec![Qos::for_topic("/tf")])
                        .expect("qos"),
                    type_description_hash: String::new(),
                },
            }],
            compression_format: String::new(),
            compression_mode: String::new(),
            files: vec![],
            custom_data: None,
            ros_distro: String::new(),
        };
        meta.write(dir.path()).expect("write");
        assert_eq!(
            BagMetadata::read(dir.path()).expect("read"),
            Some(meta.clone())
        );
        let mut sqlite = meta;
        sqlite.storage_identifier = "sqlite3".into();
        sqlite.write(dir.path()).expect("write");
        let err = BagMetadata::read(dir.path())
            .expect_err("sqlite3 refused")
            .to_string();
        assert!(
            err.contains("sqlite3") && err.contains("metadata.yaml"),
            "{err}"
        );
        std::fs::write(
            dir.path().join("metadata.yaml"),
            "rosbag2_bagfile_information: {version: 9}\n",
        )
        .expect("write");
        let err = BagMetadata::read(dir.path())
            .expect_err("missing key")
            .to_string();
        assert!(err.contains("storage_identifier"), "{err}");
    }
}
