//! Shared by the DDS tests of `skytrack run` and the split nodes: synthetic bags, replay's poses, the Cyclone
//! subscriber's JSON.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;
use skytrack_msgs::tf2_msgs::TFMessage;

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
    let bag = dir.join("bag");
    run_ok(
        Command::new(skytrack())
            .args([
                "synth",
                "--scene",
                "thesis",
                "--encoding",
                "mono8",
                "--frames",
            ])
            .arg(frames.to_string())
            .arg("--out")
            .arg(&bag),
        "skytrack synth",
    );
    bag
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
