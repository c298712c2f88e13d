//! The entry queue of each camera: bounded, with the policy that decides what happens when it is
//! full. Hand-written (a mutex and a condvar) because neither std's `sync_channel` nor
//! crossbeam's channels can drop their *oldest* element, and the live node must never drop the
//! newest frame.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};

/// What the entry does when frames arrive faster than the camera's chain takes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntryPolicy {
    /// The producer waits: every frame is processed (replay; drops = 0, deterministic).
    Block,
    /// The oldest waiting frame is dropped, never the newest (live).
    DropOldest,
}

/// With `DropOldest`, at most this many non-frame items wait beside the frames.
pub(crate) const NON_FRAME_SLACK: usize = 64;

pub(crate) struct EntryQueue<T> {
    state: Mutex<State<T>>,
    changed: Condvar,
    capacity: usize,
    policy: EntryPolicy,
}

struct State<T> {
    items: VecDeque<T>,
    closed: bool,
}

/// Why a push did not queue the item.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum PushError {
    Closed,
}

impl<T> EntryQueue<T> {
    pub(crate) fn new(capacity: usize, policy: EntryPolicy) -> Self {
        Self {
            state: Mutex::new(State {
                items: VecDeque::new(),
                closed: false,
            }),
            changed: Condvar::new(),
            capacity: capacity.max(1),
            policy,
        }
    }

    /// Queues `item` and returns how many items were dropped for it. With `DropOldest` the
    /// capacity bounds the items `droppable` accepts (frames): a frame pushed into a full queue
    /// evicts the oldest frame, and the others (calibration messages, small, each needed by its
    /// frame) are never dropped for a frame; they ride along outside the bound, up to
    /// [`NON_FRAME_SLACK`] of them, past which the oldest item goes whatever it is.
    pub(crate) fn push(&self, item: T, droppable: impl Fn(&T) -> bool) -> Result<usize, PushError> {
        let mut s = self.state.lock().map_err(|_| PushError::Closed)?;
        let mut dropped = 0;
        let is_frame = droppable(&item);
        loop {
            if s.closed {
                return Err(PushError::Closed);
            }
            match self.policy {
                EntryPolicy::Block => {
                    if s.items.len() < self.capacity {
                        break;
                    }
                    s = self.changed.wait(s).map_err(|_| PushError::Closed)?;
                }
                EntryPolicy::DropOldest => {
                    let frames = s.items.iter().filter(|i| droppable(i)).count();
                    let others = s.items.len() - frames;
                    let victim = if is_frame && frames >= self.capacity {
                        s.items.iter().position(&droppable)
                    } else if !is_frame && others >= NON_FRAME_SLACK {
                        Some(0)
                    } else {
                        None
                    };
                    match victim {
                        Some(i) => {
                            s.items.remove(i);
                            dropped += 1;
                        }
                        None => break,
                    }
                }
            }
        }
        s.items.push_back(item);
        drop(s);
        self.changed.notify_all();
        Ok(dropped)
    }

    /// The next item, waiting for one; `None` once closed and empty.
    pub(crate) fn pop(&self) -> Option<T> {
        let mut s = self.state.lock().ok()?;
        loop {
            if let Some(item) = s.items.pop_front() {
                drop(s);
                self.changed.notify_all();
                return Some(item);
            }
            if s.closed {
                return None;
            }
            s = self.changed.wait(s).ok()?;
        }
    }

    /// No more pushes; waiting producers and (once empty) the consumer return.
    pub(crate) fn close(&self) {
        if let Ok(mut s) = self.state.lock() {
            s.closed = true;
        }
        self.changed.notify_all();
    }

    /// Closes and forgets what is waiting (a failed run).
    pub(crate) fn abort(&self) {
        if let Ok(mut s) = self.state.lock() {
            s.closed = true;
            s.items.clear();
        }
        self.changed.notify_all();
    }

    pub(crate) fn len(&self) -> usize {
        self.state.lock().map(|s| s.items.len()).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::time::Duration;

    use super::*;

    #[test]
    fn drop_oldest_keeps_the_newest_and_spares_what_may_not_drop() {
        let q = EntryQueue::new(2, EntryPolicy::DropOldest);
        let frames = |v: &i32| *v >= 0;
        q.push(-1, frames).unwrap(); // a calibration message
        q.push(1, frames).unwrap();
        q.push(2, frames).unwrap();
        assert_eq!(q.push(3, frames), Ok(1));
        assert_eq!(q.push(4, frames), Ok(1));
        assert_eq!(q.len(), 3, "two frames and the calibration message");
        q.close();
        let all: Vec<i32> = std::iter::from_fn(|| q.pop()).collect();
        assert_eq!(all, [-1, 3, 4]);
        assert_eq!(q.push(5, frames), Err(PushError::Closed));
    }

    #[test]
    fn at_depth_one_calibration_is_never_lost_to_a_frame() {
        // Under overload at queue depth 1: each frame's CameraInfo and the frame itself.
        let q = EntryQueue::new(1, EntryPolicy::DropOldest);
        let frames = |v: &i32| *v >= 0;
        for k in 1..=5 {
            q.push(-k, frames).unwrap();
            q.push(k, frames).unwrap();
        }
        q.close();
        let all: Vec<i32> = std::iter::from_fn(|| q.pop()).collect();
        // Every CameraInfo kept, in order; only the newest frame.
        assert_eq!(all, [-1, -2, -3, -4, -5, 5]);
    }

    #[test]
    fn calibration_messages_are_bounded_too() {
        let q = EntryQueue::new(1, EntryPolicy::DropOldest);
        let frames = |v: &i32| *v >= 0;
        for k in 1..=(NON_FRAME_SLACK as i32 + 10) {
            q.push(-k, frames).unwrap();
        }
        assert_eq!(q.len(), NON_FRAME_SLACK);
        assert_eq!(q.pop(), Some(-11), "the oldest went first");
    }

    #[test]
    fn block_waits_for_room_and_close_releases_the_producer() {
        let q = Arc::new(EntryQueue::new(1, EntryPolicy::Block));
        q.push(1, |_| true).unwrap();
        let q2 = q.clone();
        let producer = std::thread::spawn(move || q2.push(2, |_| true));
        std::thread::sleep(Duration::from_millis(50));
        assert_eq!(q.len(), 1, "the producer must wait, not drop");
        assert_eq!(q.pop(), Some(1));
        assert_eq!(producer.join().unwrap(), Ok(0));
        assert_eq!(q.pop(), Some(2));
        let q3 = q.clone();
        q.push(3, |_| true).unwrap();
        let blocked = std::thread::spawn(move || q3.push(4, |_| true));
        std::thread::sleep(Duration::from_millis(20));
        q.abort();
        assert_eq!(blocked.join().unwrap(), Err(PushError::Closed));
        assert_eq!(q.pop(), None);
    }
}
