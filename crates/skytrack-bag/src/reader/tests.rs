use std::collections::HashSet;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use skytrack_msgs::geometry_msgs::{Transform, TransformStamped, Vector3};
use skytrack_msgs::sensor_msgs::Image;
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;

use skytrack_msgs::RosMessage;

use crate::{BagError, BagReader, BagWriter, Compression, ReaderOptions, WriterOptions};

fn image(i: u64) -> Image {
    Image {
        header: Header {
            stamp: skytrack_msgs::builtin_interfaces::Time::from_nanos(i * 1000),
            frame_id: "cam".into(),
        },
        height: 2,
        width: 3,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 9,
        data: (0..18).map(|b| (b as u64 + i) as u8).collect(),
    }
}

fn tf(i: u64) -> TFMessage {
    TFMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp: skytrack_msgs::builtin_interfaces::Time::from_nanos(i),
                frame_id: "field".into(),
            },
            child_frame_id: format!("robot_{i}"),
            transform: Transform {
                translation: Vector3 {
                    x: i as f64,
                    y: 0.5,
                    z: -1.0,
                },
                ..Default::default()
            },
        }],
    }
}

fn opts(compression: Compression, chunk_size: u64) -> WriterOptions {
    WriterOptions {
        compression,
        chunk_size,
        flush_interval: Duration::from_secs(3600),
        ..Default::default()
    }
}

/// Writes `n` images and `n` transforms, interleaved, at log times 1000*i and 1000*i+1.
fn write_sample(path: &std::path::Path, n: u64, options: WriterOptions) {
    let mut w = BagWriter::create(path, options).expect("create");
    for i in 0..n {
        w.write("/camera/image_raw", 1000 * i, &image(i))
            .expect("write image");
        w.write("/tf", 1000 * i + 1, &tf(i)).expect("write tf");
    }
    w.finish().expect("finish");
}

#[test]
fn round_trips_every_compression_as_file_and_directory() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (k, compression) in [Compression::Zstd, Compression::Lz4, Compression::None]
        .into_iter()
        .enumerate()
    {
        for bare in [true, false] {
            let path = if bare {
                dir.path().join(format!("b{k}.mcap"))
            } else {
                dir.path().join(format!("d{k}"))
            };
            write_sample(&path, 50, opts(compression, 700));
            let bag = BagReader::open(&path).expect("open");
            assert!(bag.damage().is_empty(), "{:?}", bag.damage());
            let topics = bag.topics();
            assert_eq!(topics.len(), 2);
            assert_eq!(topics[0].name, "/camera/image_raw");
            assert_eq!(topics[0].type_name, "sensor_msgs/msg/Image");
            assert_eq!(topics[0].message_count, 50);
            assert_eq!(topics[1].serialization_format, "cdr");
            let msgs: Vec<_> = bag
                .messages(None)
                .expect("messages")
                .collect::<Result<_, _>>()
                .expect("read");
            assert_eq!(msgs.len(), 100);
            for (j, m) in msgs.iter().enumerate() {
                let i = j as u64 / 2;
                if j % 2 == 0 {
                    assert_eq!(m.decode::<Image>().expect("image"), image(i));
                    assert_eq!(m.log_time, 1000 * i);
                } else {
                    assert_eq!(m.decode::<TFMessage>().expect("tf"), tf(i));
                    assert_eq!(m.publish_time, 1000 * i + 1);
                }
            }
            assert_eq!(
                bag.schema_text("tf2_msgs/msg/TFMessage"),
                Some(TFMessage::schema_text().as_str())
            );
            assert_eq!(bag.schema_text("nope/msg/Nope"), None);
            let only_tf: Vec<_> = bag
                .messages(Some(&["/tf"]))
                .expect("messages")
                .collect::<Result<_, _>>()
                .expect("read");
            assert_eq!(only_tf.len(), 50);
            assert!(only_tf.iter().all(|m| m.topic == "/tf"));
            let info = bag.info().expect("info");
            assert_eq!((info.start, info.end, info.message_count), (0, 49_001, 100));
            let text = info.to_string();
            assert!(
                text.contains("Topic: /tf")
                    && text.contains("Count: 50")
                    && text.contains("Messages:          100"),
                "{text}"
            );
        }
    }
}

