use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use skytrack_msgs::RosMessage;

use crate::BagError;
use crate::metadata::{
    BagMetadata, FileMetadata, METADATA_VERSION, Nanoseconds, NanosecondsSinceEpoch, Qos,
    TopicMetadata, TopicWithCount,
};

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// zstd (the default).
    Zstd,
    /// lz4: faster than zstd, larger chunks.
    Lz4,
    /// Uncompressed chunks; the reader then slices messages without decompressing.
    None,
}

/// Writer settings.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// How each chunk is compressed.
    pub compression: Compression,
    /// zstd/lz4 level; 0 is the library default.
    pub compression_level: u32,
    /// Target uncompressed chunk size; a chunk also closes at every flush.
    pub chunk_size: u64,
    /// Longest a written message waits in memory before its chunk is closed and handed to the
    /// OS, so at most this much is lost when the process is killed.
    pub flush_interval: Duration,
    /// `ros_distro` recorded in metadata.yaml.
    pub ros_distro: String,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            compression_level: 0,
            chunk_size: 4 << 20,
            flush_interval: Duration::from_millis(500),
            ros_distro: String::new(),
        }
    }
}

struct Topic {
    channel_id: u16,
    type_name: String,
    count: u64,
    sequence: u32,
}

struct State {
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    topics: BTreeMap<String, Topic>,
    schemas: HashMap<String, u16>,
    oldest_unflushed: Option<Instant>,
    start: u64,
    end: u64,
    count: u64,
    metadata_dirty: bool,
    flush_error: Option<String>,
}

struct Shared {
    state: Mutex<State>,
    stop: Mutex<bool>,
    wake: Condvar,
    mcap_path: PathBuf,
    /// The bag directory, when writing one.
    dir: Option<PathBuf>,
    options: WriterOptions,
}

/// Writes a rosbag2 bag: a bare `.mcap` file when the path ends in `.mcap`, else a directory
/// holding `<name>_0.mcap` and `metadata.yaml`.
pub struct BagWriter {
    shared: Arc<Shared>,
    flusher: Option<JoinHandle<()>>,
    encode_buf: Vec<u8>,
    finished: bool,
}

