//! AprilTag stage speed at 2048x1536 with 10 tags (issue 4), side by side in one run:
//! the bare C call, our stage full-frame (decimate 1/2 x threads 1/2), the Python reference
//! (pupil_apriltags + cv2.undistortPoints + cv2.solvePnP IPPE_SQUARE), and the tracking mode's
//! sustained frames/s with its accuracy against ground truth and against full-frame decimate 1.
//!
//! cargo run --release -p skytrack-bench --bin bench_tags_speed -- [--frames 40] [--no-python]

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use clap::Parser;
use nalgebra::Isometry3;
use skytrack_bench::bare::BareDetector;
use skytrack_bench::cpu::{measure, median_ms, thread_cpu};
use skytrack_bench::{BenchError, Sequence, TAGS10_FRAMES};
use skytrack_camera::Distortion;
use skytrack_tags::{GrayView, Search, TagStage, TagTracker};

#[derive(Parser)]
struct Args {
    /// Frames of the sequence (rendered once, then cached).
    #[arg(long, default_value_t = TAGS10_FRAMES)]
    frames: u32,
    /// Skip the Python reference (for profiling runs).
    #[arg(long)]
    no_python: bool,
    /// Skip the full-frame table (tracking only).
    #[arg(long)]
    no_full: bool,
    /// Passes of the tracking mode over the sequence (reset between passes).
    #[arg(long, default_value_t = 3)]
    passes: u32,
    /// Whole-frame scan intervals (frames) of the tracking mode to measure; 0 skips it.
    #[arg(long, value_delimiter = ',', default_value = "10")]
    intervals: Vec<u32>,
    /// Window margins (pixels) of the tracking mode to measure.
    #[arg(long, value_delimiter = ',', default_value = "16,24")]
    margins: Vec<f64>,
    /// Also run each tracking configuration with frames arriving at this rate (0: don't), as
    /// from the camera, to show the latency and scan cadence in live use.
    #[arg(long, default_value_t = 36.0)]
    pace_fps: f64,
    /// Decimations of the full-frame table.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    decimates: Vec<f32>,
    /// C thread counts of the full-frame table.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<u32>,
    /// Where the rendered frames are cached.
    #[arg(long)]
    cache: Option<PathBuf>,
}

/// Poses per frame per tag id.
type Poses = Vec<HashMap<u32, Isometry3<f64>>>;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let args = Args::parse();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let cache = args
        .cache
        .clone()
        .unwrap_or_else(|| root.join("target/bench-cache/tags-speed"));
    let t0 = Instant::now();
    let seq = Sequence::tags10(args.frames, &cache)?;
    let cam = &seq.scene.cameras[0].model;
    println!(
        "sequence: scene match seed {} ({} robots, tag25h9 {} m), {} frames {}x{} at {} fps, \
         cached in {} (loaded in {:.1} s)",
        seq.seed,
        seq.scene.robots.len(),
        seq.scene.default_tag_size,
        seq.frames.len(),
        cam.width(),
        cam.height(),
        seq.scene.fps,
        seq.dir.display(),
        t0.elapsed().as_secs_f64()
    );
    let mut full_d1: Option<Poses> = None;
    if !args.no_full {
        full_d1 = Some(full_frame_table(&seq, &root, &args)?);
    }
    tracking_table(&seq, &args, full_d1.as_ref())?;
    Ok(())
}