#[test]
fn overlapping_chunks_come_out_in_log_time_order() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("o.mcap");
    let mut w = BagWriter::create(&path, opts(Compression::Zstd, 1 << 20)).expect("create");
    // Three chunks: [10, 50], [5, 60], [20, 30].
    for batch in [[10u64, 50], [5, 60], [20, 30]] {
        for t in batch {
            w.write("/tf", t, &tf(t)).expect("write");
        }
        w.flush().expect("flush");
    }
    w.finish().expect("finish");
    let times: Vec<u64> = BagReader::open(&path)
        .expect("open")
        .messages(None)
        .expect("iter")
        .map(|m| m.expect("msg").log_time)
        .collect();
    assert_eq!(times, vec![5, 10, 20, 30, 50, 60]);

    // The same without a summary: cut the file right after the data section.
    let bytes = std::fs::read(&path).expect("read");
    let footer_summary_start = u64::from_le_bytes(
        bytes[bytes.len() - 8 - 20..bytes.len() - 8 - 12]
            .try_into()
            .expect("8 bytes"),
    );
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..footer_summary_start as usize]).expect("write");
    let bag = BagReader::open(&cut).expect("open cut");
    assert!(
        !bag.damage().is_empty(),
        "a file without summary is reported"
    );
    let times: Vec<u64> = bag
        .messages(None)
        .expect("iter")
        .map(|m| m.expect("msg").log_time)
        .collect();
    assert_eq!(times, vec![5, 10, 20, 30, 50, 60]);
}

#[test]
fn directory_files_are_merged_by_log_time() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bag_dir = dir.path().join("split");
    std::fs::create_dir(&bag_dir).expect("mkdir");
    for (k, times) in [[0u64, 20, 40], [10, 30, 50]].into_iter().enumerate() {
        let mut w = BagWriter::create(
            bag_dir.join(format!("split_{k}.mcap")),
            opts(Compression::Zstd, 1 << 20),
        )
        .expect("create");
        for t in times {
            w.write("/tf", t, &tf(t)).expect("write");
        }
        w.finish().expect("finish");
    }
    // No metadata.yaml: the directory's files are read, in name order, and merged.
    let bag = BagReader::open(&bag_dir).expect("open");
    assert_eq!(bag.files().len(), 2);
    let times: Vec<u64> = bag
        .messages(None)
        .expect("iter")
        .map(|m| m.expect("msg").log_time)
        .collect();
    assert_eq!(times, vec![0, 10, 20, 30, 40, 50]);
    assert_eq!(bag.topics()[0].message_count, 6);
}

#[test]
fn bad_paths_and_files_give_named_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("nope");
    assert!(matches!(
        BagReader::open(&missing),
        Err(BagError::NotFound { .. })
    ));
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").expect("write");
    let err = BagReader::open(&empty).expect_err("empty");
    assert!(
        matches!(err, BagError::Empty { .. }) && err.to_string().contains("empty.mcap"),
        "{err}"
    );
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").expect("write");
    assert!(matches!(
        BagReader::open(&junk),
        Err(BagError::NotMcap { .. })
    ));
    let empty_dir = dir.path().join("emptydir");
    std::fs::create_dir(&empty_dir).expect("mkdir");
    assert!(matches!(
        BagReader::open(&empty_dir),
        Err(BagError::NoBagFiles { .. })
    ));
    // metadata.yaml naming a file that is not there.
    let bag = dir.path().join("bag");
    write_sample(&bag, 3, opts(Compression::Zstd, 1 << 20));
    std::fs::remove_file(bag.join("bag_0.mcap")).expect("rm");
    let err = BagReader::open(&bag).expect_err("missing file").to_string();
    assert!(
        err.contains("bag_0.mcap") && err.contains("metadata.yaml"),
        "{err}"
    );
}

