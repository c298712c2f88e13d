//! The whole stage on rendered ceiling-camera scenes.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

mod common;

use common::*;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_tags::FamilyBitmap;
use skytrack_tags::ros::{to_detection_array, to_tf_message};
use skytrack_tags::{
    ChoiceReason, GrayView, PoseConfig, RobotConfig, RobotTagConfig, TagCamera, TagFamily,
    TagStage, TagsConfig,
};

fn config(family: TagFamily, size: f64) -> TagsConfig {
    TagsConfig {
        family,
        size,
        quad_decimate: 1.0,
        ..Default::default()
    }
}

fn view(img: &[u8]) -> GrayView<'_> {
    GrayView::new(img, W, H, W).unwrap()
}

#[test]
fn standalone_tag_pose_and_tf_in_field() {
    let fam = TagFamily::Tag36h11;
    let b = fam.bitmap(3).unwrap();
    let truth = field_from_tag(0.6, -0.4, 0.35, 0.7, 0.05);
    let cam = pinhole();
    let img = scene(&cam, &[(&b, 0.16, truth)]);
    let mut stage = TagStage::new(config(fam, 0.16), &[], field_from_camera()).unwrap();
    let frame = stage.process(&view(&img), &cam).unwrap();
    assert_eq!(frame.observations.len(), 1, "{frame:?}");
    let o = &frame.observations[0];
    assert_eq!(o.id, 3);
    assert!(o.decision_margin > 100.0, "{}", o.decision_margin);
    let field_from_tag = field_from_camera() * o.camera_from_tag;
    assert!(
        translation_error(&field_from_tag, &truth) < 0.005,
        "{field_from_tag:?}"
    );
    assert!(
        rotation_error_deg(&field_from_tag, &truth) < 2.0,
        "{}",
        rotation_error_deg(&field_from_tag, &truth)
    );
    assert!(o.covariance[(2, 2)] > 0.0 && o.covariance[(2, 2)].sqrt() < 0.02);
    let tf = to_tf_message(&frame, Time { sec: 5, nanosec: 7 }, &field_from_camera());
    assert_eq!(tf.transforms.len(), 1);
    let t = &tf.transforms[0];
    assert_eq!(
        (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
        ("field", "tag36h11:3")
    );
    assert_eq!(t.header.stamp, Time { sec: 5, nanosec: 7 });
    assert!(
        (t.transform.translation.x - 0.6).abs() < 0.005
            && (t.transform.translation.z - 0.35).abs() < 0.005
    );
    let dets = to_detection_array(
        &frame,
        Time { sec: 5, nanosec: 7 },
        "ceiling_camera_optical",
    );
    assert_eq!(dets.detections[0].family, "tag36h11");
    assert_eq!(dets.detections[0].corners[0].x, o.corners[0].x);
}

/// A tilted tag far off-centre: the mirrored solution fits the pixels nearly as well but faces
/// away from "up"; the normal prior must pick the true one and say so when it decides.
#[test]
fn normal_prior_disambiguates_and_reports_why() {
    let fam = TagFamily::Tag25h9;
    let b = fam.bitmap(1).unwrap();
    let truth = field_from_tag(-1.1, 0.8, 0.3, -0.4, 0.25);
    let cam = pinhole();
    let img = scene(&cam, &[(&b, 0.12, truth)]);
    let mut stage = TagStage::new(config(fam, 0.12), &[], field_from_camera()).unwrap();
    let o = stage
        .process(&view(&img), &cam)
        .unwrap()
        .observations
        .remove(0);
    assert_eq!(
        o.solutions.len(),
        2,
        "expected a genuine ambiguity here: {:?}",
        o.solutions
    );
    assert!(o.ambiguity_ratio > 0.0 && o.ambiguity_ratio <= 1.0);
    let chosen = field_from_camera() * o.camera_from_tag;
    assert!(
        rotation_error_deg(&chosen, &truth) < 3.0,
        "chose {chosen:?}, reason {:?}",
        o.choice
    );
    assert!(o.choice.margin > 0.0);
    let other = field_from_camera() * o.solutions[1 - o.choice.index].refined.camera_from_tag;
    assert!(rotation_error_deg(&other, &truth) > 5.0);
    // Without the prior and without history the same image can only be decided by reprojection.
    let mut no_prior = config(fam, 0.12);
    no_prior.normal_prior = None;
    let mut stage = TagStage::new(no_prior, &[], field_from_camera()).unwrap();
    let o2 = stage
        .process(&view(&img), &cam)
        .unwrap()
        .observations
        .remove(0);
    assert_eq!(o2.choice.reason, ChoiceReason::Reprojection);
    assert_eq!(o2.choice.index, 0);
}

#[test]
fn two_tag_hat_is_solved_jointly() {
    let fam = TagFamily::Tag36h11;
    let (b0, b1) = (fam.bitmap(10).unwrap(), fam.bitmap(11).unwrap());
    // Robot frame: z up; front tag tilted 35 degrees forward, back tag 35 degrees backward.
    let tilt = 35f64.to_radians();
    let robot_from_front = Isometry3::from_parts(
        Translation3::new(0.05, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_2)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -tilt),
    );
    let robot_from_back = Isometry3::from_parts(
        Translation3::new(-0.05, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -tilt),
    );
    let field_from_robot = field_from_tag(0.9, 0.5, 0.45, 0.8, 0.0);
    let cam = pinhole();
    let img = scene(
        &cam,
        &[
            (&b0, 0.08, field_from_robot * robot_from_front),
            (&b1, 0.08, field_from_robot * robot_from_back),
        ],
    );
    let pc = |p: &Isometry3<f64>| {
        let q = p.rotation.into_inner();
        let t = p.translation.vector;
        PoseConfig {
            translation: [t.x, t.y, t.z],
            rotation: [q.i, q.j, q.k, q.w],
        }
    };
    let robot = RobotConfig {
        name: "robot_1".into(),
        tags: vec![
            RobotTagConfig {
                id: 10,
                size: Some(0.08),
                robot_from_tag: pc(&robot_from_front),
            },
            RobotTagConfig {
                id: 11,
                size: Some(0.08),
                robot_from_tag: pc(&robot_from_back),
            },
        ],
    };
    let mut stage = TagStage::new(config(fam, 0.16), &[robot], field_from_camera()).unwrap();
    let frame = stage.process(&view(&img), &cam).unwrap();
    assert_eq!(frame.observations.len(), 2, "{:?}", frame.pose_failures);
    assert_eq!(frame.robots.len(), 1);
    let r = &frame.robots[0];
    assert_eq!(r.tag_ids, vec![10, 11]);
    let est = field_from_camera() * r.camera_from_robot;
    assert!(
        translation_error(&est, &field_from_robot) < 0.005,
        "{est:?}"
    );
    assert!(rotation_error_deg(&est, &field_from_robot) < 1.0);
    assert!(r.reprojection_rms_px < 0.3, "{}", r.reprojection_rms_px);
    // Wrong minima fit 8 corners far worse: the choice is by reprojection, with a wide margin.
    if r.candidates.len() > 1 {
        assert!(r.choice.margin > 10.0, "{:?}", r.choice);
    }
    let tf = to_tf_message(&frame, Time::default(), &field_from_camera());
    let names: Vec<&str> = tf
        .transforms
        .iter()
        .map(|t| t.child_frame_id.as_str())
        .collect();
    assert_eq!(
        names,
        vec!["robot_1"],
        "robot tags must not be published as tag frames"
    );
}

