//! Shared by the DDS tests of `skytrack run` and the split nodes: synthetic bags, replay's poses, the
//! start-up of a node and a Cyclone subscriber, the subscriber's JSON. Needs `ros_netns.rs` as `netns`.

#![allow(dead_code)]
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc::Receiver;
use std::time::Duration;

use serde_json::Value;
use skytrack_msgs::tf2_msgs::TFMessage;

use crate::netns::{Netns, Proc, wait_line};

pub fn skytrack() -> &'static str {
    env!("CARGO_BIN_EXE_skytrack")
}

pub fn run_ok(cmd: &mut Command, what: &str) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {what}: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A synthetic thesis bag (mono8: small enough for best-effort DDS without raised buffers).
pub fn thesis_bag(dir: &Path, frames: usize) -> PathBuf {
    synth_thesis(dir, frames, &["--encoding", "mono8"])
}

/// `skytrack synth --scene thesis` with `frames` frames and the image options `image_args`,
/// into `dir/bag`.
pub fn synth_thesis(dir: &Path, frames: usize, image_args: &[&str]) -> PathBuf {
    let bag = dir.join("bag");
    run_ok(
        Command::new(skytrack())
            .args(["synth", "--scene", "thesis"])
            .args(image_args)
            .arg("--frames")
            .arg(frames.to_string())
            .arg("--out")
            .arg(&bag),
        "skytrack synth",
    );
    bag
}

/// A mono8 thesis bag and replay's /tf for it.
pub fn bag_and_replay(dir: &Path, frames: usize) -> (PathBuf, BTreeMap<u64, Poses>) {
    let bag = thesis_bag(dir, frames);
    let replayed = dir.join("replay.mcap");
    replay(&bag, &replayed);
    (bag, bag_tf(&replayed, "/tf"))
}

/// `skytrack run --config CONFIG ARGS` in `ns` (info log in `dir/run.log`) and its stdout.
pub fn spawn_run(ns: &Netns, dir: &Path, config: &Path, args: &[&str]) -> (Proc, Receiver<String>) {
    let mut cmd = ns.command(skytrack());
    cmd.arg("run")
        .arg("--config")
        .arg(config)
        .args(args)
        .env("RUST_LOG", "info");
    let mut node = Proc::spawn(cmd, "skytrack run", &dir.join("run.log"));
    let out = node.lines();
    (node, out)
}

/// A Python peer `script ARGS` of tests/python in `ns` (log in `dir/<script>.log`) and its stdout.
pub fn spawn_python(
    ns: &Netns,
    dir: &Path,
    script: &str,
    args: &[&str],
) -> (Proc, Receiver<String>) {
    let mut cmd = ns.python(script);
    cmd.args(args);
    let mut p = Proc::spawn(cmd, script, &dir.join(format!("{script}.log")));
    let out = p.lines();
    (p, out)
}

/// Waits until a Cyclone peer says it matched its DDS peers (`"ready"`); panics with every log.
pub fn wait_ready(out: &Receiver<String>, what: &str, logs: &[&Proc]) {
    wait_line(out, Duration::from_secs(60), what, logs, |l| {
        l.contains("\"ready\"")
    });
}

/// Stops `p` with SIGTERM, asserts it exited successfully and returns its summary line (the first
/// line of its stdout that `summary` accepts).
pub fn stop(p: &mut Proc, out: &Receiver<String>, summary: impl Fn(&str) -> bool) -> String {
    p.terminate();
    let status = p
        .wait_timeout(Duration::from_secs(30))
        .unwrap_or_else(|| panic!("{} ignored SIGTERM\n{}", p.what, p.log_text()));
    assert!(
        status.success(),
        "{} exited {status}\n{}",
        p.what,
        p.log_text()
    );
    wait_line(out, Duration::from_secs(5), "the summary", &[&*p], summary)
}

/// `skytrack run`'s summary line.
pub fn run_summary(line: &str) -> bool {
    line.starts_with("ran ")
}

/// ros_sub.py's report (`{"tf": ...}`, once it has what it expected or timed out), parsed.
pub fn wait_report(out: &Receiver<String>, limit: Duration, logs: &[&Proc]) -> Value {
    let line = wait_line(out, limit, "the subscriber's report", logs, |l| {
        l.starts_with("{\"tf\"")
    });
    serde_json::from_str(&line).unwrap_or_else(|e| panic!("subscriber JSON: {e}: {line}"))
}

/// The /tf messages of ros_sub.py's report that carry poses, in the order received.
pub fn received_tf(report: &Value) -> Vec<(u64, Poses)> {
    report["tf"]
        .as_array()
        .expect("tf list")
        .iter()
        .map(json_poses)
        .filter_map(|(s, p)| s.map(|s| (s, p)))
        .collect()
}

/// The first /tf_static message of ros_sub.py's report (transient local: it must be there) and
/// replay's.
pub fn tf_static_pair<'a>(report: &Value, replay: &'a BTreeMap<u64, Poses>) -> (Poses, &'a Poses) {
    let statics = report["tf_static"].as_array().expect("tf_static list");
    assert!(
        !statics.is_empty(),
        "/tf_static not received (transient local)"
    );
    let (_, got) = json_poses(&statics[0]);
    let want = replay.values().next().expect("replay wrote /tf_static");
    (got, want)
}

/// `skytrack run` with ros_sub.py receiving its `/tf`, `/tf_static` and `/diagnostics`, started
/// the way every live test starts them: the node first, then the subscriber, until it has matched
/// the node's writers (so no output is sent before someone hears it).
pub struct Live {
    pub node: Proc,
    node_out: Receiver<String>,
    pub sub: Proc,
    sub_out: Receiver<String>,
}

