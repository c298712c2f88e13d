//! End to end, the after-the-game workflow on synthetic data: `skytrack synth` -> `skytrack
//! replay` (skytrack's /tf, the truth) -> `scripts/simulate_robot_estimate.py` (the robot's own
//! localization: the ground truth plus noise, latency, a flip window, in its own `map` frame) ->
//! `skytrack compare --json`, asserting that compare gives back what the simulator injected,
//! within bounds measured on these exact inputs (printed by the test).
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

#[path = "cli_common.rs"]
mod cli_common;
use cli_common::skytrack;

/// Frames of the `thesis` scene (20 fps: 0.75 s). robot_4 walks the longest, curved path in
/// them (about 0.45 m), which the offset and the SE(2) yaw need.
const FRAMES: u32 = 16;
const ROBOT: &str = "robot_4";
/// Injected: position noise per axis (m), yaw noise (deg), latency (s), rate (Hz).
const NOISE_POS: f64 = 0.01;
const NOISE_YAW_DEG: f64 = 1.0;
const LATENCY: f64 = 0.05;
const RATE: &str = "100";
/// The flip window, seconds after the first truth stamp (10 poses at 100 Hz).
const FLIP: [&str; 2] = ["0.3", "0.4"];
/// field -> map: x, y (m), yaw (deg).
const MAP: [f64; 3] = [0.4, -0.3, 8.0];

/// synth + replay of `FRAMES` thesis frames into `dir`; returns (synthetic bag, skytrack's output).
fn synth_replay(dir: &Path) -> (PathBuf, PathBuf) {
    let bag = dir.join("thesis");
    let out = dir.join("thesis.mcap");
    let (bag_s, out_s) = (bag.to_str().unwrap(), out.to_str().unwrap());
    skytrack(&[
        "synth",
        "--scene",
        "thesis",
        "--frames",
        &FRAMES.to_string(),
        "--seed",
        "1",
        "--out",
        bag_s,
    ]);
    let config = bag.join("config.yaml");
    skytrack(&[
        "replay",
        "--config",
        config.to_str().unwrap(),
        "--input",
        bag_s,
        "--output",
        out_s,
    ]);
    (bag, out)
}

