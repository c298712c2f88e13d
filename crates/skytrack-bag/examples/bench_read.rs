//! Read throughput of bags of 2048x1536 bgr8 images, from page cache.
//!
//! Writes two temporary bags of N images (default 100; first argument overrides): one with
//! uncompressed chunks, one with zstd chunks. Then reads each with our reader (CRC checks on
//! and off; inline, and with 1, 2 and 3 read-ahead helper threads), and, as the reference,
//! decompresses the zstd bag's chunk bytes (already in memory) with the `zstd` crate alone on
//! one thread. Also times, on one thread, the steps a read adds to that decompression (file
//! read, CRC, a copy per message), to show where time goes. Prints MB/s of message payload
//! (1 MB = 1e6 bytes) and the ratio to the reference, best of 5 interleaved rounds.
//!
//! Run: `cargo run --release -p skytrack-bag --example bench_read [N]`
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::fs::File;
use std::time::Instant;

use skytrack_bag::{BagReader, Compression, ReaderOptions};

#[path = "../tests/support/read_bench_input.rs"]
mod read_bench_input;
use read_bench_input::{H, W, chunk_payloads, write_image_bag};

/// CPU time a thread has run, from `/proc/<..>/schedstat` (ns, not 10 ms ticks); 0 where
/// the kernel does not say.
fn thread_cpu(schedstat: &std::path::Path) -> f64 {
    std::fs::read_to_string(schedstat)
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .map_or(0.0, |ns| ns as f64 * 1e-9)
}

/// Ids of the read-ahead helper threads now alive in this process.
fn helper_threads() -> Vec<std::path::PathBuf> {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return Vec::new();
    };
    tasks
        .filter_map(|t| t.ok().map(|t| t.path()))
        .filter(|t| {
            std::fs::read_to_string(t.join("comm")).is_ok_and(|c| c.starts_with("bag-read-ahead"))
        })
        .collect()
}

/// One timed run: (wall seconds, payload bytes, CPU seconds of the busiest thread: the
/// caller's, or a read-ahead helper's when one ran longer). Payload over the busiest thread's
/// CPU is the speed with a free core per thread, whatever else loads the machine.
fn measure<F: FnMut() -> (u64, f64)>(mut f: F) -> (f64, u64, f64) {
    let me = std::path::Path::new("/proc/thread-self/schedstat");
    let cpu0 = thread_cpu(me);
    let t = Instant::now();
    let (bytes, helper_cpu) = f();
    let wall = t.elapsed().as_secs_f64();
    let caller_cpu = thread_cpu(me) - cpu0;
    (wall, bytes, caller_cpu.max(helper_cpu))
}

/// Reads every message; `threads` 0: inline, else that many read-ahead helpers. Returns the
/// payload bytes and the CPU seconds of the busiest helper.
fn read_all(path: &std::path::Path, verify_crc: bool, threads: usize) -> (u64, f64) {
    let options = ReaderOptions {
        verify_crc,
        read_ahead: threads > 0,
        read_threads: threads,
        ..Default::default()
    };
    let bag = BagReader::open_with(path, options).expect("open");
    let before = helper_threads();
    let mut payload = 0u64;
    let mut messages = bag.messages(None).expect("messages");
    for m in messages.by_ref() {
        payload += m.expect("message").data.len() as u64;
    }
    // The helpers are still alive (idle) while `messages` is: read their CPU time now.
    let helper_cpu = helper_threads()
        .iter()
        .filter(|t| !before.contains(t))
        .map(|t| thread_cpu(&t.join("schedstat")))
        .fold(0.0, f64::max);
    drop(messages);
    (payload, helper_cpu)
}

