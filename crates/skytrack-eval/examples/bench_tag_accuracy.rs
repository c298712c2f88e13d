//! AprilTag accuracy benchmark: our replay against the Python reference pipeline
//! (`tests/python/eval_reference.py`: C library corners, cv2.undistortPoints, cv2.solvePnP
//! IPPE_SQUARE) on the synthetic scenes, all scored by `skytrack-eval`. The reference runs twice:
//! on pupil_apriltags' bundled (older) C library, and on the corners of the very C library build
//! skytrack links (`apriltag-sys`, whole frame at the configured decimation, the same decision
//! margin and Hamming filters), so "beats the reference" separates our work (pose solve, corner
//! refinement, priors) from the library's version.
//!
//! ```text
//! cargo build --release -p skytrack
//! cargo run --release -p skytrack-eval --example bench_tag_accuracy -- \
//!     [--scenes grid,tilt,thesis,match,decoys] [--match-frames 40] [--seed N] [--set tags.KEY=VALUE]...
//! ```
//! Seeds: 1 is the tuning set (every detector default and threshold was chosen looking at it);
//! 101 is the report set, rendered after the choices (docs/bench/seeds.md).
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
    /// The scenes' seed: 1 = the tuning set, 101 = the report set (docs/bench/seeds.md).
    #[arg(long, default_value_t = 1)]
    seed: u64,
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
fn bag(scene: &str, frames: Option<u32>, seed: u64) -> Result<PathBuf> {
    let mut name = match frames {
        Some(n) => format!("{scene}_{n}"),
        None => scene.to_string(),
    };
    // Seed 1's bags keep their old names, shared with scripts/make_bags.sh.
    if seed != 1 {
        name.push_str(&format!("_s{seed}"));
    }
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
    cmd.args([
        "synth",
        "--scene",
        scene,
        "--seed",
        &seed.to_string(),
        "--out",
    ])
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
    /// The reference pipeline on our C library build's corners.
    reference_ours_c: Evaluation,
    ours_s: f64,
    reference_s: f64,
    /// Whole-frame detection by our C library build, ms per frame.
    ours_c_detect_ms: f64,
}

/// Every image's detections by the C library build skytrack links, whole frame at the config's
/// decimation, as `eval_reference.py --corners` reads them: one JSON line per image,
/// `{"stamp_ns", "detections": [{"id", "hamming", "decision_margin", "corners"}]}`, corners in
/// OpenCV pixels (centres at integers) in the C library's order. Returns ms per frame.
fn c_library_corners(bag: &Path, cfg: &Value, out: &Path) -> Result<f64> {
    use std::io::Write as _;
    if cfg.get("cameras").is_some() {
        bail!(
            "{}: multi-camera configs are not benchmarked here",
            bag.display()
        );
    }
    let topic = cfg["camera"]["image_topic"]
        .as_str()
        .unwrap_or("/camera/image_raw")
        .to_string();
    let tags: skytrack_tags::TagsConfig = serde_yaml::from_value(cfg["tags"].clone())
        .with_context(|| format!("{}: tags section", bag.display()))?;
    let mut detector = skytrack_tags::TagDetector::new(tags.detector_config())?;
    let reader = skytrack_bag::BagReader::open(bag)?;
    let mut file = std::io::BufWriter::new(
        std::fs::File::create(out).with_context(|| format!("cannot create {}", out.display()))?,
    );
    let (mut frames, mut seconds) = (0usize, 0.0f64);
    for m in reader.messages(Some(&[topic.as_str()]))? {
        let m = m?;
        let msg: skytrack_msgs::sensor_msgs::Image = m
            .decode()
            .with_context(|| format!("{}: {topic}: not a sensor_msgs/Image", bag.display()))?;
        let gray = skytrack_image::decode_image(&msg, &topic, skytrack_image::Target::Gray)?;
        let view = skytrack_tags::GrayView::new(
            gray.data(),
            gray.width() as usize,
            gray.height() as usize,
            gray.stride(),
        )?;
        let start = Instant::now();
        let found = detector.detect(&view)?;
        seconds += start.elapsed().as_secs_f64();
        frames += 1;
        let detections: Vec<serde_json::Value> = found
            .iter()
            .map(|d| {
                serde_json::json!({
                    "id": d.id,
                    "hamming": d.hamming,
                    "decision_margin": d.decision_margin,
                    "corners": d.corners.iter().map(|c| [c.x, c.y]).collect::<Vec<_>>(),
                })
            })
            .collect();
        let line = serde_json::json!({
            "stamp_ns": msg.header.stamp.as_nanos(),
            "detections": detections,
        });
        writeln!(file, "{line}")?;
    }
    file.flush()?;
    if frames == 0 {
        bail!("{}: no images on {topic}", bag.display());
    }
    Ok(seconds * 1e3 / frames as f64)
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
    let corners = dir.join("ours_c_corners.jsonl");
    let ours_c_detect_ms = c_library_corners(bag, cfg, &corners)?;
    let ref_c_out = dir.join("reference_ours_c");
    if ref_c_out.exists() {
        std::fs::remove_dir_all(&ref_c_out)?;
    }
    run(
        Command::new(skytrack_pypeer::python())
            .arg(skytrack_pypeer::script("eval_reference.py"))
            .arg("--corners")
            .arg(&corners)
            .arg(bag)
            .arg(&config)
            .arg(&ref_c_out),
        "eval_reference.py --corners",
    )?;
    let options = EvalOptions::default();
    Ok(Outcome {
        ours: evaluate_bag(&ours_out, &options)?,
        reference: evaluate_bag(&ref_out, &options)?,
        reference_ours_c: evaluate_bag(&ref_c_out, &options)?,
        ours_s,
        reference_s,
        ours_c_detect_ms,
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
        let bag = bag(scene, frames, args.seed)?;
        let cfg = effective_config(&bag, &args.sets, None)?;
        let dir = out_dir.join(scene);
        let o = compare(&bag, &cfg, &dir)?;
        let frames = o.ours.stamps;
        println!(
            "{}",
            report::side_by_side(
                &format!(
                    "## {scene}, seed {} ({frames} frames; ours {:.1} s, reference {:.1} s incl. \
                     bag I/O; our C library build detects in {:.1} ms/frame)",
                    args.seed, o.ours_s, o.reference_s, o.ours_c_detect_ms
                ),
                &[
                    ("ours", &o.ours),
                    ("reference", &o.reference),
                    ("ref. on our C lib", &o.reference_ours_c),
                ],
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
                    "decoys with family {family}: false tag reports ours {}, reference {}, \
                     reference on our C library {}\n",
                    count(&o.ours),
                    count(&o.reference),
                    count(&o.reference_ours_c)
                );
            }
        }
    }
    Ok(())
}
