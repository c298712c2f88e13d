//! Constructed cases with known answers, and bad inputs that must fail naming the culprit.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use skytrack_bag::{BagWriter, WriterOptions};
use skytrack_compare::source::transform_stamped;
use skytrack_compare::{
    AlignMode, Association, Metric, Options, PoseRelation, Report, Source, Trajectory, compare,
};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::geometry_msgs::{Pose, Quaternion};
use skytrack_msgs::geometry_stamped::{PointStamped, PoseStamped};
use skytrack_msgs::nav_msgs::Odometry;
use skytrack_msgs::sensor_msgs::CompressedImage;
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;

/// A robot driving a figure on the field, turning as it goes.
fn robot(t: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(2.5 * (0.4 * t).cos(), 1.5 * (0.8 * t).sin(), 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.6 * t + 0.3 * t.sin()),
    )
}

fn sampled(rate: f64, start: f64, n: usize, f: impl Fn(f64) -> Isometry3<f64>) -> Trajectory {
    let mut tr = Trajectory::new("constructed");
    for i in 0..n {
        let t = start + i as f64 / rate;
        tr.push(t, f(t));
    }
    tr
}

fn ape_only() -> Options {
    Options {
        metric: Metric::Ape,
        relations: vec![PoseRelation::TransPart, PoseRelation::YawDeg],
        ..Options::default()
    }
}

#[test]
fn interpolated_truth_matches_a_densely_sampled_truth() {
    // Truth at 30 Hz, estimate exact at 47 Hz stamps: interpolation error only (smooth motion).
    let truth = sampled(30.0, 0.0, 300, robot);
    let estimate = sampled(47.0, 0.01, 500, robot);
    let r = compare(&truth, &estimate, &ape_only()).unwrap();
    let trans = r.ape["trans_part"];
    assert!(trans.max < 2e-3, "interpolation error {} m", trans.max);
    assert!(r.ape["yaw_deg"].max < 0.1);
    // estimate stamps past the truth's end are uncovered, not dropped silently
    assert_eq!(r.pairs + r.uncovered, estimate.len());
    assert!(r.uncovered > 0);
    assert!((r.coverage - r.pairs as f64 / estimate.len() as f64).abs() < 1e-12);
}

#[test]
fn a_truth_gap_longer_than_max_gap_is_uncovered() {
    let mut truth = sampled(30.0, 0.0, 300, robot);
    let keep: Vec<usize> = (0..truth.len())
        .filter(|&i| !(100..130).contains(&i))
        .collect();
    truth = truth.select(&keep);
    let estimate = sampled(30.0, 0.5 / 30.0, 290, robot);
    let r = compare(&truth, &estimate, &ape_only()).unwrap();
    // truth 99 -> 130 spans 31 frames: the 30 estimate stamps between are uncovered
    assert_eq!(r.uncovered, 31, "uncovered {}", r.uncovered);
}

#[test]
fn se2_alignment_recovers_a_planar_offset() {
    let truth = sampled(30.0, 0.0, 300, robot);
    let field_from_map = Isometry3::from_parts(
        Translation3::new(0.7, -0.4, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5),
    );
    let mut estimate = truth.clone();
    for p in &mut estimate.frame_from_body {
        *p = field_from_map.inverse() * *p;
    }
    let options = Options {
        align: AlignMode::Se2,
        ..ape_only()
    };
    let r = compare(&truth, &estimate, &options).unwrap();
    let a = r.alignment.unwrap();
    assert!((a.yaw_deg() - 0.5f64.to_degrees()).abs() < 1e-9);
    assert!((a.translation[0] - 0.7).abs() < 1e-9 && (a.translation[1] + 0.4).abs() < 1e-9);
    assert!(r.ape["trans_part"].max < 1e-9);
    assert!(r.ape["yaw_deg"].max < 1e-7);
}

