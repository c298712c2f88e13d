//! Interop with independent implementations, both directions: Python `rosbags` (AnyReader and
//! Writer) and `mcap` + `mcap-ros2-support`. Fails, never skips, when the peers are missing.

mod common;

use common::{samples, write_samples};
use serde_json::Value;
use skytrack_bag::{BagReader, Compression, WriterOptions};

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn peer(args: &[&str]) -> Value {
    let out = skytrack_pypeer::run_stdout("bag_check.py", args);
    serde_json::from_str(&out)
        .unwrap_or_else(|e| panic!("bag_check.py {args:?} printed no JSON ({e}): {out}"))
}

/// Every message the peer decoded equals ours, field by field, in the same order.
fn assert_messages_equal(peer_out: &Value, what: &str) {
    let expected = samples();
    let got = peer_out["messages"]
        .as_array()
        .unwrap_or_else(|| panic!("{what}: no messages array"));
    assert_eq!(got.len(), expected.len(), "{what}: message count");
    for (g, (topic, t, m)) in got.iter().zip(&expected) {
        assert_eq!(g["topic"], *topic, "{what}");
        assert_eq!(g["type"], m.type_name(), "{what}: {topic}");
        assert_eq!(g["log_time"], *t, "{what}: {topic}");
        assert_eq!(g["msg"], m.json(), "{what}: {topic}: decoded fields differ");
        assert_eq!(
            g["raw_hex"],
            hex(&m.cdr()),
            "{what}: {topic}: stored bytes differ"
        );
    }
}

#[test]
fn bags_we_write_open_in_rosbags_and_mcap() {
    let dir = tempfile::tempdir().expect("tempdir");
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let options = WriterOptions {
            compression,
            chunk_size: 2000,
            ..Default::default()
        };
        let bag_dir = dir.path().join(format!("dir_{compression:?}"));
        let bare = dir.path().join(format!("bare_{compression:?}.mcap"));
        write_samples(&bag_dir, options.clone());
        write_samples(&bare, options);
        let what = format!("{compression:?}");

        let out = peer(&["rosbags", bag_dir.to_str().expect("utf-8 path")]);
        assert_messages_equal(&out, &format!("rosbags directory {what}"));
        assert_eq!(out["info"]["message_count"], samples().len());
        let out = peer(&["rosbags", bare.to_str().expect("utf-8 path")]);
        assert_messages_equal(&out, &format!("rosbags bare {what}"));

        let inner = bag_dir.join(format!("dir_{compression:?}_0.mcap"));
        for file in [&inner, &bare] {
            let out = peer(&["mcap", file.to_str().expect("utf-8 path")]);
            assert_messages_equal(&out, &format!("mcap {what}"));
            let info = &out["info"];
            assert_eq!(info["profile"], "ros2");
            assert_eq!(info["message_count"], samples().len());
            assert!(
                info["chunk_count"].as_u64().is_some_and(|n| n > 1),
                "{info}"
            );
            let expected_compression = match compression {
                Compression::Zstd => "zstd",
                Compression::Lz4 => "lz4",
                Compression::None => "",
            };
            assert_eq!(
                info["chunk_compression"],
                serde_json::json!([expected_compression])
            );
            assert_eq!(info["every_chunk_has_message_indexes"], true);
            assert_eq!(info["schema_encodings"], serde_json::json!(["ros2msg"]));
            assert_eq!(info["message_encodings"], serde_json::json!(["cdr"]));
            assert_eq!(
                info["channel_metadata_keys"],
                serde_json::json!(["offered_qos_profiles"])
            );
        }
    }
}

/// Golden bytes: rosbags' own serializer, fed the values it decoded, produces exactly our CDR
/// for every type (Image, CameraInfo and TFMessage among them).
#[test]
fn our_cdr_matches_rosbags_serializer_byte_for_byte() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bare = dir.path().join("golden.mcap");
    write_samples(&bare, WriterOptions::default());
    let out = peer(&["rosbags", bare.to_str().expect("utf-8 path")]);
    let got = out["messages"].as_array().expect("messages");
    let expected = samples();
    assert_eq!(got.len(), expected.len());
    let mut types = std::collections::BTreeSet::new();
    for (g, (topic, _, m)) in got.iter().zip(&expected) {
        assert_eq!(
            g["cdr_hex"],
            hex(&m.cdr()),
            "{topic} ({}): rosbags bytes differ from ours",
            m.type_name()
        );
        types.insert(m.type_name());
    }
    for t in [
        "sensor_msgs/msg/Image",
        "sensor_msgs/msg/CameraInfo",
        "tf2_msgs/msg/TFMessage",
    ] {
        assert!(types.contains(t), "golden check covers {t}");
    }
}

/// Bags written by rosbags (directory, storage mcap, zstd-free) and by mcap-ros2-support (bare,
/// lz4 chunks) read back with every field equal.
#[test]
fn we_read_bags_written_by_rosbags_and_mcap_ros2() {
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("src.mcap");
    write_samples(&src, WriterOptions::default());
    let rosbags_dir = dir.path().join("by_rosbags");
    let mcap_file = dir.path().join("by_mcap_ros2.mcap");
    skytrack_pypeer::run(
        "bag_rewrite.py",
        &[
            src.to_str().expect("utf-8"),
            rosbags_dir.to_str().expect("utf-8"),
            mcap_file.to_str().expect("utf-8"),
        ],
    );
    for path in [&rosbags_dir, &mcap_file] {
        let bag = BagReader::open(path).expect("open peer bag");
        assert!(
            bag.damage().is_empty(),
            "{}: {:?}",
            path.display(),
            bag.damage()
        );
        let msgs: Vec<_> = bag
            .messages(None)
            .expect("iter")
            .collect::<Result<_, _>>()
            .expect("read peer bag");
        let expected = samples();
        assert_eq!(msgs.len(), expected.len(), "{}", path.display());
        for (raw, (topic, t, m)) in msgs.iter().zip(&expected) {
            assert_eq!(raw.topic, *topic, "{}", path.display());
            assert_eq!(raw.log_time, *t, "{}", path.display());
            assert_eq!(raw.type_name, m.type_name(), "{}", path.display());
            assert!(
                m.matches(raw),
                "{}: {topic}: decoded message differs",
                path.display()
            );
            assert!(
                bag.schema_text(m.type_name())
                    .is_some_and(|t| !t.is_empty()),
                "{}: no ros2msg schema for {}",
                path.display(),
                m.type_name()
            );
        }
        let topics = bag.topics();
        assert_eq!(
            topics.iter().map(|t| t.message_count).sum::<u64>(),
            expected.len() as u64
        );
        assert!(topics.iter().all(|t| t.serialization_format == "cdr"));
    }
}
