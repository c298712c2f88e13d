use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, HashMap, HashSet, VecDeque};
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;

use crate::metadata::BagMetadata;
use crate::payload::{Payload, SHARE_DIVISOR};
use crate::records::{self, Decoder, MAGIC, MESSAGE_HEADER, RECORD_PREFIX, RecordIter, op};
use crate::{BagError, BagInfo};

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

/// Most read-ahead helpers one iterator starts.
const MAX_READ_THREADS: usize = 32;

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
    pub name: String,
    pub type_name: String,
    pub message_count: u64,
    pub serialization_format: String,
}

/// Where a file was found damaged and what was done about it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    pub path: PathBuf,
    pub offset: u64,
    pub reason: String,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: byte {}: {}",
            self.path.display(),
            self.offset,
            self.reason
        )
    }
}

/// One message as stored: CDR bytes (encapsulation header included) and where it came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    pub topic: String,
    pub type_name: String,
    pub log_time: u64,
    pub publish_time: u64,
    /// Shares the decompressed chunk when the message is a large part of it (no copy of an
    /// image frame); see [`Payload`].
    pub data: Payload,
}

impl RawMessage {
    /// Decodes the CDR payload as `T`, refusing a topic whose recorded type is not `T`.
    pub fn decode<T: skytrack_msgs::RosMessage>(&self) -> Result<T, BagError> {
        if self.type_name != T::TYPE_NAME {
            return Err(BagError::TypeMismatch {
                topic: self.topic.clone(),
                bag_type: self.type_name.clone(),
                requested: T::TYPE_NAME,
            });
        }
        skytrack_msgs::decode::<T>(&self.data).map_err(|source| BagError::Decode {
            topic: self.topic.clone(),
            source,
        })
    }
}

#[derive(Debug, Clone)]
struct ChannelInfo {
    topic: String,
    type_name: String,
    encoding: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SpanKind {
    /// A chunk record.
    Chunk,
    /// A run of records written outside chunks.
    Loose,
}

/// A readable unit of a file: a chunk record, or a run of top-level message records.
#[derive(Debug, Clone)]
struct Span {
    file: usize,
    offset: u64,
    len: u64,
    start: u64,
    end: u64,
    kind: SpanKind,
    /// Channels with messages in it, when the chunk index says.
    channels: Option<Vec<u16>>,
}

#[derive(Debug, Clone)]
struct FileState {
    path: PathBuf,
    size: u64,
    schemas: HashMap<u16, String>,
    /// `ros2msg` definition text by type name.
    schema_texts: HashMap<String, String>,
    channels: HashMap<u16, ChannelInfo>,
    counts: BTreeMap<u16, u64>,
    start: u64,
    end: u64,
    message_count: u64,
}

impl FileState {
    fn add_record(&mut self, opcode: u8, body: &[u8], offset: u64) -> Result<(), BagError> {
        let bad = |reason: String| BagError::corrupt(&self.path, offset, reason);
        match opcode {
            op::SCHEMA => {
                let schema = records::parse_schema(body).map_err(bad)?;
                self.add_schema(schema);
            }
            op::CHANNEL => {
                let ch = records::parse_channel(body).map_err(bad)?;
                self.add_channel(ch)
                    .map_err(|r| BagError::corrupt(&self.path, offset, r))?;
            }
            _ => {}
        }
        Ok(())
    }

    fn add_schema(&mut self, schema: records::SchemaRec) {
        if let Some(text) = schema.ros2msg {
            self.schema_texts.entry(schema.name.clone()).or_insert(text);
        }
        self.schemas.insert(schema.id, schema.name);
    }

