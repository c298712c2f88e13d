//! A recording killed with SIGKILL keeps every message written more than a second before the
//! kill, and nothing altered. The test runs itself as the child process that records.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use skytrack_bag::{BagReader, BagWriter, WriterOptions};
use skytrack_msgs::geometry_msgs::{Transform, TransformStamped, Vector3};
use skytrack_msgs::sensor_msgs::Image;
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;

const CHILD_ENV: &str = "SKYTRACK_BAG_SIGKILL_CHILD";
const TEST_NAME: &str = "sigkill_loses_at_most_the_last_second";

fn tf(i: u64) -> TFMessage {
    TFMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp: skytrack_msgs::builtin_interfaces::Time::from_nanos(i),
                frame_id: "field".into(),
            },
            child_frame_id: "robot_1".into(),
            transform: Transform {
                translation: Vector3 {
                    x: i as f64,
                    y: 1.0,
                    z: 0.0,
                },
                ..Default::default()
            },
        }],
    }
}

fn image(i: u64) -> Image {
    Image {
        height: 48,
        width: 64,
        encoding: "mono8".into(),
        step: 64,
        data: vec![i as u8; 64 * 48],
        ..Default::default()
    }
}

/// The recording process: writes until killed (or 60 s), printing each message's number after
/// `write` returns.
fn child(path: &str) {
    let mut w = BagWriter::create(path, WriterOptions::default()).expect("create");
    let start = Instant::now();
    let mut i = 0u64;
    while start.elapsed() < Duration::from_secs(60) {
        w.write("/tf", i * 1_000_000, &tf(i)).expect("write tf");
        if i.is_multiple_of(10) {
            w.write("/camera/image_raw", i * 1_000_000, &image(i))
                .expect("write image");
        }
        println!("wrote {i}");
        i += 1;
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn sigkill_loses_at_most_the_last_second() {
    if let Ok(path) = std::env::var(CHILD_ENV) {
        child(&path);
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let bag = dir.path().join("killed");
    let exe = std::env::current_exe().expect("test binary path");
    let mut proc = Command::new(exe)
        .args(["--exact", TEST_NAME, "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, &bag)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn recording child");
    let stdout = proc.stdout.take().expect("child stdout");
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Some(n) = line
                .strip_prefix("wrote ")
                .and_then(|n| n.parse::<u64>().ok())
                && tx.send((Instant::now(), n)).is_err()
            {
                break;
            }
        }
    });
    let first = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("child started writing");
    std::thread::sleep(Duration::from_millis(2500).saturating_sub(first.0.elapsed()));
    proc.kill().expect("SIGKILL the child");
    let killed_at = Instant::now();
    proc.wait().expect("reap child");
    reader.join().expect("stdout reader");
    let reports: Vec<(Instant, u64)> = std::iter::once(first).chain(rx.try_iter()).collect();
    let last_reported = reports.last().map(|r| r.1).expect("reports");
    let safe = reports
        .iter()
        .filter(|(at, _)| *at + Duration::from_secs(1) <= killed_at)
        .map(|r| r.1)
        .max()
        .expect("messages older than a second");
    assert!(safe > 100, "child wrote too little to test ({safe})");

    // The provisional metadata.yaml names the file; the file has no summary.
    let meta =
        std::fs::read_to_string(bag.join("metadata.yaml")).expect("provisional metadata.yaml");
    assert!(
        meta.contains("killed_0.mcap") && meta.contains("version: 9"),
        "{meta}"
    );
    let reader = BagReader::open(&bag).expect("open killed bag");
    assert!(
        !reader.damage().is_empty(),
        "a killed bag has no summary, which is reported"
    );
    let msgs: Vec<_> = reader
        .messages(None)
        .expect("iter")
        .collect::<Result<_, _>>()
        .expect("recovered messages are sound");
    let mut next_tf = 0u64;
    for m in &msgs {
        let i = m.log_time / 1_000_000;
        match m.topic.as_str() {
            "/tf" => {
                assert_eq!(i, next_tf, "tf messages recovered without a gap");
                assert_eq!(m.decode::<TFMessage>().expect("tf"), tf(i));
                next_tf += 1;
            }
            "/camera/image_raw" => assert_eq!(m.decode::<Image>().expect("image"), image(i)),
            other => panic!("unexpected topic {other}"),
        }
    }
    let recovered = next_tf.checked_sub(1).expect("something recovered");
    assert!(
        recovered >= safe,
        "recovered up to {recovered}, but {safe} was written more than 1 s before the kill"
    );
    assert!(
        recovered <= last_reported + 1,
        "recovered {recovered} beyond what was written ({last_reported})"
    );
    eprintln!(
        "killed after {} messages; {} written >1 s before the kill; recovered {}",
        last_reported + 1,
        safe + 1,
        recovered + 1
    );
}