#[test]
fn duplicate_id_keeps_the_better_one_and_reports_it() {
    let fam = TagFamily::Tag36h11;
    let b = fam.bitmap(5).unwrap();
    let cam = pinhole();
    // The second copy is steeply tilted, so its decision margin is lower.
    let img = scene(
        &cam,
        &[
            (&b, 0.16, field_from_tag(-0.5, 0.0, 0.3, 0.0, 0.0)),
            (&b, 0.16, field_from_tag(0.6, 0.2, 0.3, 0.0, 0.9)),
        ],
    );
    let mut stage = TagStage::new(config(fam, 0.16), &[], field_from_camera()).unwrap();
    let frame = stage.process(&view(&img), &cam).unwrap();
    assert_eq!(frame.observations.len(), 1);
    assert_eq!(frame.duplicates.len(), 1, "{:?}", frame.duplicates);
    let d = &frame.duplicates[0];
    assert_eq!(d.id, 5);
    assert!(d.kept_decision_margin >= d.dropped_decision_margin);
    assert_eq!(
        frame.observations[0].decision_margin,
        d.kept_decision_margin
    );
}

#[test]
fn unconfigured_ids_are_rejected_only_when_asked() {
    let fam = TagFamily::Tag16h5;
    let (a, b) = (fam.bitmap(2).unwrap(), fam.bitmap(9).unwrap());
    let cam = pinhole();
    let img = scene(
        &cam,
        &[
            (&a, 0.15, field_from_tag(-0.4, 0.0, 0.3, 0.0, 0.0)),
            (&b, 0.15, field_from_tag(0.4, 0.0, 0.3, 0.0, 0.0)),
        ],
    );
    let mut cfg = config(fam, 0.15);
    cfg.ids = vec![2];
    let mut stage = TagStage::new(cfg.clone(), &[], field_from_camera()).unwrap();
    assert_eq!(
        stage.process(&view(&img), &cam).unwrap().observations.len(),
        2
    );
    cfg.reject_unconfigured_ids = true;
    let mut stage = TagStage::new(cfg, &[], field_from_camera()).unwrap();
    let frame = stage.process(&view(&img), &cam).unwrap();
    assert_eq!(
        frame.observations.iter().map(|o| o.id).collect::<Vec<_>>(),
        vec![2]
    );
    assert_eq!(frame.unconfigured, vec![9]);
}

