//! The MCAP record layouts the reader needs, parsed by hand, plus chunk decompression.
//!
//! Why not `mcap::parse_record` / `SummaryReader`: their binrw parsers reserve whatever a string
//! or map length field says before reading it, so one flipped byte in a channel record asks for
//! gigabytes (found by `fuzz/bag_reader`). Here every length is checked against the bytes of
//! the record that holds it first.

use std::io::Read;

pub(crate) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// Opcode byte plus the u64 record length.
pub(crate) const RECORD_PREFIX: usize = 9;
/// channel_id u16, sequence u32, log_time u64, publish_time u64.
pub(crate) const MESSAGE_HEADER: usize = 22;

pub(crate) mod op {
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const DATA_END: u8 = 0x0F;
    /// Highest opcode the spec defines; 0x80 and above are private records.
    pub const LAST_DEFINED: u8 = 0x0F;
    pub const PRIVATE_START: u8 = 0x80;
}

fn u64_at(buf: &[u8], at: usize) -> Option<u64> {
    buf.get(at..at.checked_add(8)?)
        .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
}

fn u32_at(buf: &[u8], at: usize) -> Option<u32> {
    buf.get(at..at.checked_add(4)?)
        .map(|b| u32::from_le_bytes(b.try_into().unwrap_or([0; 4])))
}

/// A chunk record's header fields and its (possibly compressed) records.
#[derive(Debug)]
pub(crate) struct ChunkBody<'a> {
    pub uncompressed_size: u64,
    pub crc: u32,
    pub compression: &'a str,
    /// Offset of `data` within the body.
    pub data_offset: usize,
    pub data: &'a [u8],
}

/// Parses a chunk record body (after opcode and length).
pub(crate) fn parse_chunk(body: &[u8]) -> Result<ChunkBody<'_>, String> {
    let short = || format!("chunk header cut short ({} bytes)", body.len());
    let start = u64_at(body, 0).ok_or_else(short)?;
    let end = u64_at(body, 8).ok_or_else(short)?;
    let uncompressed_size = u64_at(body, 16).ok_or_else(short)?;
    let crc = u32_at(body, 24).ok_or_else(short)?;
    let name_len = u32_at(body, 28).ok_or_else(short)? as usize;
    let name_end = 32usize.checked_add(name_len).ok_or_else(short)?;
    let name = body.get(32..name_end).ok_or_else(short)?;
    let compression =
        std::str::from_utf8(name).map_err(|_| "chunk compression name is not UTF-8".to_string())?;
    let data_len = u64_at(body, name_end).ok_or_else(short)?;
    let data_offset = name_end + 8;
    let available = (body.len() - data_offset) as u64;
    if data_len != available {
        return Err(format!(
            "chunk says {data_len} bytes of records, its record holds {available}"
        ));
    }
    if start > end {
        return Err(format!(
            "chunk start time {start} is after its end time {end}"
        ));
    }
    Ok(ChunkBody {
        uncompressed_size,
        crc,
        compression,
        data_offset,
        data: &body[data_offset..],
    })
}

/// The fixed fields of a message record body; the payload follows at [`MESSAGE_HEADER`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct MessageHeader {
    pub channel_id: u16,
    pub log_time: u64,
    pub publish_time: u64,
}

pub(crate) fn parse_message_header(body: &[u8]) -> Option<MessageHeader> {
    let channel_id = u16::from_le_bytes(body.get(0..2)?.try_into().ok()?);
    Some(MessageHeader {
        channel_id,
        log_time: u64_at(body, 6)?,
        publish_time: u64_at(body, 14)?,
    })
}

/// Bounds-checked little-endian reads over one record body.
struct Fields<'a> {
    buf: &'a [u8],
    pos: usize,
    what: &'static str,
}

impl<'a> Fields<'a> {
    fn new(buf: &'a [u8], what: &'static str) -> Self {
        Self { buf, pos: 0, what }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| {
                format!(
                    "{} record: field at byte {} needs {n} bytes, {} remain",
                    self.what,
                    self.pos,
                    self.buf.len() - self.pos
                )
            })?;
        let out = &self.buf[self.pos..end];
        self.pos = end;
        Ok(out)
    }
    fn u16(&mut self) -> Result<u16, String> {
        Ok(u16::from_le_bytes(
            self.take(2)?.try_into().unwrap_or([0; 2]),
        ))
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().unwrap_or([0; 4]),
        ))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().unwrap_or([0; 8]),
        ))
    }
    /// u32 length, then that many bytes.
    fn sized(&mut self) -> Result<&'a [u8], String> {
        let n = self.u32()? as usize;
        self.take(n)
    }
    fn string(&mut self) -> Result<String, String> {
        let what = self.what;
        std::str::from_utf8(self.sized()?)
            .map(str::to_string)
            .map_err(|_| format!("{what} record: string is not UTF-8"))
    }
}

