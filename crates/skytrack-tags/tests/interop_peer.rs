//! Our corners against pupil_apriltags, our IPPE against OpenCV's SOLVEPNP_IPPE_SQUARE.

mod common;

use std::fmt::Write as _;

use common::*;
use skytrack_tags::FamilyBitmap;
use skytrack_tags::pose::ippe_square;
use skytrack_tags::{DetectorConfig, GrayView, TagCamera, TagDetector, TagFamily};

#[test]
fn corners_match_pupil_apriltags_and_ippe_matches_opencv() {
    for (family, ids) in [
        (TagFamily::Tag36h11, [7u32, 200]),
        (TagFamily::Tag16h5, [1, 4]),
    ] {
        let (a, b) = (
            family.bitmap(ids[0]).unwrap(),
            family.bitmap(ids[1]).unwrap(),
        );
        let truths = [
            field_from_tag(-0.6, 0.3, 0.3, 0.5, 0.2),
            field_from_tag(0.7, -0.4, 0.4, -1.2, -0.3),
        ];
        let cam = pinhole();
        let size = 0.16;
        let img = scene(&cam, &[(&a, size, truths[0]), (&b, size, truths[1])]);
        let dir = tempfile::tempdir().unwrap();
        let pgm = dir.path().join("scene.pgm");
        let mut bytes = format!("P5\n{W} {H}\n255\n").into_bytes();
        bytes.extend_from_slice(&img);
        std::fs::write(&pgm, bytes).unwrap();

        let mut det = TagDetector::new(DetectorConfig {
            family,
            quad_decimate: 1.0,
            ..Default::default()
        })
        .unwrap();
        let found = det.detect(&GrayView::new(&img, W, H, W).unwrap()).unwrap();
        assert_eq!(found.len(), 2, "{family}: {found:?}");
        let mut results = String::new();
        for d in &found {
            // Ours against the rendered truth, so that a disagreement with the peer is attributable.
            let truth = truths[ids.iter().position(|&i| i == d.id).unwrap()];
            let camera_from_tag = field_from_camera().inverse() * truth;
            for (k, c) in skytrack_tags::render::tag_corners(size).iter().enumerate() {
                let t = cam.project(&(camera_from_tag * c).coords).unwrap();
                assert!(
                    (t - d.corners[k]).norm() < 0.1,
                    "{family} id {} corner {k}: {:?} vs {t:?}",
                    d.id,
                    d.corners[k]
                );
            }
            let n = d.corners.map(|c| cam.pixel_to_normalized(&c).unwrap());
            let sols = ippe_square(&n, size).unwrap();
            write!(
                results,
                "{} {size} {} {} {} {}",
                d.id, cam.fx, cam.fy, cam.cx, cam.cy
            )
            .unwrap();
            for p in d.corners.iter().chain(n.iter()) {
                write!(results, " {:.17e} {:.17e}", p.x, p.y).unwrap();
            }
            for s in &sols {
                let r = s.rotation.to_rotation_matrix();
                for row in 0..3 {
                    for col in 0..3 {
                        write!(results, " {:.17e}", r[(row, col)]).unwrap();
                    }
                }
                let t = s.translation.vector;
                write!(results, " {:.17e} {:.17e} {:.17e}", t.x, t.y, t.z).unwrap();
            }
            results.push('\n');
        }
        let res = dir.path().join("results.txt");
        std::fs::write(&res, results).unwrap();
        let out = skytrack_pypeer::run_stdout(
            "tags_peer.py",
            &[pgm.to_str().unwrap(), family.name(), res.to_str().unwrap()],
        );
        assert_eq!(out.trim(), "ok 2", "{family}");
    }
}