#[test]
fn missing_metadata_yaml_falls_back_to_the_mcap_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bag = dir.path().join("bag");
    write_sample(&bag, 4, opts(Compression::Zstd, 1 << 20));
    std::fs::remove_file(bag.join("metadata.yaml")).expect("rm");
    let n = BagReader::open(&bag)
        .expect("open")
        .messages(None)
        .expect("iter")
        .count();
    assert_eq!(n, 8);
}

#[test]
fn wrong_type_and_wrong_schema_are_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("w.mcap");
    let mut w = BagWriter::create(&path, opts(Compression::Zstd, 1 << 20)).expect("create");
    // A topic that claims to be an Image but carries a TFMessage's bytes.
    let tf_bytes = skytrack_msgs::encode(&tf(1)).expect("encode");
    w.write_raw(
        "/liar",
        "sensor_msgs/msg/Image",
        "garbage schema",
        1,
        &tf_bytes,
    )
    .expect("raw");
    w.write("/tf", 2, &tf(2)).expect("write");
    let err = w
        .write("/tf", 3, &image(3))
        .expect_err("type conflict")
        .to_string();
    assert!(
        err.contains("/tf") && err.contains("sensor_msgs/msg/Image"),
        "{err}"
    );
    w.finish().expect("finish");
    let msgs: Vec<_> = BagReader::open(&path)
        .expect("open")
        .messages(None)
        .expect("iter")
        .collect::<Result<_, _>>()
        .expect("read");
    let err = msgs[0]
        .decode::<Image>()
        .expect_err("tf bytes are no image")
        .to_string();
    assert!(err.contains("/liar"), "{err}");
    let err = msgs[1].decode::<Image>().expect_err("type mismatch");
    assert!(
        matches!(err, BagError::TypeMismatch { .. })
            && err.to_string().contains("tf2_msgs/msg/TFMessage"),
        "{err}"
    );
}

/// Messages recovered from a damaged copy are a prefix of the originals (truncation) or a
/// subset of them (byte flips): never altered.
#[test]
fn truncation_and_byte_flips_recover_or_fail_cleanly() {
    let dir = tempfile::tempdir().expect("tempdir");
    for compression in [Compression::Zstd, Compression::None] {
        let path = dir.path().join("orig.mcap");
        write_sample(&path, 40, opts(compression, 400));
        let bytes = std::fs::read(&path).expect("read");
        let originals: Vec<_> = BagReader::open(&path)
            .expect("open")
            .messages(None)
            .expect("iter")
            .collect::<Result<Vec<_>, _>>()
            .expect("read");
        let mut rng = rand_chacha_free_rng(7);
        let damaged = dir.path().join("damaged.mcap");
        for round in 0..40 {
            let mut copy = bytes.clone();
            let truncate = round < 20;
            if truncate {
                copy.truncate(rng.random_range(0..bytes.len()));
            } else {
                for _ in 0..rng.random_range(1..4) {
                    let at = rng.random_range(0..copy.len());
                    copy[at] ^= 1 << rng.random_range(0..8);
                }
            }
            std::fs::write(&damaged, &copy).expect("write");
            let options = ReaderOptions {
                read_ahead: round % 2 == 0,
                ..Default::default()
            };
            let Ok(bag) = BagReader::open_with(&damaged, options) else {
                continue;
            };
            let _ = bag.info().expect("info").to_string();
            let Ok(iter) = bag.messages(None) else {
                continue;
            };
            let got: Vec<_> = iter.filter_map(Result::ok).collect();
            if truncate {
                assert!(got.len() <= originals.len());
                assert_eq!(
                    &originals[..got.len()],
                    &got[..],
                    "round {round}: recovered messages are the original prefix"
                );
            } else {
                for m in &got {
                    assert!(
                        originals.contains(m),
                        "round {round}: altered message {m:?}"
                    );
                }
            }
        }
    }
}