/// What a [`Live`] run left: the subscriber's report, the node's summary line and its log.
pub struct LiveResult {
    pub report: Value,
    pub summary: String,
    pub log: String,
}

impl Live {
    pub fn start(
        ns: &Netns,
        dir: &Path,
        config: &Path,
        node_args: &[&str],
        sub_args: &[&str],
    ) -> Self {
        let (node, node_out) = spawn_run(ns, dir, config, node_args);
        let (sub, sub_out) = spawn_python(ns, dir, "ros_sub.py", sub_args);
        wait_ready(
            &sub_out,
            "the Cyclone subscriber matching skytrack's /tf and /tf_static",
            &[&node, &sub],
        );
        Self {
            node,
            node_out,
            sub,
            sub_out,
        }
    }

    /// Waits for the subscriber's report (after the camera has sent everything), then stops the
    /// node; panics with both logs if either fails.
    pub fn finish(mut self) -> LiveResult {
        let report = wait_report(
            &self.sub_out,
            Duration::from_secs(120),
            &[&self.node, &self.sub],
        );
        let summary = stop(&mut self.node, &self.node_out, run_summary);
        LiveResult {
            report,
            summary,
            log: self.node.log_text(),
        }
    }
}

/// A synthetic `fullfield` bag (two cameras, mono8) and the `cameras:` config synth writes for it.
pub fn fullfield_bag(dir: &Path, frames: usize) -> (PathBuf, PathBuf) {
    let bag = dir.join("fullfield");
    run_ok(
        Command::new(skytrack())
            .args(["synth", "--scene", "fullfield", "--encoding", "mono8"])
            .args(["--frames", &frames.to_string(), "--out"])
            .arg(&bag),
        "skytrack synth",
    );
    let config = bag.join(skytrack_synth::MULTI_CAMERA_CONFIG);
    (bag, config)
}

/// `skytrack replay` of `bag` with its own `config.yaml`.
pub fn replay(bag: &Path, out: &Path) {
    replay_with(&bag.join("config.yaml"), bag, out);
}

pub fn replay_with(config: &Path, bag: &Path, out: &Path) {
    run_ok(
        Command::new(skytrack())
            .arg("replay")
            .arg("--config")
            .arg(config)
            .arg("--input")
            .arg(bag)
            .arg("--output")
            .arg(out),
        "skytrack replay",
    );
}

pub type Pose = ([f64; 3], [f64; 4]);
pub type Poses = BTreeMap<(String, String), Pose>;

/// The robots' poses only: tags are solved per frame, but ball tracks carry state across frames,
/// so after skipped frames (or without a balls node) they rightly differ from replay's.
pub fn robots(p: &Poses) -> Poses {
    p.iter()
        .filter(|((_, child), _)| child.starts_with("robot_"))
        .map(|(k, v)| (k.clone(), *v))
        .collect()
}

/// stamp -> (frame_id, child) -> pose, from a bag's TFMessage topic.
pub fn bag_tf(path: &Path, topic: &str) -> BTreeMap<u64, Poses> {
    let reader = skytrack_bag::BagReader::open(path).expect("bag opens");
    let mut out: BTreeMap<u64, Poses> = BTreeMap::new();
    for m in reader.messages(Some(&[topic])).expect("messages") {
        let m: TFMessage = m.expect("message").decode().expect("TFMessage");
        for t in m.transforms {
            let tr = &t.transform;
            out.entry(t.header.stamp.as_nanos()).or_default().insert(
                (t.header.frame_id.clone(), t.child_frame_id.clone()),
                (
                    [tr.translation.x, tr.translation.y, tr.translation.z],
                    [tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w],
                ),
            );
        }
    }
    out
}

/// One /tf message of ros_sub.py's JSON: its stamp (none when empty) and poses.
pub fn json_poses(msg: &Value) -> (Option<u64>, Poses) {
    let mut stamp = None;
    let mut poses = BTreeMap::new();
    for t in msg.as_array().expect("tf message is a list") {
        stamp = t["stamp_ns"].as_u64();
        let f = |v: &Value, i: usize| v[i].as_f64().expect("number");
        poses.insert(
            (
                t["frame_id"].as_str().expect("frame_id").to_string(),
                t["child"].as_str().expect("child").to_string(),
            ),
            (
                [f(&t["t"], 0), f(&t["t"], 1), f(&t["t"], 2)],
                [f(&t["q"], 0), f(&t["q"], 1), f(&t["q"], 2), f(&t["q"], 3)],
            ),
        );
    }
    (stamp, poses)
}

pub fn assert_same_poses(what: &str, got: &Poses, want: &Poses) {
    assert_poses_within(what, got, want, 1e-9);
}

/// As [`assert_same_poses`], within `tolerance` (metres, and the same for quaternion parts).
pub fn assert_poses_within(what: &str, got: &Poses, want: &Poses, tolerance: f64) {
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "{what}: frames differ"
    );
    for (k, (t, q)) in got {
        let (wt, wq) = &want[k];
        for i in 0..3 {
            assert!(
                (t[i] - wt[i]).abs() < tolerance,
                "{what} {k:?}: translation {t:?} vs {wt:?}"
            );
        }
        for i in 0..4 {
            assert!(
                (q[i] - wq[i]).abs() < tolerance,
                "{what} {k:?}: rotation {q:?} vs {wq:?}"
            );
        }
    }
}

/// The `/diagnostics` value `key` of the last report in ros_sub.py's JSON.
pub fn last_diagnostic(got: &Value, key: &str) -> String {
    let diags = got["diagnostics"].as_array().expect("diagnostics");
    let last = diags.last().expect("a /diagnostics message");
    last[0]["values"][key]
        .as_str()
        .unwrap_or_else(|| panic!("no {key} in {last}"))
        .to_string()
}