fn main() {
    let n: u32 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(100);
    let dir = tempfile::tempdir().expect("tempdir");
    let raw_path = dir.path().join("raw.mcap");
    let zstd_path = dir.path().join("zstd.mcap");
    for (path, compression) in [
        (&raw_path, Compression::None),
        (&zstd_path, Compression::Zstd),
    ] {
        write_image_bag(path, compression, n);
    }
    let raw_size = std::fs::metadata(&raw_path).expect("stat").len();
    let zstd_size = std::fs::metadata(&zstd_path).expect("stat").len();
    println!(
        "{n} images {W}x{H} bgr8; raw bag {:.1} MB, zstd bag {:.1} MB (ratio {:.2})",
        raw_size as f64 / 1e6,
        zstd_size as f64 / 1e6,
        raw_size as f64 / zstd_size as f64
    );
    // Warm the page cache.
    let _ = read_all(&raw_path, false, 0);
    let _ = read_all(&zstd_path, false, 0);

    let chunks = chunk_payloads(&zstd_path);
    let (payload, _) = read_all(&zstd_path, false, 0);
    let mut decoder = zstd::bulk::Decompressor::new().expect("zstd");
    let mut out = Vec::new();
    let mut reference = || {
        for (_, src, size) in &chunks {
            out.clear();
            out.reserve(*size);
            decoder
                .decompress_to_buffer(src.as_slice(), &mut out)
                .expect("decompress");
        }
        (payload, 0.0)
    };
    // The steps a read adds, each timed alone over the same chunks.
    let file = File::open(&zstd_path).expect("open");
    let mut scratch = Vec::new();
    let mut step_read = || {
        for (offset, src, _) in &chunks {
            scratch.resize(src.len(), 0);
            std::os::unix::fs::FileExt::read_exact_at(&file, &mut scratch, *offset).expect("read");
        }
        (payload, 0.0)
    };
    let decoded: Vec<u8> = {
        let (_, src, size) = &chunks[0];
        zstd::bulk::decompress(src, *size).expect("decompress")
    };
    let mut step_crc = || {
        let mut x = 0;
        for _ in &chunks {
            x ^= crc32fast::hash(&decoded);
        }
        std::hint::black_box(x);
        (payload, 0.0)
    };
    let mut step_copy = || {
        for _ in &chunks {
            std::hint::black_box(decoded.to_vec());
        }
        (payload, 0.0)
    };

    // Rounds interleave every case with the reference, so load from other processes on a
    // shared machine hits them alike; each case keeps its best round.
    let mut cases = Vec::new();
    for (label, path) in [("uncompressed", &raw_path), ("zstd", &zstd_path)] {
        for (threads, n) in [
            ("inline", 0),
            ("read-ahead 1 helper", 1),
            ("read-ahead 2 helpers", 2),
            ("read-ahead 3 helpers", 3),
        ] {
            for (crc, verify) in [("CRC on", true), ("CRC off", false)] {
                if n > 0 && !verify {
                    continue;
                }
                cases.push((
                    format!("skytrack-bag, {label}, {threads}, {crc}"),
                    path,
                    n,
                    verify,
                ));
            }
        }
    }
    let rounds = 5;
    let steps = 4;
    // Per case: best wall MB/s, best MB/s per busiest-thread CPU second.
    let mut best = vec![(0f64, 0f64); cases.len() + steps];
    let keep = |best: &mut (f64, f64), (wall, bytes, cpu): (f64, u64, f64)| {
        let mb = bytes as f64 / 1e6;
        best.0 = best.0.max(mb / wall);
        if cpu > 0.0 {
            best.1 = best.1.max(mb / cpu);
        }
    };
    let r = cases.len();
    for _ in 0..rounds {
        for (k, (_, path, threads, verify)) in cases.iter().enumerate() {
            keep(&mut best[k], measure(|| read_all(path, *verify, *threads)));
        }
        keep(&mut best[r], measure(&mut reference));
        keep(&mut best[r + 1], measure(&mut step_read));
        keep(&mut best[r + 2], measure(&mut step_crc));
        keep(&mut best[r + 3], measure(&mut step_copy));
    }
    let (reference, reference_cpu) = best[r];
    println!(
        "{:<56} {:>8} {:>6} {:>9} {:>6}",
        format!("case (payload MB/s, best of {rounds})"),
        "wall",
        "x ref",
        "busiest",
        "x ref"
    );
    let row = |label: &str, (wall, cpu): (f64, f64)| {
        println!(
            "{label:<56} {wall:>8.0} {:>6.2} {cpu:>9.0} {:>6.2}",
            wall / reference,
            cpu / reference_cpu
        );
    };
    for ((label, ..), speeds) in cases.iter().zip(&best) {
        row(label, *speeds);
    }
    row(
        "reference: zstd crate alone, 1 thread, chunks in memory",
        best[r],
    );
    println!(
        "wall: payload / elapsed time; busiest: payload / CPU time of the busiest thread \
         (the speed with a free core per thread)"
    );
    println!("steps, each alone on one thread (MB/s of payload):");
    for (k, label) in [
        "  pread of the compressed chunks (page cache)",
        "  crc32fast over the decompressed chunks",
        "  copy of each decompressed message (old reader)",
    ]
    .iter()
    .enumerate()
    {
        println!("{label:<56} {:>8.0}", best[r + 1 + k].0);
    }
}
