//! Recovery of a file without a usable summary (a recording that was killed, a damaged
//! footer): one walk over its records at open rebuilds the channel table, the counts and the
//! span list, and what could not be recovered is listed as [`Damage`].

use std::fs::File;
use std::path::PathBuf;

use super::ReaderOptions;
use super::chunk::{Span, SpanKind, index_chunk};
use super::file::{FileState, read_at};
use crate::BagError;
use crate::records::{self, Decoder, RECORD_PREFIX, op};

/// Where a file was found damaged and what was done about it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// The damaged `.mcap` file.
    pub path: PathBuf,
    /// Byte offset of the damaged record (0 when the summary was unusable, the file size when
    /// it could not be read).
    pub offset: u64,
    /// What was wrong and what the reader did instead (scanned, skipped a chunk, stopped).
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

/// Walks a file without a usable summary record by record, rebuilding its channel table,
/// counts and chunk list. Stops at the first record that cannot be framed (a cut or garbled
/// length); a chunk whose content is damaged is skipped and the walk goes on.
pub(super) fn scan(
    index: usize,
    state: &mut FileState,
    file: &File,
    options: &ReaderOptions,
    damage: &mut Vec<Damage>,
) -> Result<Vec<Span>, BagError> {
    let size = state.size;
    let mut walk = Walk {
        index,
        path: state.path.clone(),
        state,
        file,
        options,
        damage,
        spans: Vec::new(),
        loose: None,
        body: Vec::new(),
        decoded: Vec::new(),
        decoder: Decoder::default(),
    };
    let mut pos = 8u64;
    let mut clean_end = false;
    while pos < size {
        let Some(record) = walk.frame(pos)? else {
            break;
        };
        if !record.may_run_loose() {
            walk.end_loose_run();
        }
        match walk.take(&record)? {
            Next::Record => pos = record.next(),
            Next::Stop => break,
            Next::DataEnd => {
                clean_end = true;
                break;
            }
        }
    }
    walk.end_loose_run();
    if pos >= size && !clean_end {
        walk.note(size, "file ends without a data-end record (recording cut short?); every complete record recovered".into());
    }
    Ok(walk.spans)
}

/// A record whose prefix was read and whose body lies inside the file.
struct Framed {
    /// Where the record starts.
    pos: u64,
    opcode: u8,
    /// Body length.
    len: u64,
}

impl Framed {
    fn body_start(&self) -> u64 {
        self.pos + RECORD_PREFIX as u64
    }

    /// Where the next record starts.
    fn next(&self) -> u64 {
        self.body_start() + self.len
    }

    /// Whether a run of loose messages goes on over this record: messages and the schema and
    /// channel records they need; anything else ends the run.
    fn may_run_loose(&self) -> bool {
        matches!(self.opcode, op::MESSAGE | op::SCHEMA | op::CHANNEL)
    }
}

/// What the walk does after a record.
enum Next {
    /// Go on with the next record.
    Record,
    /// Stop here: the walk cannot go on past this record.
    Stop,
    /// The data section ended cleanly.
    DataEnd,
}

/// The state of one scan.
struct Walk<'a> {
    /// The file's index in its bag.
    index: usize,
    path: PathBuf,
    state: &'a mut FileState,
    file: &'a File,
    options: &'a ReaderOptions,
    damage: &'a mut Vec<Damage>,
    spans: Vec<Span>,
    /// The run of top-level messages being walked, if any.
    loose: Option<Span>,
    /// A top-level record's or a chunk's body as read.
    body: Vec<u8>,
    /// A decompressed chunk.
    decoded: Vec<u8>,
    decoder: Decoder,
}

