//! Recorded V4L2 sessions: what a device offered, what it negotiated and every buffer it
//! delivered, in a file that [`RecordedDevice`] replays through [`V4l2Camera::with_device`](crate::V4l2Camera::with_device).
//!
//! Why: the machines this project is built and tested on have no camera and cannot load `vivid`
//! or `v4l2loopback`, so the camera's own logic (format choice, negotiation, calibration check,
//! conversion, stamping, skipping of corrupt and short buffers) is tested on sessions instead,
//! through the same [`CaptureDevice`] seam the kernel device sits behind. A session recorded
//! from a misbehaving camera ([`record_session`], or the `v4l2_record` example) reproduces a
//! field bug on any machine.
//!
//! # File format (version 1, all integers little-endian)
//!
//! Header:
//!
//! | bytes | field |
//! |---|---|
//! | 8 | magic `SKYV4L2S` |
//! | 2 | version, u16 (1) |
//! | 4 | negotiated fourcc |
//! | 4 + 4 + 4 | negotiated width, height, bytes_per_line, u32 (bytes_per_line 0: none reported) |
//! | 2 | number of offered formats `n`, u16, at most 256 |
//! | 4 × n | the offered fourccs, in the driver's order |
//!
//! Then records until the end of the file, each starting with a tag byte:
//!
//! - `1`, a buffer: flags u8 (bit 0: the driver's error flag; other bits 0), arrival stamp
//!   (sec i32, nanosec u32 below 10⁹), length u32 (at most [`MAX_BUFFER_BYTES`]), then the
//!   buffer's used bytes.
//! - `2`, the device went away (poll reported POLLERR/POLLHUP); nothing follows it.
//!
//! A file ending exactly after a record is a session that ended ([`Polled::End`]); one ending
//! inside a record or the header is truncated, and the error names the file, the byte offset
//! and the record.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use skytrack_msgs::builtin_interfaces::Time;
use tracing::{debug, info};

use crate::IngestError;
use crate::v4l2::{
    CaptureDevice, CapturedBuffer, DeviceFault, LinuxDevice, NegotiatedFormat, Polled,
    device_error, negotiate,
};
use crate::v4l2_format::fourcc_text;

/// The first bytes of a session file.
pub const SESSION_MAGIC: [u8; 8] = *b"SKYV4L2S";
/// The format version this build writes and reads.
pub const SESSION_VERSION: u16 = 1;
/// Longest buffer a session holds (256 MiB, past any uncompressed 8K frame): a longer length
/// field is garbage, refused before anything is allocated for it.
pub const MAX_BUFFER_BYTES: u32 = 256 << 20;
/// Most offered formats a header holds; real drivers offer a handful.
const MAX_OFFERED: usize = 256;
const TAG_BUFFER: u8 = 1;
const TAG_GONE: u8 = 2;
const FLAG_ERROR: u8 = 1;
/// Bytes of a buffer record before its data: tag, flags, sec, nanosec, length.
const RECORD_HEAD: usize = 1 + 1 + 4 + 4 + 4;

/// Why a session file could not be written or replayed. Every variant names the file; the read
/// errors also name the byte offset and the part of the file (header or record number, from 0).
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The file could not be opened, read or written.
    #[error("V4L2 session file {path}: cannot {action}: {source}", path = path.display())]
    Io {
        /// The session file.
        path: PathBuf,
        /// What was being done ("open", "read", "create", "write").
        action: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file ends inside the header or a record: an interrupted recording or a cut copy.
    #[error(
        "V4L2 session file {path}: truncated at byte {offset}, inside {part}",
        path = path.display()
    )]
    Truncated {
        /// The session file.
        path: PathBuf,
        /// Where the file ends.
        offset: u64,
        /// "the header", or "record N (from byte M)".
        part: String,
    },
    /// A field holds what no writer writes: not a session file, another version, or corruption.
    #[error(
        "V4L2 session file {path}: garbled at byte {offset}, in {part}: {reason}",
        path = path.display()
    )]
    Garbled {
        /// The session file.
        path: PathBuf,
        /// Where the offending field starts.
        offset: u64,
        /// "the header", or "record N (from byte M)".
        part: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Something the format cannot hold was given to [`SessionWriter`] (a buffer over
    /// [`MAX_BUFFER_BYTES`], a stamp's nanoseconds of a second or more, too many formats).
    #[error("V4L2 session file {path}: cannot record {reason}", path = path.display())]
    Unrecordable {
        /// The session file.
        path: PathBuf,
        /// What was refused.
        reason: String,
    },
}

/// What a session's header holds: what the device offered and what it negotiated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionHeader {
    /// The format the driver answered the camera's request with; a [`RecordedDevice`] answers
    /// every request with it.
    pub negotiated: NegotiatedFormat,
    /// The fourccs the device offered, in the driver's order.
    pub offered: Vec<[u8; 4]>,
}

