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
    pub version: u32,
    pub storage_identifier: String,
    pub relative_file_paths: Vec<String>,
    #[serde(default)]
    pub duration: Nanoseconds,
    #[serde(default)]
    pub starting_time: NanosecondsSinceEpoch,
    #[serde(default)]
    pub message_count: u64,
    #[serde(default)]
    pub topics_with_message_count: Vec<TopicWithCount>,
    #[serde(default)]
    pub compression_format: String,
    #[serde(default)]
    pub compression_mode: String,
    #[serde(default)]
    pub files: Vec<FileMetadata>,
    #[serde(default)]
    pub custom_data: Option<std::collections::BTreeMap<String, String>>,
    #[serde(default)]
    pub ros_distro: String,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NanosecondsSinceEpoch {
    pub nanoseconds_since_epoch: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicWithCount {
    pub message_count: u64,
    pub topic_metadata: TopicMetadata,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    /// A list in version 9, a YAML string in older versions; kept as written.
    #[serde(default)]
    pub offered_qos_profiles: serde_yaml::Value,
    #[serde(default)]
    pub type_description_hash: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileMetadata {
    pub path: String,
    pub starting_time: NanosecondsSinceEpoch,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

/// A QoS profile as version 9 writes it (names, not enum numbers).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Qos {
    pub history: String,
    pub depth: u32,
    pub reliability: String,
    pub durability: String,
    pub deadline: QosTime,
    pub lifespan: QosTime,
    pub liveliness: String,
    pub liveliness_lease_duration: QosTime,
    pub avoid_ros_namespace_conventions: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosTime {
    pub sec: i64,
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
