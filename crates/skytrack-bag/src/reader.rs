//! The streaming, recovering bag reader (see the crate docs for what it promises).
//!
//! One idea per module, after rerun's `re_mcap`:
//! - `file`: the `.mcap` files of a bag path, opening one (summary or scan), positional reads,
//!   the per-file tables of schemas, channels and counts;
//! - `summary`: the footer and summary section, and the spans a summary lists;
//! - `recover`: walking a file without a usable summary, and the [`Damage`] it finds;
//! - `chunk`: spans (chunks and runs of loose records), reading and decompressing them, CRCs;
//! - `read_ahead`: helper threads that decompress the next chunks while the caller consumes;
//! - `iter`: [`MessageIter`], the log-time merge over loaded spans, and [`RawMessage`].

mod chunk;
mod file;
mod iter;
mod read_ahead;
mod recover;
mod summary;

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use crate::{BagError, BagInfo};
use chunk::Span;
use file::FileState;

pub use iter::{MessageIter, RawMessage};
pub use recover::Damage;

/// Reader settings; the defaults suit recorded bags.
#[derive(Debug, Clone)]
pub struct ReaderOptions {
    /// Check each chunk's CRC (when its writer stored one) before yielding its messages.
    pub verify_crc: bool,
    /// Largest chunk (compressed or not) we agree to hold in memory; bounds what a corrupt
    /// length field can make us allocate.
    pub max_chunk_bytes: u64,
    /// Decompress the next chunks on helper threads while the caller consumes the current
    /// one (the caller's thread reads them from the file and checks CRCs); one chunk more
    /// than there are helpers is in flight beyond those being yielded.
    pub read_ahead: bool,
    /// Helper threads for `read_ahead`, each decompressing its own chunks (chunks are
    /// independent zstd frames, so two helpers decompress about twice as fast as one);
    /// 0 picks one per core, at most 3; more than 32 count as 32.
    pub read_threads: usize,
}

impl Default for ReaderOptions {
    fn default() -> Self {
        Self {
            verify_crc: true,
            max_chunk_bytes: 1 << 30,
            read_ahead: true,
            read_threads: 0,
        }
    }
}

/// One topic of the bag, summed over its files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// ROS topic name, e.g. `/camera/image_raw`.
    pub name: String,
    /// Message type, `package/msg/Type`; empty for a channel without a schema.
    pub type_name: String,
    /// Messages on it, from the files' statistics or counted by a recovery scan.
    pub message_count: u64,
    /// The channel's message encoding; `cdr` for ROS 2 bags.
    pub serialization_format: String,
}

/// A rosbag2 bag (directory or bare `.mcap`), opened for streaming.
#[derive(Debug, Clone)]
pub struct BagReader {
    root: PathBuf,
    options: ReaderOptions,
    files: Vec<FileState>,
    spans: Vec<Span>,
    damage: Vec<Damage>,
}