#[test]
fn raw_distorted_image_gives_the_same_pose() {
    let fam = TagFamily::Tag36h11;
    let b = fam.bitmap(0).unwrap();
    let truth = field_from_tag(1.2, -0.9, 0.4, 2.0, 0.0);
    let cam = Radial {
        pinhole: pinhole(),
        k1: -0.25,
    };
    let img = scene(&cam, &[(&b, 0.16, truth)]);
    let mut stage = TagStage::new(config(fam, 0.16), &[], field_from_camera()).unwrap();
    let o = stage
        .process(&view(&img), &cam)
        .unwrap()
        .observations
        .remove(0);
    let est = field_from_camera() * o.camera_from_tag;
    assert!(translation_error(&est, &truth) < 0.006, "{est:?}");
    assert!(rotation_error_deg(&est, &truth) < 2.0);
    // Treating the raw image as rectified is visibly wrong: the test can fail.
    let wrong = field_from_camera() * {
        let mut s = TagStage::new(config(fam, 0.16), &[], field_from_camera()).unwrap();
        s.process(&view(&img), &pinhole())
            .unwrap()
            .observations
            .remove(0)
            .camera_from_tag
    };
    assert!(translation_error(&wrong, &truth) > 0.02);
    // Corners are reported in raw pixels: they reproject through the distorted model.
    let p = cam
        .project(&(o.camera_from_tag * nalgebra::Point3::new(-0.08, -0.08, 0.0)).coords)
        .unwrap();
    assert!((p - o.corners[0]).norm() < 0.3);
}

#[test]
fn tracking_mode_searches_windows_and_rescans_periodically() {
    let fam = TagFamily::Tag36h11;
    let b = fam.bitmap(4).unwrap();
    let cam = pinhole();
    let mut cfg = config(fam, 0.16);
    cfg.quad_decimate = 2.0;
    cfg.tracking.enabled = true;
    cfg.tracking.full_frame_interval = 3;
    let mut stage = TagStage::new(cfg, &[], field_from_camera()).unwrap();
    let mut scans = Vec::new();
    for k in 0..5 {
        let truth = field_from_tag(-0.5 + 0.04 * k as f64, 0.2, 0.3, 0.1 * k as f64, 0.0);
        let img = scene(&cam, &[(&b, 0.16, truth)]);
        let frame = stage.process(&view(&img), &cam).unwrap();
        assert_eq!(frame.observations.len(), 1, "frame {k}");
        let est = field_from_camera() * frame.observations[0].camera_from_tag;
        // Full scans run at decimate 2; windows at full resolution, hence tighter.
        let tol = if frame.full_scan { 0.02 } else { 0.005 };
        let err = translation_error(&est, &truth);
        assert!(
            err < tol,
            "frame {k}: {err} m (full scan: {})",
            frame.full_scan
        );
        if !frame.full_scan {
            assert_eq!(frame.windows.len(), 1);
            let (_, _, w, h) = frame.windows[0];
            assert!(w * h < W * H / 10, "window too large: {:?}", frame.windows);
        }
        scans.push(frame.full_scan);
    }
    assert_eq!(scans, vec![true, false, false, true, false]);
}

#[test]
fn invalid_robot_configs_are_named() {
    let cfg = config(TagFamily::Tag16h5, 0.1);
    let r = |name: &str, id: u32| RobotConfig {
        name: name.into(),
        tags: vec![RobotTagConfig {
            id,
            size: None,
            robot_from_tag: PoseConfig::default(),
        }],
    };
    let e = TagStage::new(cfg.clone(), &[r("a", 30)], field_from_camera())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("robots[0].tags[0].id") && e.contains("30"),
        "{e}"
    );
    let e = TagStage::new(cfg.clone(), &[r("a", 1), r("b", 1)], field_from_camera())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("robots[1]") && e.contains("already"), "{e}");
    let e = TagStage::new(cfg, &[r("a", 1), r("a", 2)], field_from_camera())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("unique"), "{e}");
}

#[test]
fn camera_model_with_plumb_bob_on_raw_image_and_image8_input() {
    use skytrack_camera::{CameraModel, Distortion};
    let k = nalgebra::Matrix3::new(700.0, 0.0, 399.5, 0.0, 700.0, 299.5, 0.0, 0.0, 1.0);
    let cam = CameraModel::new(
        W as u32,
        H as u32,
        k,
        Distortion::PlumbBob([-0.3, 0.1, 0.001, -0.001, 0.0]),
    );
    let fam = TagFamily::Tag36h11;
    let b = fam.bitmap(12).unwrap();
    let truth = field_from_tag(-1.3, 0.9, 0.35, 1.0, 0.1);
    let img = scene(&cam, &[(&b, 0.16, truth)]);
    let frame8 = skytrack_image::Image8::from_vec(W as u32, H as u32, 1, img).unwrap();
    let mut stage = TagStage::new(config(fam, 0.16), &[], field_from_camera()).unwrap();
    let view = GrayView::from_image8(&frame8).unwrap();
    let o = stage.process(&view, &cam).unwrap().observations.remove(0);
    let est = field_from_camera() * o.camera_from_tag;
    assert!(translation_error(&est, &truth) < 0.006, "{est:?}");
    assert!(rotation_error_deg(&est, &truth) < 2.0);
    let rgb = skytrack_image::Image8::from_vec(2, 2, 3, vec![0; 12]).unwrap();
    assert!(
        GrayView::from_image8(&rgb)
            .unwrap_err()
            .to_string()
            .contains("3 channels")
    );
}
