use std::path::PathBuf;

/// Everything that can go wrong reading or writing a bag; each variant names the file, topic or
/// byte offset involved.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: no such bag (neither a rosbag2 directory nor an .mcap file)")]
    NotFound { path: PathBuf },
    #[error("{path}: file is empty")]
    Empty { path: PathBuf },
    #[error("{path}: not an MCAP file (bad magic at the start)")]
    NotMcap { path: PathBuf },
    #[error("{path}: no .mcap files in the directory and no metadata.yaml")]
    NoBagFiles { path: PathBuf },
    #[error("{path}: invalid rosbag2 metadata: {reason}")]
    Metadata { path: PathBuf, reason: String },
    #[error("{path}: byte {offset}: {reason}")]
    Corrupt {
        path: PathBuf,
        offset: u64,
        reason: String,
    },
    #[error("{path}: byte {offset}: chunk of {size} bytes exceeds the {limit}-byte limit")]
    ChunkTooLarge {
        path: PathBuf,
        offset: u64,
        size: u64,
        limit: u64,
    },
    #[error(
        "{path}: byte {offset}: unsupported chunk compression {compression:?} (expected zstd, lz4 or none)"
    )]
    UnsupportedCompression {
        path: PathBuf,
        offset: u64,
        compression: String,
    },
    #[error(
        "{path}: byte {offset}: message on channel {channel_id}, which no channel record defines"
    )]
    UnknownChannel {
        path: PathBuf,
        offset: u64,
        channel_id: u16,
    },
    #[error("{path}: MCAP error: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("topic {topic}: bag has type {bag_type}, asked to decode as {requested}")]
    TypeMismatch {
        topic: String,
        bag_type: String,
        requested: &'static str,
    },
    #[error("topic {topic}: {source}")]
    Decode {
        topic: String,
        source: skytrack_msgs::CdrError,
    },
    #[error("topic {topic}: {source}")]
    Encode {
        topic: String,
        source: skytrack_msgs::CdrError,
    },
    #[error("topic {topic}: already written with type {existing}, cannot also write {new}")]
    TopicTypeConflict {
        topic: String,
        existing: String,
        new: String,
    },
    #[error("{path}: too many topics or schemas for one MCAP file")]
    TooManyChannels { path: PathBuf },
    #[error("{path}: background flush failed earlier: {reason}")]
    FlushFailed { path: PathBuf, reason: String },
}

impl BagError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
    pub(crate) fn corrupt(
        path: impl Into<PathBuf>,
        offset: u64,
        reason: impl Into<String>,
    ) -> Self {
        Self::Corrupt {
            path: path.into(),
            offset,
            reason: reason.into(),
        }
    }
}
