//! Where the runtime's outputs go: the [`Sink`] contract, a [`FanOut`] to several sinks, and a
//! [`NonBlocking`] adapter so that a slow consumer (a browser, a socket) can never stall fusion.
//!
//! The runtime calls its one sink on the fusion thread, in stamp order; an error ends the run.
//! That is right for the bag writer of a replay (nothing may be lost) and wrong for a viewer:
//! wrap such a sink in [`NonBlocking`], which hands events to a thread of its own through a
//! small queue that drops the oldest event when the consumer falls behind.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::thread::JoinHandle;

use tracing::warn;

use crate::PipelineError;
use crate::runtime::SinkEvent;

/// Where the outputs go (a bag writer, DDS publishers, a view); called on the fusion thread, in
/// stamp order. An error ends the run.
pub trait Sink: Send {
    /// Takes one event; an error ends the run.
    fn handle(&mut self, event: SinkEvent) -> Result<(), PipelineError>;
}

impl<F: FnMut(SinkEvent) -> Result<(), PipelineError> + Send> Sink for F {
    fn handle(&mut self, event: SinkEvent) -> Result<(), PipelineError> {
        self(event)
    }
}

impl Sink for Box<dyn Sink> {
    fn handle(&mut self, event: SinkEvent) -> Result<(), PipelineError> {
        (**self).handle(event)
    }
}

/// Every event to every sink, in the order they were added; the first error stops the event
/// there and is returned.
#[derive(Default)]
pub struct FanOut {
    sinks: Vec<Box<dyn Sink>>,
}

impl FanOut {
    /// No sinks yet: events go nowhere until some are added.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a sink after the ones already there.
    pub fn with(mut self, sink: impl Sink + 'static) -> Self {
        self.sinks.push(Box::new(sink));
        self
    }

    /// Adds a boxed sink after the ones already there.
    pub fn push(&mut self, sink: Box<dyn Sink>) {
        self.sinks.push(sink);
    }

    /// Whether no sink was added (every event is dropped).
    pub fn is_empty(&self) -> bool {
        self.sinks.is_empty()
    }

    /// How many sinks get each event.
    pub fn len(&self) -> usize {
        self.sinks.len()
    }
}

impl Sink for FanOut {
    fn handle(&mut self, event: SinkEvent) -> Result<(), PipelineError> {
        let Some((last, first)) = self.sinks.split_last_mut() else {
            return Ok(());
        };
        for sink in first {
            sink.handle(event.clone())?;
        }
        last.handle(event)
    }
}

impl FromIterator<Box<dyn Sink>> for FanOut {
    fn from_iter<I: IntoIterator<Item = Box<dyn Sink>>>(iter: I) -> Self {
        Self {
            sinks: iter.into_iter().collect(),
        }
    }
}

struct Mailbox {
    events: VecDeque<SinkEvent>,
    closed: bool,
}

struct Shared {
    mailbox: Mutex<Mailbox>,
    ready: Condvar,
    dropped: AtomicU64,
    failed: AtomicU64,
}

/// Runs a sink on a thread of its own. [`Sink::handle`] only queues the event and returns at
/// once; when `capacity` events wait, the oldest is dropped (and counted), so the newest state
/// always gets through. An error of the inner sink is logged and counted, never returned: a view
/// that fails must not end a match's recording.
pub struct NonBlocking {
    shared: Arc<Shared>,
    capacity: usize,
    thread: Option<JoinHandle<()>>,
}

/// What a [`NonBlocking`] sink's consumer missed, readable while it runs.
#[derive(Clone)]
pub struct NonBlockingCounters {
    shared: Arc<Shared>,
}

impl NonBlockingCounters {
    /// Events dropped because the consumer had `capacity` waiting.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Events the inner sink returned an error for.
    pub fn failed(&self) -> u64 {
        self.shared.failed.load(Ordering::Relaxed)
    }
}

impl NonBlocking {
    /// Starts `name`'s thread (named so in `top -H`) with at most `capacity` (>= 1) events
    /// waiting for it.
    pub fn spawn(
        name: &str,
        capacity: usize,
        mut inner: impl Sink + 'static,
    ) -> Result<Self, PipelineError> {
        let shared = Arc::new(Shared {
            mailbox: Mutex::new(Mailbox {
                events: VecDeque::new(),
                closed: false,
            }),
            ready: Condvar::new(),
            dropped: AtomicU64::new(0),
            failed: AtomicU64::new(0),
        });
        let worker = Arc::clone(&shared);
        let label = name.to_owned();
        let thread = std::thread::Builder::new()
            .name(format!("sink-{name}"))
            .spawn(move || {
                while let Some(event) = next_event(&worker) {
                    if let Err(e) = inner.handle(event) {
                        let n = worker.failed.fetch_add(1, Ordering::Relaxed);
                        if n == 0 {
                            warn!("sink {label}: {e} (later failures are counted, not logged)");
                        }
                    }
                }
            })
            .map_err(|e| PipelineError::Thread {
                stage: format!("sink-{name}"),
                reason: e.to_string(),
            })?;
        Ok(Self {
            shared,
            capacity: capacity.max(1),
            thread: Some(thread),
        })
    }

    /// The drop and failure counters, readable from another thread while the sink runs.
    pub fn counters(&self) -> NonBlockingCounters {
        NonBlockingCounters {
            shared: Arc::clone(&self.shared),
        }
    }

