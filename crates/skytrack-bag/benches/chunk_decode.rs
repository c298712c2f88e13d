//! MCAP chunk decode (zstd) through the public reader: a bag written in set-up by our own
//! writer, read back whole on the caller's thread (`read_ahead: false`, so the time is the
//! file read, zstd decompression, CRC and record walk of every chunk, not thread hand-offs),
//! and with the default read-ahead helpers for comparison. Two bags in the writer's default
//! 4 MiB zstd chunks: full mono8 frames (2048x1536, as a camera topic is recorded) and small
//! `/tf` messages (many records per chunk, where the record walk counts more).
//!
//! cargo bench -p skytrack-bag --bench chunk_decode

use std::path::{Path, PathBuf};
use std::sync::LazyLock;

use divan::Bencher;
use divan::counter::BytesCount;
use skytrack_bag::{BagReader, BagWriter, Compression, ReaderOptions, WriterOptions};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::geometry_msgs::{Transform, TransformStamped, Vector3};
use skytrack_msgs::sensor_msgs::Image;
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;

type SetUpError = Box<dyn std::error::Error + Send + Sync>;

const FRAMES: u64 = 8;
const TF_MESSAGES: u64 = 20_000;

fn main() {
    divan::main();
}

/// The bags, written once per run into a temporary directory removed at exit.
struct Bags {
    _dir: tempfile::TempDir,
    images: PathBuf,
    tf: PathBuf,
}

static BAGS: LazyLock<Result<Bags, String>> =
    LazyLock::new(|| write_bags().map_err(|e| e.to_string()));

fn bags() -> &'static Bags {
    match &*BAGS {
        Ok(bags) => bags,
        Err(e) => panic!("bench set-up failed: {e}"),
    }
}

fn writer_options() -> WriterOptions {
    WriterOptions {
        compression: Compression::Zstd,
        // No timed flushes: the chunk layout depends on the messages alone.
        flush_interval: std::time::Duration::from_secs(3600),
        ..Default::default()
    }
}

fn write_bags() -> Result<Bags, SetUpError> {
    let dir = tempfile::tempdir()?;
    let images = dir.path().join("images.mcap");
    let mut w = BagWriter::create(&images, writer_options())?;
    for i in 0..FRAMES {
        w.write("/camera/image_raw", i * 33_000_000, &frame(i))?;
    }
    w.finish()?;
    let tf = dir.path().join("tf.mcap");
    let mut w = BagWriter::create(&tf, writer_options())?;
    for i in 0..TF_MESSAGES {
        w.write("/tf", i * 1_000_000, &transform(i))?;
    }
    w.finish()?;
    Ok(Bags {
        _dir: dir,
        images,
        tf,
    })
}

/// A mono8 frame that compresses like a camera image (gradients and noise), not like zeros.
fn frame(i: u64) -> Image {
    let (width, height) = (2048u32, 1536u32);
    let data = (0..width as usize * height as usize)
        .map(|p| {
            let (x, y) = (p % width as usize, p / width as usize);
            let noise = (p.wrapping_mul(2_654_435_761) >> 13) % 9;
            ((x / 8 + y / 6 + i as usize) % 200 + noise) as u8
        })
        .collect();
    Image {
        header: Header {
            stamp: Time::from_nanos(i * 33_000_000),
            frame_id: "camera_0".into(),
        },
        height,
        width,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: width,
        data,
    }
}

fn transform(i: u64) -> TFMessage {
    TFMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp: Time::from_nanos(i * 1_000_000),
                frame_id: "field".into(),
            },
            child_frame_id: format!("robot_{}", i % 10),
            transform: Transform {
                translation: Vector3 {
                    x: i as f64 * 1e-3,
                    y: 0.5,
                    z: 0.4,
                },
                ..Default::default()
            },
        }],
    }
}

/// Reads every message of `bag`, returning the payload bytes seen.
fn read_all(bag: &BagReader) -> usize {
    let Ok(messages) = bag.messages(None) else {
        return 0;
    };
    messages
        .map(|m| m.map_or(0, |m| divan::black_box(m.data.len())))
        .sum()
}

fn run(bencher: Bencher, path: &Path, read_ahead: bool) {
    let options = ReaderOptions {
        read_ahead,
        ..Default::default()
    };
    let bag = match BagReader::open_with(path, options) {
        Ok(bag) => bag,
        Err(e) => panic!("bench set-up failed: {e}"),
    };
    let bytes = read_all(&bag);
    bencher
        .counter(BytesCount::new(bytes))
        .bench_local(|| read_all(&bag));
}

/// 8 frames of 3 MiB, their chunks decoded on the caller's thread.
#[divan::bench(sample_count = 20)]
fn images_inline(bencher: Bencher) {
    run(bencher, &bags().images, false);
}

/// The same with the default read-ahead helpers.
#[divan::bench(sample_count = 20)]
fn images_read_ahead(bencher: Bencher) {
    run(bencher, &bags().images, true);
}

/// 20 000 small `/tf` messages in zstd chunks, on the caller's thread.
#[divan::bench(sample_count = 20)]
fn tf_inline(bencher: Bencher) {
    run(bencher, &bags().tf, false);
}
