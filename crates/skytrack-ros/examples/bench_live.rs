//! Live-node benchmark: end-to-end latency from a Cyclone DDS camera's image write to the `/tf`
//! of that stamp, through `skytrack run`, at several input rates, beside the reference of the
//! same frames processed offline by `skytrack replay` (no DDS). All DDS participants run inside
//! a network namespace this binary creates (root needed).
//!
//! usage: cargo run --release -p skytrack-ros --example bench_live -- \
//!          --skytrack target/release/skytrack --bag DIR [--rates 2,5,10,20] [--repeat 3] [--tracking]
//!          [--queue-depth N]
//!
//! The bag's images may be raw or compressed. Each frame is stamped with the wall clock at its
//! write, so "stamp p50/p99" is image stamp to /tf reception in the subscriber (what a tf2
//! listener sees); "p50/p99" is write to the /tf's DDS source timestamp (the node's share).
//! `--tracking` runs with `tags.tracking.enabled: true`; `--queue-depth` is passed to
//! `skytrack run` (the depth of the runtime's queues). The node's per-stage p50/p99 line is
//! printed under each rate's row.

#[path = "../../../tests/ros_netns.rs"]
mod netns;

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use netns::{Netns, Proc, wait_line};

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let skytrack =
        PathBuf::from(arg(&args, "--skytrack").unwrap_or("target/release/skytrack".into()));
    let Some(bag) = arg(&args, "--bag").map(PathBuf::from) else {
        eprintln!("usage: bench_live --skytrack BIN --bag DIR [--rates 2,5,10] [--repeat 3]");
        std::process::exit(2);
    };
    let rates: Vec<f64> = arg(&args, "--rates")
        .unwrap_or("2,5,10,20".into())
        .split(',')
        .map(|r| r.parse().expect("--rates: numbers"))
        .collect();
    let repeat = arg(&args, "--repeat").unwrap_or("3".into());
    let queue_depth = arg(&args, "--queue-depth");
    let dir = tempfile::tempdir().expect("tempdir");
    let mut config = bag.join("config.yaml");
    if args.iter().any(|a| a == "--tracking") {
        let text = std::fs::read_to_string(&config).expect("config");
        let tracked = text.replacen(
            "tracking:\n    enabled: false",
            "tracking:\n    enabled: true",
            1,
        );
        assert_ne!(text, tracked, "the config has tags.tracking.enabled: false");
        config = dir.path().join("config.yaml");
        std::fs::write(&config, tracked).expect("config written");
    }

    // Reference: the same frames through replay, offline.
    let out = Command::new(&skytrack)
        .arg("replay")
        .arg("--config")
        .arg(&config)
        .arg("--input")
        .arg(&bag)
        .arg("--output")
        .arg(dir.path().join("replay.mcap"))
        .output()
        .expect("skytrack replay runs");
    assert!(
        out.status.success(),
        "replay: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let replay_fps: f64 = text
        .split(" frames/s")
        .next()
        .and_then(|s| s.rsplit('(').next())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(f64::NAN);
    println!(
        "reference: skytrack replay {:.1} frames/s = {:.1} ms/frame (no DDS)",
        replay_fps,
        1e3 / replay_fps
    );
    println!(
        "{:>8} {:>9} {:>10} {:>5} {:>5} {:>8} {:>8} {:>8} {:>8} {:>11} {:>11}  node summary",
        "rate Hz",
        "achieved",
        "write ms",
        "sent",
        "got",
        "dropped",
        "p50 ms",
        "p99 ms",
        "max ms",
        "stamp p50",
        "stamp p99"
    );
    let ns = Netns::new("bench");
    for rate in rates {
        let mut node_cmd = ns.command(&skytrack);
        node_cmd
            .arg("run")
            .arg("--config")
            .arg(&config)
            .args(
                queue_depth
                    .iter()
                    .flat_map(|d| ["--queue-depth", d.as_str()]),
            )
            .env("RUST_LOG", "warn");
        let mut node = Proc::spawn(node_cmd, "skytrack run", &dir.path().join("run.log"));
        let node_out = node.lines();
        let out = ns
            .python("ros_latency.py")
            .arg(&bag)
            .args([
                "--rate",
                &rate.to_string(),
                "--repeat",
                &repeat,
                "--now-stamps",
            ])
            .output()
            .expect("ros_latency.py runs");
        assert!(
            out.status.success(),
            "ros_latency.py: {}\n{}",
            String::from_utf8_lossy(&out.stderr),
            node.log_text()
        );
        node.terminate();
        node.wait_timeout(Duration::from_secs(20));
        let summary = wait_line(
            &node_out,
            Duration::from_secs(5),
            "summary",
            &[&node],
            |l| l.starts_with("ran "),
        );
        let stages = wait_line(
            &node_out,
            Duration::from_secs(5),
            "per-stage line",
            &[&node],
            |l| l.starts_with("stage ms p50/p99: "),
        );
        let v: serde_json::Value =
            serde_json::from_slice(&out.stdout).expect("ros_latency.py JSON");
        let mut lat: Vec<f64> = v["latency_ms"]
            .as_array()
            .expect("latency list")
            .iter()
            .filter_map(|x| x.as_f64())
            .collect();
        lat.sort_by(f64::total_cmp);
        let dropped = summary
            .split("dropped ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .unwrap_or("?");
        let mut write: Vec<f64> = v["write_ms"]
            .as_array()
            .expect("write list")
            .iter()
            .filter_map(|x| x.as_f64())
            .collect();
        write.sort_by(f64::total_cmp);
        let mut stamp: Vec<f64> = v["stamp_ms"]
            .as_array()
            .expect("stamp list")
            .iter()
            .filter_map(|x| x.as_f64())
            .collect();
        stamp.sort_by(f64::total_cmp);
        println!(
            "{:>8} {:>9.1} {:>10.1} {:>5} {:>5} {:>8} {:>8.1} {:>8.1} {:>8.1} {:>11.1} {:>11.1}  {}",
            rate,
            v["achieved_hz"].as_f64().unwrap_or(f64::NAN),
            percentile(&write, 0.5),
            v["sent"],
            v["received"],
            dropped,
            percentile(&lat, 0.5),
            percentile(&lat, 0.99),
            lat.last().copied().unwrap_or(f64::NAN),
            percentile(&stamp, 0.5),
            percentile(&stamp, 0.99),
            summary
        );
        println!("{:>8} {stages}", "");
    }
}
