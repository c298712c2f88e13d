//! End-to-end pipeline speed: `skytrack replay` (the threaded runtime, Block entry) over a bag,
//! with the tag stage in tracking mode and in full-frame mode, next to the sequential
//! `FrameProcessor` (the pre-runtime replay loop) and the Python reference tag pipeline
//! (`tests/python/eval_reference.py`: pupil_apriltags + OpenCV, tags only) on the same bag.
//!
//! ```text
//! cargo run --release -p skytrack-pipeline --example bench_pipeline -- \
//!     [--input bags/cache/match_40] [--config BAG/config.yaml] [--passes 2] [--no-python]
//! ```
//! Prints sustained frames/s (all frames over the wall time of the whole replay, bag reading and
//! output writing included), the steady rate after the first output (without the start-up: model
//! loading and the first frame's whole-frame searches, which dominate a 40-frame bag) and per-stage
//! time per frame (p50/p99 from the runtime's stats).

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use skytrack_bag::BagReader;
use skytrack_config::Config;
use skytrack_eval::{EvalOptions, ObjectClass, evaluate_bag};
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use skytrack_pipeline::{FrameProcessor, ImageMessage, ReplayOptions, ReplaySummary, replay};

/// CPU seconds of this process so far (user + system), from /proc/self/stat.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // Fields after the command name (which may hold spaces) start after the last ')'.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    // utime and stime are fields 14 and 15 (1-based) of the line, 12 and 13 here.
    (ticks(11) + ticks(12)) / 100.0
}

struct Args {
    input: PathBuf,
    config: Option<PathBuf>,
    passes: usize,
    python: bool,
    sequential: bool,
}

