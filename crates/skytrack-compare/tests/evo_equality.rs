//! Equality with evo itself: the same TUM files through `evo_ape`/`evo_rpe` (the pinned PyPI
//! package in the test venv) and through skytrack-compare, every statistic and every element of
//! the error arrays compared, for every pose relation, each alignment, delta units f, m, d and
//! r, `--all_pairs` (by frames, distance and angle), `--t_offset` and `--t_max_diff`, on trajectories with noise, gaps and
//! unequal rates. A missing venv or evo fails the test; it never skips.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use skytrack_compare::{
    AlignMode, Association, DeltaUnit, Metric, Options, PoseRelation, RpeOptions, Trajectory,
    compare, tum,
};

fn truth_pose(t: f64) -> Isometry3<f64> {
    let p = Vector3::new(
        3.0 * (0.3 * t).cos(),
        2.0 * (0.5 * t).sin(),
        0.3 + 0.1 * t.sin(),
    );
    let r =
        UnitQuaternion::from_euler_angles(0.1 * (0.7 * t).sin(), 0.05 * (0.3 * t).cos(), 0.4 * t);
    Isometry3::from_parts(Translation3::from(p), r)
}

/// Truth at 30 Hz with a 1 s gap; estimates with jittered stamps, noise, a gap, in a frame
/// that differs from the truth's by a similarity (so every alignment has work to do).
fn write_inputs(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let mut truth = Trajectory::new("truth");
    for i in 0..600 {
        let t = 100.0 + i as f64 / 30.0;
        if (108.0..109.0).contains(&t) {
            continue;
        }
        truth.push(t, truth_pose(t));
    }
    let world_from_est = Isometry3::from_parts(
        Translation3::new(0.5, -0.3, 0.1),
        UnitQuaternion::from_euler_angles(0.02, -0.01, 0.3),
    );
    let scale = 1.02;
    let noise_p = Normal::new(0.0, 0.02).unwrap();
    let noise_r = Normal::new(0.0, 0.01).unwrap();
    let mut estimate = |rate: f64, gap: std::ops::Range<f64>, n: usize| {
        let mut e = Trajectory::new("estimate");
        for i in 0..n {
            let t = 100.2 + i as f64 / rate + rng.random_range(-0.003..0.003);
            if gap.contains(&t) {
                continue;
            }
            let noisy = Isometry3::new(
                Vector3::from_fn(|_, _| noise_p.sample(&mut rng)),
                Vector3::from_fn(|_, _| noise_r.sample(&mut rng)),
            );
            let p = truth_pose(t) * noisy;
            let mut in_est = world_from_est.inverse() * p;
            in_est.translation.vector *= scale;
            e.push(t, in_est);
        }
        e
    };
    let slow = estimate(25.0, 114.0..114.6, 480);
    let fast = estimate(45.0, 104.0..104.3, 880);
    let paths = (
        dir.join("truth.txt"),
        dir.join("est25.txt"),
        dir.join("est45.txt"),
    );
    std::fs::write(&paths.0, tum::format_tum(&truth)).unwrap();
    std::fs::write(&paths.1, tum::format_tum(&slow)).unwrap();
    std::fs::write(&paths.2, tum::format_tum(&fast)).unwrap();
    (paths.0, paths.1, paths.2)
}

/// Our options from evo's arguments, so each case states its evo command line once.
fn options_from_evo_args(tool: &str, relation: PoseRelation, args: &[&str]) -> Options {
    let mut o = Options {
        metric: if tool == "ape" {
            Metric::Ape
        } else {
            Metric::Rpe
        },
        relations: vec![relation],
        association: Association::Evo { t_max_diff: 0.01 },
        flips: None,
        rpe: RpeOptions::default(),
        ..Options::default()
    };
    let (mut align, mut scale) = (false, false);
    let mut t_max_diff = 0.01;
    let mut it = args.iter();
    while let Some(&a) = it.next() {
        let mut value = || it.next().unwrap().parse::<f64>().unwrap();
        match a {
            "-a" => align = true,
            "-s" => scale = true,
            "--align_origin" => o.align = AlignMode::Origin,
            "--n_to_align" => o.n_to_align = Some(value() as usize),
            "--t_offset" => o.t_offset = value(),
            "--t_max_diff" => t_max_diff = value(),
            "-d" => o.rpe.delta = value(),
            "-t" => o.rpe.tol = value(),
            "-u" => {
                o.rpe.unit = match *it.next().unwrap() {
                    "f" => DeltaUnit::Frames,
                    "m" => DeltaUnit::Meters,
                    "d" => DeltaUnit::Degrees,
                    "r" => DeltaUnit::Radians,
                    u => panic!("unit {u}"),
                }
            }
            "--all_pairs" => o.rpe.all_pairs = true,
            "--pairs_from_reference" => o.rpe.pairs_from_reference = true,
            "--project_to_plane" => {
                assert_eq!(*it.next().unwrap(), "xy");
                o.project_to_xy = true;
            }
            other => panic!("case uses an evo argument the test does not map: {other}"),
        }
    }
    o.association = Association::Evo { t_max_diff };
    match (align, scale) {
        (true, true) => o.align = AlignMode::Sim3,
        (true, false) => o.align = AlignMode::Se3,
        (false, true) => o.align = AlignMode::Scale,
        (false, false) => {}
    }
    o
}

