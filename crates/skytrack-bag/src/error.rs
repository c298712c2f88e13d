use std::path::PathBuf;

/// Everything that can go wrong reading or writing a bag; each variant names the file, topic or
/// byte offset involved.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// A file or directory could not be read, created or written; also a new directory bag
    /// whose directory already exists.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The path to open does not exist.
    #[error("{path}: no such bag (neither a rosbag2 directory nor an .mcap file)")]
    NotFound {
        /// The path as given.
        path: PathBuf,
    },
    /// An `.mcap` file of 0 bytes.
    #[error("{path}: file is empty")]
    Empty {
        /// The `.mcap` file.
        path: PathBuf,
    },
    /// The file does not start with the 8-byte MCAP magic.
    #[error("{path}: not an MCAP file (bad magic at the start)")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// A directory with neither `metadata.yaml` nor any `.mcap` file.
    #[error("{path}: no .mcap files in the directory and no metadata.yaml")]
    NoBagFiles {
        /// The directory.
        path: PathBuf,
    },
    /// `metadata.yaml` does not parse or cannot be read as a bag: storage other than MCAP,
    /// whole-file or per-message compression, no file or a missing file listed; or it cannot
    /// be serialized for writing.
    #[error("{path}: invalid rosbag2 metadata: {reason}")]
    Metadata {
        /// The `metadata.yaml` file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A record fails its checks: a CRC mismatch, a length that does not fit, a chunk index
    /// that points elsewhere, a record cut short.
    #[error("{path}: byte {offset}: {reason}")]
    Corrupt {
        /// The `.mcap` file.
        path: PathBuf,
        /// Byte offset of the record at fault (of its chunk, for a record inside one).
        offset: u64,
        /// What check failed.
        reason: String,
    },
    /// A chunk is longer than [`crate::ReaderOptions::max_chunk_bytes`], most likely a corrupt
    /// length field.
    #[error("{path}: byte {offset}: chunk of {size} bytes exceeds the {limit}-byte limit")]
    ChunkTooLarge {
        /// The `.mcap` file.
        path: PathBuf,
        /// Byte offset of the chunk record.
        offset: u64,
        /// The chunk record's length, bytes.
        size: u64,
        /// `max_chunk_bytes`.
        limit: u64,
    },
    /// A chunk compressed with something other than zstd or lz4.
    #[error(
        "{path}: byte {offset}: unsupported chunk compression {compression:?} (expected zstd, lz4 or none)"
    )]
    UnsupportedCompression {
        /// The `.mcap` file.
        path: PathBuf,
        /// Byte offset of the chunk record.
        offset: u64,
        /// The compression the chunk names.
        compression: String,
    },
    /// A message refers to a channel id that no channel record of its file defines.
    #[error(
        "{path}: byte {offset}: message on channel {channel_id}, which no channel record defines"
    )]
    UnknownChannel {
        /// The `.mcap` file.
        path: PathBuf,
        /// Byte offset of the message's chunk (0 when not known).
        offset: u64,
        /// The undefined channel id.
        channel_id: u16,
    },
    /// The `mcap` crate failed while writing (header, schema, channel, message or summary).
    #[error("{path}: MCAP error: {source}")]
    Mcap {
        /// The `.mcap` file being written.
        path: PathBuf,
        /// The `mcap` crate's error.
        source: mcap::McapError,
    },
    /// [`crate::RawMessage::decode`] asked for another type than the topic was recorded with.
    #[error("topic {topic}: bag has type {bag_type}, asked to decode as {requested}")]
    TypeMismatch {
        /// The message's topic.
        topic: String,
        /// The recorded type, `package/msg/Type`.
        bag_type: String,
        /// The type asked for.
        requested: &'static str,
    },
    /// A payload does not decode as its recorded type (truncated or malformed CDR).
    #[error("topic {topic}: {source}")]
    Decode {
        /// The message's topic.
        topic: String,
        /// The CDR decoder's error.
        source: skytrack_msgs::CdrError,
    },
    /// [`crate::BagWriter::write`] could not serialize a message as CDR.
    #[error("topic {topic}: {source}")]
    Encode {
        /// The topic it was to be written on.
        topic: String,
        /// The CDR encoder's error.
        source: skytrack_msgs::CdrError,
    },
    /// A topic already written with one type is written with another (one MCAP channel has
    /// one schema).
    #[error("topic {topic}: already written with type {existing}, cannot also write {new}")]
    TopicTypeConflict {
        /// The topic.
        topic: String,
        /// The type it was first written with.
        existing: String,
        /// The type now asked for.
        new: String,
    },
    /// More topics or schemas than one MCAP file's 16-bit ids allow. Not returned at present:
    /// the writer reports the `mcap` crate's own error as [`BagError::Mcap`].
    #[error("{path}: too many topics or schemas for one MCAP file")]
    TooManyChannels {
        /// The `.mcap` file being written.
        path: PathBuf,
    },
    /// The writer's background flush failed since the previous write (reported once, on the
    /// next write), or the writer was already closed.
    #[error("{path}: background flush failed earlier: {reason}")]
    FlushFailed {
        /// The `.mcap` file being written.
        path: PathBuf,
        /// The flush's error, as text.
        reason: String,
    },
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