fn lock(m: &Mutex<State>) -> MutexGuard<'_, State> {
    // A panic while holding the lock cannot leave the MCAP writer half-updated in a way that
    // matters more than losing the bag, so keep going with the data we have.
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl BagWriter {
    /// Creates the `.mcap` file (and, for a directory bag, the directory, which must not exist
    /// yet, and a provisional `metadata.yaml`), writes the MCAP header at once and starts the
    /// background flush thread.
    pub fn create(path: impl AsRef<Path>, options: WriterOptions) -> Result<Self, BagError> {
        let path = path.as_ref();
        let (mcap_path, dir) = if path.extension().is_some_and(|e| e == "mcap") {
            (path.to_path_buf(), None)
        } else {
            if path.exists() {
                return Err(BagError::io(
                    path,
                    std::io::Error::new(
                        std::io::ErrorKind::AlreadyExists,
                        "bag directory already exists",
                    ),
                ));
            }
            std::fs::create_dir_all(path).map_err(|e| BagError::io(path, e))?;
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "bag".into());
            (
                path.join(format!("{name}_0.mcap")),
                Some(path.to_path_buf()),
            )
        };
        let file = File::create(&mcap_path).map_err(|e| BagError::io(&mcap_path, e))?;
        let compression = match options.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("skytrack-bag ", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .compression_level(options.compression_level)
            .chunk_size(Some(options.chunk_size))
            // Buffer each chunk and write it whole: a killed writer then leaves whole records
            // followed by at most one cut record, never a chunk with a placeholder header.
            .disable_seeking(true)
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|source| BagError::Mcap {
                path: mcap_path.clone(),
                source,
            })?;
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                mcap: Some(mcap),
                topics: BTreeMap::new(),
                schemas: HashMap::new(),
                oldest_unflushed: None,
                start: u64::MAX,
                end: 0,
                count: 0,
                metadata_dirty: false,
                flush_error: None,
            }),
            stop: Mutex::new(false),
            wake: Condvar::new(),
            mcap_path,
            dir,
            options,
        });
        {
            let mut state = lock(&shared.state);
            // The header must reach the file now, so even a bag killed before its first flush
            // is recognisable as MCAP.
            if let Some(m) = state.mcap.as_mut() {
                m.flush().map_err(|source| BagError::Mcap {
                    path: shared.mcap_path.clone(),
                    source,
                })?;
            }
            shared.write_metadata(&mut state)?;
        }
        let flusher = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name("bag-flush".into())
                .spawn(move || shared.flush_loop())
        };
        let flusher = match flusher {
            Ok(h) => Some(h),
            Err(e) => {
                tracing::warn!(error = %e, "cannot start the bag flush thread; flushing only on write");
                None
            }
        };
        Ok(Self {
            shared,
            flusher,
            encode_buf: Vec::new(),
            finished: false,
        })
    }

    /// The `.mcap` file being written.
    pub fn mcap_path(&self) -> &Path {
        &self.shared.mcap_path
    }

    /// Serializes `msg` as CDR and writes it on `topic`.
    pub fn write<T: RosMessage>(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        msg: &T,
    ) -> Result<(), BagError> {
        skytrack_msgs::encode_into(msg, &mut self.encode_buf).map_err(|source| {
            BagError::Encode {
                topic: topic.to_string(),
                source,
            }
        })?;
        let cdr = std::mem::take(&mut self.encode_buf);
        let known = lock(&self.shared.state).topics.contains_key(topic);
        let schema = if known {
            String::new()
        } else {
            T::schema_text()
        };
        let result =
            self.write_raw_with_times(topic, T::TYPE_NAME, &schema, log_time_ns, log_time_ns, &cdr);
        self.encode_buf = cdr;
        result
    }

    /// Writes an already-serialized CDR message; `schema_text` is only used the first time
    /// `topic` is seen. Publish time is the log time.
    pub fn write_raw(
        &mut self,
        topic: &str,
        type_name: &str,
        schema_text: &str,
        log_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        self.write_raw_with_times(topic, type_name, schema_text, log_time_ns, log_time_ns, cdr)
    }

    /// Like [`Self::write_raw`] with a separate publish time (to copy messages through).
    pub fn write_raw_with_times(
        &mut self,
        topic: &str,
        type_name: &str,
        schema_text: &str,
        log_time_ns: u64,
        publish_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        let shared = &self.shared;
        let mut state = lock(&shared.state);
        if let Some(reason) = state.flush_error.take() {
            return Err(BagError::FlushFailed {
                path: shared.mcap_path.clone(),
                reason,
            });
        }
        let st = &mut *state;
        let Some(mcap) = st.mcap.as_mut() else {
            return Err(BagError::FlushFailed {
                path: shared.mcap_path.clone(),
                reason: "writer already closed".into(),
            });
        };
        let map_err = |source| BagError::Mcap {
            path: shared.mcap_path.clone(),
            source,
        };
        let topic_entry = match st.topics.get_mut(topic) {
            Some(t) => {
                if t.type_name != type_name {
                    return Err(BagError::TopicTypeConflict {
                        topic: topic.to_string(),
                        existing: t.type_name.clone(),
                        new: type_name.to_string(),
                    });
                }
                t
            }
            None => {
                let schema_id = match st.schemas.get(type_name) {
                    Some(id) => *id,
                    None => {
                        let id = mcap
                            .add_schema(type_name, "ros2msg", schema_text.as_bytes())
                            .map_err(map_err)?;
                        st.schemas.insert(type_name.to_string(), id);
                        id
                    }
                };
                let qos = serde_yaml::to_string(&vec![Qos::for_topic(topic)]).unwrap_or_default();
                let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos)]);
                let channel_id = mcap
                    .add_channel(schema_id, topic, "cdr", &metadata)
                    .map_err(map_err)?;
                st.metadata_dirty = true;
                st.topics.entry(topic.to_string()).or_insert(Topic {
                    channel_id,
                    type_name: type_name.to_string(),
                    count: 0,
                    sequence: 0,
                })
            }
        };
        topic_entry.sequence = topic_entry.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: topic_entry.channel_id,
            sequence: topic_entry.sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        mcap.write_to_known_channel(&header, cdr).map_err(map_err)?;
        topic_entry.count += 1;
        st.count += 1;
        st.start = st.start.min(log_time_ns);
        st.end = st.end.max(log_time_ns);
        st.metadata_dirty = true;
        let now = Instant::now();
        let oldest = *st.oldest_unflushed.get_or_insert(now);
        if now.duration_since(oldest) >= shared.options.flush_interval {
            shared.flush_locked(&mut state)?;
        }
        Ok(())
    }

    /// Closes the open chunk and hands it to the OS now.
    pub fn flush(&mut self) -> Result<(), BagError> {
        let mut state = lock(&self.shared.state);
        self.shared.flush_locked(&mut state)
    }

    /// Writes the summary and footer and, for a directory, the final metadata.yaml.
    pub fn finish(mut self) -> Result<(), BagError> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<(), BagError> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        *self.shared.stop.lock().unwrap_or_else(|p| p.into_inner()) = true;
        self.shared.wake.notify_all();
        if let Some(h) = self.flusher.take() {
            let _ = h.join();
        }
        let shared = &self.shared;
        let mut state = lock(&shared.state);
        let Some(mut mcap) = state.mcap.take() else {
            return Ok(());
        };
        let path = shared.mcap_path.clone();
        mcap.finish().map_err(|source| BagError::Mcap {
            path: path.clone(),
            source,
        })?;
        let mut out = mcap.into_inner();
        std::io::Write::flush(&mut out).map_err(|e| BagError::io(&path, e))?;
        out.get_ref()
            .sync_all()
            .map_err(|e| BagError::io(&path, e))?;
        drop(out);
        state.metadata_dirty = true;
        shared.write_metadata(&mut state)
    }
}

