//! Read-ahead: while the caller consumes one span, its thread reads the next ones from the
//! file and helper threads decompress them, round robin.

use std::collections::VecDeque;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;

use super::ReaderOptions;
use super::chunk::{Span, SpanBuf, decode_span, load_span, needs_decoding, read_span};
use crate::BagError;
use crate::records::Decoder;

/// Most read-ahead helpers one iterator starts.
const MAX_READ_THREADS: usize = 32;

pub(super) type Loaded = Result<SpanBuf, BagError>;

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
pub(super) enum Loader {
    Inline {
        handles: Vec<File>,
        decoder: Decoder,
    },
    Ahead(Ahead),
}

pub(super) struct Ahead {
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
    /// Loads `spans` (in this order) from `handles`, ahead of the caller when the options ask
    /// for it, there are two spans or more and a helper thread starts.
    pub(super) fn new(
        handles: Vec<File>,
        paths: Vec<PathBuf>,
        spans: Vec<Span>,
        options: ReaderOptions,
    ) -> Self {
        let helpers = start_helpers(helper_count(&options, spans.len()), &paths, &options);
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
    pub(super) fn next(
        &mut self,
        order: usize,
        span: &Span,
        path: &Path,
        options: &ReaderOptions,
        buf: SpanBuf,
    ) -> Loaded {
        match self {
            Self::Inline { handles, decoder } => {
                let Some(handle) = handles.get(span.file) else {
                    return Err(BagError::io(
                        path,
                        std::io::Error::other("file handle unavailable"),
                    ));
                };
                let mut buf = buf;
                load_span(handle, path, span, options, decoder, &mut buf).map(|()| buf)
            }
            Self::Ahead(ahead) => ahead.next(order, span, path, options, buf),
        }
    }
}

/// How many helpers to start for `spans` spans.
fn helper_count(options: &ReaderOptions, spans: usize) -> usize {
    if !options.read_ahead || spans < 2 {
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
    .min(spans)
}

/// Starts up to `wanted` helpers; fewer (a warning logged) when the system refuses a thread.
fn start_helpers(wanted: usize, paths: &[PathBuf], options: &ReaderOptions) -> Vec<Helper> {
    let mut helpers = Vec::with_capacity(wanted);
    for index in 0..wanted {
        let (jobs, job_rx) = channel::<(usize, u64, SpanBuf)>();
        let (tx, decoded) = channel::<Loaded>();
        let (paths, options) = (paths.to_vec(), options.clone());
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
    helpers
}

impl Ahead {
    /// Span `order`, as read ahead (or read now when uncompressed); then reads one more ahead.
    fn next(
        &mut self,
        order: usize,
        span: &Span,
        path: &Path,
        options: &ReaderOptions,
        buf: SpanBuf,
    ) -> Loaded {
        debug_assert_eq!(order + self.queue.len(), self.issued);
        self.recycle(buf);
        let result = match self.queue.pop_front() {
            Some(Queued::Unread(k)) => {
                let mut buf = self.pool.pop().unwrap_or_default();
                match (self.handles.get(span.file), self.spans.get(k)) {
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
            Some(Queued::Helper(h)) => self.helpers[h].decoded.recv().unwrap_or_else(|_| {
                Err(BagError::io(
                    path,
                    std::io::Error::other("read-ahead thread ended early"),
                ))
            }),
            None => Err(BagError::io(
                path,
                std::io::Error::other(format!("span {order} was not read ahead")),
            )),
        };
        self.issue();
        result
    }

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
