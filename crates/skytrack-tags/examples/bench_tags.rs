//! Bench: detection (full frame at decimate 2 and 1, tracking windows) and the pose stage on a
//! rendered 1280x960 ceiling scene with 10 tags, next to pupil_apriltags on the same image.
//!
//! cargo run --release -p skytrack-tags --example bench_tags

use skytrack_tags::FamilyBitmap;
use std::time::Instant;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use skytrack_tags::render::{PlacedTag, render};
use skytrack_tags::{
    DetectorConfig, GrayView, Pinhole, TagDetector, TagFamily, TagStage, TagsConfig,
};

const W: usize = 1280;
const H: usize = 960;
const REPEATS: usize = 15;

fn median_ms(mut f: impl FnMut() -> usize) -> (f64, usize) {
    let mut t = Vec::new();
    let mut n = 0;
    for _ in 0..REPEATS {
        let t0 = Instant::now();
        n = f();
        t.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    t.sort_by(f64::total_cmp);
    (t[t.len() / 2], n)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let family = TagFamily::Tag36h11;
    let cam = Pinhole {
        fx: 1100.0,
        fy: 1100.0,
        cx: 639.5,
        cy: 479.5,
    };
    let field_from_camera = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 3.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    );
    let bitmaps: Vec<_> = (0..10)
        .map(|i| family.bitmap(i))
        .collect::<Result<_, _>>()?;
    let placed: Vec<PlacedTag<'_>> = bitmaps
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let (x, y) = (-1.2 + 0.6 * (i % 5) as f64, if i < 5 { -0.5 } else { 0.5 });
            let field_from_tag = Isometry3::from_parts(
                Translation3::new(x, y, 0.4),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3 * i as f64),
            );
            PlacedTag {
                bitmap: b,
                size: 0.12,
                camera_from_tag: field_from_camera.inverse() * field_from_tag,
            }
        })
        .collect();
    let img = render(&cam, W, H, 140, 3, &placed);
    let view = GrayView::new(&img, W, H, W)?;
    let dir = std::env::temp_dir().join(format!("skytrack_tags_bench_{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let pgm = dir.join("scene.pgm");
    let mut bytes = format!("P5\n{W} {H}\n255\n").into_bytes();
    bytes.extend_from_slice(&img);
    std::fs::write(&pgm, bytes)?;

    println!("scene: {W}x{H}, 10 tags of 36h11 (~45 px), 1 thread, median of {REPEATS}");
    println!("{:<44} {:>10} {:>6}", "what", "ms", "tags");
    for decimate in [2.0f32, 1.0] {
        let mut det = TagDetector::new(DetectorConfig {
            family,
            quad_decimate: decimate,
            ..Default::default()
        })?;
        let (ms, n) = median_ms(|| det.detect(&view).map_or(0, |d| d.len()));
        println!(
            "{:<44} {ms:>10.2} {n:>6}",
            format!("skytrack-tags detect, decimate {decimate}")
        );
        let py = python_reference(&pgm, family.name(), decimate);
        println!(
            "{:<44} {:>10} {:>6}",
            format!("pupil_apriltags detect, decimate {decimate}"),
            py.0,
            py.1
        );
    }
    for (name, tracking) in [
        ("stage full frame + poses, decimate 2", false),
        ("stage tracking windows + poses, decimate 1", true),
    ] {
        let mut cfg = TagsConfig {
            family,
            size: 0.12,
            ..Default::default()
        };
        cfg.tracking.enabled = tracking;
        cfg.tracking.full_frame_interval = 1_000_000;
        let mut stage = TagStage::new(cfg, &[], field_from_camera)?;
        stage.process(&view, &cam)?; // first frame is a full scan that seeds the tracks
        let (ms, n) = median_ms(|| {
            stage
                .process(&view, &cam)
                .map_or(0, |f| f.observations.len())
        });
        println!("{name:<44} {ms:>10.2} {n:>6}");
        if tracking {
            let f = stage.process(&view, &cam)?;
            let px: usize = f.windows.iter().map(|w| w.2 * w.3).sum();
            println!(
                "  ({} windows, {:.1}% of the frame)",
                f.windows.len(),
                100.0 * px as f64 / (W * H) as f64
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    Ok(())
}

fn python_reference(pgm: &std::path::Path, family: &str, decimate: f32) -> (String, String) {
    let python = std::env::var("SKYTRACK_PYTHON").unwrap_or_else(|_| ".venv/bin/python".into());
    let out = std::process::Command::new(python)
        .args([
            "tests/python/tags_bench.py",
            &pgm.to_string_lossy(),
            family,
            &decimate.to_string(),
            &REPEATS.to_string(),
        ])
        .output();
    match out {
        Ok(o) if o.status.success() => {
            let s = String::from_utf8_lossy(&o.stdout);
            let f: Vec<&str> = s.split_whitespace().collect();
            (
                f.get(2).unwrap_or(&"?").to_string(),
                f.get(3).unwrap_or(&"?").to_string(),
            )
        }
        Ok(o) => (
            "failed".into(),
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
                .into(),
        ),
        Err(e) => ("failed".into(), e.to_string()),
    }
}
