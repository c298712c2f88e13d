//! Renders tags with known poses, detects them, and checks corners against the true projections.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use skytrack_tags::FamilyBitmap;
use skytrack_tags::render::{PlacedTag, render, tag_corners};
use skytrack_tags::{DetectorConfig, GrayView, Pinhole, TagCamera, TagDetector, TagFamily};

fn camera() -> Pinhole {
    Pinhole {
        fx: 600.0,
        fy: 600.0,
        cx: 319.5,
        cy: 239.5,
    }
}

/// Tag seen upright from the camera: tag x = camera x, tag y = -camera y, tag z toward the camera.
fn facing(x: f64, y: f64, z: f64, yaw: f64, tilt: f64) -> Isometry3<f64> {
    let upright = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let r = upright
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt);
    Isometry3::from_parts(Translation3::new(x, y, z), r)
}

#[test]
fn corners_match_true_projection_within_a_tenth_of_a_pixel() {
    let cam = camera();
    let family = TagFamily::Tag36h11;
    let bitmap = family.bitmap(7).unwrap();
    let size = 0.16;
    for (i, pose) in [
        facing(0.0, 0.0, 1.5, 0.0, 0.0),
        facing(0.1, -0.05, 1.2, 0.4, 0.3),
        facing(-0.2, 0.1, 1.8, 2.0, -0.4),
    ]
    .into_iter()
    .enumerate()
    {
        let img = render(
            &cam,
            640,
            480,
            128,
            6,
            &[PlacedTag {
                bitmap: &bitmap,
                size,
                camera_from_tag: pose,
            }],
        );
        let view = GrayView::new(&img, 640, 480, 640).unwrap();
        let mut det = TagDetector::new(DetectorConfig {
            family,
            quad_decimate: 1.0,
            ..Default::default()
        })
        .unwrap();
        let found = det.detect(&view).unwrap();
        assert_eq!(found.len(), 1, "case {i}: {found:?}");
        let d = &found[0];
        assert_eq!(d.id, 7);
        for (k, c) in tag_corners(size).iter().enumerate() {
            let truth = cam.project(&(pose * c).coords).unwrap();
            let err = (d.corners[k] - truth).norm();
            assert!(
                err < 0.1,
                "case {i} corner {k}: {:?} vs {truth:?} ({err} px)",
                d.corners[k]
            );
        }
        // The homography maps tag coordinates in [-1, 1]^2 (y up) onto the corners.
        for (k, (x, y)) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .into_iter()
            .enumerate()
        {
            let p = d.homography * nalgebra::Vector3::new(x, y, 1.0);
            let q = nalgebra::Point2::new(p.x / p.z, p.y / p.z);
            assert!(
                (q - d.corners[k]).norm() < 1e-6,
                "case {i} homography corner {k}: {q:?}"
            );
        }
    }
}