fn full_frame_table(
    seq: &Sequence,
    root: &std::path::Path,
    args: &Args,
) -> Result<Poses, BenchError> {
    let python = !args.no_python;
    let cam = &seq.scene.cameras[0].model;
    println!();
    println!("full frame, ms per frame (wall median | process CPU mean), tags per frame (mean)");
    println!(
        "{:<10} {:>3} {:>17} {:>17} {:>9} {:>17} {:>17} {:>6}",
        "decimate",
        "thr",
        "bare C detect",
        "stage+poses",
        "overhead",
        "py detect|pipe",
        "py pipeline cpu",
        "tags"
    );
    let mut d1_poses = Vec::new();
    for &decimate in &args.decimates {
        for &threads in &args.threads {
            let mut bare = BareDetector::new(seq.scene.family, decimate, threads)?;
            let (mut bw, mut bc, mut bn) = (Vec::new(), 0.0, 0usize);
            for img in &seq.frames {
                let (n, s) = measure(|| {
                    bare.detect(
                        img.data(),
                        img.width() as usize,
                        img.height() as usize,
                        img.stride(),
                    )
                });
                bw.push(s.wall.as_secs_f64() * 1e3);
                bc += s.cpu.as_secs_f64() * 1e3;
                bn += n;
            }
            drop(bare);
            let mut cfg = seq.tags_config();
            cfg.quad_decimate = decimate;
            cfg.nthreads = threads;
            let mut stage = TagStage::new(cfg, &seq.robots(), seq.field_from_camera())?;
            let (mut sw, mut sc, mut sn) = (Vec::new(), 0.0, 0usize);
            let mut poses: Poses = Vec::new();
            for img in &seq.frames {
                let view = GrayView::from_image8(img)?;
                let (frame, s) = measure(|| stage.process_search(&view, cam, Search::FullFrame));
                let frame = frame?;
                sw.push(s.wall.as_secs_f64() * 1e3);
                sc += s.cpu.as_secs_f64() * 1e3;
                sn += frame.observations.len();
                poses.push(
                    frame
                        .observations
                        .iter()
                        .map(|o| (o.id, o.camera_from_tag))
                        .collect(),
                );
            }
            let nf = seq.frames.len().max(1) as f64;
            let (bm, sm) = (median_ms(&mut bw), median_ms(&mut sw));
            let (bc, sc) = (bc / nf, sc / nf);
            let py = if python {
                python_reference(seq, root, decimate, threads)
            } else {
                PyRef::default()
            };
            println!(
                "{:<10} {:>3} {:>8.1} | {:>6.1} {:>8.1} | {:>6.1} {:>+8.1}% {:>8} | {:>6} {:>17} {:>6.1}",
                decimate,
                threads,
                bm,
                bc,
                sm,
                sc,
                100.0 * (sc / bc - 1.0),
                py.detect,
                py.pipeline,
                py.cpu,
                sn as f64 / nf
            );
            println!(
                "{:<14} bare C finds {:.1} tags per frame (before the margin filter), reference {}",
                "",
                bn as f64 / nf,
                py.tags
            );
            if decimate == 1.0 && threads == 1 {
                d1_poses = poses;
            }
        }
    }
    println!(
        "overhead = stage CPU / bare C CPU - 1 (CPU time is steadier than wall time on a shared machine)"
    );
    let (t, r, n) = pose_errors(seq, &d1_poses, None);
    println!(
        "full frame decimate 1 vs ground truth: {n} poses, translation median {:.1} mm max {:.1} mm, \
         rotation median {:.2} deg max {:.2} deg",
        t.0, t.1, r.0, r.1
    );
    Ok(d1_poses)
}

#[derive(Default)]
struct PyRef {
    detect: String,
    pipeline: String,
    cpu: String,
    tags: String,
}