/// Compares with the time offset estimated (searching ±0.5 s) and asserts that the estimate is
/// `-latency` within a millisecond, with an uncertainty under a millisecond.
fn latency_found_within_a_millisecond(
    truth: &Trajectory,
    estimate: &Trajectory,
    latency: f64,
    case: &str,
) -> Report {
    let options = Options {
        estimate_offset: Some(0.5),
        ..ape_only()
    };
    let r = compare(truth, estimate, &options).unwrap();
    let o = r.time_offset.unwrap();
    eprintln!(
        "latency {latency} s{case}: estimated {:+.6} s ± {:.6} s",
        o.offset_s, o.std_s
    );
    assert!(
        (o.offset_s + latency).abs() < 1e-3,
        "estimated {} s, latency {latency} s",
        o.offset_s
    );
    assert!(o.std_s < 1e-3, "std {}", o.std_s);
    r
}

#[test]
fn a_known_latency_is_estimated_within_a_millisecond() {
    let latency = 0.0731;
    let truth = sampled(30.0, 0.0, 450, robot);
    // The robot's estimate of where it was, stamped `latency` late, on its own 30 Hz clock.
    let estimate = sampled(30.0, 0.2 + 0.013, 400, |t| robot(t - latency));
    let r = latency_found_within_a_millisecond(&truth, &estimate, latency, "");
    assert!(r.ape["trans_part"].rmse < 3e-3);
    // without the offset the same data is centimetres off
    let plain = compare(&truth, &estimate, &ape_only()).unwrap();
    assert!(plain.ape["trans_part"].rmse > 0.05);
}

#[test]
fn latency_is_found_past_flipped_poses() {
    let latency = 0.045;
    let truth = sampled(30.0, 0.0, 450, robot);
    let half_turn = Isometry3::rotation(Vector3::new(0.0, 0.0, PI));
    let mut estimate = sampled(30.0, 0.2 + 0.007, 400, |t| robot(t - latency));
    for p in &mut estimate.frame_from_body[200..240] {
        *p = half_turn * *p;
    }
    let r =
        latency_found_within_a_millisecond(&truth, &estimate, latency, " with 40 flipped poses");
    assert_eq!(r.flips.unwrap().count, 40);
}

#[test]
fn a_half_turn_about_the_centre_is_counted_apart() {
    let truth = sampled(30.0, 0.0, 300, robot);
    let half_turn = Isometry3::rotation(Vector3::new(0.0, 0.0, PI));
    let mut estimate = truth.clone();
    let flipped: Vec<usize> = (120..150).collect();
    for &i in &flipped {
        estimate.frame_from_body[i] = half_turn * estimate.frame_from_body[i];
    }
    let r = compare(&truth, &estimate, &ape_only()).unwrap();
    let f = r.flips.as_ref().unwrap();
    // near the centre (within 0.3 m) a mirrored pose cannot be told apart
    let near_centre = flipped
        .iter()
        .filter(|&&i| truth.frame_from_body[i].translation.vector.xy().norm() < 0.3)
        .count();
    assert_eq!(f.count, flipped.len() - near_centre);
    assert!(f.trans_part_to_mirror.unwrap().max < 1e-9);
    let s = r.ape["trans_part"];
    assert_eq!(s.n, truth.len() - f.count);
    // what is left: the near-centre mirrored poses only
    assert!(s.max < 0.6, "max {}", s.max);
    // with detection off the flips are in the statistics
    let off = compare(
        &truth,
        &estimate,
        &Options {
            flips: None,
            ..ape_only()
        },
    )
    .unwrap();
    assert!(off.ape["trans_part"].max > 2.0);
}

#[test]
fn a_straight_line_cannot_be_aligned_in_se3() {
    let truth = sampled(30.0, 0.0, 100, |t| Isometry3::translation(t, 0.5 * t, 0.0));
    let options = Options {
        align: AlignMode::Se3,
        ..ape_only()
    };
    let e = compare(&truth, &truth, &options).unwrap_err().to_string();
    assert!(
        e.contains("degenerate alignment") && e.contains("line"),
        "{e}"
    );
}

