//! `skytrack run`: the live node on DDS until Ctrl-C / SIGTERM (or `--duration`).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use skytrack_ros::{DdsEnv, InputQos, LiveOptions};

#[derive(Args)]
pub struct RunArgs {
    /// skytrack config (YAML): topics, camera pose, tags, robots.
    #[arg(long)]
    config: PathBuf,
    /// QoS of the image and camera_info subscriptions: `sensor-data` (best effort; matches
    /// best-effort and reliable publishers) or `reliable` (only reliable publishers match).
    #[arg(long, default_value_t = InputQos::SensorData)]
    qos: InputQos,
    /// ROS node name.
    #[arg(long, default_value = "skytrack")]
    node_name: String,
    /// Milliseconds an image waits for the CameraInfo with its stamp before the newest one is used.
    #[arg(long, default_value_t = 100)]
    info_wait_ms: u64,
    /// Stop after this many seconds (default: until Ctrl-C or SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
}

static STOP: AtomicBool = AtomicBool::new(false);

/// Set on Ctrl-C or SIGTERM; the node and `play` finish cleanly when it is.
pub fn stop_flag() -> Result<&'static AtomicBool> {
    ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst))
        .context("cannot install the Ctrl-C / SIGTERM handler")?;
    Ok(&STOP)
}

/// Sets `stop` after `seconds`, from a thread of its own.
pub fn stop_after(seconds: Option<f64>, stop: &'static AtomicBool) -> Result<()> {
    let Some(s) = seconds else { return Ok(()) };
    if !(s.is_finite() && s >= 0.0) {
        bail!("--duration {s}: must be a number of seconds, 0 or more");
    }
    let end = Instant::now() + Duration::from_secs_f64(s);
    std::thread::Builder::new()
        .name("skytrack-timer".into())
        .spawn(move || {
            while Instant::now() < end && !stop.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(50));
            }
            stop.store(true, Ordering::SeqCst);
        })
        .context("cannot start the --duration timer")?;
    Ok(())
}

pub fn run(args: RunArgs) -> Result<()> {
    let config = skytrack_config::Config::load(&args.config)?;
    let env = DdsEnv::from_env()?;
    let options = LiveOptions {
        node_name: args.node_name,
        input_qos: args.qos,
        info_wait: Duration::from_millis(args.info_wait_ms),
        ..LiveOptions::default()
    };
    let stop = stop_flag()?;
    stop_after(args.duration, stop)?;
    let summary = skytrack_ros::run_live(&config, &env, &options, stop)
        .with_context(|| format!("skytrack run --config {}", args.config.display()))?;
    let t = summary.totals;
    println!(
        "ran {:.1} s: received {} images and {} CameraInfo; processed {} frames, skipped {}, failed {}, dropped {} (back-pressure), {} without an exact CameraInfo",
        summary.seconds,
        t.images,
        t.camera_infos,
        t.processed,
        t.skipped,
        t.failed,
        t.dropped,
        t.unpaired
    );
    Ok(())
}