fn args() -> Result<Args, String> {
    let mut a = Args {
        input: PathBuf::from("bags/cache/match_40"),
        config: None,
        passes: 2,
        python: true,
        sequential: true,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let mut value = || it.next().ok_or(format!("{k} needs a value"));
        match k.as_str() {
            "--input" => a.input = PathBuf::from(value()?),
            "--config" => a.config = Some(PathBuf::from(value()?)),
            "--passes" => a.passes = value()?.parse().map_err(|e| format!("--passes: {e}"))?,
            "--no-python" => a.python = false,
            "--no-sequential" => a.sequential = false,
            "--help" | "-h" => {
                return Err(
                    "usage: bench_pipeline [--input BAG] [--config FILE] [--passes N] [--no-python] [--no-sequential]"
                        .into(),
                );
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(a)
}

fn main() {
    if let Err(e) = run() {
        eprintln!("bench_pipeline: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let a = args()?;
    let config_path = a
        .config
        .clone()
        .unwrap_or_else(|| a.input.join("config.yaml"));
    let base = Config::load(&config_path).map_err(|e| e.to_string())?;
    let out_dir = std::env::temp_dir().join("skytrack-bench-pipeline");
    std::fs::create_dir_all(&out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    println!(
        "bag {} ({} cameras), {} cores; {} passes each, best pass shown",
        a.input.display(),
        base.camera_list().len(),
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        a.passes
    );
    let mut rows = Vec::new();
    for (name, tracking) in [
        ("runtime, tracking mode", true),
        ("runtime, full frame", false),
    ] {
        let mut config = base.clone();
        config.tags.tracking.enabled = tracking;
        let mut best: Option<(ReplaySummary, f64, PathBuf)> = None;
        for pass in 0..a.passes {
            let output = out_dir.join(format!("{tracking}-{pass}.mcap"));
            let options = ReplayOptions {
                input: a.input.clone(),
                output: output.clone(),
                keep: Vec::new(),
            };
            let cpu0 = cpu_seconds();
            let s = replay(&config, &options, |_| {}).map_err(|e| e.to_string())?;
            let cpu = cpu_seconds() - cpu0;
            if best.as_ref().is_none_or(|b| s.rate() > b.0.rate()) {
                best = Some((s, cpu, output));
            }
        }
        if let Some(b) = best {
            rows.push((name, b));
        }
    }
    println!();
    println!(
        "{:<28} {:>8} {:>10} {:>14} {:>7} {:>13}",
        "pipeline", "frames", "frames/s", "after 1st f/s", "drops", "CPU ms/frame"
    );
    for (name, (s, cpu, _)) in &rows {
        println!(
            "{:<28} {:>8} {:>10.1} {:>14.1} {:>7} {:>13.1}",
            name,
            s.frames,
            s.rate(),
            s.steady_rate().unwrap_or(f64::NAN),
            s.dropped,
            cpu * 1e3 / s.frames.max(1) as f64
        );
    }
    if a.sequential {
        for (name, tracking) in [
            ("sequential, tracking mode", true),
            ("sequential, full frame", false),
        ] {
            let mut config = base.clone();
            config.tags.tracking.enabled = tracking;
            let cpu0 = cpu_seconds();
            let (frames, seconds) = sequential(&config, &a.input)?;
            let cpu = cpu_seconds() - cpu0;
            println!(
                "{:<28} {:>8} {:>10.1} {:>14} {:>7} {:>13.1}",
                name,
                frames,
                frames as f64 / seconds,
                "-",
                0,
                cpu * 1e3 / frames.max(1) as f64
            );
        }
    }
    if a.python {
        // Like for like with the rows above: as many passes, the best shown; the reference
        // searches every frame, so its row compares with "runtime, full frame", not tracking.
        // Its wall time includes interpreter start-up and its own bag reading and writing (ours
        // includes bag reading and writing); the reference's own count of the detection and
        // pose work alone (no decoding, no I/O) is shown beside it.
        let ref_out = out_dir.join("reference");
        let mut best: Option<(f64, Option<f64>)> = None;
        for _ in 0..a.passes {
            let _ = std::fs::remove_dir_all(&ref_out);
            let t0 = Instant::now();
            let out = Command::new(skytrack_pypeer::python())
                .arg(skytrack_pypeer::script("eval_reference.py"))
                .arg(&a.input)
                .arg(&config_path)
                .arg(&ref_out)
                .output()
                .map_err(|e| format!("eval_reference.py: {e}"))?;
            if !out.status.success() {
                return Err(format!(
                    "eval_reference.py failed: {}: {}",
                    out.status,
                    String::from_utf8_lossy(&out.stderr)
                ));
            }
            let seconds = t0.elapsed().as_secs_f64();
            let detect_ms = reference_detect_ms(&String::from_utf8_lossy(&out.stdout));
            if best.is_none_or(|b| seconds < b.0) {
                best = Some((seconds, detect_ms));
            }
        }
        let frames = rows.first().map_or(0, |(_, (s, _, _))| s.frames);
        if let Some((seconds, detect_ms)) = best {
            println!(
                "{:<28} {:>8} {:>10.1} {:>14} {:>7} {:>13}   (full frame, tags only; best of {}; interpreter start included; detection + pose alone {} ms/frame)",
                "python reference (tags)",
                frames,
                frames as f64 / seconds,
                "-",
                0,
                "-",
                a.passes,
                detect_ms.map_or_else(|| "?".into(), |m| format!("{m:.1}"))
            );
        }
    }
    for (name, (s, _, output)) in &rows {
        println!();
        println!("{name}: per-stage ms per frame (end_to_end: entry to sink, queueing included)");
        println!(
            "{:<24} {:>7} {:>9} {:>9} {:>9}",
            "stage", "frames", "p50", "p99", "max"
        );
        for st in &s.stats.stages {
            println!(
                "{:<24} {:>7} {:>9.2} {:>9.2} {:>9.2}",
                st.name,
                st.frames,
                st.latency_total.p50_ms,
                st.latency_total.p99_ms,
                st.latency_max_ms
            );
        }
        match evaluate_bag(output, &EvalOptions::default()) {
            Ok(e) => {
                for class in [ObjectClass::Robot, ObjectClass::FreeTag, ObjectClass::Ball] {
                    let Some(c) = e.score(class) else { continue };
                    let p = c.error_3d_mm.as_ref();
                    let o = c.orientation_error_deg.as_ref();
                    println!(
                        "accuracy {:?}: recall {:.1} % ({}/{}), false {}, flips {}, 3D mm mean/p95/max {}, orientation deg mean/max {}",
                        class,
                        c.recall().unwrap_or(0.0) * 100.0,
                        c.visible_detected,
                        c.visible,
                        c.false_reports,
                        c.flips,
                        p.map_or("-".into(), |p| format!(
                            "{:.3} / {:.3} / {:.3}",
                            p.mean, p.p95, p.max
                        )),
                        o.map_or("-".into(), |o| format!("{:.3} / {:.3}", o.mean, o.max)),
                    );
                }
            }
            Err(e) => println!("accuracy: cannot score {}: {e}", output.display()),
        }
    }
    Ok(())
}

/// The pre-runtime replay loop: one `FrameProcessor` call per image on this thread (tags and
/// balls in parallel inside), no output writing.
fn sequential(config: &Config, input: &PathBuf) -> Result<(u64, f64), String> {
    let reader = BagReader::open(input).map_err(|e| e.to_string())?;
    let image = config.camera.image_topic.clone();
    let compressed = format!("{image}/compressed");
    let topics = [
        image.as_str(),
        compressed.as_str(),
        config.camera.info_topic.as_str(),
    ];
    let mut processor = FrameProcessor::new(config).map_err(|e| e.to_string())?;
    let t0 = Instant::now();
    let mut frames = 0;
    for m in reader.messages(Some(&topics)).map_err(|e| e.to_string())? {
        let m = m.map_err(|e| e.to_string())?;
        if m.topic == config.camera.info_topic {
            processor.push_camera_info(&m.decode::<CameraInfo>().map_err(|e| e.to_string())?);
            continue;
        }
        let out = if m.topic == compressed {
            let msg = m.decode::<CompressedImage>().map_err(|e| e.to_string())?;
            processor.process(&m.topic, &ImageMessage::Compressed(msg))
        } else {
            let msg = m.decode::<Image>().map_err(|e| e.to_string())?;
            processor.process(&m.topic, &ImageMessage::Raw(msg))
        };
        if matches!(out, Ok(Ok(_))) {
            frames += 1;
        }
    }
    Ok((frames, t0.elapsed().as_secs_f64()))
}

/// The reference's own "ms/frame" of detection and pose work, from its last stdout line
/// (`reference: N frames, M poses, X ms/frame -> DIR`).
fn reference_detect_ms(stdout: &str) -> Option<f64> {
    let line = stdout.lines().rev().find(|l| l.starts_with("reference:"))?;
    let before = line.split(" ms/frame").next()?;
    before.rsplit(' ').next()?.parse().ok()
}
