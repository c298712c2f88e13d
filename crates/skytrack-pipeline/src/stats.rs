//! Per-stage statistics: frames, drops, queue depth, latency percentiles (last second and since
//! start) and rate, kept in bounded memory and read as a [`StatsSnapshot`] from any thread.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use skytrack_msgs::std_msgs::Header;

/// Latencies kept for the last-second window (a stage at 1000 frames/s still fits).
const WINDOW_CAP: usize = 1024;
/// Histogram for the totals: 1 us .. ~100 s in buckets of 1/16 octave (~4 % wide).
const BUCKETS_PER_OCTAVE: f64 = 16.0;
const BUCKETS: usize = 27 * 16;

#[derive(Debug)]
struct Inner {
    frames: u64,
    drops: u64,
    window: VecDeque<(Instant, Duration)>,
    histogram: Vec<u64>,
    max: Duration,
}

/// The counters of one stage, shared between its thread and snapshot readers.
#[derive(Debug, Clone)]
pub(crate) struct StageStats {
    name: Arc<str>,
    inner: Arc<Mutex<Inner>>,
    queue: Arc<AtomicUsize>,
    capacity: usize,
}

impl StageStats {
    pub(crate) fn new(name: String, capacity: usize) -> Self {
        Self {
            name: name.into(),
            inner: Arc::new(Mutex::new(Inner {
                frames: 0,
                drops: 0,
                window: VecDeque::new(),
                histogram: vec![0; BUCKETS],
                max: Duration::ZERO,
            })),
            queue: Arc::new(AtomicUsize::new(0)),
            capacity,
        }
    }

    /// The depth counter of this stage's input queue (raised by the sender, lowered on receipt).
    pub(crate) fn queue(&self) -> &Arc<AtomicUsize> {
        &self.queue
    }

    pub(crate) fn record(&self, latency: Duration) {
        let now = Instant::now();
        let Ok(mut s) = self.inner.lock() else {
            return;
        };
        s.frames += 1;
        s.max = s.max.max(latency);
        let bucket = bucket_of(latency);
        s.histogram[bucket] += 1;
        s.window.push_back((now, latency));
        trim(&mut s.window, now);
    }

    pub(crate) fn drop_one(&self) {
        if let Ok(mut s) = self.inner.lock() {
            s.drops += 1;
        }
    }

    pub(crate) fn snapshot(&self) -> StageSnapshot {
        let now = Instant::now();
        let (frames, drops, last, total, max, window_frames) = match self.inner.lock() {
            Ok(mut s) => {
                trim(&mut s.window, now);
                let mut recent: Vec<Duration> = s.window.iter().map(|(_, d)| *d).collect();
                recent.sort_unstable();
                (
                    s.frames,
                    s.drops,
                    percentiles_sorted(&recent),
                    percentiles_histogram(&s.histogram),
                    s.max,
                    recent.len(),
                )
            }
            Err(_) => (
                0,
                0,
                Latency::default(),
                Latency::default(),
                Duration::ZERO,
                0,
            ),
        };
        StageSnapshot {
            name: self.name.to_string(),
            frames,
            drops,
            queue_depth: self.queue.load(Ordering::Relaxed),
            queue_capacity: self.capacity,
            latency_last_second: last,
            latency_total: total,
            latency_max_ms: max.as_secs_f64() * 1e3,
            rate_hz: window_frames as f64,
        }
    }
}

fn trim(window: &mut VecDeque<(Instant, Duration)>, now: Instant) {
    while window
        .front()
        .is_some_and(|(t, _)| now.duration_since(*t) > Duration::from_secs(1))
        || window.len() > WINDOW_CAP
    {
        window.pop_front();
    }
}

fn bucket_of(d: Duration) -> usize {
    let us = d.as_secs_f64() * 1e6;
    if us <= 1.0 {
        return 0;
    }
    ((us.log2() * BUCKETS_PER_OCTAVE) as usize).min(BUCKETS - 1)
}

fn bucket_ms(b: usize) -> f64 {
    // The bucket's upper edge, in ms.
    2f64.powf((b as f64 + 1.0) / BUCKETS_PER_OCTAVE) / 1e3
}

fn percentiles_sorted(sorted: &[Duration]) -> Latency {
    let at = |q: f64| {
        let n = sorted.len();
        let i = ((q * n as f64).ceil() as usize).clamp(1, n) - 1;
        sorted[i].as_secs_f64() * 1e3
    };
    if sorted.is_empty() {
        return Latency::default();
    }
    Latency {
        count: sorted.len() as u64,
        p50_ms: at(0.5),
        p99_ms: at(0.99),
    }
}

fn percentiles_histogram(h: &[u64]) -> Latency {
    let n: u64 = h.iter().sum();
    if n == 0 {
        return Latency::default();
    }
    let at = |q: f64| {
        let rank = ((q * n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, c) in h.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return bucket_ms(b);
            }
        }
        bucket_ms(h.len() - 1)
    };
    Latency {
        count: n,
        p50_ms: at(0.5),
        p99_ms: at(0.99),
    }
}

/// Nearest-rank percentiles of a stage's per-frame time, in milliseconds (totals from a
/// histogram with 4 % wide buckets).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Latency {
    /// Frames the percentiles are over (0: no frame, and both percentiles 0).
    pub count: u64,
    /// Median, ms.
    pub p50_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
}