#[test]
fn no_overlapping_time_names_both_spans() {
    let truth = sampled(30.0, 0.0, 30, robot);
    let estimate = sampled(30.0, 10.0, 30, robot);
    for association in [
        Association::Evo { t_max_diff: 0.01 },
        Association::Interpolate { max_gap: 0.1 },
    ] {
        let options = Options {
            association,
            ..ape_only()
        };
        let e = compare(&truth, &estimate, &options)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no overlapping time") && e.contains("10.000"),
            "{e}"
        );
    }
}

fn header(t: f64, frame: &str) -> Header {
    Header {
        stamp: Time::from_nanos((t * 1e9).round() as u64),
        frame_id: frame.into(),
    }
}

fn pose_msg(p: &Isometry3<f64>) -> Pose {
    skytrack_msgs::tf::pose(p)
}

/// A bag holding the same robot motion as every supported message type, a TF tree
/// `field -> map -> odom -> base` (static, static, dynamic), an image topic and an empty topic.
fn write_bag(path: &Path) {
    let mut w = BagWriter::create(path, WriterOptions::default()).unwrap();
    let field_from_map = Isometry3::new(Vector3::new(1.0, 0.5, 0.0), Vector3::new(0.0, 0.0, 0.3));
    let map_from_odom = Isometry3::new(Vector3::new(-0.2, 0.1, 0.0), Vector3::new(0.0, 0.0, -0.1));
    let statics = TFMessage {
        transforms: vec![
            transform_stamped(1.0, "field", "map", &field_from_map),
            transform_stamped(1.0, "map", "odom", &map_from_odom),
            transform_stamped(1.0, "world", "elsewhere", &map_from_odom),
        ],
    };
    w.write("/tf_static", 1_000_000_000, &statics).unwrap();
    for i in 0..60 {
        let t = 1.0 + i as f64 / 30.0;
        let ns = (t * 1e9).round() as u64;
        let field_from_base = robot(t);
        let odom_from_base = (field_from_map * map_from_odom).inverse() * field_from_base;
        let pose = pose_msg(&field_from_base);
        w.write(
            "/pose",
            ns,
            &PoseStamped {
                header: header(t, "field"),
                pose,
            },
        )
        .unwrap();
        let mut odom = Odometry {
            header: header(t, "field"),
            child_frame_id: "base".into(),
            ..Odometry::default()
        };
        odom.pose.pose = pose;
        w.write("/odom", ns, &odom).unwrap();
        w.write(
            "/point",
            ns,
            &PointStamped {
                header: header(t, "field"),
                point: pose.position,
            },
        )
        .unwrap();
        w.write(
            "/tf",
            ns,
            &TFMessage {
                transforms: vec![transform_stamped(t, "odom", "base", &odom_from_base)],
            },
        )
        .unwrap();
        w.write(
            "/camera/image_raw/compressed",
            ns,
            &CompressedImage::default(),
        )
        .unwrap();
    }
    // a topic with a schema and no message: write one on a throwaway topic name is not possible,
    // so the empty case is a PoseStamped topic whose messages are all invalid
    w.write(
        "/empty",
        1_000_000_000,
        &PoseStamped {
            header: header(1.0, "field"),
            pose: Pose {
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 0.0,
                },
                ..Pose::default()
            },
        },
    )
    .unwrap();
    w.finish().unwrap();
}

