//! Process and thread CPU time next to wall time: on a shared 2-core machine the wall clock
//! alone mixes our cost with other people's builds.

use std::time::{Duration, Instant};

fn clock(id: libc::clockid_t) -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid out-pointer; clock_gettime has no other preconditions.
    let rc = unsafe { libc::clock_gettime(id, &mut ts) };
    if rc != 0 {
        return Duration::ZERO;
    }
    Duration::new(
        ts.tv_sec.max(0) as u64,
        ts.tv_nsec.clamp(0, 999_999_999) as u32,
    )
}

/// CPU time of all threads of this process.
pub fn process_cpu() -> Duration {
    clock(libc::CLOCK_PROCESS_CPUTIME_ID)
}

/// CPU time of the calling thread.
pub fn thread_cpu() -> Duration {
    clock(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// Wall and process-CPU time of one measured span.
#[derive(Debug, Clone, Copy)]
pub struct Span {
    /// Elapsed wall-clock time.
    pub wall: Duration,
    /// CPU time of all threads of the process over the span; above `wall` when threads run
    /// in parallel, below it when other processes take the cores.
    pub cpu: Duration,
}

/// Measures `f` once.
pub fn measure<T>(f: impl FnOnce() -> T) -> (T, Span) {
    let (w0, c0) = (Instant::now(), process_cpu());
    let out = f();
    let span = Span {
        wall: w0.elapsed(),
        cpu: process_cpu().saturating_sub(c0),
    };
    (out, span)
}

/// Median of milliseconds (0 for none).
pub fn median_ms(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_time_advances_with_work() {
        let (sum, span) = measure(|| (0..20_000_000u64).fold(0u64, |a, b| a ^ b.wrapping_mul(31)));
        assert!(sum != 1);
        assert!(span.cpu > Duration::ZERO && span.wall > Duration::ZERO);
        assert!(thread_cpu() > Duration::ZERO);
    }

    #[test]
    fn median_of_odd_and_even() {
        assert_eq!(median_ms(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median_ms(&mut [4.0, 1.0, 3.0, 2.0]), 3.0);
        assert_eq!(median_ms(&mut []), 0.0);
    }
}