/// Every message in a complete chunk survives a cut after it.
#[test]
fn a_cut_file_keeps_every_complete_chunk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("c.mcap");
    let mut w = BagWriter::create(&path, opts(Compression::Zstd, 1 << 20)).expect("create");
    let mut sizes = Vec::new();
    for i in 0..10u64 {
        w.write("/tf", i, &tf(i)).expect("write");
        w.flush().expect("flush");
        sizes.push(std::fs::metadata(&path).expect("stat").len());
    }
    w.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read");
    for (k, &size) in sizes.iter().enumerate() {
        for extra in [0u64, 5] {
            let cut = dir.path().join("cut.mcap");
            std::fs::write(&cut, &bytes[..(size + extra) as usize]).expect("write");
            let bag = BagReader::open(&cut).expect("open");
            assert!(!bag.damage().is_empty());
            let n = bag
                .messages(None)
                .expect("iter")
                .collect::<Result<Vec<_>, _>>()
                .expect("read")
                .len();
            assert_eq!(n, k + 1, "cut at {size}+{extra}");
            assert_eq!(bag.topics()[0].message_count, k as u64 + 1);
        }
    }
}

#[test]
fn chunk_size_limit_is_enforced() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("big.mcap");
    write_sample(&path, 3, opts(Compression::Zstd, 1 << 20));
    let bag = BagReader::open_with(
        &path,
        ReaderOptions {
            max_chunk_bytes: 64,
            ..Default::default()
        },
    )
    .expect("open");
    let results: Vec<_> = bag.messages(None).expect("iter").collect();
    assert!(
        results.iter().all(|r| r.is_err()),
        "no message of an oversized chunk is read"
    );
    assert!(
        !bag.damage().is_empty() || !results.is_empty(),
        "the refusal is reported"
    );
}

fn rand_chacha_free_rng(seed: u64) -> rand::rngs::StdRng {
    rand::rngs::StdRng::seed_from_u64(seed)
}

/// The pipeline reads on one thread and hands messages to others.
#[test]
fn reader_types_can_move_between_threads() {
    fn assert_send<T: Send>() {}
    assert_send::<BagReader>();
    assert_send::<crate::MessageIter>();
    assert_send::<crate::RawMessage>();
    assert_send::<BagWriter>();
}

/// A frame of `len` bytes that differs per `i`, so a reused buffer would show.
fn big_image(i: u64, len: usize) -> Image {
    Image {
        height: 1,
        width: len as u32 / 3,
        encoding: "rgb8".into(),
        step: len as u32,
        data: (0..len).map(|b| (b as u64 * 7 + i) as u8).collect(),
        ..image(i)
    }
}