/// One stage at one moment.
#[derive(Debug, Clone, PartialEq)]
pub struct StageSnapshot {
    /// `<camera>/decode`, `<camera>/tags`, `<camera>/balls`, `fusion`, or `end_to_end` (entry
    /// into the runtime to the sink).
    pub name: String,
    /// Frames the stage has timed since the start.
    pub frames: u64,
    /// Frames dropped at this stage's input (only the entry, and only with `DropOldest`).
    pub drops: u64,
    /// Items waiting in the stage's input queue now.
    pub queue_depth: usize,
    /// The bound of that queue (`pipeline.queue_depth`; fusion's is 2 x cameras x that; 0 for
    /// `end_to_end`, which has no queue).
    pub queue_capacity: usize,
    /// Per-frame time over the last second (its newest 1024 frames at most).
    pub latency_last_second: Latency,
    /// Per-frame time since the start.
    pub latency_total: Latency,
    /// The longest per-frame time since the start, ms.
    pub latency_max_ms: f64,
    /// Frames finished in the last second.
    pub rate_hz: f64,
}

/// Every stage of a runtime.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StatsSnapshot {
    /// Per camera (config order) `decode`, `tags` and, with balls, `balls`; then `fusion` and
    /// `end_to_end`.
    pub stages: Vec<StageSnapshot>,
    /// Seconds since the runtime started.
    pub elapsed_s: f64,
}

impl StatsSnapshot {
    /// The stage of this [`StageSnapshot::name`], if the runtime has it.
    pub fn stage(&self, name: &str) -> Option<&StageSnapshot> {
        self.stages.iter().find(|s| s.name == name)
    }

    /// Where the time went, per stage that saw a frame: `name p50/p99` (ms per frame over the
    /// whole run), comma-separated, as `skytrack replay` and `skytrack run` print it after
    /// "stage ms p50/p99: ".
    pub fn latency_summary(&self) -> String {
        self.stages
            .iter()
            .filter(|s| s.frames > 0)
            .map(|s| {
                format!(
                    "{} {:.1}/{:.1}",
                    s.name, s.latency_total.p50_ms, s.latency_total.p99_ms
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Frames dropped at any entry.
    pub fn drops(&self) -> u64 {
        self.stages.iter().map(|s| s.drops).sum()
    }

    /// `/diagnostics`: one status per stage, named `<node>: <stage>`, stamped with `stamp` (wall
    /// clock: diagnostics are the one output that may use it). A stage that dropped frames in
    /// total is WARN.
    pub fn to_diagnostics(&self, stamp: Time, node: &str) -> DiagnosticArray {
        let kv = |k: &str, v: String| KeyValue {
            key: k.into(),
            value: v,
        };
        DiagnosticArray {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            status: self
                .stages
                .iter()
                .map(|s| DiagnosticStatus {
                    level: if s.drops > 0 {
                        DiagnosticStatus::LEVEL_WARN
                    } else {
                        DiagnosticStatus::LEVEL_OK
                    },
                    name: format!("{node}: {}", s.name),
                    message: format!(
                        "{:.1} frames/s, p50 {:.1} ms, p99 {:.1} ms, {} dropped",
                        s.rate_hz,
                        s.latency_last_second.p50_ms,
                        s.latency_last_second.p99_ms,
                        s.drops
                    ),
                    hardware_id: node.into(),
                    values: vec![
                        kv("frames", s.frames.to_string()),
                        kv("drops", s.drops.to_string()),
                        kv("queue_depth", s.queue_depth.to_string()),
                        kv("queue_capacity", s.queue_capacity.to_string()),
                        kv("rate_hz", format!("{:.2}", s.rate_hz)),
                        kv(
                            "latency_p50_ms",
                            format!("{:.3}", s.latency_last_second.p50_ms),
                        ),
                        kv(
                            "latency_p99_ms",
                            format!("{:.3}", s.latency_last_second.p99_ms),
                        ),
                        kv(
                            "latency_total_p50_ms",
                            format!("{:.3}", s.latency_total.p50_ms),
                        ),
                        kv(
                            "latency_total_p99_ms",
                            format!("{:.3}", s.latency_total.p99_ms),
                        ),
                        kv("latency_max_ms", format!("{:.3}", s.latency_max_ms)),
                    ],
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_and_counts() {
        let s = StageStats::new("cam/tags".into(), 4);
        for ms in 1..=100u64 {
            s.record(Duration::from_millis(ms));
        }
        s.drop_one();
        let snap = s.snapshot();
        assert_eq!((snap.frames, snap.drops, snap.queue_capacity), (100, 1, 4));
        assert_eq!(snap.latency_last_second.p50_ms, 50.0);
        assert_eq!(snap.latency_last_second.p99_ms, 99.0);
        assert_eq!(snap.rate_hz, 100.0);
        // The histogram's totals are within a bucket (4 %) above the truth.
        let t = snap.latency_total;
        assert!(t.p50_ms >= 50.0 && t.p50_ms <= 52.5, "{t:?}");
        assert!(t.p99_ms >= 99.0 && t.p99_ms <= 103.5, "{t:?}");
        assert_eq!(snap.latency_max_ms, 100.0);
        let d = StatsSnapshot {
            stages: vec![snap],
            elapsed_s: 1.0,
        }
        .to_diagnostics(Time::default(), "skytrack");
        assert_eq!(d.status[0].name, "skytrack: cam/tags");
        assert_eq!(d.status[0].level, DiagnosticStatus::LEVEL_WARN);
        assert!(
            d.status[0]
                .values
                .iter()
                .any(|v| v.key == "drops" && v.value == "1")
        );
    }

    #[test]
    fn memory_stays_bounded() {
        let s = StageStats::new("x".into(), 1);
        for _ in 0..10_000 {
            s.record(Duration::from_micros(10));
        }
        let inner = s.inner.lock().unwrap();
        assert!(inner.window.len() <= WINDOW_CAP);
        assert_eq!(inner.histogram.len(), BUCKETS);
    }
}