    fn add_channel(&mut self, ch: records::ChannelRec) -> Result<(), String> {
        let type_name = if ch.schema_id == 0 {
            String::new()
        } else {
            self.schemas.get(&ch.schema_id).cloned().ok_or_else(|| {
                format!(
                    "channel {} ({}) uses schema {}, which no schema record defines",
                    ch.id, ch.topic, ch.schema_id
                )
            })?
        };
        self.channels.insert(
            ch.id,
            ChannelInfo {
                topic: ch.topic,
                type_name,
                encoding: ch.message_encoding,
            },
        );
        Ok(())
    }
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
        let paths = bag_files(&root)?;
        let mut reader = Self {
            root,
            options,
            files: Vec::new(),
            spans: Vec::new(),
            damage: Vec::new(),
        };
        for p in paths {
            reader.add_file(p)?;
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
        let mut handles = Vec::with_capacity(self.files.len());
        for f in &self.files {
            handles.push(File::open(&f.path).map_err(|e| BagError::io(&f.path, e))?);
        }
        let mut spans: Vec<Span> = self
            .spans
            .iter()
            .filter(|s| match (&filter, &s.channels) {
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
        let loader = Loader::new(
            handles,
            self.files.iter().map(|f| f.path.clone()).collect(),
            spans.clone(),
            self.options.clone(),
        );
        Ok(MessageIter {
            files: self.files.clone(),
            loader,
            options: self.options.clone(),
            filter,
            spans,
            next_span: 0,
            slots: Vec::new(),
            free_slots: Vec::new(),
            heap: BinaryHeap::new(),
        })
    }

    fn add_file(&mut self, path: PathBuf) -> Result<(), BagError> {
        let mut file = File::open(&path).map_err(|e| BagError::io(&path, e))?;
        let size = file.metadata().map_err(|e| BagError::io(&path, e))?.len();
        if size == 0 {
            return Err(BagError::Empty { path });
        }
        let mut magic = [0u8; 8];
        if size < 8 || file.read_exact(&mut magic).is_err() || &magic != MAGIC {
            return Err(BagError::NotMcap { path });
        }
        let index = self.files.len();
        let mut state = FileState {
            path: path.clone(),
            size,
            schemas: HashMap::new(),
            schema_texts: HashMap::new(),
            channels: HashMap::new(),
            counts: BTreeMap::new(),
            start: u64::MAX,
            end: 0,
            message_count: 0,
        };
        match read_summary(&mut file, &path, size, &self.options) {
            Ok(Some(summary)) => match self.spans_from_summary(index, &mut state, summary) {
                Ok(spans) => {
                    self.spans.extend(spans);
                    self.files.push(state);
                    return Ok(());
                }
                Err(reason) => {
                    self.damage.push(Damage {
                        path: path.clone(),
                        offset: 0,
                        reason: format!("summary unusable ({reason}); scanned the file instead"),
                    });
                    state.schemas.clear();
                    state.schema_texts.clear();
                    state.channels.clear();
                    state.counts.clear();
                    state.message_count = 0;
                    state.start = u64::MAX;
                    state.end = 0;
                }
            },
            Ok(None) => {}
            Err(e) => {
                self.damage.push(Damage {
                    path: path.clone(),
                    offset: size,
                    reason: format!("no usable summary ({e}); scanned the file instead"),
                });
            }
        }
        let spans = scan(
            index,
            &mut state,
            &mut file,
            &self.options,
            &mut self.damage,
        )?;
        self.spans.extend(spans);
        self.files.push(state);
        Ok(())
    }

    fn spans_from_summary(
        &self,
        index: usize,
        state: &mut FileState,
        summary: Summary,
    ) -> Result<Vec<Span>, String> {
        let stats = summary.stats.ok_or("no statistics record")?;
        if stats.message_count > 0 && summary.chunks.is_empty() {
            return Err("messages but no chunk indexes".into());
        }
        for schema in summary.schemas {
            state.add_schema(schema);
        }
        for ch in summary.channels {
            state.add_channel(ch)?;
        }
        for (id, _) in &stats.channel_message_counts {
            if !state.channels.contains_key(id) {
                return Err(format!(
                    "statistics count channel {id}, which the summary does not define"
                ));
            }
        }
        state.counts = stats.channel_message_counts.into_iter().collect();
        state.message_count = stats.message_count;
        state.start = stats.start;
        state.end = stats.end;
        let mut spans = Vec::with_capacity(summary.chunks.len());
        for ci in summary.chunks {
            let end = ci.chunk_start_offset.checked_add(ci.chunk_length);
            if ci.chunk_start_offset < 8
                || end.is_none_or(|e| e > state.size)
                || ci.chunk_length < RECORD_PREFIX as u64
            {
                return Err(format!(
                    "chunk index points outside the file (offset {}, length {})",
                    ci.chunk_start_offset, ci.chunk_length
                ));
            }
            if ci.start > ci.end {
                return Err(format!(
                    "chunk index at {} has start time after end time",
                    ci.chunk_start_offset
                ));
            }
            spans.push(Span {
                file: index,
                offset: ci.chunk_start_offset,
                len: ci.chunk_length,
                start: ci.start,
                end: ci.end,
                kind: SpanKind::Chunk,
                channels: (!ci.channels.is_empty()).then_some(ci.channels),
            });
        }
        Ok(spans)
    }
}

/// The `.mcap` files of a bag path, in order.
fn bag_files(root: &Path) -> Result<Vec<PathBuf>, BagError> {
    let meta = std::fs::metadata(root).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => BagError::NotFound {
            path: root.to_path_buf(),
        },
        _ => BagError::io(root, e),
    })?;
    if !meta.is_dir() {
        return Ok(vec![root.to_path_buf()]);
    }
    if let Some(m) = BagMetadata::read(root)? {
        let mut out = Vec::new();
        for rel in &m.relative_file_paths {
            // rosbag2 stores paths relative to the bag directory; older versions prefixed the
            // directory name, so only the file name counts (as in rosbag2 and rosbags).
            let name = Path::new(rel)
                .file_name()
                .ok_or_else(|| BagError::Metadata {
                    path: root.join("metadata.yaml"),
                    reason: format!("relative_file_paths entry {rel:?} has no file name"),
                })?;
            let p = root.join(name);
            if !p.is_file() {
                return Err(BagError::Metadata {
                    path: root.join("metadata.yaml"),
                    reason: format!("lists {rel:?}, which does not exist"),
                });
            }
            out.push(p);
        }
        if out.is_empty() {
            return Err(BagError::Metadata {
                path: root.join("metadata.yaml"),
                reason: "relative_file_paths is empty".into(),
            });
        }
        return Ok(out);
    }
    let mut out: Vec<PathBuf> = std::fs::read_dir(root)
        .map_err(|e| BagError::io(root, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    if out.is_empty() {
        return Err(BagError::NoBagFiles {
            path: root.to_path_buf(),
        });
    }
    // rosbag2 names split files <bag>_0.mcap, <bag>_1.mcap, ...: order by that number.
    out.sort_by_key(|p| {
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let n = stem
            .rsplit('_')
            .next()
            .and_then(|n| n.parse::<u64>().ok())
            .unwrap_or(u64::MAX);
        (n, stem)
    });
    tracing::warn!(dir = %root.display(), files = out.len(), "no metadata.yaml (recording cut short?); reading the directory's .mcap files");
    Ok(out)
}

/// What the reader keeps of a file's summary section.
struct Summary {
    schemas: Vec<records::SchemaRec>,
    channels: Vec<records::ChannelRec>,
    chunks: Vec<records::ChunkIndexRec>,
    stats: Option<records::StatisticsRec>,
}

/// Footer record (opcode, length, summary_start, summary_offset_start, crc) and end magic.
const FOOTER_TAIL: u64 = 1 + 8 + 20 + 8;

/// Reads the summary the footer points at, checking its CRC; `Ok(None)` for a file written
/// without one, `Err` (a reason) when there is no footer or the summary is damaged.
fn read_summary(
    file: &mut File,
    path: &Path,
    size: u64,
    options: &ReaderOptions,
) -> Result<Option<Summary>, String> {
    if size < 8 + FOOTER_TAIL {
        return Err("file too short for a footer (cut short?)".into());
    }
    let footer_start = size - FOOTER_TAIL;
    let mut tail = [0u8; FOOTER_TAIL as usize];
    read_at(file, path, footer_start, &mut tail).map_err(|e| e.to_string())?;
    let le64 = |b: &[u8]| u64::from_le_bytes(b.try_into().unwrap_or([0; 8]));
    if &tail[29..] != MAGIC || tail[0] != op::FOOTER || le64(&tail[1..9]) != 20 {
        return Err("no footer at the end of the file (recording cut short?)".into());
    }
    let summary_start = le64(&tail[9..17]);
    let stored_crc = u32::from_le_bytes(tail[25..29].try_into().unwrap_or([0; 4]));
    if summary_start == 0 {
        return Ok(None);
    }
    if summary_start < 8 || summary_start > footer_start {
        return Err(format!(
            "footer puts the summary at byte {summary_start}, outside the file"
        ));
    }
    let len = footer_start - summary_start;
    if len > options.max_chunk_bytes {
        return Err(format!(
            "summary of {len} bytes exceeds the {}-byte limit",
            options.max_chunk_bytes
        ));
    }
    let mut buf = vec![0u8; len as usize];
    read_at(file, path, summary_start, &mut buf).map_err(|e| e.to_string())?;
    if stored_crc != 0 {
        // The CRC covers the summary and the footer up to (not including) the CRC field.
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&buf);
        hasher.update(&tail[..25]);
        let actual = hasher.finalize();
        if actual != stored_crc {
            return Err(format!(
                "summary CRC mismatch (stored {stored_crc:08x}, computed {actual:08x})"
            ));
        }
    }
    let mut summary = Summary {
        schemas: Vec::new(),
        channels: Vec::new(),
        chunks: Vec::new(),
        stats: None,
    };
    for item in RecordIter::new(&buf) {
        let (opcode, off, body) = item.map_err(|(at, reason)| {
            format!("summary byte {}: {reason}", summary_start + at as u64)
        })?;
        let at = |r: String| format!("summary byte {}: {r}", summary_start + off as u64);
        match opcode {
            op::SCHEMA => summary
                .schemas
                .push(records::parse_schema(body).map_err(at)?),
            op::CHANNEL => summary
                .channels
                .push(records::parse_channel(body).map_err(at)?),
            op::CHUNK_INDEX => summary
                .chunks
                .push(records::parse_chunk_index(body).map_err(at)?),
            op::STATISTICS => summary.stats = Some(records::parse_statistics(body).map_err(at)?),
            _ => {}
        }
    }
    Ok(Some(summary))
}

/// Positional read (no shared file offset), so read-ahead helpers can share one handle.
fn read_at(file: &File, path: &Path, offset: u64, buf: &mut [u8]) -> Result<(), BagError> {
    #[cfg(unix)]
    {
        std::os::unix::fs::FileExt::read_exact_at(file, buf, offset)
            .map_err(|e| BagError::io(path, e))
    }
    #[cfg(windows)]
    {
        let mut done = 0;
        while done < buf.len() {
            match std::os::windows::fs::FileExt::seek_read(
                file,
                &mut buf[done..],
                offset + done as u64,
            ) {
                Ok(0) => {
                    return Err(BagError::io(
                        path,
                        std::io::Error::from(std::io::ErrorKind::UnexpectedEof),
                    ));
                }
                Ok(n) => done += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(BagError::io(path, e)),
            }
        }
        Ok(())
    }
}

/// Walks a file without a usable summary record by record, rebuilding its channel table,
/// counts and chunk list. Stops at the first record that cannot be framed (a cut or garbled
/// length); a chunk whose content is damaged is skipped and the walk goes on.
fn scan(
    index: usize,
    state: &mut FileState,
    file: &mut File,
    options: &ReaderOptions,
    damage: &mut Vec<Damage>,
) -> Result<Vec<Span>, BagError> {
    let path = state.path.clone();
    let size = state.size;
    let mut spans = Vec::new();
    let mut loose: Option<Span> = None;
    let mut pos = 8u64;
    let mut body = Vec::new();
    let mut decoded = Vec::new();
    let mut decoder = Decoder::default();
    let note = |damage: &mut Vec<Damage>, offset: u64, reason: String| {
        damage.push(Damage {
            path: path.clone(),
            offset,
            reason,
        })
    };
    let mut clean_end = false;
    while pos < size {
        if size - pos < RECORD_PREFIX as u64 {
            note(
                damage,
                pos,
                format!(
                    "file ends {} bytes into a record header (cut short); recovered everything before",
                    size - pos
                ),
            );
            break;
        }
        let mut prefix = [0u8; RECORD_PREFIX];
        read_at(file, &path, pos, &mut prefix)?;
        let opcode = prefix[0];
        let len = u64::from_le_bytes(prefix[1..9].try_into().unwrap_or([0; 8]));
        let body_start = pos + RECORD_PREFIX as u64;
        if opcode == 0 || (opcode > op::LAST_DEFINED && opcode < op::PRIVATE_START) {
            note(
                damage,
                pos,
                format!(
                    "unknown record opcode 0x{opcode:02x}; stopped, recovered everything before"
                ),
            );
            break;
        }
        if len > size - body_start {
            note(
                damage,
                pos,
                format!(
                    "record 0x{opcode:02x} of {len} bytes runs past the end of the file (cut short); recovered everything before"
                ),
            );
            break;
        }
        let next = body_start + len;
        if opcode != op::MESSAGE
            && opcode != op::SCHEMA
            && opcode != op::CHANNEL
            && let Some(span) = loose.take()
        {
            spans.push(span);
        }
        match opcode {
            op::SCHEMA | op::CHANNEL | op::MESSAGE => {
                if len > options.max_chunk_bytes {
                    note(
                        damage,
                        pos,
                        format!(
                            "record of {len} bytes exceeds the {}-byte limit; stopped",
                            options.max_chunk_bytes
                        ),
                    );
                    break;
                }
                body.resize(len as usize, 0);
                read_at(file, &path, body_start, &mut body)?;
                if opcode == op::MESSAGE {
                    let Some(h) = records::parse_message_header(&body) else {
                        note(
                            damage,
                            pos,
                            "message record shorter than its header; stopped".into(),
                        );
                        break;
                    };
                    if !state.channels.contains_key(&h.channel_id) {
                        note(
                            damage,
                            pos,
                            format!("message on undefined channel {}; stopped", h.channel_id),
                        );
                        break;
                    }
                    count(state, h.channel_id, h.log_time);
                    let span = loose.get_or_insert(Span {
                        file: index,
                        offset: pos,
                        len: 0,
                        start: h.log_time,
                        end: h.log_time,
                        kind: SpanKind::Loose,
                        channels: None,
                    });
                    span.start = span.start.min(h.log_time);
                    span.end = span.end.max(h.log_time);
                } else if let Err(e) = state.add_record(opcode, &body, pos) {
                    note(damage, pos, format!("{e}; stopped"));
                    break;
                }
                if let Some(span) = &mut loose {
                    span.len = next - span.offset;
                }
            }
            op::CHUNK => {
                if len > options.max_chunk_bytes {
                    note(
                        damage,
                        pos,
                        format!(
                            "chunk of {len} bytes exceeds the {}-byte limit; skipped",
                            options.max_chunk_bytes
                        ),
                    );
                    pos = next;
                    continue;
                }
                body.resize(len as usize, 0);
                read_at(file, &path, body_start, &mut body)?;
                match index_chunk(state, &body, pos, options, &mut decoder, &mut decoded) {
                    Ok(Some((start, end))) => spans.push(Span {
                        file: index,
                        offset: pos,
                        len: next - pos,
                        start,
                        end,
                        kind: SpanKind::Chunk,
                        channels: None,
                    }),
                    Ok(None) => {}
                    Err(reason) => note(damage, pos, format!("damaged chunk skipped: {reason}")),
                }
            }
            op::DATA_END | op::FOOTER => {
                clean_end = true;
                break;
            }
            _ => {}
        }
        pos = next;
    }
    if let Some(span) = loose.take() {
        spans.push(span);
    }
    if pos >= size && !clean_end {
        note(damage, size, "file ends without a data-end record (recording cut short?); every complete record recovered".into());
    }
    Ok(spans)
}

fn count(state: &mut FileState, channel: u16, log_time: u64) {
    *state.counts.entry(channel).or_insert(0) += 1;
    state.message_count += 1;
    state.start = state.start.min(log_time);
    state.end = state.end.max(log_time);
}

/// Decodes and checks one chunk during a scan, registering its schemas and channels and
/// counting its messages. Nothing is counted unless the whole chunk is sound. Returns the
/// chunk's log-time range, `None` for a chunk without messages.
fn index_chunk(
    state: &mut FileState,
    body: &[u8],
    pos: u64,
    options: &ReaderOptions,
    decoder: &mut Decoder,
    decoded: &mut Vec<u8>,
) -> Result<Option<(u64, u64)>, String> {
    let chunk = records::parse_chunk(body)?;
    let data = decode_chunk(&chunk, options, decoder, decoded)?;
    check_crc(data, chunk.crc, options)?;
    let mut scratch = state.clone();
    let mut seen = false;
    let (mut lo, mut hi) = (u64::MAX, 0);
    for item in RecordIter::new(data) {
        let (opcode, off, rec) =
            item.map_err(|(at, reason)| format!("inside chunk at {at}: {reason}"))?;
        if opcode == op::MESSAGE {
            let h = records::parse_message_header(rec).ok_or_else(|| {
                format!("inside chunk at {off}: message record shorter than its header")
            })?;
            if !scratch.channels.contains_key(&h.channel_id) {
                return Err(format!("message on undefined channel {}", h.channel_id));
            }
            count(&mut scratch, h.channel_id, h.log_time);
            lo = lo.min(h.log_time);
            hi = hi.max(h.log_time);
            seen = true;
        } else {
            scratch
                .add_record(opcode, rec, pos)
                .map_err(|e| e.to_string())?;
        }
    }
    *state = scratch;
    // The messages' own times, not the header's: in a file we must recover, the header is no
    // more trustworthy than the records it describes, and the range only orders the merge.
    Ok(seen.then_some((lo, hi)))
}

/// The chunk's records, decompressed into `out` when compressed (CRC not yet checked).
fn decode_chunk<'a>(
    chunk: &records::ChunkBody<'a>,
    options: &ReaderOptions,
    decoder: &mut Decoder,
    out: &'a mut Vec<u8>,
) -> Result<&'a [u8], String> {
    if chunk.uncompressed_size > options.max_chunk_bytes {
        return Err(format!(
            "chunk of {} bytes uncompressed exceeds the {}-byte limit",
            chunk.uncompressed_size, options.max_chunk_bytes
        ));
    }
    let data: &'a [u8] = if chunk.compression.is_empty() {
        if chunk.data.len() as u64 != chunk.uncompressed_size {
            return Err(format!(
                "uncompressed chunk holds {} bytes, its header says {}",
                chunk.data.len(),
                chunk.uncompressed_size
            ));
        }
        chunk.data
    } else {
        decoder.decompress(
            chunk.compression,
            chunk.data,
            chunk.uncompressed_size as usize,
            out,
        )?;
        out.as_slice()
    };
    Ok(data)
}

