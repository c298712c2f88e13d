//! rosbag2 bags in MCAP: a streaming, recovering reader and a crash-tolerant writer.
//!
//! **Reading.** [`BagReader::open`] takes a rosbag2 directory (`metadata.yaml` plus one or more
//! `.mcap` files) or a bare `.mcap` file. Messages stream in log-time order across all files, with
//! memory bounded by the chunks whose time ranges overlap (normally one chunk per file), never
//! the whole file. Each file is read through its summary (chunk indexes and statistics, its CRC
//! checked) when it has one; otherwise (a recording that was killed,
//! a damaged footer) the file is scanned once at open to rebuild the chunk list, and every
//! complete chunk whose CRC matches is recovered. Damage is logged with `tracing` and listed by
//! [`BagReader::damage`]; recovered messages then stream normally. A scan stops at the first
//! record it cannot frame (a cut or garbled length) and skips, with a note, a chunk whose
//! content fails its checks. A directory without `metadata.yaml` (a `ros2 bag record` that was
//! killed) is read from its `.mcap` files, ordered by their `_N` suffix.
//!
//! MCAP records are parsed and chunks decoded here (the `records` module), not by the `mcap`
//! crate's `SummaryReader`/`IndexedReader`, for four reasons: their binrw parsers reserve
//! whatever a corrupt string length says (multi-GB allocations, found by `fuzz/bag_reader`);
//! we want each chunk's CRC checked before its bytes are trusted, so a flipped byte is an
//! error, never garbage; uncompressed chunks are sliced without a second copy; and indexed and
//! recovered files share one code path. The `mcap` crate still writes our bags.
//!
//! With [`ReaderOptions::read_ahead`] (default) the caller's thread reads the next chunks and
//! [`ReaderOptions::read_threads`] helpers decompress them, round robin, while the caller
//! consumes the current one; CRC checks stay on the caller's thread. Decompression is the one
//! costly step, so one helper reads at the zstd crate's own speed and each further one adds
//! about as much. A message that is a large part of its chunk (an image) is a slice of the
//! decompressed chunk ([`Payload`]), not a copy; small ones are copied, so holding them pins
//! no chunk. Errors name the file and the byte offset of the record at fault.
//!
//! Ordering: chunks are visited by start time and merged through a heap, so chunks whose time
//! ranges overlap (within a file or across the files of a directory) still yield messages in
//! log-time order; equal log times keep file order. In a recovered file each chunk's time range
//! is taken from the messages the scan found in it, so the same guarantee holds. Messages written outside chunks
//! form spans ordered by their first and last log time, in the same merge.
//!
//! **Writing.** [`BagWriter`] writes ros2-profile MCAP (`ros2msg` schemas, `cdr` messages) with
//! zstd chunks, message and chunk indexes, statistics and a summary, through the `mcap` crate.
//! Chunks are buffered in memory and written whole, and a background thread closes the open
//! chunk at least every [`WriterOptions::flush_interval`], so a writer killed with SIGKILL
//! leaves a file whose every message older than that interval is recovered by our reader. A
//! directory bag also gets `metadata.yaml` (rosbag2 format version 9): a provisional one at
//! create, refreshed at each flush, and the final one at [`BagWriter::finish`].

#![warn(missing_docs)]

mod error;
mod info;
mod metadata;
mod payload;
mod reader;
mod records;
mod writer;

pub use error::BagError;
pub use info::BagInfo;
pub use metadata::{BagMetadata, FileMetadata, Qos, TopicMetadata};
pub use payload::Payload;
pub use reader::{BagReader, Damage, MessageIter, RawMessage, ReaderOptions, TopicInfo};
pub use writer::{BagWriter, Compression, WriterOptions};
