//! AprilTag accuracy benchmark: our replay against the Python reference pipeline
//! (`tests/python/eval_reference.py`: pupil_apriltags corners, cv2.undistortPoints,
//! cv2.solvePnP IPPE_SQUARE) on the synthetic scenes, both scored by `skytrack-eval`.
//!
//! ```text
//! cargo build --release -p skytrack
//! cargo run --release -p skytrack-eval --example bench_tag_accuracy -- \
//!     [--scenes grid,tilt,thesis,match,decoys] [--match-frames 40] [--set tags.KEY=VALUE]...
//! ```
//! Bags are rendered into `bags/cache/` when missing. Both pipelines get the same config: the
//! bag's camera and robots, `TagsConfig::default()` for every detector parameter (so the current
//! defaults are what is measured), then `--set` overrides. For `tilt` it also writes the error
//! and detection against tilt angle to `docs/img/tilt_accuracy.png`; for `decoys` it reruns with
//! the tag25h9 and tag36h11 families to count their false reports.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Parser;
use serde_yaml::Value;
use skytrack_eval::{EvalOptions, Evaluation, ObjectClass, Record, evaluate_bag, report};

#[derive(Parser)]
struct Args {
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "grid,tilt,thesis,match,decoys"
    )]
    scenes: Vec<String>,
    /// `match` is shortened to this many frames (bags/cache/match_<N>).
    #[arg(long, default_value_t = 40)]
    match_frames: u32,
    /// Config overrides, e.g. `tags.quad_decimate=1` (value parsed as YAML).
    #[arg(long = "set")]
    sets: Vec<String>,
    /// Where outputs go (default: target/bench_tag_accuracy).
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// The tilt plot (default: docs/img/tilt_accuracy.png).
    #[arg(long)]
    plot: Option<PathBuf>,
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(cmd: &mut Command, what: &str) -> Result<String> {
    let out = cmd
        .output()
        .with_context(|| format!("cannot start {what}"))?;
    if !out.status.success() {
        bail!(
            "{what} failed ({}): {}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

fn skytrack_bin() -> Result<PathBuf> {
    let p = root().join("target/release/skytrack");
    if !p.exists() {
        bail!(
            "{} missing: run `cargo build --release -p skytrack` first",
            p.display()
        );
    }
    Ok(p)
}

/// The cached bag of a scene, rendered when missing.
fn bag(scene: &str, frames: Option<u32>) -> Result<PathBuf> {
    let name = match frames {
        Some(n) => format!("{scene}_{n}"),
        None => scene.to_string(),
    };
    let dir = root().join("bags/cache").join(&name);
    if dir.join("metadata.yaml").exists() && dir.join("config.yaml").exists() {
        return Ok(dir);
    }
    if dir.exists() {
        std::fs::remove_dir_all(&dir)
            .with_context(|| format!("cannot remove {}", dir.display()))?;
    }
    eprintln!("rendering {}", dir.display());
    let mut cmd = Command::new(skytrack_bin()?);
    cmd.args(["synth", "--scene", scene, "--seed", "1", "--out"])
        .arg(&dir);
    if let Some(n) = frames {
        cmd.args(["--frames", &n.to_string()]);
    }
    run(&mut cmd, &format!("skytrack synth --scene {scene}"))?;
    Ok(dir)
}

/// The bag's config with every detector parameter at today's default, then the overrides.
fn effective_config(bag: &Path, sets: &[String], family: Option<&str>) -> Result<Value> {
    let path = bag.join("config.yaml");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut cfg: Value =
        serde_yaml::from_str(&text).with_context(|| format!("cannot parse {}", path.display()))?;
    let tags = cfg
        .get("tags")
        .cloned()
        .with_context(|| format!("{}: no tags section", path.display()))?;
    let mut fresh = serde_yaml::to_value(skytrack_tags::TagsConfig::default())?;
    for key in ["family", "size", "ids"] {
        if let Some(v) = tags.get(key) {
            fresh[key] = v.clone();
        }
    }
    if let Some(f) = family {
        fresh["family"] = Value::String(f.into());
    }
    cfg["tags"] = fresh;
    for s in sets {
        let (key, value) = s
            .split_once('=')
            .with_context(|| format!("--set {s}: expected KEY=VALUE"))?;
        let value: Value =
            serde_yaml::from_str(value).with_context(|| format!("--set {s}: bad value"))?;
        let mut node = &mut cfg;
        let parts: Vec<&str> = key.split('.').collect();
        for (i, part) in parts.iter().enumerate() {
            if i + 1 == parts.len() {
                node[*part] = value.clone();
            } else {
                node = &mut node[*part];
            }
        }
    }
    Ok(cfg)
}

struct Outcome {
    ours: Evaluation,
    reference: Evaluation,
    ours_s: f64,
    reference_s: f64,
}

fn compare(bag: &Path, cfg: &Value, dir: &Path) -> Result<Outcome> {
    std::fs::create_dir_all(dir)?;
    let config = dir.join("config.yaml");
    std::fs::write(&config, serde_yaml::to_string(cfg)?)?;
    let ours_out = dir.join("ours.mcap");
    let start = Instant::now();
    run(
        Command::new(skytrack_bin()?)
            .arg("replay")
            .arg("--config")
            .arg(&config)
            .arg("--input")
            .arg(bag)
            .arg("--output")
            .arg(&ours_out),
        "skytrack replay",
    )?;
    let ours_s = start.elapsed().as_secs_f64();
    let ref_out = dir.join("reference");
    if ref_out.exists() {
        std::fs::remove_dir_all(&ref_out)?;
    }
    let start = Instant::now();
    run(
        Command::new(skytrack_pypeer::python())
            .arg(skytrack_pypeer::script("eval_reference.py"))
            .arg(bag)
            .arg(&config)
            .arg(&ref_out),
        "eval_reference.py",
    )?;
    let reference_s = start.elapsed().as_secs_f64();
    let options = EvalOptions::default();
    Ok(Outcome {
        ours: evaluate_bag(&ours_out, &options)?,
        reference: evaluate_bag(&ref_out, &options)?,
        ours_s,
        reference_s,
    })
}

/// Angle between a tag's normal and its line of sight to the camera, degrees.
fn view_angle(r: &Record, camera: [f64; 3]) -> f64 {
    let d = [
        camera[0] - r.position[0],
        camera[1] - r.position[1],
        camera[2] - r.position[2],
    ];
    let dn = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let c = (d[0] * r.normal[0] + d[1] * r.normal[1] + d[2] * r.normal[2]) / dn;
    c.clamp(-1.0, 1.0).acos().to_degrees()
}

/// Recall of visible tags and robots whose tilt (and view angle) is at most `max_deg`.
fn recall_upto(e: &Evaluation, max_deg: f64, camera: [f64; 3], by_view: bool) -> (usize, usize) {
    let rs: Vec<&Record> = e
        .records
        .iter()
        .filter(|r| r.class != ObjectClass::Ball && r.visible)
        .filter(|r| {
            if by_view {
                view_angle(r, camera) <= max_deg
            } else {
                r.tilt_deg <= max_deg + 1e-6
            }
        })
        .collect();
    (rs.iter().filter(|r| r.estimate.is_some()).count(), rs.len())
}

fn camera_position(cfg: &Value) -> [f64; 3] {
    let t = &cfg["camera"]["pose_in_field"]["translation"];
    [0, 1, 2].map(|i| t[i].as_f64().unwrap_or(f64::NAN))
}

fn main() -> Result<()> {
    let args = Args::parse();
    let out_dir = args
        .out_dir
        .clone()
        .unwrap_or_else(|| root().join("target/bench_tag_accuracy"));
    for scene in &args.scenes {
        let frames = (scene == "match").then_some(args.match_frames);
        let bag = bag(scene, frames)?;
        let cfg = effective_config(&bag, &args.sets, None)?;
        let dir = out_dir.join(scene);
        let o = compare(&bag, &cfg, &dir)?;
        let frames = o.ours.stamps;
        println!(
            "{}",
            report::side_by_side(
                &format!(
                    "## {scene} ({frames} frames; ours {:.1} s, reference {:.1} s incl. bag I/O)",
                    o.ours_s, o.reference_s
                ),
                &[("ours", &o.ours), ("reference", &o.reference)],
            )
        );
        if scene == "tilt" {
            let cam = camera_position(&cfg);
            for max in [60.0, 70.0] {
                for by_view in [false, true] {
                    let (a, n) = recall_upto(&o.ours, max, cam, by_view);
                    let (b, m) = recall_upto(&o.reference, max, cam, by_view);
                    println!(
                        "recall of visible tags with {} <= {max} deg: ours {a}/{n}, reference {b}/{m}",
                        if by_view {
                            "view angle (normal to line of sight)"
                        } else {
                            "tilt (normal to field z)"
                        }
                    );
                }
            }
            let ours_json = dir.join("ours_records.json");
            let ref_json = dir.join("reference_records.json");
            std::fs::write(&ours_json, serde_json::to_string(&o.ours.records)?)?;
            std::fs::write(&ref_json, serde_json::to_string(&o.reference.records)?)?;
            let plot = args
                .plot
                .clone()
                .unwrap_or_else(|| root().join("docs/img/tilt_accuracy.png"));
            let stdout = run(
                Command::new(skytrack_pypeer::python())
                    .arg(skytrack_pypeer::script("eval_plot_tilt.py"))
                    .arg(&ours_json)
                    .arg(&ref_json)
                    .arg(&plot),
                "eval_plot_tilt.py",
            )?;
            print!("{stdout}");
            println!();
        }
        if scene == "decoys" {
            for family in ["tag25h9", "tag36h11"] {
                let cfg = effective_config(&bag, &args.sets, Some(family))?;
                let o = compare(&bag, &cfg, &out_dir.join(format!("decoys_{family}")))?;
                let count = |e: &Evaluation| {
                    e.false_reports
                        .iter()
                        .filter(|f| f.class == ObjectClass::FreeTag)
                        .count()
                };
                println!(
                    "decoys with family {family}: false tag reports ours {}, reference {}\n",
                    count(&o.ours),
                    count(&o.reference)
                );
            }
        }
    }
    Ok(())
}