/// Writes a session file: the header at creation, then one record per buffer. Used by
/// [`record_session`] on a real device and by tests to build sessions synthetically.
#[derive(Debug)]
pub struct SessionWriter {
    out: BufWriter<File>,
    path: PathBuf,
    records: u64,
}

impl SessionWriter {
    /// Creates (or replaces) `path` and writes the header.
    pub fn create(path: impl AsRef<Path>, header: &SessionHeader) -> Result<Self, IngestError> {
        let path = path.as_ref().to_path_buf();
        if header.offered.len() > MAX_OFFERED {
            return Err(SessionError::Unrecordable {
                path,
                reason: format!(
                    "{} offered formats (at most {MAX_OFFERED})",
                    header.offered.len()
                ),
            }
            .into());
        }
        let file = File::create(&path).map_err(|source| SessionError::Io {
            path: path.clone(),
            action: "create",
            source,
        })?;
        let mut head = Vec::with_capacity(26 + 4 * header.offered.len());
        head.extend_from_slice(&SESSION_MAGIC);
        head.extend_from_slice(&SESSION_VERSION.to_le_bytes());
        let f = header.negotiated;
        head.extend_from_slice(&f.fourcc);
        for v in [f.width, f.height, f.bytes_per_line] {
            head.extend_from_slice(&v.to_le_bytes());
        }
        // At most MAX_OFFERED (checked above), so it fits a u16.
        let n = u16::try_from(header.offered.len()).unwrap_or(u16::MAX);
        head.extend_from_slice(&n.to_le_bytes());
        for fourcc in &header.offered {
            head.extend_from_slice(fourcc);
        }
        let mut writer = Self {
            out: BufWriter::new(file),
            path,
            records: 0,
        };
        writer.write(&head)?;
        Ok(writer)
    }

    /// Appends one dequeued buffer as the driver delivered it (`error`: its error flag; `data`:
    /// its used bytes, however short), stamped `arrival`.
    pub fn write_buffer(
        &mut self,
        arrival: Time,
        error: bool,
        data: &[u8],
    ) -> Result<(), IngestError> {
        let len = u32::try_from(data.len())
            .ok()
            .filter(|&n| n <= MAX_BUFFER_BYTES)
            .ok_or_else(|| SessionError::Unrecordable {
                path: self.path.clone(),
                reason: format!(
                    "a buffer of {} bytes (at most {MAX_BUFFER_BYTES})",
                    data.len()
                ),
            })?;
        if arrival.nanosec >= 1_000_000_000 {
            return Err(SessionError::Unrecordable {
                path: self.path.clone(),
                reason: format!("a stamp with {} ns past the second", arrival.nanosec),
            }
            .into());
        }
        let mut head = [0u8; RECORD_HEAD];
        head[0] = TAG_BUFFER;
        head[1] = if error { FLAG_ERROR } else { 0 };
        head[2..6].copy_from_slice(&arrival.sec.to_le_bytes());
        head[6..10].copy_from_slice(&arrival.nanosec.to_le_bytes());
        head[10..14].copy_from_slice(&len.to_le_bytes());
        self.write(&head)?;
        self.write(data)?;
        self.records += 1;
        Ok(())
    }

    /// Appends the device's going away (POLLERR/POLLHUP); a replay reports it where it happened.
    pub fn write_gone(&mut self) -> Result<(), IngestError> {
        self.write(&[TAG_GONE])?;
        self.records += 1;
        Ok(())
    }

    /// Records written so far, buffers and a going away.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Flushes the file; its path back.
    pub fn finish(mut self) -> Result<PathBuf, IngestError> {
        self.out.flush().map_err(|source| SessionError::Io {
            path: self.path.clone(),
            action: "write",
            source,
        })?;
        Ok(self.path)
    }

    fn write(&mut self, bytes: &[u8]) -> Result<(), SessionError> {
        self.out
            .write_all(bytes)
            .map_err(|source| SessionError::Io {
                path: self.path.clone(),
                action: "write",
                source,
            })
    }
}

