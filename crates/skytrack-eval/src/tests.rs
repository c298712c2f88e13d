use super::*;

fn pose(stamp_ns: u64, name: &str, xyz: [f64; 3], axis_angle: [f64; 3]) -> StampedPose {
    StampedPose {
        stamp_ns,
        name: name.into(),
        field_from_object: Isometry3::from_parts(
            Translation3::new(xyz[0], xyz[1], xyz[2]),
            UnitQuaternion::from_scaled_axis(Vector3::from(axis_angle)),
        ),
    }
}

fn vis(stamp_ns: u64, name: &str, fraction: f64) -> Visibility {
    Visibility {
        stamp_ns,
        name: name.into(),
        fraction,
    }
}

#[test]
fn classes_follow_the_contract_names() {
    assert_eq!(ObjectClass::of("ball_0"), ObjectClass::Ball);
    assert_eq!(ObjectClass::of("ball_12"), ObjectClass::Ball);
    assert_eq!(ObjectClass::of("tag25h9:3"), ObjectClass::FreeTag);
    assert_eq!(ObjectClass::of("tag36h11:587"), ObjectClass::FreeTag);
    assert_eq!(ObjectClass::of("robot_1"), ObjectClass::Robot);
    assert_eq!(ObjectClass::of("ball_x"), ObjectClass::Robot);
    assert_eq!(ObjectClass::of("tag25h9:"), ObjectClass::Robot);
    assert_eq!(ObjectClass::of("tagxh9:1"), ObjectClass::Robot);
    assert_eq!(ObjectClass::of("tag25:1"), ObjectClass::Robot);
}

#[test]
fn stats_are_mean_nearest_rank_p95_and_max() {
    let s = Stats::of((1..=100).map(f64::from)).unwrap();
    assert_eq!(s.n, 100);
    assert_eq!(s.mean, 50.5);
    assert_eq!(s.p95, 95.0);
    assert_eq!(s.max, 100.0);
    let s = Stats::of([3.0, f64::NAN, 1.0]).unwrap();
    assert_eq!((s.n, s.mean, s.p95, s.max), (2, 2.0, 3.0, 3.0));
    assert!(Stats::of([]).is_none());
    let one = Stats::of([7.0]).unwrap();
    assert_eq!((one.p95, one.max), (7.0, 7.0));
}

#[test]
fn errors_recall_false_reports_and_flips_on_hand_made_inputs() {
    let truth = vec![
        pose(1, "robot_1", [1.0, 2.0, 0.5], [0.0, 0.0, 0.3]),
        pose(1, "tag25h9:4", [0.0, 0.0, 0.6], [0.0, 0.0, 0.0]),
        pose(2, "robot_1", [1.1, 2.0, 0.5], [0.0, 0.0, 0.3]),
        pose(2, "tag25h9:4", [0.0, 0.0, 0.6], [0.0, 0.0, 0.0]),
        // Hidden at stamp 2: not counted in recall, though its report is scored.
        pose(2, "robot_2", [-1.0, 0.0, 0.5], [0.0, 0.0, 0.0]),
    ];
    let visibility = vec![
        vis(1, "robot_1", 1.0),
        vis(1, "tag25h9:4", 0.995),
        vis(2, "robot_1", 0.2),
        // Two cameras: the better one counts.
        vis(2, "robot_1", 1.0),
        vis(2, "tag25h9:4", 0.98),
        vis(2, "robot_2", 0.5),
    ];
    let estimates = vec![
        // 3 mm off in x and 4 mm in z: 5 mm 3D, 3 mm 2D; 1 degree about x.
        StampedPose {
            stamp_ns: 1,
            name: "robot_1".into(),
            field_from_object: Isometry3::from_parts(
                Translation3::new(1.003, 2.0, 0.504),
                UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.3))
                    * UnitQuaternion::from_scaled_axis(Vector3::new(1f64.to_radians(), 0.0, 0.0)),
            ),
        },
        // Exact but flipped by 20 degrees.
        pose(
            1,
            "tag25h9:4",
            [0.0, 0.0, 0.6],
            [0.0, 20f64.to_radians(), 0.0],
        ),
        // Too far (0.4 m): false, and robot_1 at 2 is a miss.
        pose(2, "robot_1", [1.5, 2.0, 0.5], [0.0, 0.0, 0.3]),
        // No such object at stamp 2.
        pose(2, "tag25h9:5", [0.0, 0.0, 0.6], [0.0, 0.0, 0.0]),
        pose(2, "robot_2", [-1.0, 0.0, 0.501], [0.0, 0.0, 0.0]),
        // Duplicate of the line above.
        pose(2, "robot_2", [-1.0, 0.0, 0.5], [0.0, 0.0, 0.0]),
    ];
    let inputs = Inputs {
        estimates,
        truth,
        visibility: Some(visibility),
        foreign_parent: 0,
    };
    let e = evaluate(&inputs, &EvalOptions::default());
    assert_eq!(e.stamps, 2);
    let r = e.score(ObjectClass::Robot).unwrap();
    assert_eq!((r.truth, r.visible, r.visible_detected), (3, 2, 1));
    assert_eq!(r.recall(), Some(0.5));
    assert_eq!((r.reports, r.true_reports, r.false_reports), (4, 2, 2));
    assert_eq!(r.flips, 0);
    let e3 = r.error_3d_mm.unwrap();
    assert_eq!(e3.n, 2);
    assert!((e3.max - 5.0).abs() < 1e-9, "{e3:?}");
    assert!((e3.mean - 3.0).abs() < 1e-9, "{e3:?}");
    let e2 = r.error_2d_mm.unwrap();
    assert!((e2.max - 3.0).abs() < 1e-9 && (e2.mean - 1.5).abs() < 1e-9);
    let o = r.orientation_error_deg.unwrap();
    assert!((o.max - 1.0).abs() < 1e-9, "{o:?}");

    let t = e.score(ObjectClass::FreeTag).unwrap();
    assert_eq!((t.truth, t.visible, t.visible_detected), (2, 1, 1));
    assert_eq!(
        (t.reports, t.true_reports, t.false_reports, t.flips),
        (2, 1, 1, 1)
    );
    assert!((t.orientation_error_deg.unwrap().mean - 20.0).abs() < 1e-9);

    let reasons: Vec<(&str, FalseReason)> = e
        .false_reports
        .iter()
        .map(|f| (f.name.as_str(), f.reason))
        .collect();
    assert_eq!(reasons.len(), 3);
    assert!(
        matches!(reasons[0], ("robot_1", FalseReason::TooFar { distance_m }) if (distance_m - 0.4).abs() < 1e-9)
    );
    assert_eq!(reasons[1], ("tag25h9:5", FalseReason::NoTruth));
    assert_eq!(reasons[2], ("robot_2", FalseReason::Duplicate));

    let tilted = e
        .records
        .iter()
        .find(|r| r.name == "robot_1" && r.stamp_ns == 1)
        .unwrap();
    assert!(tilted.tilt_deg.abs() < 1e-9);
    assert_eq!(tilted.visible_fraction, Some(1.0));
    assert_eq!(e.flips(), 1);
}

