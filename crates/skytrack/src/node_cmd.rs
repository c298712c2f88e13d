//! `skytrack node <stage>`: one stage of the pipeline as its own ROS 2 node, until Ctrl-C /
//! SIGTERM (or `--duration`). Topics: see the `skytrack-nodes` crate and launch_scripts/README.md.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;
use skytrack_nodes::{NodeOptions, Stage};
use skytrack_ros::{DdsEnv, InputQos};

use crate::run_cmd::{stop_after, stop_flag};

#[derive(Args)]
pub struct NodeArgs {
    /// The stage: undistort, tags, balls or fusion.
    stage: Stage,
    /// skytrack config (YAML). fusion takes one per camera (repeat --config).
    #[arg(long, required = true)]
    config: Vec<PathBuf>,
    /// The camera's name in topic and node names (`/skytrack/<camera>/...`); default: the
    /// namespace of its image topic (`camera` for `/camera/image_raw`).
    #[arg(long)]
    camera: Option<String>,
    /// QoS of the image and camera_info subscriptions (and of the undistort node's output):
    /// `sensor-data` (best effort) or `reliable`.
    #[arg(long, default_value_t = InputQos::SensorData)]
    qos: InputQos,
    /// ROS node name (default `skytrack_<stage>_<camera>`, `skytrack_fusion`).
    #[arg(long)]
    node_name: Option<String>,
    /// Milliseconds an image waits for the CameraInfo with its stamp before the newest one is used.
    #[arg(long, default_value_t = 100)]
    info_wait_ms: u64,
    /// fusion: milliseconds a stamp waits for a camera's missing observations.
    #[arg(long, default_value_t = 1000)]
    join_wait_ms: u64,
    /// fusion: seconds a stamp waits for a detector that has sent nothing yet (one still loading
    /// its model), and the first observations wait for a camera that has not spoken yet, before
    /// fusion publishes without it.
    #[arg(long, default_value_t = 60.0, value_parser = parse_seconds)]
    startup_wait_s: f64,
    /// Stop after this many seconds (default: until Ctrl-C or SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
}

fn parse_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && (0.0..=1e6).contains(&s) => Ok(s),
        _ => Err(format!("{text:?}: expected seconds, 0 to 1000000")),
    }
}

pub fn run(args: NodeArgs) -> Result<()> {
    let mut configs = Vec::new();
    for path in &args.config {
        configs.push(skytrack_config::Config::load(path)?);
    }
    if args.stage != Stage::Fusion && configs.len() != 1 {
        bail!(
            "skytrack node {}: give exactly one --config (got {}); only fusion takes one per camera",
            args.stage,
            configs.len()
        );
    }
    if args.stage == Stage::Fusion && args.camera.is_some() {
        bail!(
            "skytrack node fusion: --camera does not apply (fusion subscribes every camera of its --config files)"
        );
    }
    let env = DdsEnv::from_env()?;
    let options = NodeOptions {
        node_name: args.node_name,
        input_qos: args.qos,
        info_wait: Duration::from_millis(args.info_wait_ms),
        join_wait: Duration::from_millis(args.join_wait_ms),
        startup_wait: Duration::from_secs_f64(args.startup_wait_s),
        ..NodeOptions::default()
    };
    let stop = stop_flag()?;
    stop_after(args.duration, stop)?;
    let camera = args.camera.as_deref();
    let what = || {
        format!(
            "skytrack node {} --config {}",
            args.stage,
            args.config
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" --config ")
        )
    };
    let summary = match args.stage {
        Stage::Undistort => {
            skytrack_nodes::run_undistort(&configs[0], camera, &env, &options, stop)
        }
        Stage::Tags => skytrack_nodes::run_tags(&configs[0], camera, &env, &options, stop),
        Stage::Balls => skytrack_nodes::run_balls(&configs[0], camera, &env, &options, stop),
        Stage::Fusion => skytrack_nodes::run_fusion(&configs, &env, &options, stop),
    }
    .with_context(what)?;
    let input = if args.stage == Stage::Fusion {
        "observation messages"
    } else {
        "images"
    };
    println!(
        "{} ran {:.1} s: received {} {input}; processed {}, skipped {}, failed {}, dropped {}, {} without an exact CameraInfo",
        args.stage,
        summary.seconds,
        summary.received,
        summary.processed,
        summary.skipped,
        summary.failed,
        summary.dropped,
        summary.unpaired
    );
    Ok(())
}