/// A session file read forward, knowing its byte offset so that every error can name it.
struct SessionReader {
    input: BufReader<File>,
    path: PathBuf,
    offset: u64,
}

impl SessionReader {
    /// Fills `buf` as far as the file goes; the number of bytes read (short only at the end).
    fn fill(&mut self, buf: &mut [u8]) -> Result<usize, SessionError> {
        let mut got = 0;
        while got < buf.len() {
            match self.input.read(&mut buf[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(source) => {
                    return Err(SessionError::Io {
                        path: self.path.clone(),
                        action: "read",
                        source,
                    });
                }
            }
        }
        self.offset += got as u64;
        Ok(got)
    }

    /// Fills `buf` exactly; the file ending first is [`SessionError::Truncated`] in `part`.
    fn exact(&mut self, buf: &mut [u8], part: &dyn Fn() -> String) -> Result<(), SessionError> {
        if self.fill(buf)? < buf.len() {
            return Err(self.truncated(part()));
        }
        Ok(())
    }

    fn truncated(&self, part: String) -> SessionError {
        SessionError::Truncated {
            path: self.path.clone(),
            offset: self.offset,
            part,
        }
    }

    fn garbled(&self, offset: u64, part: String, reason: String) -> SessionError {
        SessionError::Garbled {
            path: self.path.clone(),
            offset,
            part,
            reason,
        }
    }

    fn u16(&mut self, part: &dyn Fn() -> String) -> Result<u16, SessionError> {
        let mut b = [0; 2];
        self.exact(&mut b, part)?;
        Ok(u16::from_le_bytes(b))
    }

    fn u32(&mut self, part: &dyn Fn() -> String) -> Result<u32, SessionError> {
        let mut b = [0; 4];
        self.exact(&mut b, part)?;
        Ok(u32::from_le_bytes(b))
    }

    fn fourcc(&mut self, part: &dyn Fn() -> String) -> Result<[u8; 4], SessionError> {
        let mut b = [0; 4];
        self.exact(&mut b, part)?;
        Ok(b)
    }

    fn header(&mut self) -> Result<SessionHeader, SessionError> {
        let part = &|| "the header".to_string();
        let mut magic = [0; 8];
        self.exact(&mut magic, part)?;
        if magic != SESSION_MAGIC {
            return Err(self.garbled(
                0,
                part(),
                "no session file (its first bytes are not SKYV4L2S)".into(),
            ));
        }
        let version = self.u16(part)?;
        if version != SESSION_VERSION {
            return Err(self.garbled(
                8,
                part(),
                format!("version {version}, this build reads version {SESSION_VERSION}"),
            ));
        }
        let negotiated = NegotiatedFormat {
            fourcc: self.fourcc(part)?,
            width: self.u32(part)?,
            height: self.u32(part)?,
            bytes_per_line: self.u32(part)?,
        };
        let at = self.offset;
        let n = usize::from(self.u16(part)?);
        if n > MAX_OFFERED {
            return Err(self.garbled(
                at,
                part(),
                format!("{n} offered formats (at most {MAX_OFFERED})"),
            ));
        }
        let offered = (0..n)
            .map(|_| self.fourcc(part))
            .collect::<Result<_, _>>()?;
        Ok(SessionHeader {
            negotiated,
            offered,
        })
    }
}

/// One record as read.
enum Record {
    Buffer { arrival: Time, error: bool },
    Gone,
    End,
}

/// A [`CaptureDevice`] that replays a session file: it offers the recorded formats, answers
/// every format request with the recorded negotiated format (so a request the device changed is
/// seen changed, as with the real driver), and delivers the recorded buffers with their
/// recorded stamps, error flags and lengths, without waiting. The file is read as it is
/// replayed, so a long session does not sit in memory.
pub struct RecordedDevice {
    reader: SessionReader,
    header: SessionHeader,
    /// Records read so far: the number of the next one.
    record: u64,
    formatted: bool,
    streaming: bool,
    gone: bool,
    data: Vec<u8>,
}

impl RecordedDevice {
    /// Opens a session file and reads its header; a missing, truncated or garbled header is an
    /// error naming the file and the byte offset.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, IngestError> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path).map_err(|source| SessionError::Io {
            path: path.clone(),
            action: "open",
            source,
        })?;
        let mut reader = SessionReader {
            input: BufReader::new(file),
            path,
            offset: 0,
        };
        let header = reader.header()?;
        Ok(Self {
            reader,
            header,
            record: 0,
            formatted: false,
            streaming: false,
            gone: false,
            data: Vec::new(),
        })
    }

    /// The recorded header.
    pub fn header(&self) -> &SessionHeader {
        &self.header
    }

    /// Reads the next record; its data into `self.data`.
    fn read_record(&mut self) -> Result<Record, SessionError> {
        let start = self.reader.offset;
        let record = self.record;
        let part = &|| format!("record {record} (from byte {start})");
        let mut tag = [0u8; 1];
        if self.reader.fill(&mut tag)? == 0 {
            return Ok(Record::End);
        }
        self.record += 1;
        match tag[0] {
            TAG_GONE => return Ok(Record::Gone),
            TAG_BUFFER => {}
            other => {
                return Err(self.reader.garbled(
                    start,
                    part(),
                    format!("record tag {other} is neither {TAG_BUFFER} (buffer) nor {TAG_GONE} (device gone)"),
                ));
            }
        }
        let mut flags = [0u8; 1];
        self.reader.exact(&mut flags, part)?;
        if flags[0] & !FLAG_ERROR != 0 {
            return Err(self.reader.garbled(
                start + 1,
                part(),
                format!("flags {:#04x} has bits other than the error flag", flags[0]),
            ));
        }
        let mut sec = [0u8; 4];
        self.reader.exact(&mut sec, part)?;
        let at = self.reader.offset;
        let nanosec = self.reader.u32(part)?;
        if nanosec >= 1_000_000_000 {
            return Err(self.reader.garbled(
                at,
                part(),
                format!("a stamp with {nanosec} ns past the second"),
            ));
        }
        let at = self.reader.offset;
        let len = self.reader.u32(part)?;
        if len > MAX_BUFFER_BYTES {
            return Err(self.reader.garbled(
                at,
                part(),
                format!("a buffer of {len} bytes (at most {MAX_BUFFER_BYTES})"),
            ));
        }
        // Read in place up to `len`, so a length larger than the rest of the file costs no more
        // memory than the file has.
        self.data.clear();
        let got = (&mut self.reader.input)
            .take(u64::from(len))
            .read_to_end(&mut self.data)
            .map_err(|source| SessionError::Io {
                path: self.reader.path.clone(),
                action: "read",
                source,
            })?;
        self.reader.offset += got as u64;
        if got < len as usize {
            return Err(self
                .reader
                .truncated(format!("{} (its {len} bytes of data)", part())));
        }
        Ok(Record::Buffer {
            arrival: Time {
                sec: i32::from_le_bytes(sec),
                nanosec,
            },
            error: flags[0] & FLAG_ERROR != 0,
        })
    }
}

