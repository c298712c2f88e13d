//! [`MessageIter`]: spans loaded in start-time order, their messages merged through a heap so
//! they come out in log-time order, and each message handed out as a [`RawMessage`].

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashSet};
use std::fs::File;
use std::path::Path;

use super::ReaderOptions;
use super::chunk::{Span, SpanBuf, check_crc};
use super::file::FileState;
use super::read_ahead::Loader;
use crate::BagError;
use crate::payload::{Payload, SHARE_DIVISOR};
use crate::records::{self, MESSAGE_HEADER, RecordIter, op};

/// One message as stored: CDR bytes (encapsulation header included) and where it came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// ROS topic name.
    pub topic: String,
    /// The topic's recorded type, `package/msg/Type`.
    pub type_name: String,
    /// When the recorder received it, ns since the epoch; the order messages stream in.
    pub log_time: u64,
    /// Publish time as the recorder stored it, ns; [`crate::BagWriter::write`] stores the log
    /// time.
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

/// A loaded span whose messages are waiting in the heap.
struct Slot {
    file: usize,
    buf: SpanBuf,
    /// Messages of it not yet taken; the slot is free again at 0.
    remaining: usize,
}

/// A message waiting in the heap; ordered by log time, then by span order and position, so
/// equal log times keep file order.
#[derive(PartialEq, Eq, PartialOrd, Ord)]
struct Pending {
    log_time: u64,
    span_order: usize,
    position: usize,
    slot: usize,
    channel: u16,
    body_len: usize,
}

/// Messages in log-time order; see [`crate::BagReader::messages`]. After an error in one chunk
/// the iterator goes on with the next one, so stop at the first `Err` if partial data is
/// useless.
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
    /// Opens every file and starts loading `spans`, which are in merge order.
    pub(super) fn new(
        files: Vec<FileState>,
        spans: Vec<Span>,
        options: ReaderOptions,
        filter: Option<HashSet<String>>,
    ) -> Result<Self, BagError> {
        let mut handles = Vec::with_capacity(files.len());
        for f in &files {
            handles.push(File::open(&f.path).map_err(|e| BagError::io(&f.path, e))?);
        }
        let loader = Loader::new(
            handles,
            files.iter().map(|f| f.path.clone()).collect(),
            spans.clone(),
            options.clone(),
        );
        Ok(Self {
            files,
            loader,
            options,
            filter,
            spans,
            next_span: 0,
            slots: Vec::new(),
            free_slots: Vec::new(),
            heap: BinaryHeap::new(),
        })
    }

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
