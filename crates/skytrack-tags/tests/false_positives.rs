//! tag16h5 with default settings reports no false tags on cluttered images, while the library's
//! own defaults (2-bit correction, no margin filter) do.

mod common;

use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skytrack_tags::FamilyBitmap;
use skytrack_tags::{DetectorConfig, GrayView, TagDetector, TagFamily};

/// Random dark and light rectangles, many of them square-ish: the clutter that makes 16h5 lie.
fn clutter(seed: u64) -> Vec<u8> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut img = vec![128u8; W * H];
    for _ in 0..1500 {
        let (w, h) = (rng.random_range(3..30), rng.random_range(3..30));
        let (x, y) = (rng.random_range(0..W - w), rng.random_range(0..H - h));
        let v: u8 = if rng.random_bool(0.5) {
            rng.random_range(0..60)
        } else {
            rng.random_range(190..=255)
        };
        for r in y..y + h {
            img[r * W + x..r * W + x + w].fill(v);
        }
    }
    img
}

#[test]
fn no_false_tag16h5_with_defaults() {
    let family = TagFamily::Tag16h5;
    let mut ours = TagDetector::new(DetectorConfig {
        family,
        ..Default::default()
    })
    .unwrap();
    let mut library_defaults = TagDetector::new(DetectorConfig {
        family,
        max_hamming: 2,
        min_decision_margin: 0.0,
        ..Default::default()
    })
    .unwrap();
    let (mut ours_false, mut lib_false) = (0, 0);
    for seed in 0..6 {
        let img = clutter(seed);
        let view = GrayView::new(&img, W, H, W).unwrap();
        ours_false += ours.detect(&view).unwrap().len();
        lib_false += library_defaults.detect(&view).unwrap().len();
    }
    assert_eq!(ours_false, 0, "false tag16h5 reports with default settings");
    assert!(
        lib_false > 0,
        "the clutter should fool the library's defaults, else this test proves nothing"
    );
    // And a real tag in the same clutter is still found.
    let b = family.bitmap(3).unwrap();
    let mut img = clutter(99);
    let tag = scene(
        &pinhole(),
        &[(&b, 0.2, field_from_tag(0.0, 0.0, 0.3, 0.3, 0.0))],
    );
    for (p, t) in img.iter_mut().zip(&tag) {
        if *t != 150 {
            *p = *t;
        }
    }
    let found = ours.detect(&GrayView::new(&img, W, H, W).unwrap()).unwrap();
    assert_eq!(
        found.iter().map(|d| d.id).collect::<Vec<_>>(),
        vec![3],
        "{found:?}"
    );
}