/// An error for a call made before the one the camera makes first.
fn out_of_order(what: &str) -> std::io::Error {
    std::io::Error::other(format!("{what} called out of order"))
}

impl CaptureDevice for RecordedDevice {
    fn offered_formats(&mut self) -> Vec<[u8; 4]> {
        self.header.offered.clone()
    }

    /// The negotiated size: the device's current format is what it last negotiated.
    fn current_size(&mut self) -> std::io::Result<Option<(u32, u32)>> {
        let f = self.header.negotiated;
        Ok(Some((f.width, f.height)))
    }

    fn set_format(
        &mut self,
        fourcc: [u8; 4],
        width: u32,
        height: u32,
    ) -> std::io::Result<NegotiatedFormat> {
        let f = self.header.negotiated;
        if (fourcc, width, height) != (f.fourcc, f.width, f.height) {
            debug!(
                "session {}: requested {width}x{height} {}, the recorded driver answered {}x{} {}",
                self.reader.path.display(),
                fourcc_text(fourcc),
                f.width,
                f.height,
                fourcc_text(f.fourcc)
            );
        }
        self.formatted = true;
        Ok(f)
    }

    fn start_streaming(&mut self) -> std::io::Result<()> {
        if !self.formatted {
            return Err(out_of_order("start_streaming"));
        }
        self.streaming = true;
        Ok(())
    }