#[test]
fn bag_sources_agree_and_bad_ones_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("robot.mcap");
    write_bag(&bag);
    let b = bag.display().to_string();
    let read = |s: &str| Source::parse(s).and_then(|src| src.read(s));
    let pose = read(&format!("{b}:/pose")).unwrap();
    assert_eq!(pose.len(), 60);
    for src in [format!("{b}:/odom"), format!("{b}:/tf:field.base")] {
        let other = read(&src).unwrap();
        let r = compare(&pose, &other, &ape_only()).unwrap();
        assert_eq!(r.pairs, 60, "{src}");
        assert!(r.ape["trans_part"].max < 1e-6, "{src}: {:?}", r.ape);
        assert!(r.ape["yaw_deg"].max < 1e-6, "{src}");
    }
    // the inverse pair through the same chain
    let inverse = read(&format!("{b}:/tf:base.field")).unwrap();
    let p0 = inverse.frame_from_body[0].inverse();
    assert!((p0.translation.vector - pose.frame_from_body[0].translation.vector).norm() < 1e-6);
    // points: positions only, orientation relations refused
    let points = read(&format!("{b}:/point")).unwrap();
    assert!(!points.has_orientation);
    let e = compare(&pose, &points, &ape_only())
        .unwrap_err()
        .to_string();
    assert!(e.contains("yaw_deg") && e.contains("positions only"), "{e}");
    let only_trans = Options {
        relations: vec![PoseRelation::TransPart],
        ..ape_only()
    };
    assert!(compare(&pose, &points, &only_trans).unwrap().ape["trans_part"].max < 1e-9);

    let err = |s: String| read(&s).unwrap_err().to_string();
    let e = err(format!("{b}:/empty"));
    assert!(e.contains("/empty") && e.contains("no poses"), "{e}");
    let e = err(format!("{b}:/camera/image_raw/compressed"));
    assert!(
        e.contains("/camera/image_raw/compressed") && e.contains("sensor_msgs/msg/CompressedImage"),
        "{e}"
    );
    let e = err(format!("{b}:/nothing"));
    assert!(
        e.contains("no topic /nothing") && e.contains("/pose [geometry_msgs/msg/PoseStamped]"),
        "{e}"
    );
    let e = err(format!("{b}:/tf:field.robot_9"));
    assert!(
        e.contains("field -> robot_9") && e.contains("\"robot_9\""),
        "{e}"
    );
    let e = err(format!("{b}:/tf:field.elsewhere"));
    assert!(
        e.contains("no common ancestor") && e.contains("elsewhere -> world"),
        "{e}"
    );
    let e = err(format!("{b}:/tf"));
    assert!(
        e.contains("TFMessage") && e.contains("PARENT") || e.contains("frame pair"),
        "{e}"
    );
    let e = err("/no/such/file.txt".into());
    assert!(e.contains("/no/such/file.txt"), "{e}");
}