/// Checks a chunk's records against the CRC its writer stored (0: none stored).
fn check_crc(data: &[u8], stored: u32, options: &ReaderOptions) -> Result<(), String> {
    if options.verify_crc && stored != 0 {
        let actual = crc32fast::hash(data);
        if actual != stored {
            return Err(format!(
                "chunk CRC mismatch (stored {stored:08x}, computed {actual:08x})"
            ));
        }
    }
    Ok(())
}

/// The buffers of one loaded span.
#[derive(Default)]
struct SpanBuf {
    /// The compressed chunk record as read from the file (compressed chunks only).
    raw: Vec<u8>,
    /// The span's records: decompressed, or (uncompressed chunks, loose spans) the record as
    /// read. Messages large enough share it (see [`Payload`]); it is reused once none does.
    records: Arc<Vec<u8>>,
    /// The records' range within `records`.
    range: (usize, usize),
    /// CRC the chunk header stores for its records (0: none).
    crc: u32,
}

impl SpanBuf {
    fn records(&self) -> &[u8] {
        self.records.get(self.range.0..self.range.1).unwrap_or(&[])
    }
}

/// A chunk buffer for writing: the old one when no message holds it any more (its pages are
/// already mapped), else a fresh one.
fn unshared(records: &mut Arc<Vec<u8>>) -> &mut Vec<u8> {
    if Arc::get_mut(records).is_none() {
        *records = Arc::default();
    }
    // Unique now, so this never clones.
    Arc::make_mut(records)
}

