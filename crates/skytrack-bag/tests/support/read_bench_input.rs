//! The bag-read benchmark's input, shared by `examples/bench_read.rs` and the speed test
//! `tests/speed_against_zstd.rs`, so that the CI guard reads what BENCHMARKS.md reports.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};

use skytrack_bag::{BagWriter, Compression, WriterOptions};
use skytrack_msgs::sensor_msgs::Image;
use skytrack_msgs::std_msgs::Header;

/// Frame width, px.
pub const W: u32 = 2048;
/// Frame height, px.
pub const H: u32 = 1536;

/// A camera-like frame: smooth gradients plus sensor noise in the low bits, so zstd gets the
/// ratio it gets on real images (about 2:1), not the 1000:1 of a constant frame.
pub fn frame(i: u32) -> Vec<u8> {
    let mut state = 0x9e37_79b9u32 ^ i;
    let mut data = Vec::with_capacity((W * H * 3) as usize);
    for y in 0..H {
        for x in 0..W {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            let noise = (state & 7) as u8;
            data.push(((x / 8 + i) as u8).wrapping_add(noise));
            data.push(((y / 6) as u8).wrapping_add(noise));
            data.push((((x + y) / 16) as u8).wrapping_add(noise));
        }
    }
    data
}

/// The compressed data of every chunk (offset in the file, bytes, uncompressed size), read
/// through the summary's chunk indexes.
pub fn chunk_payloads(path: &std::path::Path) -> Vec<(u64, Vec<u8>, usize)> {
    let bytes = std::fs::read(path).expect("read bag");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("bag has a summary");
    let mut file = File::open(path).expect("open");
    summary
        .chunk_indexes
        .iter()
        .map(|ci| {
            let offset = ci.compressed_data_offset().expect("offset");
            let mut buf = vec![0u8; ci.compressed_size as usize];
            file.seek(SeekFrom::Start(offset)).expect("seek");
            file.read_exact(&mut buf).expect("read chunk");
            (offset, buf, ci.uncompressed_size as usize)
        })
        .collect()
}

/// Writes a bag of `n` bgr8 camera frames at 30 Hz (four distinct [`frame`]s in turn) with
/// `compression`.
pub fn write_image_bag(path: &std::path::Path, compression: Compression, n: u32) {
    let frames: Vec<Vec<u8>> = (0..4).map(frame).collect();
    let mut w = BagWriter::create(
        path,
        WriterOptions {
            compression,
            ..Default::default()
        },
    )
    .expect("create");
    let mut img = Image {
        header: Header::default(),
        height: H,
        width: W,
        encoding: "bgr8".into(),
        is_bigendian: 0,
        step: W * 3,
        data: Vec::new(),
    };
    for i in 0..n {
        let t = u64::from(i) * 33_000_000;
        img.header.stamp = skytrack_msgs::builtin_interfaces::Time::from_nanos(t);
        img.data.clone_from(&frames[(i % 4) as usize]);
        w.write("/camera/image_raw", t, &img).expect("write");
    }
    w.finish().expect("finish");
}