/// NEES end to end: a robot bag's PoseWithCovarianceStamped in `map`, turned 90° and shifted
/// from `field` (`--fixed-tf field.map=...`), with noise drawn from the covariance it states
/// (5 cm along map x, 1 cm along map y, 2° yaw). Read with the fixed transform, the poses and
/// the covariances turn into `field` together and the NEES is consistent; the same robot stating
/// half its noise is not; Odometry with ROS's all-zero "no covariance" gives no NEES at all.
#[test]
fn nees_of_a_covariance_topic_in_a_turned_map() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use skytrack_compare::FixedTf;
    use skytrack_msgs::geometry_msgs::{PoseWithCovariance, PoseWithCovarianceStamped};

    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("robot.mcap");
    let fixed = FixedTf::parse("field.map=0.4,-0.3,90").unwrap();
    let map_from_field = fixed.parent_from_child.inverse();
    let (sx, sy, syaw) = (0.05, 0.01, 2f64.to_radians());
    let stated = |scale: f64| {
        let mut c = [0.0; 36];
        c[0] = (scale * sx).powi(2);
        c[7] = (scale * sy).powi(2);
        c[14] = 1e-4;
        c[21] = 1e-4;
        c[28] = 1e-4;
        c[35] = (scale * syaw).powi(2);
        c
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut truth = Trajectory::new("truth");
    let mut w = BagWriter::create(&bag, WriterOptions::default()).unwrap();
    for i in 0..1500 {
        let t = 1.0 + i as f64 / 30.0;
        let field_from_base = robot(t);
        truth.push(t, field_from_base);
        let map_from_base = map_from_field * field_from_base;
        let noisy = Isometry3::from_parts(
            Translation3::new(
                map_from_base.translation.x + Normal::new(0.0, sx).unwrap().sample(&mut rng),
                map_from_base.translation.y + Normal::new(0.0, sy).unwrap().sample(&mut rng),
                map_from_base.translation.z,
            ),
            UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                Normal::new(0.0, syaw).unwrap().sample(&mut rng),
            ) * map_from_base.rotation,
        );
        let ns = (t * 1e9).round() as u64;
        for (topic, scale) in [("/pose", 1.0), ("/overconfident", 0.5)] {
            let msg = PoseWithCovarianceStamped {
                header: header(t, "map"),
                pose: PoseWithCovariance {
                    pose: pose_msg(&noisy),
                    covariance: stated(scale),
                },
            };
            w.write(topic, ns, &msg).unwrap();
        }
        let mut odom = Odometry {
            header: header(t, "map"),
            child_frame_id: "base".into(),
            ..Odometry::default()
        };
        odom.pose.pose = pose_msg(&noisy);
        w.write("/odom", ns, &odom).unwrap();
    }
    w.finish().unwrap();
    let b = bag.display().to_string();
    let fixed = [fixed];
    let read = |topic: &str| {
        let s = format!("{b}:{topic}");
        Source::parse(&s).unwrap().read_with(&s, &fixed).unwrap()
    };
    let est = read("/pose");
    assert_eq!(est.covariance.iter().flatten().count(), 1500);
    // The truth's last stamp rounds a hair before the estimate's: 1499 of 1500 pairs.
    let summary = |n: &skytrack_compare::Nees| {
        format!(
            "dof {} n {} mean {:.4} in {:?}: {}, within 95% {:.4}",
            n.dof, n.n, n.mean, n.mean_interval_95, n.consistent, n.within_95
        )
    };
    let r = compare(&truth, &est, &ape_only()).unwrap();
    let n = r.nees.as_ref().unwrap();
    println!("consistent: {}", summary(n));
    assert!(n.dof == 3 && n.n >= 1498, "{}", summary(n));
    assert!(
        n.consistent && (n.mean - 3.0).abs() < 0.25,
        "{}",
        summary(n)
    );
    assert!((n.within_95 - 0.95).abs() < 0.02, "{}", summary(n));
    let over = compare(&truth, &read("/overconfident"), &ape_only()).unwrap();
    let n = over.nees.as_ref().unwrap();
    println!("overconfident: {}", summary(n));
    assert!(
        !n.consistent && (n.mean - 12.0).abs() < 1.0,
        "{}",
        summary(n)
    );
    let odom = read("/odom");
    assert!(!odom.has_covariance());
    assert_eq!(compare(&truth, &odom, &ape_only()).unwrap().nees, None);
}

/// A topic declared with no message at all (an MCAP channel and schema, no message, written by
/// the `mcap` package, the independent peer; our writer and rosbags cannot write one): named as
/// empty, for a pose topic and through the TF path.
#[test]
fn a_declared_topic_without_messages_is_named_empty() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("declared.mcap");
    let code = "import sys\nfrom mcap.writer import Writer\nwith open(sys.argv[1], 'wb') as f:\n    w = Writer(f)\n    w.start(profile='ros2', library='test')\n    s = w.register_schema(name='geometry_msgs/msg/PoseStamped', encoding='ros2msg', data=b'std_msgs/Header header\\ngeometry_msgs/Pose pose\\n')\n    w.register_channel(topic='/robot_1/pose', message_encoding='cdr', schema_id=s)\n    t = w.register_schema(name='tf2_msgs/msg/TFMessage', encoding='ros2msg', data=b'geometry_msgs/TransformStamped[] transforms\\n')\n    w.register_channel(topic='/tf', message_encoding='cdr', schema_id=t)\n    w.finish()\n";
    let o = std::process::Command::new(skytrack_pypeer::python())
        .args(["-c", code])
        .arg(&bag)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let b = bag.display().to_string();
    for (src, needles) in [
        (
            format!("{b}:/robot_1/pose"),
            vec!["declared.mcap:/robot_1/pose", "no poses"],
        ),
        (
            format!("{b}:/tf:field.robot_1"),
            vec!["declared.mcap", "robot_1"],
        ),
    ] {
        let e = Source::parse(&src)
            .and_then(|s| s.read(&src))
            .unwrap_err()
            .to_string();
        for n in needles {
            assert!(e.contains(n), "{src}: {n:?} not in {e}");
        }
    }
}