/// Reads span `span` into `buf` and decompresses it; CRC and records are checked by the caller.
fn load_span(
    handle: &File,
    path: &Path,
    span: &Span,
    options: &ReaderOptions,
    decoder: &mut Decoder,
    buf: &mut SpanBuf,
) -> Result<(), BagError> {
    if read_span(handle, path, span, options, buf)? {
        decode_span(path, span.offset, options, decoder, buf)?;
    }
    Ok(())
}

/// Reads span `span` into `buf`: ready to use when uncompressed; `Ok(true)` when the chunk
/// still needs [`decode_span`].
fn read_span(
    handle: &File,
    path: &Path,
    span: &Span,
    options: &ReaderOptions,
    buf: &mut SpanBuf,
) -> Result<bool, BagError> {
    if span.len > options.max_chunk_bytes.saturating_add(RECORD_PREFIX as u64) {
        return Err(BagError::ChunkTooLarge {
            path: path.to_path_buf(),
            offset: span.offset,
            size: span.len,
            limit: options.max_chunk_bytes,
        });
    }
    let len = span.len as usize;
    buf.crc = 0;
    buf.range = (0, 0);
    if span.kind == SpanKind::Loose {
        let records = unshared(&mut buf.records);
        records.resize(len, 0);
        read_at(handle, path, span.offset, records)?;
        buf.range = (0, len);
        return Ok(false);
    }
    // A chunk: its header says whether the data needs decompressing (then the record goes to
    // `raw`) or can be used where it lies (then straight into `records`).
    let compressed = needs_decoding(handle, path, span)?;
    if compressed {
        buf.raw.resize(len, 0);
        read_at(handle, path, span.offset, &mut buf.raw)?;
        let chunk = parse_loaded(&buf.raw, path, span.offset, compressed)?;
        if chunk.uncompressed_size > options.max_chunk_bytes {
            return Err(BagError::corrupt(
                path,
                span.offset,
                format!(
                    "chunk of {} bytes uncompressed exceeds the {}-byte limit",
                    chunk.uncompressed_size, options.max_chunk_bytes
                ),
            ));
        }
    } else {
        let records = unshared(&mut buf.records);
        records.resize(len, 0);
        read_at(handle, path, span.offset, records)?;
        let chunk = parse_loaded(records, path, span.offset, compressed)?;
        decode_chunk(&chunk, options, &mut Decoder::default(), &mut Vec::new())
            .map_err(|r| BagError::corrupt(path, span.offset, r))?;
        buf.range = (RECORD_PREFIX + chunk.data_offset, len);
        buf.crc = chunk.crc;
    }
    Ok(compressed)
}