impl BagReader {
    /// Opens a rosbag2 directory or a bare `.mcap` file with default options.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, BagError> {
        Self::open_with(path, ReaderOptions::default())
    }

    /// Opens with explicit options. Reads each file's summary; a file without a usable summary
    /// is scanned once here, and what could not be recovered is listed by [`Self::damage`].
    pub fn open_with(path: impl AsRef<Path>, options: ReaderOptions) -> Result<Self, BagError> {
        let root = path.as_ref().to_path_buf();
        let paths = file::bag_files(&root)?;
        let mut reader = Self {
            root,
            options,
            files: Vec::new(),
            spans: Vec::new(),
            damage: Vec::new(),
        };
        for p in paths {
            let opened = file::open_file(p, reader.files.len(), &reader.options)?;
            reader.files.push(opened.state);
            reader.spans.extend(opened.spans);
            reader.damage.extend(opened.damage);
        }
        for d in &reader.damage {
            tracing::warn!(damage = %d, "bag damaged; reading what could be recovered");
        }
        Ok(reader)
    }

    /// The path this reader was opened with.
    pub fn path(&self) -> &Path {
        &self.root
    }

    /// The `.mcap` files read, in order.
    pub fn files(&self) -> Vec<PathBuf> {
        self.files.iter().map(|f| f.path.clone()).collect()
    }

    /// Damage found at open; empty for an intact bag.
    pub fn damage(&self) -> &[Damage] {
        &self.damage
    }

    /// The `ros2msg` definition the bag stores for `type_name` (e.g. `sensor_msgs/msg/Image`),
    /// to copy a topic into another bag with [`crate::BagWriter::write_raw`].
    pub fn schema_text(&self, type_name: &str) -> Option<&str> {
        self.files
            .iter()
            .find_map(|f| f.schema_texts.get(type_name).map(String::as_str))
    }

    /// Topics over all files, sorted by name.
    pub fn topics(&self) -> Vec<TopicInfo> {
        let mut by_name: BTreeMap<String, TopicInfo> = BTreeMap::new();
        for f in &self.files {
            for (id, ch) in &f.channels {
                let count = f.counts.get(id).copied().unwrap_or(0);
                let entry = by_name
                    .entry(ch.topic.clone())
                    .or_insert_with(|| TopicInfo {
                        name: ch.topic.clone(),
                        type_name: ch.type_name.clone(),
                        message_count: 0,
                        serialization_format: ch.encoding.clone(),
                    });
                if entry.type_name != ch.type_name {
                    tracing::warn!(topic = %ch.topic, first = %entry.type_name, other = %ch.type_name, file = %f.path.display(), "topic recorded with two types");
                }
                entry.message_count += count;
            }
        }
        by_name.into_values().collect()
    }

    /// Summary for `skytrack bag info`.
    pub fn info(&self) -> Result<BagInfo, BagError> {
        let message_count: u64 = self.files.iter().map(|f| f.message_count).sum();
        let with_messages = self.files.iter().filter(|f| f.message_count > 0);
        let start = with_messages.clone().map(|f| f.start).min().unwrap_or(0);
        let end = with_messages.map(|f| f.end).max().unwrap_or(0);
        Ok(BagInfo {
            path: self.root.clone(),
            files: self
                .files
                .iter()
                .map(|f| (f.path.clone(), f.size))
                .collect(),
            start,
            end,
            message_count,
            topics: self.topics(),
            damage: self.damage.clone(),
        })
    }

    /// Streams messages in log-time order, all topics or only `topics`.
    pub fn messages(&self, topics: Option<&[&str]>) -> Result<MessageIter, BagError> {
        let filter: Option<HashSet<String>> =
            topics.map(|t| t.iter().map(|s| s.to_string()).collect());
        if let Some(filter) = &filter {
            let known: HashSet<String> = self.topics().into_iter().map(|t| t.name).collect();
            for t in filter.iter().filter(|t| !known.contains(*t)) {
                tracing::warn!(topic = %t, bag = %self.root.display(), "topic not in bag");
            }
        }
        let spans = self.spans_in_merge_order(filter.as_ref());
        MessageIter::new(self.files.clone(), spans, self.options.clone(), filter)
    }

    /// The spans that may hold messages of `filter` (all when the chunk index does not say
    /// which channels a chunk holds), ordered by start time, then file, then offset: the order
    /// in which the merge loads them.
    fn spans_in_merge_order(&self, filter: Option<&HashSet<String>>) -> Vec<Span> {
        let mut spans: Vec<Span> = self
            .spans
            .iter()
            .filter(|s| match (filter, &s.channels) {
                (Some(filter), Some(ids)) => ids.iter().any(|id| {
                    self.files[s.file]
                        .channels
                        .get(id)
                        .is_some_and(|c| filter.contains(&c.topic))
                }),
                _ => true,
            })
            .cloned()
            .collect();
        spans.sort_by_key(|s| (s.start, s.file, s.offset));
        spans
    }
}

#[cfg(test)]
mod tests;