/// Runs the simulator on `bag` into `out` with the injected noise, the flip window, `latency`
/// and `map` (field -> map); returns what it printed (its JSON summary).
fn simulate(bag: &Path, out: &Path, latency: f64, map: [f64; 3]) -> Value {
    let script = skytrack_pypeer::workspace_root().join("scripts/simulate_robot_estimate.py");
    let o = Command::new(skytrack_pypeer::python())
        .arg(&script)
        .arg(bag)
        .arg(out)
        .args(["--robot", ROBOT, "--rate", RATE, "--seed", "1"])
        .args(["--noise-pos", &NOISE_POS.to_string()])
        .args(["--noise-yaw-deg", &NOISE_YAW_DEG.to_string()])
        .args(["--latency", &latency.to_string()])
        .args(["--flip", FLIP[0], FLIP[1], "--map-offset"])
        .args(map.map(|v| v.to_string()))
        .output()
        .expect("cannot start the simulator");
    assert!(
        o.status.success(),
        "simulate_robot_estimate.py failed: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("simulator output is not JSON")
}

/// `skytrack compare` of `estimate`'s pose topic against skytrack's `field -> ROBOT`, with
/// `extra` options; returns the JSON report and prints the table.
fn compare(truth: &Path, estimate: &Path, json: &Path, extra: &[&str]) -> Value {
    let t = format!("{}:/tf:field.{ROBOT}", truth.display());
    let e = format!("{}:/{ROBOT}/pose", estimate.display());
    let mut args = vec!["compare", "--truth", &t, "--estimate", &e];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--json", json.to_str().unwrap()]);
    println!("{}", skytrack(&args));
    serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap()
}

fn f(v: &Value, path: &[&str]) -> f64 {
    let mut v = v;
    for k in path {
        v = &v[k];
    }
    v.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number: {v}"))
}

/// The injected position noise seen as APE trans_part: per-axis sigma in x and y, so the
/// expected RMSE is sqrt(2) sigma (skytrack's own error, about 1.5 mm, is small beside it).
fn assert_noise(report: &Value, what: &str) {
    let rmse = f(report, &["ape", "trans_part", "rmse"]);
    let expected = NOISE_POS * 2f64.sqrt();
    println!("{what}: APE trans_part rmse {rmse:.5} m, injected {expected:.5} m");
    assert!((rmse / expected - 1.0).abs() < 0.3, "{what}: rmse {rmse}");
    let angle = f(report, &["ape", "angle_deg", "rmse"]);
    println!("{what}: APE angle_deg rmse {angle:.3} deg, injected {NOISE_YAW_DEG} deg");
    assert!(
        (angle / NOISE_YAW_DEG - 1.0).abs() < 0.3,
        "{what}: angle {angle}"
    );
}

fn assert_flips(report: &Value, sim: &Value, what: &str) {
    let flipped = sim["flipped"].as_u64().unwrap();
    let found = report["flips"]["count"].as_u64().unwrap();
    println!("{what}: flips found {found}, injected {flipped}");
    assert_eq!(flipped, 10, "{what}: the window holds 10 poses at 100 Hz");
    assert_eq!(found, flipped, "{what}: flips");
}

/// The SE(2) alignment is `truth_from_estimate`, i.e. field -> map: yaw, x, y as injected.
fn assert_alignment(report: &Value, what: &str, yaw_deg: f64, xy_m: f64) {
    let a = &report["alignment"];
    let r = |i: usize, j: usize| a["rotation"][i][j].as_f64().unwrap();
    let yaw = r(1, 0).atan2(r(0, 0)).to_degrees();
    let (x, y) = (
        a["translation"][0].as_f64().unwrap(),
        a["translation"][1].as_f64().unwrap(),
    );
    let (dyaw, dx, dy) = (yaw - MAP[2], x - MAP[0], y - MAP[1]);
    println!(
        "{what}: field -> map found yaw {yaw:.4} deg, x {x:.5} m, y {y:.5} m; error {dyaw:+.4} deg, {dx:+.5} m, {dy:+.5} m"
    );
    assert!(dyaw.abs() < yaw_deg, "{what}: yaw {yaw}");
    assert!(dx.abs() < xy_m && dy.abs() < xy_m, "{what}: x {x}, y {y}");
}

#[test]
fn compare_gives_back_the_simulated_robots_latency_flips_noise_and_map() {
    let dir = tempfile::tempdir().unwrap();
    let (bag, truth) = synth_replay(dir.path());

    // 1. Latency, flips, noise: the estimate's `map` coincides with `field` (--estimate-offset
    // here without alignment, both in one frame; the last test adds the map offset).
    // Measured (seed 1): offset error -1.15 ms (±1.54 ms reported; seeds 2-5: -0.50, -0.86,
    // +2.43, +0.63 ms), trans_part rmse 0.01268 m (0.90 of injected), angle_deg 0.993 deg.
    let est = dir.path().join("estimate_field");
    let sim = simulate(&bag, &est, LATENCY, [0.0; 3]);
    let r = compare(
        &truth,
        &est,
        &dir.path().join("a.json"),
        &["--estimate-offset"],
    );
    let offset = f(&r, &["time_offset_s"]);
    let std = f(&r, &["time_offset", "std_s"]);
    println!(
        "offset {offset:.6} s (±{std:.6}), injected latency {LATENCY} s, error {:+.2e} s",
        offset + LATENCY
    );
    assert!((offset + LATENCY).abs() < 0.003, "time offset {offset}");
    assert_flips(&r, &sim, "latency");
    assert_noise(&r, "latency");

    // 2. field -> map found by --align se2 (no latency). Measured (seed 1): yaw error -0.30
    // deg, x +6.1 mm, y -6.7 mm (seeds 2-5: yaw -0.48, +0.38, +0.57, +1.35 deg; the path is
    // 0.45 m long, and x/y follow the yaw error through the robot's 1.5 m from the centre).
    let est = dir.path().join("estimate_map");
    let sim = simulate(&bag, &est, 0.0, MAP);
    let report = dir.path().join("report");
    let config = bag.join("config.yaml");
    let r = compare(
        &truth,
        &est,
        &dir.path().join("b.json"),
        &[
            "--align",
            "se2",
            "--report",
            report.to_str().unwrap(),
            "--config",
            config.to_str().unwrap(),
        ],
    );
    assert_alignment(&r, "map", 0.8, 0.018);
    assert_flips(&r, &sim, "map");
    assert_noise(&r, "map");
    assert_report(&report, &r);
}

/// `--report DIR`: index.html names the estimate, shows its RMSE as the JSON has it, draws the
/// thesis field of the config, and every chart it shows is a PNG of the charts' width.
fn assert_report(dir: &Path, r: &Value) {
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    let rmse = format!("{:.6}", f(r, &["ape", "trans_part", "rmse"]));
    assert!(html.contains(&format!("/{ROBOT}/pose")), "{html}");
    assert!(html.contains(&rmse), "APE rmse {rmse} not in the page");
    assert!(html.contains("field drawn: 5.48 x 3.94 m"), "{html}");
    let charts: Vec<&str> = html
        .split("<img src=\"")
        .skip(1)
        .filter_map(|s| s.split('"').next())
        .collect();
    for want in [
        "trajectories.png",
        "ape_trans_part_over_time.png",
        "ape_angle_deg_over_time.png",
        "rpe_trans_part_over_time.png",
        "ape_trans_part_histogram.png",
        "ape_trans_part_rmse.png",
    ] {
        assert!(charts.contains(&want), "{want} not in {charts:?}");
    }
    for c in &charts {
        let png = std::fs::read(dir.join(c)).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{c} is not a PNG");
        let width = u32::from_be_bytes(png[16..20].try_into().unwrap());
        assert_eq!(width, 1100, "{c}");
    }
}

/// The whole robot at once: latency and a `map` offset from `field`, `--align se2
/// --estimate-offset`: the offset is searched with the SE(2) alignment refitted at every
/// candidate. Three more unknowns on a 0.75 s path leave the offset less determined than in
/// one frame: measured (seed 1) -55.1 ms for the injected -50 ms, reported ±5.5 ms; so the
/// bound is the reported uncertainty (3 sigma), itself bounded.
#[test]
fn compare_gives_back_latency_and_map_together() {
    let dir = tempfile::tempdir().unwrap();
    let (bag, truth) = synth_replay(dir.path());
    let est = dir.path().join("estimate");
    let sim = simulate(&bag, &est, LATENCY, MAP);
    let r = compare(
        &truth,
        &est,
        &dir.path().join("c.json"),
        &["--align", "se2", "--estimate-offset"],
    );
    let offset = f(&r, &["time_offset_s"]);
    let std = f(&r, &["time_offset", "std_s"]);
    println!("offset {offset:.6} s (±{std:.6}), injected latency {LATENCY} s");
    assert!(std < 0.008, "offset uncertainty {std} s");
    assert!(
        (offset + LATENCY).abs() < 3.0 * std,
        "time offset {offset} ± {std}"
    );
    assert_alignment(&r, "map+latency", 0.8, 0.018);
    assert_flips(&r, &sim, "map+latency");
    assert_noise(&r, "map+latency");
}

/// Balls: skytrack's /balls from the replay against the simulated robot's ball estimates
/// (BallArray in `base_footprint`, its pose belief on /tf as `map -> base_footprint`, `map` at
/// `MAP` in `field`, resolved by `--fixed-tf`), with ball noise, misses and false reports
/// injected. Measured (seed 1): 14 messages (the first and last camera frames fall outside the
/// robot's pose span), tp 12, false 2, miss 2 as injected, precision = recall = 12/14; x/y
/// error rmse 0.0246 m for an injected 0.0283 m (0.02 m per axis; 12 errors), all 1-2 m from
/// robot_4.
#[test]
fn compare_scores_the_simulated_robots_balls() {
    let dir = tempfile::tempdir().unwrap();
    let (bag, truth) = synth_replay(dir.path());
    let est = dir.path().join("estimate_balls");
    let script = skytrack_pypeer::workspace_root().join("scripts/simulate_robot_estimate.py");
    let o = Command::new(skytrack_pypeer::python())
        .arg(&script)
        .arg(&bag)
        .arg(&est)
        .args([
            "--robot",
            ROBOT,
            "--rate",
            RATE,
            "--seed",
            "1",
            "--latency",
            "0",
        ])
        .arg("--map-offset")
        .args(MAP.map(|v| v.to_string()))
        .args(["--balls", "/robot/balls", "--ball-noise", "0.02"])
        .args(["--ball-miss", "2", "--ball-false", "2"])
        .output()
        .expect("cannot start the simulator");
    assert!(
        o.status.success(),
        "simulate_robot_estimate.py failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let sim: Value = serde_json::from_slice(&o.stdout).unwrap();
    let injected = &sim["balls"];
    let fixed = format!("field.map={},{},{}", MAP[0], MAP[1], MAP[2]);
    let t = format!("{}:/balls", truth.display());
    let e = format!("{}:/robot/balls", est.display());
    let json = dir.path().join("balls.json");
    let mut args = vec![
        "compare",
        "--truth",
        &t,
        "--estimate",
        &e,
        "--fixed-tf",
        &fixed,
    ];
    args.extend_from_slice(&["--robot-frame", ROBOT, "--json", json.to_str().unwrap()]);
    let report = dir.path().join("ball_report");
    let mut with_report = args.clone();
    with_report.extend_from_slice(&["--report", report.to_str().unwrap(), "--field", "5.48x3.94"]);
    println!("{}", skytrack(&with_report));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let n = |v: &Value| v.as_u64().unwrap();
    let messages = n(&injected["messages"]);
    let (misses, falses) = (n(&injected["misses"]), n(&injected["false_reports"]));
    let truth_balls = n(&injected["truth_balls"]);
    let b = &r["balls"];
    println!(
        "balls: tp {} false {} miss {} (injected: {truth_balls} balls in {messages} messages, {misses} misses, {falses} false)",
        b["true_positives"], b["false_reports"], b["misses"]
    );
    assert_eq!(
        n(&r["covered"]),
        messages,
        "every message has a truth frame"
    );
    assert_eq!(n(&b["misses"]), misses, "misses");
    assert_eq!(n(&b["false_reports"]), falses, "false reports");
    assert_eq!(
        n(&b["true_positives"]),
        truth_balls - misses,
        "true positives"
    );
    let tp = (truth_balls - misses) as f64;
    let precision = f(&r, &["balls", "precision"]);
    let recall = f(&r, &["balls", "recall"]);
    assert!(
        (precision - tp / (tp + falses as f64)).abs() < 1e-12,
        "{precision}"
    );
    assert!((recall - tp / truth_balls as f64).abs() < 1e-12, "{recall}");
    let rmse = f(&r, &["balls", "error", "rmse"]);
    let expected = 0.02 * 2f64.sqrt();
    println!("balls: x/y error rmse {rmse:.4} m, injected {expected:.4} m");
    assert!(
        rmse > 0.5 * expected && rmse < 1.5 * expected,
        "ball rmse {rmse}"
    );
    // every ball binned by its distance from robot_4
    let binned: u64 = r["bins"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| n(&b["true_positives"]) + n(&b["false_reports"]) + n(&b["misses"]))
        .sum();
    assert_eq!(binned, truth_balls + falses, "bins");
    // --report: the page's summary row holds the counts as the JSON has them, and the charts
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    let row = format!(
        "<td>{}</td><td>{}</td><td>{}</td>",
        b["true_positives"], b["false_reports"], b["misses"]
    );
    assert!(html.contains(&row), "{row} not in {html}");
    for chart in [
        "balls_over_the_field.png",
        "ball_error_over_time.png",
        "ball_error_histogram.png",
        "ball_recall_by_distance.png",
        "ball_precision_by_distance.png",
    ] {
        assert!(html.contains(&format!("<img src=\"{chart}\"")), "{chart}");
        let png = std::fs::read(report.join(chart)).unwrap();
        assert!(png.starts_with(b"\x89PNG"), "{chart}");
    }
    // --fail-if on a ball report
    let fail = Command::new(env!("CARGO_BIN_EXE_skytrack"))
        .args(&args)
        .args(["--fail-if", "balls.recall > 0.5"])
        .output()
        .unwrap();
    assert!(!fail.status.success(), "the threshold is broken");
    assert!(String::from_utf8_lossy(&fail.stderr).contains("balls.recall > 0.5"));
}