/// Whether span `span` is a compressed chunk, from its header alone.
fn needs_decoding(handle: &File, path: &Path, span: &Span) -> Result<bool, BagError> {
    if span.kind == SpanKind::Loose {
        return Ok(false);
    }
    let mut prefix = [0u8; RECORD_PREFIX + 8 + 8 + 8 + 4 + 4];
    if span.len < prefix.len() as u64 {
        return Err(BagError::corrupt(
            path,
            span.offset,
            format!(
                "chunk record of {} bytes is shorter than a chunk header",
                span.len
            ),
        ));
    }
    read_at(handle, path, span.offset, &mut prefix)?;
    let body_len = u64::from_le_bytes(prefix[1..9].try_into().unwrap_or([0; 8]));
    if prefix[0] != op::CHUNK || body_len != span.len - RECORD_PREFIX as u64 {
        return Err(BagError::corrupt(
            path,
            span.offset,
            "chunk index points at something that is not that chunk",
        ));
    }
    Ok(u32::from_le_bytes(prefix[RECORD_PREFIX + 28..].try_into().unwrap_or([0; 4])) != 0)
}

/// Decompresses the chunk [`read_span`] left in `buf.raw` into `buf.records`.
/// `offset` is the chunk's, for errors.
fn decode_span(
    path: &Path,
    offset: u64,
    options: &ReaderOptions,
    decoder: &mut Decoder,
    buf: &mut SpanBuf,
) -> Result<(), BagError> {
    let chunk = parse_loaded(&buf.raw, path, offset, true)?;
    let decoded = decode_chunk(&chunk, options, decoder, unshared(&mut buf.records))
        .map_err(|r| BagError::corrupt(path, offset, r))?;
    buf.range = (0, decoded.len());
    buf.crc = chunk.crc;
    Ok(())
}

