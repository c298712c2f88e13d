//! `skytrack play` onto DDS, received by an independent implementation (Cyclone DDS from
//! Python) inside a network namespace the test creates: every message arrives, intact, in
//! order, spread over the recorded duration divided by the rate.

#[path = "ros_common.rs"]
mod common;
#[path = "ros_netns.rs"]
mod netns;

use std::time::Duration;

use common::{skytrack, spawn_python, thesis_bag, wait_ready};
use netns::{Netns, Proc, wait_line};
use serde_json::Value;
use skytrack_msgs::sensor_msgs::{CameraInfo, Image};

const FRAMES: usize = 8;

#[test]
fn play_publishes_a_bag_that_cyclone_dds_receives_intact_at_the_rate() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bag = thesis_bag(dir.path(), FRAMES);

    // What the bag holds, decoded by skytrack-bag.
    let reader = skytrack_bag::BagReader::open(&bag).expect("bag opens");
    let mut images = Vec::new();
    let mut infos = Vec::new();
    let mut log_times = Vec::new();
    for m in reader
        .messages(Some(&["/camera/image_raw", "/camera/camera_info"]))
        .expect("messages")
    {
        let m = m.expect("message");
        if m.topic == "/camera/image_raw" {
            log_times.push(m.log_time);
            images.push(m.decode::<Image>().expect("Image"));
        } else {
            infos.push(m.decode::<CameraInfo>().expect("CameraInfo"));
        }
    }
    assert_eq!(images.len(), FRAMES);
    let recorded = (log_times[FRAMES - 1] - log_times[0]) as f64 * 1e-9;
    assert!(recorded > 0.1, "frames span {recorded} s");

    let ns = Netns::new("play");
    let (echo, echo_out) = spawn_python(
        &ns,
        dir.path(),
        "ros_echo.py",
        &[
            "/camera/image_raw:sensor_msgs/msg/Image,/camera/camera_info:sensor_msgs/msg/CameraInfo",
            "--expect",
            &(2 * FRAMES).to_string(),
            "--timeout",
            "90",
        ],
    );

    let rate = 0.5;
    let mut play_cmd = ns.command(skytrack());
    play_cmd
        .arg("play")
        .arg(&bag)
        .args(["--rate", &rate.to_string(), "--delay", "3"])
        .args(["--topics", "/camera/image_raw,/camera/camera_info"]);
    let mut play = Proc::spawn(play_cmd, "skytrack play", &dir.path().join("play.log"));
    let play_out = play.lines();

    wait_ready(
        &echo_out,
        "the Cyclone readers matching skytrack play's writers",
        &[&play, &echo],
    );
    let line = wait_line(
        &echo_out,
        Duration::from_secs(120),
        "the echo's report",
        &[&play, &echo],
        |l| l.starts_with('{') && !l.contains("\"ready\""),
    );
    let status = play
        .wait_timeout(Duration::from_secs(30))
        .unwrap_or_else(|| panic!("skytrack play did not end\n{}", play.log_text()));
    assert!(
        status.success(),
        "skytrack play exited {status}\n{}",
        play.log_text()
    );
    let summary = wait_line(
        &play_out,
        Duration::from_secs(5),
        "play's summary",
        &[&play],
        |l| l.starts_with("played "),
    );
    assert!(
        summary.contains(&format!("played {} messages", 2 * FRAMES)),
        "{summary}"
    );

    let got: Value = serde_json::from_str(&line).expect("echo JSON");
    let got_images = got["/camera/image_raw"].as_array().expect("images");
    let got_infos = got["/camera/camera_info"].as_array().expect("infos");
    assert_eq!(
        got_images.len(),
        FRAMES,
        "all images arrive\n{}",
        echo.log_text()
    );
    assert_eq!(
        got_infos.len(),
        FRAMES,
        "all CameraInfo arrive, once: {got_infos:?}"
    );
    for (g, want) in got_images.iter().zip(&images) {
        assert_eq!(
            g["stamp_ns"].as_u64(),
            Some(want.header.stamp.as_nanos()),
            "order and stamps"
        );
        assert_eq!(g["width"].as_u64(), Some(u64::from(want.width)));
        assert_eq!(g["height"].as_u64(), Some(u64::from(want.height)));
        assert_eq!(g["encoding"].as_str(), Some(want.encoding.as_str()));
        assert_eq!(g["len"].as_u64(), Some(want.data.len() as u64));
        assert_eq!(
            g["crc32"].as_u64(),
            Some(u64::from(crc32fast::hash(&want.data))),
            "pixels intact"
        );
    }
    for (g, want) in got_infos.iter().zip(&infos) {
        assert_eq!(g["stamp_ns"].as_u64(), Some(want.header.stamp.as_nanos()));
        let k: Vec<f64> = g["k"]
            .as_array()
            .expect("k")
            .iter()
            .map(|v| v.as_f64().expect("f64"))
            .collect();
        assert_eq!(k, want.k.to_vec());
    }
    // Spread as recorded, slowed by the rate (loose bounds: a loaded 2-core machine).
    let recv = |i: usize| got_images[i]["recv"].as_f64().expect("recv");
    let span = recv(FRAMES - 1) - recv(0);
    let expected = recorded / rate;
    assert!(
        span > expected * 0.7 && span < expected * 1.3 + 0.3,
        "images arrived over {span:.3} s; recorded {recorded:.3} s at rate {rate} is {expected:.3} s"
    );
}
