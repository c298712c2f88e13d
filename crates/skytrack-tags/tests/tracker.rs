//! Tracking mode with the background whole-frame scanner, on rendered scenes.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

mod common;

use skytrack_tags::FamilyBitmap;
use std::time::Duration;

use common::*;
use skytrack_image::Image8;
use skytrack_tags::{
    GrayView, Pinhole, Search, TagBitmap, TagFamily, TagStage, TagTracker, TagsConfig,
};

const FAMILY: TagFamily = TagFamily::Tag36h11;
const SIZE: f64 = 0.16;

fn config(interval: u32) -> TagsConfig {
    let mut cfg = TagsConfig {
        family: FAMILY,
        size: SIZE,
        quad_decimate: 2.0,
        ..Default::default()
    };
    cfg.tracking.enabled = true;
    cfg.tracking.full_frame_interval = interval;
    // These tests count frames until a scan seeds a tag; one frame of lag keeps those counts.
    cfg.tracking.scan_lag_frames = 1;
    cfg
}

fn frame(cam: &Pinhole, tags: &[(&TagBitmap, f64, nalgebra::Isometry3<f64>)]) -> Image8 {
    Image8::from_vec(W as u32, H as u32, 1, scene(cam, tags)).unwrap()
}

/// Gives the scanner thread time to finish (an 800x600 scan takes a few ms).
fn settle() {
    std::thread::sleep(Duration::from_millis(60));
}

#[test]
fn first_frame_waits_for_a_scan_then_windows_only_at_full_resolution() {
    let cam = pinhole();
    let a = FAMILY.bitmap(1).unwrap();
    let mut tracker = TagTracker::new(config(1000), &[], field_from_camera()).unwrap();
    for k in 0..6 {
        let truth = field_from_tag(-0.6 + 0.03 * k as f64, 0.1, 0.3, 0.05 * k as f64, 0.0);
        let out = tracker
            .process(&frame(&cam, &[(&a, SIZE, truth)]), &cam)
            .unwrap();
        assert!(
            !out.tags.full_scan,
            "frame {k}: the caller never scans the whole frame"
        );
        assert_eq!(out.tags.observations.len(), 1, "frame {k}: {out:?}");
        assert_eq!(out.tags.windows.len(), 1, "frame {k}");
        let (_, _, w, h) = out.tags.windows[0];
        assert!(
            w * h < W * H / 10,
            "frame {k}: window {:?}",
            out.tags.windows
        );
        if k == 0 {
            assert!(out.scan_requested);
            assert_eq!(out.seeded, vec![1]);
            assert_eq!(out.seeded_from_frame, Some(0));
        }
        // Windows are searched at decimate 1 even though the scanner runs at decimate 2.
        let est = field_from_camera() * out.tags.observations[0].camera_from_tag;
        let err = translation_error(&est, &truth);
        assert!(err < 0.005, "frame {k}: {err} m");
    }
    assert_eq!(tracker.stats().frames, 6);
    assert_eq!(
        tracker.stats().scans_done,
        1,
        "interval 1000: only the bootstrap scan"
    );
}

#[test]
fn the_scanner_seeds_a_tag_that_appears_later() {
    let cam = pinhole();
    let (a, b) = (FAMILY.bitmap(1).unwrap(), FAMILY.bitmap(2).unwrap());
    let ta = field_from_tag(-0.5, 0.2, 0.3, 0.2, 0.0);
    let tb = field_from_tag(0.6, -0.3, 0.3, -0.4, 0.1);
    let mut tracker = TagTracker::new(config(2), &[], field_from_camera()).unwrap();
    let only_a = frame(&cam, &[(&a, SIZE, ta)]);
    let both = frame(&cam, &[(&a, SIZE, ta), (&b, SIZE, tb)]);
    for _ in 0..3 {
        let out = tracker.process(&only_a, &cam).unwrap();
        assert_eq!(out.tags.observations.len(), 1);
        settle();
    }
    let mut found_at = None;
    for k in 0..20 {
        let out = tracker.process(&both, &cam).unwrap();
        if let Some(o) = out.tags.observations.iter().find(|o| o.id == 2) {
            // Found in its window in the frame where the seed arrived, not by the scan itself.
            assert!(out.seeded.contains(&2), "frame {k}: {out:?}");
            assert!(!out.tags.full_scan);
            let err = translation_error(&(field_from_camera() * o.camera_from_tag), &tb);
            assert!(err < 0.005, "{err} m");
            found_at = Some(k);
            break;
        }
        settle();
    }
    let k = found_at.expect("the scanner never seeded tag 2");
    assert!(k <= 4, "tag 2 took {k} frames (scan interval 2)");
    let out = tracker.process(&both, &cam).unwrap();
    assert_eq!(out.tags.observations.len(), 2, "{out:?}");
    assert!(out.seeded.is_empty() || out.seeded_from_frame.is_some());
}