/// The chunk record `raw` as read by [`load_span`], checked against what its header promised.
fn parse_loaded<'a>(
    raw: &'a [u8],
    path: &Path,
    offset: u64,
    compressed: bool,
) -> Result<records::ChunkBody<'a>, BagError> {
    let chunk = records::parse_chunk(raw.get(RECORD_PREFIX..).unwrap_or(&[]))
        .map_err(|r| BagError::corrupt(path, offset, r))?;
    if !matches!(chunk.compression, "" | "zstd" | "lz4") {
        return Err(BagError::UnsupportedCompression {
            path: path.to_path_buf(),
            offset,
            compression: chunk.compression.to_string(),
        });
    }
    if chunk.compression.is_empty() == compressed {
        return Err(BagError::corrupt(
            path,
            offset,
            "chunk header changed while it was read (file being rewritten?)",
        ));
    }
    Ok(chunk)
}

type Loaded = Result<SpanBuf, BagError>;

/// A span being read ahead.
enum Queued {
    /// Not compressed: read when its turn comes, so its bytes are still in cache for the CRC
    /// and the consumer.
    Unread(usize),
    /// Done: failed, or read and usable as it is.
    Ready(Loaded),
    /// Read, and being decompressed by this helper.
    Helper(usize),
}

/// One read-ahead helper: it decompresses the chunks it is sent, in the order sent.
struct Helper {
    /// File index, chunk offset, the chunk as read.
    jobs: Sender<(usize, u64, SpanBuf)>,
    decoded: Receiver<Loaded>,
    _thread: JoinHandle<()>,
}

/// Produces the spans, in order, either on the caller's thread or ahead of it.
///
/// Ahead, the caller's thread reads each chunk from the file and hands compressed ones to
/// helpers that only decompress, round robin: decompression is the one step that costs much
/// (the read of the compressed bytes and the CRC are a few percent of it), so one helper
/// decompresses without a pause and each more helper adds its speed again.
enum Loader {
    Inline {
        handles: Vec<File>,
        decoder: Decoder,
    },
    Ahead(Ahead),
}

struct Ahead {
    handles: Vec<File>,
    paths: Vec<PathBuf>,
    spans: Vec<Span>,
    options: ReaderOptions,
    helpers: Vec<Helper>,
    /// The spans after the last one handed out, up to `issued`: one more than there are
    /// helpers, so a helper finishing a chunk finds the next one waiting.
    queue: VecDeque<Queued>,
    /// The next span to read ahead.
    issued: usize,
    /// Helper of the next compressed span.
    turn: usize,
    /// Free buffers.
    pool: Vec<SpanBuf>,
}

