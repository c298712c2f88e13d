//! Runs the ball stage alone on a synthetic bag (`skytrack synth` output: images, CameraInfo,
//! `/ground_truth/tf`, `/ground_truth/visibility`) and prints, frame by frame, every ball's
//! ground truth, visibility and nearest report, then recall as `skytrack eval` counts it (visible
//! = at least half of the ball seen, found = a report within 0.3 m). For finding out why a bag's
//! ball recall differs from the bench's:
//! `cargo run --release -p skytrack-balls --example ball_bag -- BAG [RADIUS_M] [--interval N]
//! [--model PATH] [--full-frame]`. `--full-frame` also prints, for every frame the stage searches
//! whole, that pass's raw boxes down to score 0.05 beside each ball's expected box, so that a
//! ball the pass misses shows whether its score, its box or the later checks lost it.

use std::collections::HashMap;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use skytrack_bag::BagReader;
use skytrack_balls::{
    BallDetector, BallStage, BallStageConfig, DecodeOptions, Region, default_model_path,
};
use skytrack_camera::CameraModel;
use skytrack_msgs::diagnostic_msgs::DiagnosticArray;
use skytrack_msgs::sensor_msgs::{CameraInfo, Image};
use skytrack_msgs::tf2_msgs::TFMessage;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let bag = args
        .get(1)
        .ok_or("usage: ball_bag BAG [RADIUS_M] [--interval N] [--model PATH] [--full-frame]")?;
    let radius: f64 = args
        .get(2)
        .filter(|a| !a.starts_with("--"))
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(0.0725);
    let interval: Option<u32> = args
        .iter()
        .position(|a| a == "--interval")
        .and_then(|i| args.get(i + 1))
        .map(|s| s.parse())
        .transpose()?;
    let model_path = args
        .iter()
        .position(|a| a == "--model")
        .and_then(|i| args.get(i + 1))
        .map(std::path::PathBuf::from)
        .unwrap_or_else(default_model_path);
    let show_full = args.iter().any(|a| a == "--full-frame");
    let reader = BagReader::open(bag)?;
    let mut truth: HashMap<u64, Vec<(String, Vector3<f64>)>> = HashMap::new();
    let mut visible: HashMap<(u64, String), f64> = HashMap::new();
    let mut images: Vec<(u64, Image)> = Vec::new();
    let mut info: Option<CameraInfo> = None;
    for m in reader.messages(None)? {
        let m = m?;
        match m.topic.as_str() {
            "/ground_truth/tf" => {
                let tf: TFMessage = m.decode()?;
                for t in tf.transforms {
                    if t.child_frame_id.starts_with("ball_") {
                        let v = t.transform.translation;
                        truth
                            .entry(t.header.stamp.as_nanos())
                            .or_default()
                            .push((t.child_frame_id, Vector3::new(v.x, v.y, v.z)));
                    }
                }
            }
            "/ground_truth/visibility" => {
                let d: DiagnosticArray = m.decode()?;
                for s in d.status {
                    let f = s
                        .values
                        .iter()
                        .find(|k| k.key == "visible_fraction")
                        .and_then(|k| k.value.parse().ok())
                        .unwrap_or(0.0);
                    visible.insert((d.header.stamp.as_nanos(), s.name), f);
                }
            }
            "/camera/camera_info" if info.is_none() => info = Some(m.decode()?),
            "/camera/image_raw" => {
                let im: Image = m.decode()?;
                images.push((im.header.stamp.as_nanos(), im));
            }
            _ => {}
        }
    }
    let info = info.ok_or("no /camera/camera_info")?;
    let model = CameraModel::from_camera_info(&info)?;
    // The synthetic scenes' camera: 3.37 m above the centre, looking down (config.yaml).
    let field_from_camera = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 3.37),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.0, 1.0, 0.0, 0.0)),
    );
    let mut config = BallStageConfig::new(radius, model_path.clone());
    if let Some(n) = interval {
        config.full_frame_interval = n;
    }
    let mut probe = if show_full {
        Some(BallDetector::load(&model_path, 1)?)
    } else {
        None
    };
    let (probe_interval, probe_shrink) = (
        config.full_frame_interval.max(1) as usize,
        config.full_frame_shrink,
    );
    let mut stage = BallStage::new(config, &model, field_from_camera)?;
    let (mut n_visible, mut n_found) = (0, 0);
    // 3D errors of the visible balls found, mm.
    let mut errors: Vec<f64> = Vec::new();
    let t0 = images.first().map(|i| i.0).unwrap_or(0);
    for (index, (stamp, im)) in images.iter().enumerate() {
        let bgr =
            skytrack_image::decode_image(im, "/camera/image_raw", skytrack_image::Target::Bgr)?;
        if let Some(probe) = probe.as_mut().filter(|_| index % probe_interval == 0) {
            let options = DecodeOptions {
                score_threshold: 0.05,
                ..DecodeOptions::default()
            };
            let found = probe.detect(&bgr, Region::whole(&bgr, probe_shrink), &options)?;
            println!("frame {index}: whole-frame pass (shrink {probe_shrink}), boxes >= 0.05:");
            for d in &found {
                println!(
                    "    score {:.3} at ({:7.1}, {:7.1}) size {:5.1} x {:5.1}",
                    d.score, d.cx, d.cy, d.width, d.height
                );
            }
            for (name, p) in truth.get(stamp).map(Vec::as_slice).unwrap_or(&[]) {
                if let Some(b) = stage.expected_box(p) {
                    println!(
                        "    {name} expected at ({:7.1}, {:7.1}) size {:5.1} x {:5.1}",
                        (b[0] + b[2]) / 2.0,
                        (b[1] + b[3]) / 2.0,
                        b[2] - b[0],
                        b[3] - b[1]
                    );
                }
            }
        }
        let reports = stage.process(&bgr, *stamp)?;
        let timings = stage.timings();
        let mut line = format!(
            "{:6.0} ms{}",
            (*stamp - t0) as f64 * 1e-6,
            if timings.full_frame_ms.is_some() {
                " W"
            } else {
                "  "
            }
        );
        for (name, p) in truth.get(stamp).map(Vec::as_slice).unwrap_or(&[]) {
            let vis = visible.get(&(*stamp, name.clone())).copied().unwrap_or(0.0);
            let nearest = reports
                .iter()
                .map(|r| (r.position_in_field - p).norm())
                .reduce(f64::min);
            let found = nearest.is_some_and(|d| d < 0.3);
            if vis >= 0.5 {
                n_visible += 1;
                n_found += found as u32;
                if let Some(d) = nearest.filter(|_| found) {
                    errors.push(d * 1e3);
                }
            }
            line += &format!(
                "  {name} vis {vis:.2} {}",
                match nearest {
                    Some(d) if found => format!("{:5.1} mm", d * 1e3),
                    _ => "  miss  ".into(),
                }
            );
        }
        line += &format!(" | {} reports, {} crops", reports.len(), timings.crops);
        println!("{line}");
    }
    errors.sort_by(f64::total_cmp);
    let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    let p95 = errors
        .get((errors.len() as f64 * 0.95).ceil() as usize)
        .or(errors.last())
        .copied()
        .unwrap_or(f64::NAN);
    println!(
        "recall {:.3} ({n_found}/{n_visible}) over {} frames; error of the found mean {mean:.1} mm, p95 {p95:.1} mm, max {:.1} mm",
        n_found as f64 / n_visible.max(1) as f64,
        images.len(),
        errors.last().copied().unwrap_or(f64::NAN)
    );
    Ok(())
}
