//! A bag's files: which `.mcap` files a bag path names, opening one (through its summary, or
//! by a scan when it has none), positional reads, and what the reader keeps of each file.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use super::ReaderOptions;
use super::chunk::Span;
use super::recover::{self, Damage};
use super::summary;
use crate::BagError;
use crate::metadata::BagMetadata;
use crate::records::{self, MAGIC, op};

/// A channel as its file defines it.
#[derive(Debug, Clone)]
pub(super) struct ChannelInfo {
    pub(super) topic: String,
    pub(super) type_name: String,
    pub(super) encoding: String,
}

/// What the reader knows of one `.mcap` file: its schemas and channels (from the summary, or
/// rebuilt by a scan and completed by the chunks as they are read) and its message counts.
#[derive(Debug, Clone)]
pub(super) struct FileState {
    pub(super) path: PathBuf,
    pub(super) size: u64,
    pub(super) schemas: HashMap<u16, String>,
    /// `ros2msg` definition text by type name.
    pub(super) schema_texts: HashMap<String, String>,
    pub(super) channels: HashMap<u16, ChannelInfo>,
    pub(super) counts: BTreeMap<u16, u64>,
    pub(super) start: u64,
    pub(super) end: u64,
    pub(super) message_count: u64,
}

impl FileState {
    /// A file of `size` bytes whose tables are still empty.
    fn new(path: PathBuf, size: u64) -> Self {
        Self {
            path,
            size,
            schemas: HashMap::new(),
            schema_texts: HashMap::new(),
            channels: HashMap::new(),
            counts: BTreeMap::new(),
            start: u64::MAX,
            end: 0,
            message_count: 0,
        }
    }

    /// Forgets what an unusable summary put in the tables, so a scan starts from nothing.
    fn clear_tables(&mut self) {
        self.schemas.clear();
        self.schema_texts.clear();
        self.channels.clear();
        self.counts.clear();
        self.message_count = 0;
        self.start = u64::MAX;
        self.end = 0;
    }

    /// Registers a schema or channel record found at `offset`; other records are ignored.
    pub(super) fn add_record(
        &mut self,
        opcode: u8,
        body: &[u8],
        offset: u64,
    ) -> Result<(), BagError> {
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

    pub(super) fn add_schema(&mut self, schema: records::SchemaRec) {
        if let Some(text) = schema.ros2msg {
            self.schema_texts.entry(schema.name.clone()).or_insert(text);
        }
        self.schemas.insert(schema.id, schema.name);
    }

    /// Registers a channel; its schema must be defined already.
    pub(super) fn add_channel(&mut self, ch: records::ChannelRec) -> Result<(), String> {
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

    /// Counts one message found by a scan (a summary's statistics count them otherwise).
    pub(super) fn count(&mut self, channel: u16, log_time: u64) {
        *self.counts.entry(channel).or_insert(0) += 1;
        self.message_count += 1;
        self.start = self.start.min(log_time);
        self.end = self.end.max(log_time);
    }
}

/// One file, opened: its tables, its spans and the damage found on the way.
pub(super) struct OpenedFile {
    pub(super) state: FileState,
    pub(super) spans: Vec<Span>,
    pub(super) damage: Vec<Damage>,
}

/// Opens the file at `path`, the `index`th of its bag: through its summary when it has a usable
/// one, else by a scan (the reason noted as damage, as is whatever the scan could not recover).
pub(super) fn open_file(
    path: PathBuf,
    index: usize,
    options: &ReaderOptions,
) -> Result<OpenedFile, BagError> {
    let mut file = File::open(&path).map_err(|e| BagError::io(&path, e))?;
    let size = file.metadata().map_err(|e| BagError::io(&path, e))?.len();
    if size == 0 {
        return Err(BagError::Empty { path });
    }
    let mut magic = [0u8; 8];
    if size < 8 || file.read_exact(&mut magic).is_err() || &magic != MAGIC {
        return Err(BagError::NotMcap { path });
    }
    let mut state = FileState::new(path.clone(), size);
    let mut damage = Vec::new();
    match summary::read_summary(&mut file, &path, size, options) {
        Ok(Some(found)) => match summary::spans_from_summary(index, &mut state, found) {
            Ok(spans) => {
                return Ok(OpenedFile {
                    state,
                    spans,
                    damage,
                });
            }
            Err(reason) => {
                damage.push(Damage {
                    path: path.clone(),
                    offset: 0,
                    reason: format!("summary unusable ({reason}); scanned the file instead"),
                });
                state.clear_tables();
            }
        },
        Ok(None) => {}
        Err(e) => {
            damage.push(Damage {
                path: path.clone(),
                offset: size,
                reason: format!("no usable summary ({e}); scanned the file instead"),
            });
        }
    }
    let spans = recover::scan(index, &mut state, &file, options, &mut damage)?;
    Ok(OpenedFile {
        state,
        spans,
        damage,
    })
}

/// The `.mcap` files of a bag path, in order.
pub(super) fn bag_files(root: &Path) -> Result<Vec<PathBuf>, BagError> {
    let meta = std::fs::metadata(root).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => BagError::NotFound {
            path: root.to_path_buf(),
        },
        _ => BagError::io(root, e),
    })?;
    if !meta.is_dir() {
        return Ok(vec![root.to_path_buf()]);
    }
    match BagMetadata::read(root)? {
        Some(m) => files_listed(root, &m),
        None => files_found(root),
    }
}

/// The files `metadata.yaml` lists, each of which must exist.
fn files_listed(root: &Path, m: &BagMetadata) -> Result<Vec<PathBuf>, BagError> {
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
    Ok(out)
}

/// The `.mcap` files of a directory without `metadata.yaml` (a recording killed before
/// writing it), in rosbag2's split order.
fn files_found(root: &Path) -> Result<Vec<PathBuf>, BagError> {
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

/// Positional read (no shared file offset), so read-ahead helpers can share one handle.
pub(super) fn read_at(
    file: &File,
    path: &Path,
    offset: u64,
    buf: &mut [u8],
) -> Result<(), BagError> {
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