#[test]
fn balls_pair_by_distance_not_by_number() {
    let truth = vec![
        pose(5, "ball_0", [1.0, 0.0, 0.07], [0.0; 3]),
        pose(5, "ball_1", [-1.0, 0.0, 0.07], [0.0; 3]),
    ];
    let estimates = vec![
        // Track numbers swapped relative to the ground truth.
        pose(5, "ball_1", [1.002, 0.0, 0.07], [0.0; 3]),
        pose(5, "ball_0", [-1.0, 0.001, 0.07], [0.0; 3]),
        pose(5, "ball_7", [3.0, 0.0, 0.07], [0.0; 3]),
        pose(6, "ball_1", [1.0, 0.0, 0.07], [0.0; 3]),
    ];
    let inputs = Inputs {
        estimates,
        truth,
        visibility: None,
        foreign_parent: 0,
    };
    let e = evaluate(&inputs, &EvalOptions::default());
    let b = e.score(ObjectClass::Ball).unwrap();
    assert_eq!((b.visible, b.visible_detected), (2, 2));
    assert_eq!((b.reports, b.true_reports, b.false_reports), (4, 2, 2));
    let err = b.error_3d_mm.unwrap();
    assert!((err.max - 2.0).abs() < 1e-9 && (err.mean - 1.5).abs() < 1e-9);
    assert!(b.orientation_error_deg.is_none());
    assert!(!e.visibility_known);
    assert_eq!(
        e.false_reports[0].reason,
        FalseReason::TooFar { distance_m: 2.0 }
    );
    assert_eq!(e.false_reports[1].reason, FalseReason::NoTruth);
}

#[test]
fn tilt_is_the_angle_of_the_object_z_to_field_z() {
    let truth = vec![pose(
        1,
        "tag25h9:0",
        [0.0; 3],
        [0.0, 35f64.to_radians(), 0.0],
    )];
    let e = evaluate(
        &Inputs {
            truth,
            visibility: Some(vec![vis(1, "tag25h9:0", 0.5)]),
            ..Inputs::default()
        },
        &EvalOptions::default(),
    );
    assert!((e.records[0].tilt_deg - 35.0).abs() < 1e-9);
    assert!(!e.records[0].visible);
    let t = e.score(ObjectClass::FreeTag).unwrap();
    assert_eq!(t.recall(), None);
    assert!(t.error_3d_mm.is_none());
}

#[test]
fn side_by_side_table_has_a_column_per_evaluation() {
    let truth = vec![pose(1, "robot_1", [0.0; 3], [0.0; 3])];
    let a = evaluate(
        &Inputs {
            estimates: vec![pose(1, "robot_1", [0.001, 0.0, 0.0], [0.0; 3])],
            truth: truth.clone(),
            ..Inputs::default()
        },
        &EvalOptions::default(),
    );
    let b = evaluate(
        &Inputs {
            truth,
            ..Inputs::default()
        },
        &EvalOptions::default(),
    );
    let s = report::side_by_side("scene", &[("ours", &a), ("reference", &b)]);
    assert!(s.contains("| robots: recall of visible"), "{s}");
    assert!(s.contains("100.0 % (1)") && s.contains("0.0 % (0)"), "{s}");
    assert!(s.contains("1.000 / 1.000 / 1.000"), "{s}");
}
