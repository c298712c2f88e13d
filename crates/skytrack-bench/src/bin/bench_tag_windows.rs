//! Where the tracking mode's time goes: the C detector on windows around known tags, by window
//! margin, against the fixed cost of one call, on the cached 2048x1536 sequence.
//!
//! cargo run --release -p skytrack-bench --bin bench_tag_windows -- [--frames 10]

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use skytrack_bench::Sequence;
use skytrack_bench::cpu::thread_cpu;
use skytrack_tags::{Detection, DetectorConfig, GrayView, TagDetector};

#[derive(Parser)]
struct Args {
    /// Frames of the cached sequence to use (its first ones).
    #[arg(long, default_value_t = 10)]
    frames: u32,
    /// Frames of the sequence as cached by bench_tags_speed.
    #[arg(long, default_value_t = skytrack_bench::TAGS10_FRAMES)]
    sequence: u32,
    /// Window margins around the tag's corners, pixels.
    #[arg(long, value_delimiter = ',', default_value = "4,8,12,16,24,32,48")]
    margins: Vec<usize>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let seq = Sequence::tags10(args.sequence, &root.join("target/bench-cache/tags-speed"))?;
    let frames = &seq.frames[..(args.frames as usize).min(seq.frames.len())];
    let cfg = DetectorConfig {
        family: seq.scene.family,
        quad_decimate: 1.0,
        ..Default::default()
    };
    let mut det = TagDetector::new(cfg)?;
    // Reference corners: whole-frame detection at decimate 1.
    let mut truth: Vec<Vec<Detection>> = Vec::new();
    for img in frames {
        truth.push(det.detect(&GrayView::from_image8(img)?)?);
    }
    let tags: usize = truth.iter().map(Vec::len).sum();
    println!(
        "{} frames, {tags} tags (whole-frame decimate 1 as reference), 1 C thread, CPU time of this thread",
        frames.len()
    );

    // Fixed cost of one call: a blank window (no quads), and a window with one tag.
    let blank = vec![128u8; 64 * 64];
    let view = GrayView::new(&blank, 64, 64, 64)?;
    let n = 2000;
    let c0 = thread_cpu();
    for _ in 0..n {
        det.detect_window(&view, (0, 0))?;
    }
    let per_call_us = (thread_cpu() - c0).as_secs_f64() * 1e6 / n as f64;
    println!("blank 64x64 window: {per_call_us:.1} us per call (the fixed cost of one C call)");

    println!(
        "{:>7} {:>10} {:>11} {:>13} {:>11} {:>9} {:>14}",
        "margin", "window px", "ms / frame", "us / window", "ns / pixel", "found", "corner diff px"
    );
    for &m in &args.margins {
        let (mut cpu, mut px, mut found, mut worst) = (0.0, 0usize, 0usize, 0.0f64);
        for (img, dets) in frames.iter().zip(&truth) {
            let view = GrayView::from_image8(img)?;
            for d in dets {
                let (x0, y0, x1, y1) = bbox(d);
                let x0 = (x0 as usize).saturating_sub(m);
                let y0 = (y0 as usize).saturating_sub(m);
                let (w, h) = (x1 as usize + m + 1 - x0, y1 as usize + m + 1 - y0);
                let (win, origin) = view.window(x0, y0, w, h);
                px += win.width() * win.height();
                let (c0, _w0) = (thread_cpu(), Instant::now());
                let got = det.detect_window(&win, origin)?;
                cpu += (thread_cpu() - c0).as_secs_f64();
                if let Some(g) = got.iter().find(|g| g.id == d.id) {
                    found += 1;
                    for (a, b) in g.corners.iter().zip(&d.corners) {
                        worst = worst.max((a - b).norm());
                    }
                }
            }
        }
        let nf = frames.len().max(1) as f64;
        println!(
            "{m:>7} {:>10.0} {:>11.2} {:>13.1} {:>11.1} {:>5}/{tags:<3} {:>14.3}",
            px as f64 / tags.max(1) as f64,
            cpu * 1e3 / nf,
            cpu * 1e6 / tags.max(1) as f64,
            cpu * 1e9 / px.max(1) as f64,
            found,
            worst
        );
    }
    Ok(())
}

fn bbox(d: &Detection) -> (f64, f64, f64, f64) {
    let xs = d.corners.iter().map(|c| c.x);
    let ys = d.corners.iter().map(|c| c.y);
    (
        xs.clone().fold(f64::MAX, f64::min).max(0.0),
        ys.clone().fold(f64::MAX, f64::min).max(0.0),
        xs.fold(f64::MIN, f64::max).max(0.0),
        ys.fold(f64::MIN, f64::max).max(0.0),
    )
}