impl Walk<'_> {
    fn note(&mut self, offset: u64, reason: String) {
        self.damage.push(Damage {
            path: self.path.clone(),
            offset,
            reason,
        });
    }

    /// Reads the prefix of the record at `pos`; `None` (damage noted) when it cannot be
    /// framed: cut short, an unknown opcode, or a length past the end of the file.
    fn frame(&mut self, pos: u64) -> Result<Option<Framed>, BagError> {
        let size = self.state.size;
        if size - pos < RECORD_PREFIX as u64 {
            self.note(
                pos,
                format!(
                    "file ends {} bytes into a record header (cut short); recovered everything before",
                    size - pos
                ),
            );
            return Ok(None);
        }
        let mut prefix = [0u8; RECORD_PREFIX];
        read_at(self.file, &self.path, pos, &mut prefix)?;
        let opcode = prefix[0];
        let len = u64::from_le_bytes(prefix[1..9].try_into().unwrap_or([0; 8]));
        let record = Framed { pos, opcode, len };
        if opcode == 0 || (opcode > op::LAST_DEFINED && opcode < op::PRIVATE_START) {
            self.note(
                pos,
                format!(
                    "unknown record opcode 0x{opcode:02x}; stopped, recovered everything before"
                ),
            );
            return Ok(None);
        }
        if len > size - record.body_start() {
            self.note(
                pos,
                format!(
                    "record 0x{opcode:02x} of {len} bytes runs past the end of the file (cut short); recovered everything before"
                ),
            );
            return Ok(None);
        }
        Ok(Some(record))
    }

    /// Closes the run of loose messages being walked, if any.
    fn end_loose_run(&mut self) {
        if let Some(span) = self.loose.take() {
            self.spans.push(span);
        }
    }

    /// Takes in one framed record.
    fn take(&mut self, record: &Framed) -> Result<Next, BagError> {
        match record.opcode {
            op::SCHEMA | op::CHANNEL | op::MESSAGE => self.top_level(record),
            op::CHUNK => self.chunk(record),
            op::DATA_END | op::FOOTER => Ok(Next::DataEnd),
            _ => Ok(Next::Record),
        }
    }

    /// A schema, channel or message record outside chunks.
    fn top_level(&mut self, record: &Framed) -> Result<Next, BagError> {
        let pos = record.pos;
        if record.len > self.options.max_chunk_bytes {
            let reason = format!(
                "record of {} bytes exceeds the {}-byte limit; stopped",
                record.len, self.options.max_chunk_bytes
            );
            self.note(pos, reason);
            return Ok(Next::Stop);
        }
        self.body.resize(record.len as usize, 0);
        read_at(self.file, &self.path, record.body_start(), &mut self.body)?;
        if record.opcode == op::MESSAGE {
            if let Next::Stop = self.loose_message(pos) {
                return Ok(Next::Stop);
            }
        } else if let Err(e) = self.state.add_record(record.opcode, &self.body, pos) {
            self.note(pos, format!("{e}; stopped"));
            return Ok(Next::Stop);
        }
        if let Some(span) = &mut self.loose {
            span.len = record.next() - span.offset;
        }
        Ok(Next::Record)
    }

    /// Counts the message in `self.body` (its record at `pos`) and adds it to the run of loose
    /// messages, starting one if needed.
    fn loose_message(&mut self, pos: u64) -> Next {
        let Some(h) = records::parse_message_header(&self.body) else {
            self.note(
                pos,
                "message record shorter than its header; stopped".into(),
            );
            return Next::Stop;
        };
        if !self.state.channels.contains_key(&h.channel_id) {
            self.note(
                pos,
                format!("message on undefined channel {}; stopped", h.channel_id),
            );
            return Next::Stop;
        }
        self.state.count(h.channel_id, h.log_time);
        let span = self.loose.get_or_insert(Span {
            file: self.index,
            offset: pos,
            len: 0,
            start: h.log_time,
            end: h.log_time,
            kind: SpanKind::Loose,
            channels: None,
        });
        span.start = span.start.min(h.log_time);
        span.end = span.end.max(h.log_time);
        Next::Record
    }

    /// A chunk record: indexed when its content is sound, skipped (damage noted) when not.
    fn chunk(&mut self, record: &Framed) -> Result<Next, BagError> {
        let pos = record.pos;
        if record.len > self.options.max_chunk_bytes {
            let reason = format!(
                "chunk of {} bytes exceeds the {}-byte limit; skipped",
                record.len, self.options.max_chunk_bytes
            );
            self.note(pos, reason);
            return Ok(Next::Record);
        }
        self.body.resize(record.len as usize, 0);
        read_at(self.file, &self.path, record.body_start(), &mut self.body)?;
        match index_chunk(
            self.state,
            &self.body,
            pos,
            self.options,
            &mut self.decoder,
            &mut self.decoded,
        ) {
            Ok(Some((start, end))) => self.spans.push(Span {
                file: self.index,
                offset: pos,
                len: record.next() - pos,
                start,
                end,
                kind: SpanKind::Chunk,
                channels: None,
            }),
            Ok(None) => {}
            Err(reason) => self.note(pos, format!("damaged chunk skipped: {reason}")),
        }
        Ok(Next::Record)
    }
}
