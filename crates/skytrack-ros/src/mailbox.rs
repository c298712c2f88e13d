//! A one-slot mailbox between the DDS ingest thread and the processing loop. A new frame
//! replaces a waiting one: the newest image is the one worth processing, and the count of
//! replaced frames is the back-pressure figure `/diagnostics` reports.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

pub struct Mailbox<T> {
    state: Mutex<State<T>>,
    ready: Condvar,
    taken: Condvar,
}

/// How often [`Mailbox::wait_empty`] looks at its stop flag.
const STOP_CHECK: Duration = Duration::from_millis(50);

struct State<T> {
    slot: Option<T>,
    dropped: u64,
    closed: bool,
}

impl<T> Default for Mailbox<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T> Mailbox<T> {
    pub fn new() -> Self {
        Self {
            state: Mutex::new(State {
                slot: None,
                dropped: 0,
                closed: false,
            }),
            ready: Condvar::new(),
            taken: Condvar::new(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, State<T>> {
        // A panic while holding this lock leaves a consistent Option and counter behind.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Puts `value` in, dropping the waiting one (returned) if any.
    pub fn put(&self, value: T) -> Option<T> {
        let mut s = self.lock();
        let old = s.slot.replace(value);
        if old.is_some() {
            s.dropped += 1;
        }
        drop(s);
        self.ready.notify_one();
        old
    }

    /// Waits up to `timeout` for a value; `None` on timeout or once closed and empty.
    pub fn take_timeout(&self, timeout: Duration) -> Option<T> {
        let deadline = Instant::now() + timeout;
        let mut s = self.lock();
        loop {
            if let Some(v) = s.slot.take() {
                drop(s);
                self.taken.notify_all();
                return Some(v);
            }
            if s.closed {
                return None;
            }
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            s = self
                .ready
                .wait_timeout(s, deadline - now)
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
    }

    /// Waits until the slot is empty (taken) or closed; `false` when `stop` was set first.
    /// A lossless producer (a recording played as fast as possible) waits here before `put`.
    pub fn wait_empty(&self, stop: &AtomicBool) -> bool {
        let mut s = self.lock();
        loop {
            if stop.load(Ordering::Relaxed) {
                return false;
            }
            if s.slot.is_none() || s.closed {
                return true;
            }
            s = self
                .taken
                .wait_timeout(s, STOP_CHECK)
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
    }

    /// Frames replaced before they were taken.
    pub fn dropped(&self) -> u64 {
        self.lock().dropped
    }

    /// Wakes a waiting taker; later takes return what is left, then `None` at once.
    pub fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_all();
        self.taken.notify_all();
    }

    pub fn is_closed(&self) -> bool {
        self.lock().closed
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;

    #[test]
    fn keeps_the_newest_and_counts_drops() {
        let m = Mailbox::new();
        assert_eq!(m.put(1), None);
        assert_eq!(m.put(2), Some(1));
        assert_eq!(m.put(3), Some(2));
        assert_eq!(m.dropped(), 2);
        assert_eq!(m.take_timeout(Duration::ZERO), Some(3));
        assert_eq!(m.take_timeout(Duration::from_millis(5)), None);
        assert_eq!(m.dropped(), 2);
    }

    #[test]
    fn take_wakes_on_put_from_another_thread() {
        let m = Arc::new(Mailbox::new());
        let m2 = Arc::clone(&m);
        let t = std::thread::spawn(move || m2.take_timeout(Duration::from_secs(10)));
        std::thread::sleep(Duration::from_millis(20));
        m.put("frame");
        assert_eq!(t.join().unwrap(), Some("frame"));
    }

    #[test]
    fn close_releases_a_waiter_and_keeps_a_last_value() {
        let m = Arc::new(Mailbox::<u8>::new());
        let m2 = Arc::clone(&m);
        let t = std::thread::spawn(move || m2.take_timeout(Duration::from_secs(10)));
        std::thread::sleep(Duration::from_millis(20));
        m.close();
        assert_eq!(t.join().unwrap(), None);
        m.put(9);
        assert!(m.is_closed());
        assert_eq!(m.take_timeout(Duration::from_secs(10)), Some(9));
        let start = Instant::now();
        assert_eq!(m.take_timeout(Duration::from_secs(10)), None);
        assert!(start.elapsed() < Duration::from_secs(5));
    }

    #[test]
    fn a_lossless_producer_waits_for_each_take() {
        let m = Arc::new(Mailbox::new());
        let stop = Arc::new(AtomicBool::new(false));
        let (m2, stop2) = (Arc::clone(&m), Arc::clone(&stop));
        let producer = std::thread::spawn(move || {
            for i in 0..200u32 {
                assert!(m2.wait_empty(&stop2));
                m2.put(i);
            }
        });
        let mut taken = Vec::new();
        while taken.len() < 200 {
            if let Some(v) = m.take_timeout(Duration::from_secs(10)) {
                taken.push(v);
            } else {
                break;
            }
        }
        producer.join().unwrap();
        assert_eq!(taken, (0..200).collect::<Vec<_>>());
        assert_eq!(m.dropped(), 0);
        // A full slot and a stop request: the wait gives up.
        m.put(1);
        stop.store(true, Ordering::Relaxed);
        assert!(!m.wait_empty(&stop));
    }

    #[test]
    fn a_fast_producer_never_blocks_and_the_last_value_survives() {
        let m = Arc::new(Mailbox::new());
        let m2 = Arc::clone(&m);
        let producer = std::thread::spawn(move || {
            for i in 0..10_000u32 {
                m2.put(i);
            }
        });
        let mut taken = Vec::new();
        while taken.last() != Some(&9_999) {
            if let Some(v) = m.take_timeout(Duration::from_secs(10)) {
                taken.push(v);
            } else {
                break;
            }
        }
        producer.join().unwrap();
        assert_eq!(taken.last(), Some(&9_999));
        assert!(taken.windows(2).all(|w| w[0] < w[1]), "order kept");
        assert_eq!(m.dropped() + taken.len() as u64, 10_000);
    }
}
