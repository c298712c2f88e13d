//! rosbag2 bags in MCAP: a streaming, recovering reader and a crash-tolerant writer.
//!
//! **Reading.** [`BagReader::open`] takes a rosbag2 directory (`metadata.yaml` plus one or more
//! `.mcap` files) or a bare `.mcap` file. Messages stream in log-time order across all files, with
//! memory bounded by the chunks whose time ranges overlap (normally one chunk per file), never
//! the whole file. Each file is read through its summary (chunk indexes and statistics, parsed
//! by the `mcap` crate's `SummaryReader`) when it has one; otherwise (a recording that was killed,
//! a damaged footer) the file is scanned once at open to rebuild the chunk list, and every
//! complete chunk whose CRC matches is recovered. Damage is logged with `tracing` and listed by
//! [`BagReader::damage`]; recovered messages then stream normally.
//!
//! Chunks are decoded here rather than by `mcap::sans_io::IndexedReader` because we want three
//! things it does not do: verify each chunk's CRC before trusting its bytes (so a flipped byte is
//! an error, never garbage), slice messages out of uncompressed chunks without a second copy,
//! and use the same path for indexed and recovered files. Record parsing of schemas and channels
//! still goes through `mcap::parse_record`.
//!
//! Ordering: chunks are visited by start time and merged through a heap, so chunks whose time
//! ranges overlap (within a file or across the files of a directory) still yield messages in
//! log-time order; equal log times keep file order. In a recovered file the time range of each
//! chunk is taken from its header, so the same guarantee holds. Messages written outside chunks
//! form spans ordered by their first and last log time, in the same merge.
//!
//! **Writing.** [`BagWriter`] writes ros2-profile MCAP (`ros2msg` schemas, `cdr` messages) with
//! zstd chunks, message and chunk indexes, statistics and a summary, through the `mcap` crate.
//! Chunks are buffered in memory and written whole, and a background thread closes the open
//! chunk at least every [`WriterOptions::flush_interval`], so a writer killed with SIGKILL
//! leaves a file whose every message older than that interval is recovered by our reader. A
//! directory bag also gets `metadata.yaml` (rosbag2 format version 9): a provisional one at
//! create, refreshed at each flush, and the final one at [`BagWriter::finish`].

mod error;
mod info;
mod metadata;
mod reader;
mod records;
mod writer;

pub use error::BagError;
pub use info::BagInfo;
pub use metadata::{BagMetadata, FileMetadata, Qos, TopicMetadata};
pub use reader::{BagReader, Damage, MessageIter, RawMessage, ReaderOptions, TopicInfo};
pub use writer::{BagWriter, Compression, WriterOptions};