#[test]
fn a_lost_track_is_scanned_for_in_the_next_frame_and_back_in_it() {
    let cam = pinhole();
    let a = FAMILY.bitmap(5).unwrap();
    let here = field_from_tag(-0.7, -0.4, 0.3, 0.0, 0.0);
    let there = field_from_tag(0.8, 0.5, 0.3, 1.0, 0.0);
    let mut tracker = TagTracker::new(config(1000), &[], field_from_camera()).unwrap();
    let img_here = frame(&cam, &[(&a, SIZE, here)]);
    let img_there = frame(&cam, &[(&a, SIZE, there)]);
    for _ in 0..2 {
        assert_eq!(
            tracker
                .process(&img_here, &cam)
                .unwrap()
                .tags
                .observations
                .len(),
            1
        );
    }
    // The tag jumps out of its window: lost in this frame...
    let out = tracker.process(&img_there, &cam).unwrap();
    assert!(out.tags.observations.is_empty(), "{out:?}");
    // ...so the next frame goes to the scanner despite the long interval and (replay: fixed
    // lag) waits for it, and the tag is back in that frame.
    let out = tracker.process(&img_there, &cam).unwrap();
    assert!(out.scan_requested, "{out:?}");
    assert_eq!(out.seeded_from_frame, Some(3), "{out:?}");
    let o = out.tags.observations.first().expect("tag 5 re-acquired");
    let err = translation_error(&(field_from_camera() * o.camera_from_tag), &there);
    assert!(err < 0.005, "{err} m");
    assert_eq!(tracker.stats().recovery_scans, 1);
    // Tracked from there on, no more scans needed.
    settle();
    let out = tracker.process(&img_there, &cam).unwrap();
    assert!(
        !out.scan_requested && out.tags.observations.len() == 1,
        "{out:?}"
    );
}

#[test]
fn reset_forgets_tracks_and_waits_for_a_fresh_scan() {
    let cam = pinhole();
    let a = FAMILY.bitmap(3).unwrap();
    let b = FAMILY.bitmap(4).unwrap();
    let mut tracker = TagTracker::new(config(1000), &[], field_from_camera()).unwrap();
    let img_a = frame(
        &cam,
        &[(&a, SIZE, field_from_tag(-0.5, 0.0, 0.3, 0.0, 0.0))],
    );
    let img_b = frame(&cam, &[(&b, SIZE, field_from_tag(0.5, 0.3, 0.3, 0.5, 0.0))]);
    assert_eq!(
        tracker.process(&img_a, &cam).unwrap().tags.observations[0].id,
        3
    );
    tracker.reset();
    let out = tracker.process(&img_b, &cam).unwrap();
    assert_eq!(out.seeded, vec![4], "{out:?}");
    assert_eq!(out.tags.observations.len(), 1);
    assert_eq!(out.tags.observations[0].id, 4);
}

#[test]
fn old_seeds_get_wider_windows() {
    let cam = pinhole();
    let a = FAMILY.bitmap(7).unwrap();
    let img = scene(&cam, &[(&a, SIZE, field_from_tag(0.0, 0.0, 0.3, 0.3, 0.0))]);
    let view = GrayView::new(&img, W, H, W).unwrap();
    let mut cfg = config(1000);
    cfg.quad_decimate = 1.0;
    let mut scan = TagStage::new(cfg.clone(), &[], field_from_camera()).unwrap();
    let dets: Vec<_> = scan
        .process_search(&view, &cam, Search::FullFrame)
        .unwrap()
        .observations
        .iter()
        .map(|o| skytrack_tags::Detection {
            family: o.family,
            id: o.id,
            hamming: o.hamming,
            decision_margin: o.decision_margin,
            corners: o.corners,
            centre: o.centre,
            homography: o.homography,
        })
        .collect();
    assert_eq!(dets.len(), 1);
    let area = |age: u32| {
        let mut stage = TagStage::new(cfg.clone(), &[], field_from_camera()).unwrap();
        stage.seed_tracks(&dets, age);
        let f = stage.process_search(&view, &cam, Search::Windows).unwrap();
        assert_eq!(f.observations.len(), 1, "age {age}");
        f.windows.iter().map(|w| w.2 * w.3).sum::<usize>()
    };
    let (fresh, old) = (area(0), area(4));
    assert!(old > fresh * 2, "age 1: {fresh} px, age 4: {old} px");
    // Windows search needs tracks: none, nothing searched.
    let mut stage = TagStage::new(cfg, &[], field_from_camera()).unwrap();
    let f = stage.process_search(&view, &cam, Search::Windows).unwrap();
    assert!(f.windows.is_empty() && f.observations.is_empty());
}
