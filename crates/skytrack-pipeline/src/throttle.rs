//! Rate-limited logging of a recurring problem (a node that warns on every frame drowns its log).

use std::time::{Duration, Instant};

/// Lets a recurring problem be logged at most every few seconds, counting the ones not logged.
#[derive(Default)]
pub struct Throttle {
    last: Option<Instant>,
    suppressed: u64,
}

const THROTTLE: Duration = Duration::from_secs(5);

impl Throttle {
    /// `Some(n)` when this occurrence may be logged, `n` being how many were not since the last.
    pub fn ready(&mut self) -> Option<u64> {
        if self.last.is_some_and(|t| t.elapsed() < THROTTLE) {
            self.suppressed += 1;
            return None;
        }
        self.last = Some(Instant::now());
        Some(std::mem::take(&mut self.suppressed))
    }
}

/// The note a logged line carries about the occurrences that were not logged.
pub fn more_note(n: u64) -> String {
    if n == 0 {
        String::new()
    } else {
        format!(" ({n} more like it since the last report)")
    }
}