impl Loader {
    fn new(
        handles: Vec<File>,
        paths: Vec<PathBuf>,
        spans: Vec<Span>,
        options: ReaderOptions,
    ) -> Self {
        let wanted = if !options.read_ahead || spans.len() < 2 {
            0
        } else if options.read_threads > 0 {
            // Each helper holds a chunk: a huge count would only hold memory.
            options.read_threads.min(MAX_READ_THREADS)
        } else {
            // The caller's own share (file reads, CRC) is a few percent of a core, so every
            // core can decompress.
            std::thread::available_parallelism()
                .map_or(1, std::num::NonZero::get)
                .clamp(1, 3)
        }
        .min(spans.len());
        let mut helpers = Vec::with_capacity(wanted);
        for index in 0..wanted {
            let (jobs, job_rx) = channel::<(usize, u64, SpanBuf)>();
            let (tx, decoded) = channel::<Loaded>();
            let (paths, options) = (paths.clone(), options.clone());
            let work = move || {
                let mut decoder = Decoder::default();
                for (file, offset, mut buf) in job_rx {
                    let path = paths.get(file).map_or(Path::new(""), PathBuf::as_path);
                    let result = decode_span(path, offset, &options, &mut decoder, &mut buf);
                    // The iterator was dropped: stop.
                    if tx.send(result.map(|()| buf)).is_err() {
                        return;
                    }
                }
            };
            match std::thread::Builder::new()
                .name(format!("bag-read-ahead-{index}"))
                .spawn(work)
            {
                Ok(thread) => helpers.push(Helper {
                    jobs,
                    decoded,
                    _thread: thread,
                }),
                Err(e) => {
                    tracing::warn!(error = %e, started = helpers.len(), "cannot start a read-ahead thread; using those started");
                    break;
                }
            }
        }
        if helpers.is_empty() {
            return Self::Inline {
                handles,
                decoder: Decoder::default(),
            };
        }
        let mut ahead = Ahead {
            handles,
            paths,
            spans,
            options,
            helpers,
            queue: VecDeque::new(),
            issued: 0,
            turn: 0,
            pool: Vec::new(),
        };
        for _ in 0..=ahead.helpers.len() {
            ahead.issue();
        }
        Self::Ahead(ahead)
    }

    /// Span `order` (loads are asked for in order 0, 1, 2, ...); `buf` is a free buffer to
    /// reuse.
    fn next(
        &mut self,
        order: usize,
        span: &Span,
        path: &Path,
        options: &ReaderOptions,
        mut buf: SpanBuf,
    ) -> Loaded {
        match self {
            Self::Inline { handles, decoder } => {
                let Some(handle) = handles.get(span.file) else {
                    return Err(BagError::io(
                        path,
                        std::io::Error::other("file handle unavailable"),
                    ));
                };
                load_span(handle, path, span, options, decoder, &mut buf).map(|()| buf)
            }
            Self::Ahead(ahead) => {
                debug_assert_eq!(order + ahead.queue.len(), ahead.issued);
                ahead.recycle(buf);
                let result = match ahead.queue.pop_front() {
                    Some(Queued::Unread(k)) => {
                        let mut buf = ahead.pool.pop().unwrap_or_default();
                        match (ahead.handles.get(span.file), ahead.spans.get(k)) {
                            (Some(handle), Some(s)) => {
                                read_span(handle, path, s, options, &mut buf).map(|_| buf)
                            }
                            _ => Err(BagError::io(
                                path,
                                std::io::Error::other("file handle unavailable"),
                            )),
                        }
                    }
                    Some(Queued::Ready(result)) => result,
                    Some(Queued::Helper(h)) => {
                        ahead.helpers[h].decoded.recv().unwrap_or_else(|_| {
                            Err(BagError::io(
                                path,
                                std::io::Error::other("read-ahead thread ended early"),
                            ))
                        })
                    }
                    None => Err(BagError::io(
                        path,
                        std::io::Error::other(format!("span {order} was not read ahead")),
                    )),
                };
                ahead.issue();
                result
            }
        }
    }
}

impl Ahead {
    /// Keeps a free buffer for the next read (two at most: more would only hold memory).
    fn recycle(&mut self, buf: SpanBuf) {
        if self.pool.len() < 2 && (buf.raw.capacity() > 0 || buf.records.capacity() > 0) {
            self.pool.push(buf);
        }
    }

    /// Reads the next span ahead and passes it to a helper when compressed; an uncompressed
    /// one only has its header checked.
    fn issue(&mut self) {
        let k = self.issued;
        let Some(span) = self.spans.get(k) else {
            return;
        };
        self.issued += 1;
        let (Some(handle), Some(path)) = (self.handles.get(span.file), self.paths.get(span.file))
        else {
            self.queue.push_back(Queued::Ready(Err(BagError::io(
                "",
                std::io::Error::other(format!("span {k} names no open file")),
            ))));
            return;
        };
        let queued = match needs_decoding(handle, path, span) {
            Ok(false) => Queued::Unread(k),
            Ok(true) => {
                let mut buf = self.pool.pop().unwrap_or_default();
                match read_span(handle, path, span, &self.options, &mut buf) {
                    Ok(true) => {
                        let h = self.turn % self.helpers.len();
                        self.turn += 1;
                        match self.helpers[h].jobs.send((span.file, span.offset, buf)) {
                            Ok(()) => Queued::Helper(h),
                            Err(_) => Queued::Ready(Err(BagError::io(
                                path,
                                std::io::Error::other("read-ahead thread ended early"),
                            ))),
                        }
                    }
                    // The file changed between the two reads; `read_span` made it usable.
                    Ok(false) => Queued::Ready(Ok(buf)),
                    Err(e) => Queued::Ready(Err(e)),
                }
            }
            Err(e) => Queued::Ready(Err(e)),
        };
        self.queue.push_back(queued);
    }
}

struct Slot {
    file: usize,
    buf: SpanBuf,
    remaining: usize,
}

#[derive(PartialEq, Eq, PartialOrd, Ord)]
struct Pending {
    log_time: u64,
    span_order: usize,
    position: usize,
    slot: usize,
    channel: u16,
    body_len: usize,
}