/// Schema record: what the reader keeps of it.
pub(crate) struct SchemaRec {
    pub id: u16,
    pub name: String,
    /// The definition text, when the encoding is `ros2msg` and the text is UTF-8.
    pub ros2msg: Option<String>,
}

pub(crate) fn parse_schema(body: &[u8]) -> Result<SchemaRec, String> {
    let mut f = Fields::new(body, "schema");
    let id = f.u16()?;
    let name = f.string()?;
    let encoding = f.sized()?;
    let data = f.sized()?;
    let ros2msg = (encoding == b"ros2msg")
        .then(|| std::str::from_utf8(data).ok().map(str::to_string))
        .flatten();
    Ok(SchemaRec { id, name, ros2msg })
}

/// Channel record, without its metadata map (which we skip, bounds-checked).
pub(crate) struct ChannelRec {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
}

pub(crate) fn parse_channel(body: &[u8]) -> Result<ChannelRec, String> {
    let mut f = Fields::new(body, "channel");
    let id = f.u16()?;
    let schema_id = f.u16()?;
    let topic = f.string()?;
    let message_encoding = f.string()?;
    let _metadata = f.sized()?;
    Ok(ChannelRec {
        id,
        schema_id,
        topic,
        message_encoding,
    })
}

/// Chunk index record.
pub(crate) struct ChunkIndexRec {
    pub start: u64,
    pub end: u64,
    pub chunk_start_offset: u64,
    pub chunk_length: u64,
    /// Channels with a message index in the chunk.
    pub channels: Vec<u16>,
}

pub(crate) fn parse_chunk_index(body: &[u8]) -> Result<ChunkIndexRec, String> {
    let mut f = Fields::new(body, "chunk index");
    let start = f.u64()?;
    let end = f.u64()?;
    let chunk_start_offset = f.u64()?;
    let chunk_length = f.u64()?;
    let map = f.sized()?;
    if map.len() % 10 != 0 {
        return Err(format!(
            "chunk index record: message index map of {} bytes is not whole (u16, u64) entries",
            map.len()
        ));
    }
    let channels = map
        .chunks_exact(10)
        .map(|e| u16::from_le_bytes([e[0], e[1]]))
        .collect();
    Ok(ChunkIndexRec {
        start,
        end,
        chunk_start_offset,
        chunk_length,
        channels,
    })
}

/// Statistics record.
pub(crate) struct StatisticsRec {
    pub message_count: u64,
    pub start: u64,
    pub end: u64,
    pub channel_message_counts: Vec<(u16, u64)>,
}

pub(crate) fn parse_statistics(body: &[u8]) -> Result<StatisticsRec, String> {
    let mut f = Fields::new(body, "statistics");
    let message_count = f.u64()?;
    let _schema_count = f.u16()?;
    let _channel_count = f.u32()?;
    let _attachment_count = f.u32()?;
    let _metadata_count = f.u32()?;
    let _chunk_count = f.u32()?;
    let start = f.u64()?;
    let end = f.u64()?;
    let map = f.sized()?;
    if map.len() % 10 != 0 {
        return Err(format!(
            "statistics record: channel count map of {} bytes is not whole (u16, u64) entries",
            map.len()
        ));
    }
    let channel_message_counts = map
        .chunks_exact(10)
        .map(|e| {
            (
                u16::from_le_bytes([e[0], e[1]]),
                u64::from_le_bytes(e[2..10].try_into().unwrap_or([0; 8])),
            )
        })
        .collect();
    Ok(StatisticsRec {
        message_count,
        start,
        end,
        channel_message_counts,
    })
}

/// Walks the records of an in-memory buffer (a decompressed chunk or a span of the file).
pub(crate) struct RecordIter<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> RecordIter<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }
}

/// One record: opcode, offset of the body in the buffer, body.
pub(crate) type Record<'a> = (u8, usize, &'a [u8]);

impl<'a> Iterator for RecordIter<'a> {
    type Item = Result<Record<'a>, (usize, String)>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.pos >= self.buf.len() {
            return None;
        }
        let at = self.pos;
        let rest = &self.buf[at..];
        if rest.len() < RECORD_PREFIX {
            self.pos = self.buf.len();
            return Some(Err((
                at,
                format!("record header cut short ({} bytes left)", rest.len()),
            )));
        }
        let opcode = rest[0];
        let len = u64_at(rest, 1).unwrap_or(u64::MAX);
        let available = (rest.len() - RECORD_PREFIX) as u64;
        if len > available {
            self.pos = self.buf.len();
            return Some(Err((
                at,
                format!("record 0x{opcode:02x} says {len} bytes, only {available} remain"),
            )));
        }
        let body_start = at + RECORD_PREFIX;
        let body_end = body_start + len as usize;
        self.pos = body_end;
        Some(Ok((opcode, body_start, &self.buf[body_start..body_end])))
    }
}