fn python_reference(seq: &Sequence, root: &std::path::Path, decimate: f32, threads: u32) -> PyRef {
    let cam = &seq.scene.cameras[0].model;
    let (fx, fy, cx, cy) = cam.intrinsics();
    let d = match cam.distortion() {
        Distortion::PlumbBob(d) => *d,
        _ => [0.0; 5],
    };
    let python = std::env::var("SKYTRACK_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|_| root.join(".venv/bin/python"));
    let mut args: Vec<String> = vec![
        root.join("tests/python/bench_tags_ref.py")
            .to_string_lossy()
            .into_owned(),
        seq.dir.to_string_lossy().into_owned(),
        seq.frames.len().to_string(),
        decimate.to_string(),
        threads.to_string(),
        seq.scene.default_tag_size.to_string(),
    ];
    args.extend([fx, fy, cx, cy].iter().map(|v| v.to_string()));
    args.extend(d.iter().map(|v| v.to_string()));
    let failed = |why: String| PyRef {
        detect: "failed".into(),
        pipeline: String::new(),
        cpu: String::new(),
        tags: why,
    };
    match Command::new(&python).args(&args).output() {
        Ok(o) if o.status.success() => {
            let s = String::from_utf8_lossy(&o.stdout);
            let f: Vec<&str> = s.split_whitespace().collect();
            if f.len() < 7 || f[0] != "ref" {
                return failed(format!("unexpected output {s:?}"));
            }
            PyRef {
                detect: f[3].into(),
                pipeline: f[4].into(),
                cpu: f[5].into(),
                tags: format!("{} tags per frame", f[6]),
            }
        }
        Ok(o) => failed(
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
                .into(),
        ),
        Err(e) => failed(format!("{}: {e}", python.display())),
    }
}

/// (translation median, max) in mm, (rotation median, max) in degrees, count; against ground
/// truth, or against `reference` poses where given.
fn pose_errors(
    seq: &Sequence,
    poses: &Poses,
    reference: Option<&Poses>,
) -> ((f64, f64), (f64, f64), usize) {
    let (mut dt, mut dr) = (Vec::new(), Vec::new());
    for (f, frame) in poses.iter().enumerate() {
        for (id, p) in frame {
            let truth = match reference {
                Some(r) => r.get(f).and_then(|m| m.get(id)).copied(),
                None => seq.camera_from_tag_truth(f as u32, *id),
            };
            if let Some(t) = truth {
                dt.push((p.translation.vector - t.translation.vector).norm() * 1e3);
                dr.push(p.rotation.angle_to(&t.rotation).to_degrees());
            }
        }
    }
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let n = dt.len();
    let (mt, xt) = (median_ms(&mut dt), max(&dt));
    let (mr, xr) = (median_ms(&mut dr), max(&dr));
    ((mt, xt), (mr, xr), n)
}

fn tracking_table(seq: &Sequence, args: &Args, full_d1: Option<&Poses>) -> Result<(), BenchError> {
    let cam = &seq.scene.cameras[0].model;
    println!();
    println!(
        "tracking mode: windows at decimate 1 on the calling thread, whole-frame scan (decimate 2, \
         1 thread) on a second thread; {} passes over the sequence, reset between passes",
        args.passes
    );
    println!(
        "{:<9} {:>8} {:>22} {:>10} {:>7} {:>6} {:>6} {:>9} {:>22} {:>18}",
        "int/marg",
        "frames/s",
        "latency ms med/p95/max",
        "caller CPU",
        "scans",
        "tags",
        "window",
        "first ms",
        "vs truth mm | deg med",
        "vs full d1 mm|deg"
    );
    let runs = args
        .intervals
        .iter()
        .filter(|&&i| i > 0)
        .flat_map(|&i| args.margins.iter().map(move |&m| (i, m)))
        .flat_map(|(i, m)| {
            let paced = (args.pace_fps > 0.0).then_some((i, m, Some(args.pace_fps)));
            std::iter::once((i, m, None)).chain(paced)
        });
    for (interval, margin, pace) in runs {
        let mut cfg = seq.tags_config();
        cfg.tracking.window_margin_px = margin;
        cfg.quad_decimate = 2.0;
        cfg.nthreads = 1;
        cfg.tracking.enabled = true;
        cfg.tracking.full_frame_interval = interval.max(1);
        let mut tracker = TagTracker::new(cfg, &seq.robots(), seq.field_from_camera())?;
        let mut latencies = Vec::new();
        let mut first_ms = Vec::new();
        let (mut tags, mut window_px, mut steady_frames) = (0usize, 0usize, 0usize);
        let mut steady_wall = 0.0;
        let mut caller_cpu = 0.0;
        let mut poses: Poses = Vec::new();
        for pass in 0..args.passes.max(1) {
            tracker.reset();
            let start = Instant::now();
            for (f, img) in seq.frames.iter().enumerate() {
                if let Some(fps) = pace {
                    let due = std::time::Duration::from_secs_f64(f as f64 / fps);
                    if let Some(wait) = due.checked_sub(start.elapsed()) {
                        std::thread::sleep(wait);
                    }
                }
                let (c0, w0) = (thread_cpu(), Instant::now());
                let out = tracker.process(img, cam)?;
                let ms = w0.elapsed().as_secs_f64() * 1e3;
                if f == 0 {
                    first_ms.push(ms);
                } else {
                    latencies.push(ms);
                    steady_wall += ms;
                    steady_frames += 1;
                    caller_cpu += (thread_cpu() - c0).as_secs_f64() * 1e3;
                    tags += out.tags.observations.len();
                    window_px += out.tags.windows.iter().map(|w| w.2 * w.3).sum::<usize>();
                }
                if pass == 0 {
                    poses.push(
                        out.tags
                            .observations
                            .iter()
                            .map(|o| (o.id, o.camera_from_tag))
                            .collect(),
                    );
                }
            }
        }
        let stats = tracker.stats().clone();
        drop(tracker);
        let n = steady_frames.max(1) as f64;
        let mut sorted = latencies.clone();
        sorted.sort_by(f64::total_cmp);
        let p95 = sorted
            .get(((sorted.len() as f64) * 0.95) as usize)
            .or(sorted.last())
            .copied()
            .unwrap_or(0.0);
        let max = sorted.last().copied().unwrap_or(0.0);
        let (t, r, _) = pose_errors(seq, &poses, None);
        let vs_full = full_d1.map_or_else(
            || "-".to_string(),
            |full| {
                let (t, r, _) = pose_errors(seq, &poses, Some(full));
                format!("{:.2} | {:.3}", t.0, r.0)
            },
        );
        println!(
            "{:<9} {:>8.1} {:>8.1} {:>6.1} {:>6.1} {:>10.1} {:>7} {:>6.1} {:>5.1}% {:>9.0} {:>9.1} | {:<10.2} {:>18}",
            match pace {
                Some(fps) => format!("{interval}/{margin}@{fps}"),
                None => format!("{interval}/{margin}"),
            },
            1e3 * n / steady_wall.max(1e-9),
            median_ms(&mut latencies),
            p95,
            max,
            caller_cpu / n,
            stats.scans_done,
            tags as f64 / n,
            100.0 * window_px as f64 / n / f64::from(cam.width() * cam.height()),
            median_ms(&mut first_ms),
            t.0,
            r.0,
            vs_full
        );
        println!(
            "{:<9} scanner: {:.1} ms per scan, scan results used {:.1} frames after their frame, \
             {} tracks seeded; vs truth max {:.1} mm {:.2} deg",
            "",
            stats.scan_time.as_secs_f64() * 1e3 / stats.scans_done.max(1) as f64,
            stats.scan_latency_frames as f64 / stats.scans_done.max(1) as f64,
            stats.seeded,
            t.1,
            r.1
        );
    }
    println!(
        "frames/s = 1 / mean latency, excluding each pass's first frame (it waits for a whole-frame scan: \
         'first ms'); @N: frames fed at N frames/s like a camera; caller CPU = CPU of the calling thread \
         per frame; window = searched share of the frame"
    );
    Ok(())
}
