//! Split-pipeline benchmark: end-to-end latency from a Cyclone DDS camera's image write to the
//! `/tf` of that stamp, through the split nodes (`skytrack node tags`, `balls`, `fusion`, and
//! `undistort` in remap mode), beside the reference of the composed node (`skytrack run`) on the
//! same frames at the same rates, in the same invocation. All DDS participants run inside a
//! network namespace this binary creates (root needed).
//!
//! usage: cargo run --release -p skytrack-nodes --example bench_split -- \
//!          --skytrack target/release/skytrack --bag DIR [--rates 1,2,5] [--repeat 2] [--remap]
//!
//! "p50/p99" is write to the /tf's DDS source timestamp (the pipeline's share, transport
//! included); "stamp p50" is image stamp to /tf reception in the subscriber.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

#[path = "../../../tests/ros_netns.rs"]
mod netns;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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

fn sorted(v: &serde_json::Value, key: &str) -> Vec<f64> {
    let mut out: Vec<f64> = v[key]
        .as_array()
        .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
        .unwrap_or_default();
    out.sort_by(f64::total_cmp);
    out
}

fn wait_log(p: &Proc, needle: &str, limit: Duration) {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if p.log_text().contains(needle) {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("{}: {needle:?} not logged\n{}", p.what, p.log_text());
}

fn spawn(ns: &Netns, skytrack: &Path, args: &[&str], config: &Path, log: &Path) -> Proc {
    let mut cmd = ns.command(skytrack);
    cmd.args(args)
        .arg("--config")
        .arg(config)
        .env("RUST_LOG", "info,rustdds=error,ros2_client=error");
    Proc::spawn(cmd, &args.join(" "), log)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let skytrack =
        PathBuf::from(arg(&args, "--skytrack").unwrap_or("target/release/skytrack".into()));
    let Some(bag) = arg(&args, "--bag").map(PathBuf::from) else {
        eprintln!(
            "usage: bench_split --skytrack BIN --bag DIR [--rates 1,2,5] [--repeat 2] [--remap]"
        );
        std::process::exit(2);
    };
    let rates: Vec<f64> = arg(&args, "--rates")
        .unwrap_or("1,2,5".into())
        .split(',')
        .map(|r| r.parse().expect("--rates: numbers"))
        .collect();
    let repeat = arg(&args, "--repeat").unwrap_or("2".into());
    let remap = args.iter().any(|a| a == "--remap");
    let dir = tempfile::tempdir().expect("tempdir");
    let mut config = bag.join("config.yaml");
    if remap {
        let text = std::fs::read_to_string(&config).expect("config");
        let changed = text.replacen("mode: points", "mode: remap", 1);
        assert_ne!(text, changed, "the config has undistort mode: points");
        config = dir.path().join("config.yaml");
        std::fs::write(&config, changed).expect("config written");
    }
    println!(
        "{:>9} {:>7} {:>8} {:>5} {:>5} {:>8} {:>8} {:>8} {:>10}",
        "pipeline", "rate Hz", "achieved", "sent", "got", "p50 ms", "p99 ms", "max ms", "stamp p50"
    );
    let ns = Netns::new("bench-split");
    for rate in rates {
        for split in [false, true] {
            let mut procs = Vec::new();
            if split {
                let fusion = spawn(
                    &ns,
                    &skytrack,
                    &["node", "fusion"],
                    &config,
                    &dir.path().join("fusion.log"),
                );
                let tags = spawn(
                    &ns,
                    &skytrack,
                    &["node", "tags"],
                    &config,
                    &dir.path().join("tags.log"),
                );
                let balls = spawn(
                    &ns,
                    &skytrack,
                    &["node", "balls"],
                    &config,
                    &dir.path().join("balls.log"),
                );
                wait_log(&tags, "tag_observations: matched", Duration::from_secs(30));
                wait_log(
                    &balls,
                    "ball_observations: matched",
                    Duration::from_secs(30),
                );
                procs.extend([fusion, tags, balls]);
                if remap {
                    let undistort = spawn(
                        &ns,
                        &skytrack,
                        &["node", "undistort"],
                        &config,
                        &dir.path().join("undistort.log"),
                    );
                    wait_log(&undistort, "image_rect: matched", Duration::from_secs(30));
                    procs.push(undistort);
                }
            } else {
                procs.push(spawn(
                    &ns,
                    &skytrack,
                    &["run"],
                    &config,
                    &dir.path().join("run.log"),
                ));
            }
            let mut outs: Vec<_> = procs.iter_mut().map(Proc::lines).collect();
            // Let the Python camera be discovered by every image reader before its first frame.
            std::thread::sleep(Duration::from_secs(2));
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
                "ros_latency.py: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let mut summaries = Vec::new();
            for (p, o) in procs.iter_mut().zip(outs.iter_mut()) {
                p.terminate();
                p.wait_timeout(Duration::from_secs(20));
                summaries.push(wait_line(
                    o,
                    Duration::from_secs(5),
                    "summary",
                    &[&*p],
                    |l| l.contains("ran "),
                ));
            }
            let v: serde_json::Value =
                serde_json::from_slice(&out.stdout).expect("ros_latency.py JSON");
            let lat = sorted(&v, "latency_ms");
            let stamp = sorted(&v, "stamp_ms");
            println!(
                "{:>9} {:>7} {:>8.1} {:>5} {:>5} {:>8.1} {:>8.1} {:>8.1} {:>10.1}",
                if split { "split" } else { "composed" },
                rate,
                v["achieved_hz"].as_f64().unwrap_or(f64::NAN),
                v["sent"],
                v["received"],
                percentile(&lat, 0.5),
                percentile(&lat, 0.99),
                lat.last().copied().unwrap_or(f64::NAN),
                percentile(&stamp, 0.5),
            );
            for s in summaries {
                println!("            {s}");
            }
        }
    }
}