    /// The next recorded buffer at once (`timeout` is not waited: a replay has its frames).
    fn next_buffer(
        &mut self,
        _timeout: Duration,
        on_buffer: &mut dyn FnMut(CapturedBuffer<'_>),
    ) -> Result<Polled, DeviceFault> {
        if !self.streaming {
            return Err(DeviceFault::Dequeue(out_of_order("next_buffer")));
        }
        if self.gone {
            return Err(DeviceFault::Gone);
        }
        match self.read_record()? {
            Record::End => Ok(Polled::End),
            Record::Gone => {
                self.gone = true;
                Err(DeviceFault::Gone)
            }
            Record::Buffer { arrival, error } => {
                on_buffer(CapturedBuffer {
                    data: &self.data,
                    error,
                    arrival,
                });
                Ok(Polled::Buffer)
            }
        }
    }
}

/// What [`record_session`] recorded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordSummary {
    /// The session file.
    pub path: PathBuf,
    /// The header written.
    pub header: SessionHeader,
    /// Buffers recorded, flagged and short ones included.
    pub buffers: u64,
    /// Of those, buffers the driver flagged as corrupt.
    pub flagged: u64,
    /// Data bytes recorded.
    pub bytes: u64,
}

/// How long [`record_session`] waits for a buffer before it gives up: a camera that streams
/// nothing for this long is broken, and a recording should end rather than hang.
const NO_BUFFER_LIMIT: Duration = Duration::from_secs(5);
/// One poll's wait while recording, as in [`V4l2Camera`](crate::V4l2Camera)'s `next_frame`.
const RECORD_WAIT: Duration = Duration::from_millis(100);

/// Records `frames` buffers from the V4L2 device `device` into `out`, at the device's current
/// size; see [`record_session_at`].
pub fn record_session(
    device: impl AsRef<Path>,
    out: impl AsRef<Path>,
    frames: u64,
) -> Result<RecordSummary, IngestError> {
    record_session_at(device, out, frames, None)
}

/// Records `frames` buffers from the V4L2 device `device` into the session file `out`,
/// negotiating exactly as [`V4l2Camera`](crate::V4l2Camera) does (the same preference, `size` or the current size).
/// Every buffer is recorded as delivered, flagged and short ones included, since those are what
/// a bug report needs; the negotiated format is recorded even when skytrack does not take it, so
/// that a replay reproduces the refusal.
///
/// When the device goes away, stops delivering for 5 s or fails, what was recorded up to then is
/// kept in `out` (a going away as its last record) and the error says so.
pub fn record_session_at(
    device: impl AsRef<Path>,
    out: impl AsRef<Path>,
    frames: u64,
    size: Option<(u32, u32)>,
) -> Result<RecordSummary, IngestError> {
    let (device, out) = (device.as_ref(), out.as_ref());
    let name = device.display().to_string();
    let mut camera = LinuxDevice::open(device)?;
    let offered = camera.offered_formats();
    let negotiated = negotiate(&mut camera, size, &name)?;
    let header = SessionHeader {
        negotiated,
        offered,
    };
    let mut writer = SessionWriter::create(out, &header)?;
    camera
        .start_streaming()
        .map_err(|e| device_error(&name, "cannot start streaming", e))?;
    info!(
        "recording {frames} buffers of {}x{} {} from {name} into {}",
        negotiated.width,
        negotiated.height,
        fourcc_text(negotiated.fourcc),
        out.display()
    );
    let (mut flagged, mut bytes) = (0u64, 0u64);
    let mut last = Instant::now();
    // The device error that ended the recording early, reported once the file is complete.
    let mut stopped = None;
    while writer.records() < frames {
        let mut written = Ok(());
        let polled = camera.next_buffer(RECORD_WAIT, &mut |buf| {
            flagged += u64::from(buf.error);
            bytes += buf.data.len() as u64;
            written = writer.write_buffer(buf.arrival, buf.error, buf.data);
        });
        match polled {
            Ok(Polled::Buffer) => {
                written?;
                last = Instant::now();
            }
            Ok(Polled::Timeout) if last.elapsed() >= NO_BUFFER_LIMIT => {
                stopped = Some(format!("no buffer within {} s", NO_BUFFER_LIMIT.as_secs()));
                break;
            }
            Ok(Polled::Timeout) => {}
            Ok(Polled::End) => break,
            Err(DeviceFault::Gone) => {
                writer.write_gone()?;
                stopped = Some(DeviceFault::Gone.to_string());
                break;
            }
            Err(e) => {
                stopped = Some(e.to_string());
                break;
            }
        }
    }
    let buffers = writer.records();
    let path = writer.finish()?;
    if let Some(why) = stopped {
        return Err(IngestError::Device {
            device: name,
            reason: format!(
                "{why} after {buffers} of {frames} records; those are kept in {}",
                path.display()
            ),
        });
    }
    Ok(RecordSummary {
        path,
        header,
        buffers,
        flagged,
        bytes,
    })
}
