//! CI guard of README's bag-read claim ("zstd read at the zstd crate's speed per thread"): our
//! reader, inline with CRC checks on (the default a replay uses, minus read-ahead), against the
//! `zstd` crate alone decompressing the same chunks already in memory on one thread, in one run,
//! best of interleaved rounds each. A speed ratio within one run survives a slower or busier CI
//! machine; a 2x regression of ours does not pass. Its own test binary, so no other test of
//! this crate runs beside it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test stops with its message

#[path = "support/read_bench_input.rs"]
mod read_bench_input;

use std::time::Instant;

use read_bench_input::{H, W, chunk_payloads, write_image_bag};
use skytrack_bag::{BagReader, Compression, ReaderOptions};

const FRAMES: u32 = 12;
const ROUNDS: usize = 4;

/// Smallest allowed (our MB/s) / (zstd crate alone MB/s). Measured 2026-12-25 on the 2-core
/// AMD EPYC VM (test profile), three runs: 0.917-0.925. Release: 0.97 (BENCHMARKS.md). The bound sits at
/// 1/1.5 of the worst run: half the speed fails.
const MIN_RATIO: f64 = 0.61;

#[test]
fn inline_zstd_read_keeps_the_zstd_crates_speed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("zstd.mcap");
    write_image_bag(&path, Compression::Zstd, FRAMES);

    let read = || {
        let options = ReaderOptions {
            verify_crc: true,
            read_ahead: false,
            ..Default::default()
        };
        let bag = BagReader::open_with(&path, options).unwrap();
        let mut payload = 0u64;
        for m in bag.messages(None).unwrap() {
            payload += m.unwrap().data.len() as u64;
        }
        payload
    };
    let payload = read();
    assert!(
        payload >= u64::from(FRAMES * W * H * 3),
        "{payload} bytes read"
    );
    let chunks = chunk_payloads(&path);
    let mut decoder = zstd::bulk::Decompressor::new().unwrap();
    let mut out = Vec::new();
    let (mut ours_s, mut theirs_s) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..ROUNDS {
        let t = Instant::now();
        std::hint::black_box(read());
        ours_s = ours_s.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        for (_, src, size) in &chunks {
            out.clear();
            out.reserve(*size);
            decoder
                .decompress_to_buffer(src.as_slice(), &mut out)
                .unwrap();
        }
        std::hint::black_box(&out);
        theirs_s = theirs_s.min(t.elapsed().as_secs_f64());
    }
    let mb = payload as f64 / 1e6;
    let ratio = (mb / ours_s) / (mb / theirs_s);
    eprintln!(
        "ours {:.0} MB/s, zstd crate alone {:.0} MB/s: ratio {ratio:.3} (bound {MIN_RATIO})",
        mb / ours_s,
        mb / theirs_s
    );
    assert!(
        ratio >= MIN_RATIO,
        "our inline zstd read runs at {ratio:.3} of the zstd crate's speed, below {MIN_RATIO}"
    );
}
