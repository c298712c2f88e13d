//! Spans (a chunk record, or a run of records written outside chunks): reading one from its
//! file, decompressing it, checking its CRC, and indexing a chunk during a scan.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use super::ReaderOptions;
use super::file::{FileState, read_at};
use crate::BagError;
use crate::records::{self, Decoder, RECORD_PREFIX, RecordIter, op};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SpanKind {
    /// A chunk record.
    Chunk,
    /// A run of records written outside chunks.
    Loose,
}

/// A readable unit of a file: a chunk record, or a run of top-level message records.
#[derive(Debug, Clone)]
pub(super) struct Span {
    /// Index of the file in its bag.
    pub(super) file: usize,
    pub(super) offset: u64,
    pub(super) len: u64,
    /// Earliest log time in it (orders the merge).
    pub(super) start: u64,
    /// Latest log time in it.
    pub(super) end: u64,
    pub(super) kind: SpanKind,
    /// Channels with messages in it, when the chunk index says.
    pub(super) channels: Option<Vec<u16>>,
}

/// The buffers of one loaded span.
#[derive(Default)]
pub(super) struct SpanBuf {
    /// The compressed chunk record as read from the file (compressed chunks only).
    pub(super) raw: Vec<u8>,
    /// The span's records: decompressed, or (uncompressed chunks, loose spans) the record as
    /// read. Messages large enough share it (see [`crate::Payload`]); it is reused once none
    /// does.
    pub(super) records: Arc<Vec<u8>>,
    /// The records' range within `records`.
    pub(super) range: (usize, usize),
    /// CRC the chunk header stores for its records (0: none).
    pub(super) crc: u32,
}

impl SpanBuf {
    pub(super) fn records(&self) -> &[u8] {
        self.records.get(self.range.0..self.range.1).unwrap_or(&[])
    }
}

/// Decodes and checks one chunk during a scan, registering its schemas and channels and
/// counting its messages. Nothing is counted unless the whole chunk is sound. Returns the
/// chunk's log-time range, `None` for a chunk without messages.
pub(super) fn index_chunk(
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
            scratch.count(h.channel_id, h.log_time);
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
pub(super) fn check_crc(data: &[u8], stored: u32, options: &ReaderOptions) -> Result<(), String> {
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
pub(super) fn load_span(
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
pub(super) fn read_span(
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
pub(super) fn needs_decoding(handle: &File, path: &Path, span: &Span) -> Result<bool, BagError> {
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
pub(super) fn decode_span(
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