impl Shared {
    fn flush_loop(&self) {
        let tick = (self.options.flush_interval / 4).max(Duration::from_millis(10));
        let mut stop = self.stop.lock().unwrap_or_else(|p| p.into_inner());
        while !*stop {
            let (guard, _) = self
                .wake
                .wait_timeout(stop, tick)
                .unwrap_or_else(|p| p.into_inner());
            stop = guard;
            if *stop {
                break;
            }
            let mut state = lock(&self.state);
            let due = state
                .oldest_unflushed
                .is_some_and(|t| t.elapsed() >= self.options.flush_interval / 2);
            if due
                && state.flush_error.is_none()
                && let Err(e) = self.flush_locked(&mut state)
            {
                tracing::error!(path = %self.mcap_path.display(), error = %e, "bag flush failed");
                state.flush_error = Some(e.to_string());
            }
        }
    }

    fn flush_locked(&self, state: &mut State) -> Result<(), BagError> {
        if let Some(mcap) = state.mcap.as_mut() {
            mcap.flush().map_err(|source| BagError::Mcap {
                path: self.mcap_path.clone(),
                source,
            })?;
        }
        state.oldest_unflushed = None;
        if state.metadata_dirty {
            self.write_metadata(state)
        } else {
            Ok(())
        }
    }

    fn write_metadata(&self, state: &mut State) -> Result<(), BagError> {
        let Some(dir) = &self.dir else {
            return Ok(());
        };
        let file_name = self
            .mcap_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let (start, duration) = if state.count > 0 {
            (state.start, state.end - state.start)
        } else {
            (0, 0)
        };
        let meta = BagMetadata {
            version: METADATA_VERSION,
            storage_identifier: "mcap".into(),
            relative_file_paths: vec![file_name.clone()],
            duration: Nanoseconds {
                nanoseconds: duration,
            },
            starting_time: NanosecondsSinceEpoch {
                nanoseconds_since_epoch: start,
            },
            message_count: state.count,
            topics_with_message_count: state
                .topics
                .iter()
                .map(|(name, t)| TopicWithCount {
                    message_count: t.count,
                    topic_metadata: TopicMetadata {
                        name: name.clone(),
                        type_name: t.type_name.clone(),
                        serialization_format: "cdr".into(),
                        offered_qos_profiles: serde_yaml::to_value(vec![Qos::for_topic(name)])
                            .unwrap_or_default(),
                        type_description_hash: String::new(),
                    },
                })
                .collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
            files: vec![FileMetadata {
                path: file_name,
                starting_time: NanosecondsSinceEpoch {
                    nanoseconds_since_epoch: start,
                },
                duration: Nanoseconds {
                    nanoseconds: duration,
                },
                message_count: state.count,
            }],
            custom_data: None,
            ros_distro: self.options.ros_distro.clone(),
        };
        state.metadata_dirty = false;
        meta.write(dir)
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if let Err(e) = self.finish_inner() {
            tracing::error!(path = %self.shared.mcap_path.display(), error = %e, "finishing the bag on drop failed");
        }
    }
}
