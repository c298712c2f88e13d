//! The summary section: found through the footer, its CRC checked, parsed into the schemas,
//! channels, chunk indexes and statistics the reader uses instead of walking the file.

use std::fs::File;
use std::path::Path;

use super::ReaderOptions;
use super::chunk::{Span, SpanKind};
use super::file::{FileState, read_at};
use crate::records::{self, MAGIC, RECORD_PREFIX, RecordIter, op};

/// What the reader keeps of a file's summary section.
pub(super) struct Summary {
    schemas: Vec<records::SchemaRec>,
    channels: Vec<records::ChannelRec>,
    chunks: Vec<records::ChunkIndexRec>,
    stats: Option<records::StatisticsRec>,
}

/// Footer record (opcode, length, summary_start, summary_offset_start, crc) and end magic.
const FOOTER_TAIL: u64 = 1 + 8 + 20 + 8;

/// The footer's fields the reader uses.
struct Footer {
    /// Byte where the footer record starts (the summary ends there).
    start: u64,
    /// Byte where the summary starts; 0 when the file has none.
    summary_start: u64,
    /// CRC of the summary and the footer up to the CRC field; 0 when none was stored.
    summary_crc: u32,
    /// The footer record and end magic as read, for the CRC.
    tail: [u8; FOOTER_TAIL as usize],
}

/// Reads the summary the footer points at, checking its CRC; `Ok(None)` for a file written
/// without one, `Err` (a reason) when there is no footer or the summary is damaged.
pub(super) fn read_summary(
    file: &mut File,
    path: &Path,
    size: u64,
    options: &ReaderOptions,
) -> Result<Option<Summary>, String> {
    let footer = read_footer(file, path, size)?;
    if footer.summary_start == 0 {
        return Ok(None);
    }
    let summary_start = footer.summary_start;
    if summary_start < 8 || summary_start > footer.start {
        return Err(format!(
            "footer puts the summary at byte {summary_start}, outside the file"
        ));
    }
    let len = footer.start - summary_start;
    if len > options.max_chunk_bytes {
        return Err(format!(
            "summary of {len} bytes exceeds the {}-byte limit",
            options.max_chunk_bytes
        ));
    }
    let mut buf = vec![0u8; len as usize];
    read_at(file, path, summary_start, &mut buf).map_err(|e| e.to_string())?;
    check_summary_crc(&buf, &footer)?;
    parse_summary(&buf, summary_start).map(Some)
}

/// Reads and checks the footer record at the end of a file of `size` bytes.
fn read_footer(file: &File, path: &Path, size: u64) -> Result<Footer, String> {
    if size < 8 + FOOTER_TAIL {
        return Err("file too short for a footer (cut short?)".into());
    }
    let start = size - FOOTER_TAIL;
    let mut tail = [0u8; FOOTER_TAIL as usize];
    read_at(file, path, start, &mut tail).map_err(|e| e.to_string())?;
    let le64 = |b: &[u8]| u64::from_le_bytes(b.try_into().unwrap_or([0; 8]));
    if &tail[29..] != MAGIC || tail[0] != op::FOOTER || le64(&tail[1..9]) != 20 {
        return Err("no footer at the end of the file (recording cut short?)".into());
    }
    Ok(Footer {
        start,
        summary_start: le64(&tail[9..17]),
        summary_crc: u32::from_le_bytes(tail[25..29].try_into().unwrap_or([0; 4])),
        tail,
    })
}

/// Checks the summary bytes against the CRC the footer stores (0: none stored).
fn check_summary_crc(summary: &[u8], footer: &Footer) -> Result<(), String> {
    let stored_crc = footer.summary_crc;
    if stored_crc != 0 {
        // The CRC covers the summary and the footer up to (not including) the CRC field.
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(summary);
        hasher.update(&footer.tail[..25]);
        let actual = hasher.finalize();
        if actual != stored_crc {
            return Err(format!(
                "summary CRC mismatch (stored {stored_crc:08x}, computed {actual:08x})"
            ));
        }
    }
    Ok(())
}

/// Parses the summary section `buf`, read from byte `summary_start` (for errors).
fn parse_summary(buf: &[u8], summary_start: u64) -> Result<Summary, String> {
    let mut summary = Summary {
        schemas: Vec::new(),
        channels: Vec::new(),
        chunks: Vec::new(),
        stats: None,
    };
    for item in RecordIter::new(buf) {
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
    Ok(summary)
}

/// Fills `state` from the summary of file `index` and returns its chunks as spans; `Err` (a
/// reason) when the summary contradicts itself or the file, and the file must be scanned.
pub(super) fn spans_from_summary(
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
    summary
        .chunks
        .into_iter()
        .map(|ci| chunk_span(index, state.size, ci))
        .collect()
}

/// The span of the chunk a chunk index describes, checked to lie inside a file of `size` bytes.
fn chunk_span(index: usize, size: u64, ci: records::ChunkIndexRec) -> Result<Span, String> {
    let end = ci.chunk_start_offset.checked_add(ci.chunk_length);
    if ci.chunk_start_offset < 8
        || end.is_none_or(|e| e > size)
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
    Ok(Span {
        file: index,
        offset: ci.chunk_start_offset,
        len: ci.chunk_length,
        start: ci.start,
        end: ci.end,
        kind: SpanKind::Chunk,
        channels: (!ci.channels.is_empty()).then_some(ci.channels),
    })
}