    fn close(&mut self) {
        lock(&self.shared).closed = true;
        self.shared.ready.notify_all();
        if let Some(thread) = self.thread.take()
            && thread.join().is_err()
        {
            warn!("a non-blocking sink's thread panicked");
        }
    }
}

fn lock(shared: &Shared) -> std::sync::MutexGuard<'_, Mailbox> {
    // A panic of the consumer cannot leave the queue half-changed: push and pop are single
    // VecDeque calls, so a poisoned lock still guards a consistent queue.
    shared
        .mailbox
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
}

/// The next event for the consumer; `None` once closed and empty.
fn next_event(shared: &Shared) -> Option<SinkEvent> {
    let mut mailbox = lock(shared);
    loop {
        if let Some(event) = mailbox.events.pop_front() {
            return Some(event);
        }
        if mailbox.closed {
            return None;
        }
        mailbox = shared
            .ready
            .wait(mailbox)
            .unwrap_or_else(PoisonError::into_inner);
    }
}

impl Sink for NonBlocking {
    fn handle(&mut self, event: SinkEvent) -> Result<(), PipelineError> {
        let mut mailbox = lock(&self.shared);
        while mailbox.events.len() >= self.capacity {
            mailbox.events.pop_front();
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
        }
        mailbox.events.push_back(event);
        drop(mailbox);
        self.shared.ready.notify_one();
        Ok(())
    }
}

/// Dropping the adapter lets the consumer finish what is queued, then joins its thread.
impl Drop for NonBlocking {
    fn drop(&mut self) {
        self.close();
    }
}

#[cfg(test)]
mod tests {
    use std::sync::mpsc;
    use std::time::{Duration, Instant};

    use skytrack_msgs::builtin_interfaces::Time;

    use super::*;
    use crate::runtime::SkippedFrame;

    fn event(n: u64) -> SinkEvent {
        SinkEvent::Skipped(SkippedFrame {
            camera: 0,
            topic: "/camera/image_raw".into(),
            stamp: Time::from_nanos(n),
            tag: n,
            reason: "test".into(),
        })
    }

    fn tag_of(e: &SinkEvent) -> u64 {
        match e {
            SinkEvent::Skipped(s) => s.tag,
            SinkEvent::Output(_) => u64::MAX,
        }
    }

    #[test]
    fn fan_out_gives_every_sink_every_event_in_order() {
        let (a_tx, a_rx) = mpsc::channel();
        let (b_tx, b_rx) = mpsc::channel();
        let mut fan = FanOut::new()
            .with(move |e: SinkEvent| {
                a_tx.send(tag_of(&e)).ok();
                Ok(())
            })
            .with(move |e: SinkEvent| {
                b_tx.send(tag_of(&e)).ok();
                Ok(())
            });
        for n in 0..5 {
            fan.handle(event(n)).unwrap();
        }
        drop(fan);
        assert_eq!(a_rx.iter().collect::<Vec<_>>(), vec![0, 1, 2, 3, 4]);
        assert_eq!(b_rx.iter().collect::<Vec<_>>(), vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn fan_out_stops_at_the_first_error() {
        let (tx, rx) = mpsc::channel();
        let mut fan = FanOut::new()
            .with(|_: SinkEvent| Err(PipelineError::Sink("disk full".into())))
            .with(move |e: SinkEvent| {
                tx.send(tag_of(&e)).ok();
                Ok(())
            });
        let err = fan.handle(event(1)).unwrap_err().to_string();
        assert!(err.contains("disk full"), "{err}");
        drop(fan);
        assert_eq!(rx.iter().count(), 0);
    }

    #[test]
    fn a_stuck_consumer_never_blocks_the_caller_and_gets_the_newest_events() {
        let (release_tx, release_rx) = mpsc::channel::<()>();
        let (seen_tx, seen_rx) = mpsc::channel();
        let mut first = true;
        let mut sink = NonBlocking::spawn("stuck", 2, move |e: SinkEvent| {
            if std::mem::take(&mut first) {
                // Stuck on its first event until the test lets it go.
                release_rx.recv().ok();
            }
            seen_tx.send(tag_of(&e)).ok();
            Ok(())
        })
        .unwrap();
        let counters = sink.counters();
        let start = Instant::now();
        sink.handle(event(0)).unwrap();
        // Let the consumer take event 0 and get stuck on it.
        while lock(&sink.shared).events.len() == 1 && start.elapsed() < Duration::from_secs(5) {
            std::thread::yield_now();
        }
        for n in 1..=100 {
            sink.handle(event(n)).unwrap();
        }
        assert!(
            start.elapsed() < Duration::from_secs(2),
            "handle blocked: {:?}",
            start.elapsed()
        );
        assert_eq!(counters.dropped(), 98);
        release_tx.send(()).unwrap();
        drop(sink);
        assert_eq!(seen_rx.iter().collect::<Vec<_>>(), vec![0, 99, 100]);
    }

    #[test]
    fn a_failing_consumer_is_counted_not_returned() {
        let mut sink = NonBlocking::spawn("failing", 8, |_: SinkEvent| {
            Err(PipelineError::Sink("socket closed".into()))
        })
        .unwrap();
        let counters = sink.counters();
        for n in 0..3 {
            sink.handle(event(n)).unwrap();
        }
        drop(sink);
        assert_eq!(counters.failed(), 3);
    }
}