/// evo creates `~/.evo` (settings, version file) on its first import without a lock: two tests
/// starting evo at once on a fresh machine race (`FileExistsError`). One import, once per test
/// binary, before any evo process starts.
fn init_evo_settings_once() {
    static INIT: std::sync::Once = std::sync::Once::new();
    INIT.call_once(|| {
        let out = Command::new(skytrack_pypeer::python())
            .args(["-c", "import evo.tools.settings"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "importing evo's settings failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    });
}

fn evo_bin(name: &str) -> PathBuf {
    init_evo_settings_once();
    let python = skytrack_pypeer::python();
    let bin = python.parent().unwrap().join(name);
    assert!(
        bin.exists(),
        "{} is missing: run scripts/setup.sh (evo is pinned in scripts/requirements-test.txt)",
        bin.display()
    );
    bin
}

struct Case {
    tool: &'static str,
    relation: PoseRelation,
    estimate: usize,
    args: Vec<&'static str>,
}

fn cases() -> Vec<Case> {
    use PoseRelation::*;
    let evo_relations = [Full, TransPart, RotPart, AngleDeg, AngleRad, PointDistance];
    let mut c = Vec::new();
    let mut add = |tool, relation, estimate, args: &[&'static str]| {
        c.push(Case {
            tool,
            relation,
            estimate,
            args: args.to_vec(),
        })
    };
    for r in evo_relations {
        add("ape", r, 0, &[]);
        add("ape", r, 0, &["-a"]);
        add("rpe", r, 0, &[]);
    }
    for r in [TransPart, AngleDeg, Full] {
        add("ape", r, 0, &["-a", "-s"]);
        add("ape", r, 1, &["-s"]);
        add("ape", r, 0, &["--align_origin"]);
        add("ape", r, 1, &["-a", "--n_to_align", "120"]);
    }
    for r in [TransPart, RotPart] {
        add(
            "ape",
            r,
            0,
            &["--t_offset", "0.004", "--t_max_diff", "0.02"],
        );
        add("ape", r, 1, &["--t_offset", "-0.0061"]);
        add("ape", r, 1, &["--t_max_diff", "0.005"]);
    }
    for r in [TransPart, AngleDeg] {
        add("rpe", r, 0, &["-d", "5", "-u", "f", "--all_pairs"]);
        add("rpe", r, 1, &["-d", "7", "-u", "f"]);
        add("rpe", r, 0, &["-d", "1.0", "-u", "m"]);
        add(
            "rpe",
            r,
            1,
            &["-d", "0.5", "-u", "m", "--all_pairs", "-t", "0.05"],
        );
        add("rpe", r, 0, &["-a", "-s", "-d", "0.8", "-u", "m"]);
        add(
            "rpe",
            r,
            1,
            &["-d", "0.8", "-u", "m", "--pairs_from_reference"],
        );
    }
    for r in [TransPart, AngleDeg, Full] {
        add("ape", r, 0, &["-a", "--project_to_plane", "xy"]);
        add("rpe", r, 1, &["--project_to_plane", "xy"]);
    }
    for r in [TransPart, AngleDeg] {
        add("rpe", r, 0, &["-d", "10", "-u", "d"]);
        add("rpe", r, 1, &["-d", "0.3", "-u", "r", "-a"]);
        add(
            "rpe",
            r,
            0,
            &["-d", "20", "-u", "d", "--all_pairs", "-t", "0.05"],
        );
        add(
            "rpe",
            r,
            1,
            &["-d", "0.2", "-u", "r", "--all_pairs", "-t", "0.1", "-a"],
        );
    }
    for r in [Full, PointDistance, AngleRad] {
        add(
            "rpe",
            r,
            1,
            &["-a", "-s", "-d", "3", "--all_pairs", "--t_offset", "0.002"],
        );
    }
    c
}

fn close(ours: f64, theirs: f64, tol: f64) -> bool {
    (ours - theirs).abs() <= tol * theirs.abs().max(1.0)
}

#[test]
fn ape_and_rpe_equal_evo() {
    let dir = tempfile::tempdir().unwrap();
    let (truth_path, est25, est45) = write_inputs(dir.path());
    let estimates = [est25, est45];
    let truth = tum::read_tum(&truth_path).unwrap();
    let ests: Vec<Trajectory> = estimates
        .iter()
        .map(|p| tum::read_tum(p).unwrap())
        .collect();
    let cases = cases();
    let mut zips = Vec::new();
    for (k, case) in cases.iter().enumerate() {
        let zip = dir.path().join(format!("case{k}.zip"));
        let tool = evo_bin(&format!("evo_{}", case.tool));
        let out = Command::new(&tool)
            .arg("tum")
            .arg(&truth_path)
            .arg(&estimates[case.estimate])
            .args(["-r", case.relation.name()])
            .args(&case.args)
            .arg("--save_results")
            .arg(&zip)
            .args(["--no_warnings", "--silent"])
            .output()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", tool.display()));
        assert!(
            out.status.success(),
            "evo_{} {:?} {:?} failed: {}\n{}",
            case.tool,
            case.relation,
            case.args,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        zips.push(zip);
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/evo_results.py");
    let out = Command::new(skytrack_pypeer::python())
        .arg(&script)
        .args(&zips)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let results: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();

    let mut failures = Vec::new();
    let mut compared = 0usize;
    let mut worst = 0.0f64;
    for (case, evo) in cases.iter().zip(&results) {
        let label = format!(
            "evo_{} -r {} {:?} on estimate {}",
            case.tool,
            case.relation.name(),
            case.args,
            case.estimate
        );
        let options = options_from_evo_args(case.tool, case.relation, &case.args);
        let report = match compare(&truth, &ests[case.estimate], &options) {
            Ok(r) => r,
            Err(e) => {
                failures.push(format!("{label}: ours failed: {e}"));
                continue;
            }
        };
        let (stats, errors) = if case.tool == "ape" {
            (&report.ape, &report.ape_errors)
        } else {
            (&report.rpe, &report.rpe_errors)
        };
        let ours = &errors[&case.relation];
        let s = stats[case.relation.name()];
        let tol = if matches!(case.relation, PoseRelation::AngleDeg) {
            1e-5
        } else {
            1e-6
        };
        let theirs: Vec<f64> = evo["error_array"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        if theirs.len() != ours.values.len() {
            failures.push(format!(
                "{label}: {} errors, evo {}",
                ours.values.len(),
                theirs.len()
            ));
            continue;
        }
        for (a, b) in ours.values.iter().zip(&theirs) {
            worst = worst.max((a - b).abs() / b.abs().max(1.0));
        }
        for (i, (a, b)) in ours.values.iter().zip(&theirs).enumerate() {
            if !close(*a, *b, tol) {
                failures.push(format!("{label}: error[{i}] {a} vs evo {b}"));
                break;
            }
        }
        if case.tool == "ape" {
            let stamps: Vec<f64> = evo["timestamps"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            // evo's TUM reader parses decimals a few ulp off the correctly rounded value (which
            // is what Rust's parser gives), so stamps are compared to 1 ns.
            if stamps.len() != ours.stamps.len()
                || stamps
                    .iter()
                    .zip(&ours.stamps)
                    .any(|(a, b)| (a - b).abs() > 1e-9)
            {
                failures.push(format!(
                    "{label}: timestamps differ: ours {:?}.. evo {:?}..",
                    &ours.stamps[..3.min(ours.stamps.len())],
                    &stamps[..3.min(stamps.len())]
                ));
            }
        }
        for key in ["rmse", "mean", "median", "std", "min", "max", "sse"] {
            let theirs = evo["stats"][key].as_f64().unwrap();
            let mine = s.get(key).unwrap();
            worst = worst.max((mine - theirs).abs() / theirs.abs().max(1.0));
            if !close(mine, theirs, tol) {
                failures.push(format!("{label}: {key} {mine} vs evo {theirs}"));
            }
            compared += 1;
        }
        compared += theirs.len();
    }
    eprintln!(
        "{} evo cases, {compared} numbers compared, largest difference {worst:.3e} (relative above 1)",
        cases.len()
    );
    assert!(
        failures.is_empty(),
        "{} mismatches:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// evo reads rosbag2 (through rosbags) without ROS: the same poses as an Odometry truth topic and
/// a PoseStamped estimate topic of a bag we write give evo's numbers through our bag reader too,
/// which also shows rosbags accepts the new message schemas.
#[test]
fn bag_topics_equal_evo() {
    use skytrack_bag::{BagWriter, WriterOptions};
    use skytrack_msgs::builtin_interfaces::Time;
    use skytrack_msgs::geometry_stamped::PoseStamped;
    use skytrack_msgs::nav_msgs::Odometry;
    use skytrack_msgs::std_msgs::Header;

    let dir = tempfile::tempdir().unwrap();
    let (truth_path, est_path, _) = write_inputs(dir.path());
    let truth = tum::read_tum(&truth_path).unwrap();
    let est = tum::read_tum(&est_path).unwrap();
    let bag = dir.path().join("robot_bag");
    let mut w = BagWriter::create(&bag, WriterOptions::default()).unwrap();
    let msg = |t: f64, p: &Isometry3<f64>| {
        let ns = (t * 1e9).round() as u64;
        (
            ns,
            Header {
                stamp: Time::from_nanos(ns),
                frame_id: "field".into(),
            },
            skytrack_msgs::tf::pose(p),
        )
    };
    // log-time order across both topics, as a recorder writes them
    let mut all: Vec<(f64, bool, Isometry3<f64>)> = truth
        .stamps
        .iter()
        .zip(&truth.frame_from_body)
        .map(|(&t, p)| (t, true, *p))
        .chain(
            est.stamps
                .iter()
                .zip(&est.frame_from_body)
                .map(|(&t, p)| (t, false, *p)),
        )
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (t, is_truth, p) in &all {
        let (ns, header, pose) = msg(*t, p);
        if *is_truth {
            let mut o = Odometry {
                header,
                child_frame_id: "robot_1".into(),
                ..Odometry::default()
            };
            o.pose.pose = pose;
            w.write("/truth", ns, &o).unwrap();
        } else {
            w.write("/estimate", ns, &PoseStamped { header, pose })
                .unwrap();
        }
    }
    w.finish().unwrap();

    let b = bag.display().to_string();
    let read = |s: String| {
        skytrack_compare::Source::parse(&s)
            .unwrap()
            .read(&s)
            .unwrap()
    };
    let (truth, est) = (read(format!("{b}:/truth")), read(format!("{b}:/estimate")));
    let mut zips = Vec::new();
    let cases: [(&str, PoseRelation, &[&str]); 3] = [
        ("ape", PoseRelation::TransPart, &["-a"]),
        ("ape", PoseRelation::AngleDeg, &["-a", "-s"]),
        ("rpe", PoseRelation::Full, &["-d", "0.5", "-u", "m"]),
    ];
    for (k, (tool, relation, args)) in cases.iter().enumerate() {
        let zip = dir.path().join(format!("bag{k}.zip"));
        let out = Command::new(evo_bin(&format!("evo_{tool}")))
            .arg("bag2")
            .arg(&bag)
            .args(["/truth", "/estimate", "-r", relation.name()])
            .args(*args)
            .arg("--save_results")
            .arg(&zip)
            .args(["--no_warnings", "--silent"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "evo_{tool} bag2: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        zips.push(zip);
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/evo_results.py");
    let out = Command::new(skytrack_pypeer::python())
        .arg(&script)
        .args(&zips)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let results: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    for ((tool, relation, args), evo) in cases.iter().zip(&results) {
        let report = compare(&truth, &est, &options_from_evo_args(tool, *relation, args)).unwrap();
        let (stats, errors) = if *tool == "ape" {
            (&report.ape, &report.ape_errors)
        } else {
            (&report.rpe, &report.rpe_errors)
        };
        let theirs: Vec<f64> = evo["error_array"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let ours = &errors[relation].values;
        assert_eq!(
            ours.len(),
            theirs.len(),
            "evo_{tool} bag2 {relation:?} {args:?}"
        );
        for (a, b) in ours.iter().zip(&theirs) {
            assert!(
                close(*a, *b, 1e-5),
                "evo_{tool} bag2 {relation:?} {args:?}: {a} vs {b}"
            );
        }
        for key in ["rmse", "mean", "median", "std", "min", "max", "sse"] {
            let (mine, theirs) = (
                stats[relation.name()].get(key).unwrap(),
                evo["stats"][key].as_f64().unwrap(),
            );
            assert!(
                close(mine, theirs, 1e-5),
                "evo_{tool} bag2 {relation:?} {args:?} {key}: {mine} vs {theirs}"
            );
        }
    }
}