/// Large messages share their chunk, small ones are copied; a message still held keeps its
/// bytes while later chunks are read into recycled buffers, for every helper count.
#[test]
fn held_messages_survive_buffer_reuse_with_any_helper_count() {
    let dir = tempfile::tempdir().expect("tempdir");
    for compression in [Compression::Zstd, Compression::None, Compression::Lz4] {
        let path = dir.path().join("big.mcap");
        // One chunk per (tf, frame) pair: the chunk closes once the frame passes its size.
        let mut w = BagWriter::create(&path, opts(compression, 3100)).expect("create");
        for i in 0..12u64 {
            w.write("/tf", 10 * i, &tf(i)).expect("write tf");
            w.write("/camera/image_raw", 10 * i + 1, &big_image(i, 3000))
                .expect("write image");
        }
        w.finish().expect("finish");
        for threads in 0..4 {
            let options = ReaderOptions {
                read_ahead: threads > 0,
                read_threads: threads,
                ..Default::default()
            };
            let bag = BagReader::open_with(&path, options).expect("open");
            let mut held = Vec::new();
            let mut image_ptrs = Vec::new();
            for (j, m) in bag.messages(None).expect("iter").enumerate() {
                let m = m.expect("message");
                let i = j as u64 / 2;
                if j % 2 == 1 {
                    assert!(
                        m.data.is_shared(),
                        "{compression:?}/{threads}: frame is shared"
                    );
                    assert_eq!(m.decode::<Image>().expect("image"), big_image(i, 3000));
                    image_ptrs.push(m.data.as_ptr());
                    // Hold every third frame; drop the others, freeing their buffers.
                    if i.is_multiple_of(3) {
                        held.push((i, m));
                    }
                } else {
                    assert!(
                        !m.data.is_shared(),
                        "{compression:?}/{threads}: tf is copied"
                    );
                    assert_eq!(m.decode::<TFMessage>().expect("tf"), tf(i));
                }
            }
            assert_eq!(held.len(), 4);
            for (i, m) in &held {
                assert_eq!(
                    m.decode::<Image>().expect("held image"),
                    big_image(*i, 3000),
                    "{compression:?}/{threads}: held frame {i} intact"
                );
            }
            if threads == 0 {
                let distinct: HashSet<_> = image_ptrs.iter().collect();
                assert!(
                    distinct.len() < image_ptrs.len(),
                    "{compression:?}: freed chunk buffers are reused"
                );
            }
            let data = held.pop().expect("held").1.data;
            let expected = skytrack_msgs::encode(&big_image(9, 3000)).expect("encode");
            assert_eq!(data.into_vec(), expected);
        }
    }
}

/// A damaged chunk in the middle is one error in its place, and every other chunk's messages
/// still come, in order, whatever the number of read-ahead helpers.
#[test]
fn a_damaged_chunk_is_reported_in_place_with_any_helper_count() {
    let dir = tempfile::tempdir().expect("tempdir");
    for compression in [Compression::Zstd, Compression::None] {
        let path = dir.path().join("six.mcap");
        let mut w = BagWriter::create(&path, opts(compression, 1)).expect("create");
        for i in 0..6u64 {
            w.write("/camera/image_raw", 10 * i, &big_image(i, 3000))
                .expect("write");
        }
        w.finish().expect("finish");
        let mut bytes = std::fs::read(&path).expect("read");
        let summary = mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("has summary");
        // The chunk holding the third frame (log time 20), alone.
        let third = summary
            .chunk_indexes
            .iter()
            .find(|c| (c.message_start_time, c.message_end_time) == (20, 20))
            .expect("a chunk of frame 2 alone");
        let at = third.compressed_data_offset().expect("offset") + third.compressed_size / 2;
        bytes[at as usize] ^= 0x40;
        std::fs::write(&path, &bytes).expect("write damaged");
        for threads in 0..4 {
            let options = ReaderOptions {
                read_ahead: threads > 0,
                read_threads: threads,
                ..Default::default()
            };
            let got: Vec<Result<u64, String>> = BagReader::open_with(&path, options)
                .expect("open")
                .messages(None)
                .expect("iter")
                .map(|m| m.map(|m| m.log_time).map_err(|e| e.to_string()))
                .collect();
            assert_eq!(got.len(), 6, "{compression:?}/{threads}: {got:?}");
            for (k, r) in got.iter().enumerate() {
                if k == 2 {
                    let e = r.as_ref().expect_err("damaged chunk");
                    assert!(
                        e.contains("six.mcap")
                            && e.contains(&format!("byte {}", third.chunk_start_offset)),
                        "{compression:?}/{threads}: error names file and chunk: {e}"
                    );
                } else {
                    assert_eq!(
                        r.as_ref().ok(),
                        Some(&(10 * k as u64)),
                        "{compression:?}/{threads}"
                    );
                }
            }
        }
    }
}