/// Messages in log-time order; see [`BagReader::messages`]. After an error in one chunk the
/// iterator goes on with the next one, so stop at the first `Err` if partial data is useless.
pub struct MessageIter {
    files: Vec<FileState>,
    loader: Loader,
    options: ReaderOptions,
    filter: Option<HashSet<String>>,
    spans: Vec<Span>,
    next_span: usize,
    slots: Vec<Slot>,
    free_slots: Vec<usize>,
    heap: BinaryHeap<Reverse<Pending>>,
}

impl MessageIter {
    fn load(&mut self, order: usize) -> Result<(), BagError> {
        let span = self.spans[order].clone();
        let path = self.files[span.file].path.clone();
        let slot_idx = match self.free_slots.pop() {
            Some(i) => i,
            None => {
                self.slots.push(Slot {
                    file: 0,
                    buf: SpanBuf::default(),
                    remaining: 0,
                });
                self.slots.len() - 1
            }
        };
        let old = std::mem::take(&mut self.slots[slot_idx].buf);
        let result = match self.loader.next(order, &span, &path, &self.options, old) {
            Ok(buf) => {
                let slot = &mut self.slots[slot_idx];
                slot.buf = buf;
                slot.file = span.file;
                slot.remaining = 0;
                self.index_slot(slot_idx, &span, order, &path)
            }
            Err(e) => Err(e),
        };
        if result.is_err() || self.slots[slot_idx].remaining == 0 {
            self.free_slots.push(slot_idx);
        }
        result
    }

    /// Checks the CRC, then queues the span's messages; registers schemas and channels defined
    /// inside it.
    fn index_slot(
        &mut self,
        slot_idx: usize,
        span: &Span,
        order: usize,
        path: &Path,
    ) -> Result<(), BagError> {
        let slot = &self.slots[slot_idx];
        check_crc(slot.buf.records(), slot.buf.crc, &self.options)
            .map_err(|r| BagError::corrupt(path, span.offset, r))?;
        let file = &mut self.files[span.file];
        let mut pending = Vec::new();
        for item in RecordIter::new(slot.buf.records()) {
            let (opcode, off, rec) = item.map_err(|(at, reason)| {
                BagError::corrupt(path, span.offset, format!("inside chunk at {at}: {reason}"))
            })?;
            if opcode != op::MESSAGE {
                file.add_record(opcode, rec, span.offset)?;
                continue;
            }
            let h = records::parse_message_header(rec).ok_or_else(|| {
                BagError::corrupt(
                    path,
                    span.offset,
                    format!("inside chunk at {off}: message record shorter than its header"),
                )
            })?;
            let Some(ch) = file.channels.get(&h.channel_id) else {
                return Err(BagError::UnknownChannel {
                    path: path.to_path_buf(),
                    offset: span.offset,
                    channel_id: h.channel_id,
                });
            };
            if self.filter.as_ref().is_some_and(|f| !f.contains(&ch.topic)) {
                continue;
            }
            pending.push(Pending {
                log_time: h.log_time,
                span_order: order,
                position: off,
                slot: slot_idx,
                channel: h.channel_id,
                body_len: rec.len(),
            });
        }
        self.slots[slot_idx].remaining = pending.len();
        self.heap.extend(pending.into_iter().map(Reverse));
        Ok(())
    }

    fn take(&mut self, p: Pending) -> Result<RawMessage, BagError> {
        let slot = &mut self.slots[p.slot];
        let file = &self.files[slot.file];
        let body = slot
            .buf
            .records()
            .get(p.position..p.position + p.body_len)
            .unwrap_or(&[]);
        let h = records::parse_message_header(body)
            .ok_or_else(|| BagError::corrupt(&file.path, 0, "message vanished from its chunk"))?;
        let ch = file
            .channels
            .get(&p.channel)
            .ok_or_else(|| BagError::UnknownChannel {
                path: file.path.clone(),
                offset: 0,
                channel_id: p.channel,
            })?;
        let payload = &body[MESSAGE_HEADER..];
        let records = slot.buf.records();
        // Large messages (an image frame) share the chunk; small ones are copied so a held
        // `/tf` does not pin a chunk of images.
        let start = slot.buf.range.0 + p.position + MESSAGE_HEADER;
        let data = if payload.len().saturating_mul(SHARE_DIVISOR) >= records.len() {
            Payload::shared(&slot.buf.records, start..start + payload.len())
        } else {
            None
        }
        .unwrap_or_else(|| Payload::from(payload));
        let msg = RawMessage {
            topic: ch.topic.clone(),
            type_name: ch.type_name.clone(),
            log_time: h.log_time,
            publish_time: h.publish_time,
            data,
        };
        slot.remaining -= 1;
        if slot.remaining == 0 {
            self.free_slots.push(p.slot);
        }
        Ok(msg)
    }
}

impl Iterator for MessageIter {
    type Item = Result<RawMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let must_load = self.next_span < self.spans.len()
                && self
                    .heap
                    .peek()
                    .is_none_or(|Reverse(top)| self.spans[self.next_span].start <= top.log_time);
            if must_load {
                let order = self.next_span;
                self.next_span += 1;
                if let Err(e) = self.load(order) {
                    return Some(Err(e));
                }
                continue;
            }
            let Reverse(p) = self.heap.pop()?;
            return Some(self.take(p));
        }
    }
}

#[cfg(test)]
mod tests;
