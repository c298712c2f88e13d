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
//! printed under each rate's row, and then the node's CPU time per processed frame by thread
//! (from /proc: `decode-<camera>`, `tags-<camera>`, `balls-<camera>`, the background `tag-scan`
//! and `balls-full`, DDS), which says where the time goes however the cores were shared.
//! The camera writes frames it serialized once (see tests/python/ros_latency.py), as a driver
//! writes its frame buffer: Python's serializer would otherwise take ~18 ms of CPU per JPEG
//! from the node on a 2-core machine.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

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
        "{:>8} {:>9} {:>10} {:>5} {:>5} {:>8} {:>8} {:>8} {:>8} {:>11} {:>11} {:>10} {:>10}  node summary",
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
        "stamp p99",
        "steady p50",
        "steady p99"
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
        // Per-thread CPU before the node exits: where the time goes, independent of how the
        // two cores were shared with the camera peer.
        let cpu = thread_cpu(node.child.id());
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
        // In send order: the frames after the first second are the steady state (the first
        // frame waits for its own whole-frame scans, and the frames behind it queue).
        let skip = rate.round() as usize;
        let mut steady: Vec<f64> = lat.iter().skip(skip).copied().collect();
        steady.sort_by(f64::total_cmp);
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
            "{:>8} {:>9.1} {:>10.1} {:>5} {:>5} {:>8} {:>8.1} {:>8.1} {:>8.1} {:>11.1} {:>11.1} {:>10.1} {:>10.1}  {}",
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
            percentile(&steady, 0.5),
            percentile(&steady, 0.99),
            summary
        );
        println!("{:>8} {stages}", "");
        let processed: f64 = summary
            .split("processed ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .and_then(|s| s.parse().ok())
            .unwrap_or(f64::NAN);
        let total: f64 = cpu.iter().map(|(_, ms)| ms).sum();
        let per_frame: Vec<String> = cpu
            .iter()
            .filter(|(_, ms)| *ms / processed >= 0.05)
            .map(|(name, ms)| format!("{name} {:.1}", ms / processed))
            .collect();
        println!(
            "{:>8} node CPU ms per processed frame: total {:.1} = {}",
            "",
            total / processed,
            per_frame.join(", ")
        );
    }
}

/// CPU time (user + system, ms) of each thread of process `pid`, summed by thread name,
/// largest first. Threads that already ended are not counted.
fn thread_cpu(pid: u32) -> Vec<(String, f64)> {
    let tick_ms = 1e3 / 100.0; // USER_HZ is 100 on Linux
    let mut by_name: std::collections::BTreeMap<String, f64> = Default::default();
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return Vec::new();
    };
    for task in tasks.flatten() {
        let path = task.path();
        let (Ok(comm), Ok(stat)) = (
            std::fs::read_to_string(path.join("comm")),
            std::fs::read_to_string(path.join("stat")),
        ) else {
            continue;
        };
        // Fields after the ")" that closes the name: state is field 3, utime 14, stime 15.
        let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else {
            continue;
        };
        let fields: Vec<&str> = rest.split_whitespace().collect();
        let ticks: f64 = [11, 12]
            .iter()
            .filter_map(|&i| fields.get(i).and_then(|f| f.parse::<f64>().ok()))
            .sum();
        // Thread pools name their threads "name-N": group them.
        let name = comm.trim().trim_end_matches(|c: char| c.is_ascii_digit());
        let name = name.trim_end_matches(['-', '_', ' ']).to_owned();
        *by_name.entry(name).or_default() += ticks * tick_ms;
    }
    let mut v: Vec<(String, f64)> = by_name.into_iter().collect();
    v.sort_by(|a, b| b.1.total_cmp(&a.1));
    v
}
