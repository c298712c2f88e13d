//! Background work (the tag tracker's whole-frame scans, the ball stage's whole-frame passes)
//! must never slow the per-frame work of any stage. On Linux the nice value belongs to a thread,
//! not to the process, so a background thread lowers its own priority and the scheduler hands
//! the cores to the per-frame threads whenever both want them.
//!
//! Hand-written (one system call) rather than taken from `thread-priority`: that crate maps
//! SCHED_OTHER priorities through its own scale, while what is meant here is exactly "nice +10
//! for this thread", which one `setpriority` call says and a test reads back from `/proc`.

#![warn(missing_docs)]

/// The nice value a background thread takes: low enough to yield to per-frame work, not so low
/// that an idle machine leaves it waiting.
pub const BACKGROUND_NICE: i32 = 10;

/// Sets the calling thread (only it) to nice [`BACKGROUND_NICE`]. `what` names the thread in
/// the warning: failing to lower one's own priority changes only speed, so it is logged, not
/// returned.
pub fn lower_this_threads_priority(what: &str) {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: plain system calls on the calling thread's id, no memory is passed.
        let rc = unsafe {
            let tid = libc::gettid();
            libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, BACKGROUND_NICE)
        };
        if rc != 0 {
            tracing::warn!(
                "cannot lower the {what}'s priority: {}",
                std::io::Error::last_os_error()
            );
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = what;
}

#[cfg(test)]
#[cfg(target_os = "linux")]
mod tests {
    use super::*;

    /// Field 19 of `/proc/thread-self/stat` is the nice value (after the `(comm)` field, which
    /// may hold spaces, so split after its closing parenthesis).
    fn this_threads_nice() -> i32 {
        let stat = std::fs::read_to_string("/proc/thread-self/stat").expect("stat");
        let after_comm = &stat[stat.rfind(')').expect("comm") + 2..];
        after_comm
            .split_whitespace()
            .nth(16)
            .expect("nice field")
            .parse()
            .expect("nice")
    }

    #[test]
    fn only_the_calling_thread_is_lowered() {
        let before = this_threads_nice();
        let lowered = std::thread::spawn(|| {
            lower_this_threads_priority("test thread");
            this_threads_nice()
        })
        .join()
        .expect("thread");
        assert_eq!(lowered, BACKGROUND_NICE.max(before));
        assert_eq!(
            this_threads_nice(),
            before,
            "the spawning thread is unchanged"
        );
    }
}