/// Reusable chunk decompressors.
#[derive(Default)]
pub(crate) struct Decoder {
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

impl Decoder {
    /// Decompresses `src` into `out` (cleared first), which must come out exactly
    /// `uncompressed_size` bytes long.
    pub fn decompress(
        &mut self,
        compression: &str,
        src: &[u8],
        uncompressed_size: usize,
        out: &mut Vec<u8>,
    ) -> Result<(), String> {
        out.clear();
        match compression {
            "zstd" => {
                let zstd = match &mut self.zstd {
                    Some(z) => z,
                    None => self.zstd.insert(
                        zstd::bulk::Decompressor::new().map_err(|e| format!("zstd init: {e}"))?,
                    ),
                };
                out.reserve_exact(uncompressed_size);
                zstd.decompress_to_buffer(src, out)
                    .map_err(|e| format!("zstd: {e}"))?;
            }
            "lz4" => {
                out.reserve_exact(uncompressed_size);
                lz4_flex::frame::FrameDecoder::new(src)
                    .take(uncompressed_size as u64 + 1)
                    .read_to_end(out)
                    .map_err(|e| format!("lz4: {e}"))?;
            }
            other => return Err(format!("unsupported compression {other:?}")),
        }
        if out.len() != uncompressed_size {
            return Err(format!(
                "chunk decompressed to {} bytes, its header says {uncompressed_size}",
                out.len()
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_iter_reports_cut_records() {
        let mut buf = vec![op::MESSAGE];
        buf.extend_from_slice(&30u64.to_le_bytes());
        buf.extend_from_slice(&[0; 10]);
        let items: Vec<_> = RecordIter::new(&buf).collect();
        assert_eq!(items.len(), 1);
        let err = items[0].as_ref().expect_err("cut record");
        assert_eq!(err.0, 0);
        assert!(err.1.contains("30 bytes"), "{}", err.1);
    }

    /// Regression (fuzz/bag_reader): a huge string length is an error, not a huge allocation.
    #[test]
    fn lengths_are_checked_against_the_record() {
        let mut body = vec![1, 0, 2, 0];
        body.extend_from_slice(&0x9b9b_9b9bu32.to_le_bytes());
        body.extend_from_slice(b"/tf");
        let err = parse_channel(&body)
            .err()
            .expect("length beyond the record");
        assert!(
            err.contains("channel record") && err.contains("2610666395"),
            "{err}"
        );
        let mut stats = vec![0u8; 42];
        stats.extend_from_slice(&7u32.to_le_bytes());
        stats.extend_from_slice(&[0; 7]);
        assert!(
            parse_statistics(&stats)
                .err()
                .expect("7-byte map")
                .contains("whole")
        );
    }

    #[test]
    fn chunk_header_rejects_wrong_data_length() {
        let mut body = Vec::new();
        body.extend_from_slice(&1u64.to_le_bytes());
        body.extend_from_slice(&2u64.to_le_bytes());
        body.extend_from_slice(&3u64.to_le_bytes());
        body.extend_from_slice(&0u32.to_le_bytes());
        body.extend_from_slice(&0u32.to_le_bytes());
        body.extend_from_slice(&5u64.to_le_bytes());
        body.extend_from_slice(&[1, 2, 3]);
        assert!(
            parse_chunk(&body)
                .expect_err("length mismatch")
                .contains("5 bytes")
        );
        body.truncate(body.len() - 11);
        assert!(parse_chunk(&body).is_err());
    }

    #[test]
    fn decoder_rejects_size_mismatch_and_unknown_compression() {
        let data = vec![7u8; 1000];
        let packed = zstd::bulk::compress(&data, 3).expect("compress");
        let mut out = Vec::new();
        let mut d = Decoder::default();
        d.decompress("zstd", &packed, 1000, &mut out)
            .expect("round trip");
        assert_eq!(out, data);
        assert!(d.decompress("zstd", &packed, 999, &mut out).is_err());
        assert!(d.decompress("brotli", &packed, 1000, &mut out).is_err());
        let lz = lz4_flex::frame::FrameEncoder::new(Vec::new());
        let mut lz = lz;
        std::io::Write::write_all(&mut lz, &data).expect("lz4 write");
        let lz = lz.finish().expect("lz4 finish");
        d.decompress("lz4", &lz, 1000, &mut out).expect("lz4");
        assert_eq!(out, data);
        assert!(d.decompress("lz4", &lz, 10, &mut out).is_err());
    }
}
