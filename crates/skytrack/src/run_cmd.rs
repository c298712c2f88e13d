//! `skytrack run`: the live node on DDS until Ctrl-C / SIGTERM (or `--duration`), on the config's
//! camera topics or on a local source (`--images`, `--v4l2`, `--bag`).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use skytrack_config::Config;
use skytrack_ros::ingest::{
    BagSource, BagSourceOptions, FileStamps, FrameSource, ImageFiles, ImageFilesOptions, Pace,
};
use skytrack_ros::{DdsEnv, InputQos, LiveInput, LiveOptions};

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
    /// Depth of the pipeline's queues; beyond it the oldest waiting image is dropped. Each
    /// waiting frame adds a frame time of latency, so keep it small; at 1 an overloaded node can
    /// lose a CameraInfo (the entry holds calibrations and images together), hence 2.
    #[arg(long, default_value_t = LiveOptions::default().queue_depth as u64, value_parser = clap::value_parser!(u64).range(1..=64))]
    queue_depth: u64,
    /// Stop after this many seconds (default: until Ctrl-C or SIGTERM, or the end of a local source).
    #[arg(long)]
    duration: Option<f64>,
    /// Instead of DDS input: image files, a folder or a glob such as 'frames/*.png' (quote it),
    /// played in path order. Needs --calibration (or the config's calibration_file).
    #[arg(long, value_name = "GLOB", conflicts_with_all = ["v4l2", "bag"])]
    images: Option<String>,
    /// ROS camera_calibration YAML of --images or --v4l2 (default: the config's calibration_file).
    #[arg(long, value_name = "YAML")]
    calibration: Option<PathBuf>,
    /// Frame rate of --images: frame i is stamped start + i/HZ and played at that rate
    /// (default: each file's modification time).
    #[arg(long, value_name = "HZ", requires = "images")]
    rate: Option<f64>,
    /// Instead of DDS input: a V4L2 camera such as /dev/video0 (YUYV, MJPEG or GREY).
    #[arg(long, value_name = "DEVICE", conflicts_with = "bag")]
    v4l2: Option<PathBuf>,
    /// Capture size of --v4l2 as WIDTHxHEIGHT (default: the device's current size).
    #[arg(long, value_name = "WxH", requires = "v4l2")]
    v4l2_size: Option<String>,
    /// Instead of DDS input: the config's camera topics from a bag.
    #[arg(long, value_name = "BAG")]
    bag: Option<PathBuf>,
    /// Speed factor of --bag and --images: 2 plays twice as fast as recorded.
    #[arg(long, default_value_t = 1.0, conflicts_with = "fast")]
    speed: f64,
    /// Play --bag or --images as fast as the node processes them, dropping no frame.
    #[arg(long)]
    fast: bool,
    /// Seconds a local source waits before its first frame, so that subscribers discover the
    /// node first.
    #[arg(long, default_value_t = 1.0)]
    delay: f64,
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

fn calibration(args: &RunArgs, config: &Config, what: &str) -> Result<PathBuf> {
    args.calibration
        .clone()
        .or_else(|| config.camera.calibration_file.clone())
        .with_context(|| {
            format!("{what} needs --calibration YAML (or camera.calibration_file in the config)")
        })
}

fn parse_size(text: &str) -> Result<(u32, u32)> {
    let parsed = text
        .split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)));
    match parsed {
        Some((w, h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => bail!("--v4l2-size {text:?}: expected WIDTHxHEIGHT, e.g. 1280x720"),
    }
}

/// The input the arguments ask for: DDS unless a local source is named.
fn input(args: &RunArgs, config: &Config) -> Result<LiveInput> {
    let pace = if args.fast {
        Pace::AsFastAsPossible
    } else {
        Pace::recorded(args.speed).context("--speed")?
    };
    let source: Box<dyn FrameSource> = if let Some(pattern) = &args.images {
        let stamps = match args.rate {
            Some(hz) => FileStamps::Rate {
                hz,
                start: skytrack_msgs::builtin_interfaces::Time::now(),
            },
            None => FileStamps::Mtime,
        };
        Box::new(
            ImageFiles::open(ImageFilesOptions {
                pattern: pattern.clone(),
                calibration: calibration(args, config, "--images")?,
                stamps,
                frame_id: config.camera.frame_id.clone(),
                topic: config.camera.image_topic.clone(),
            })
            .with_context(|| format!("--images {pattern}"))?,
        )
    } else if let Some(device) = &args.v4l2 {
        v4l2_source(args, config, device)?
    } else if let Some(bag) = &args.bag {
        Box::new(
            BagSource::open(BagSourceOptions {
                path: bag.clone(),
                image_topic: config.camera.image_topic.clone(),
                info_topic: config.camera.info_topic.clone(),
            })
            .with_context(|| format!("--bag {}", bag.display()))?,
        )
    } else {
        if args.calibration.is_some() || args.fast || args.speed != 1.0 {
            bail!("--calibration, --speed and --fast apply to --images, --v4l2 or --bag");
        }
        return Ok(LiveInput::Dds);
    };
    Ok(LiveInput::Local { source, pace })
}

#[cfg(target_os = "linux")]
fn v4l2_source(
    args: &RunArgs,
    config: &Config,
    device: &std::path::Path,
) -> Result<Box<dyn FrameSource>> {
    let size = args.v4l2_size.as_deref().map(parse_size).transpose()?;
    let calibration = match (&args.calibration, &config.camera.calibration_file) {
        (Some(c), _) => Some(c.clone()),
        // The pipeline uses the config's calibration file by itself.
        (None, Some(_)) => None,
        (None, None) => Some(calibration(args, config, "--v4l2")?),
    };
    Ok(Box::new(skytrack_ros::ingest::V4l2Camera::open(
        skytrack_ros::ingest::V4l2Options {
            device: device.to_path_buf(),
            size,
            calibration,
            frame_id: config.camera.frame_id.clone(),
            topic: config.camera.image_topic.clone(),
        },
    )?))
}

#[cfg(not(target_os = "linux"))]
fn v4l2_source(_: &RunArgs, _: &Config, device: &std::path::Path) -> Result<Box<dyn FrameSource>> {
    bail!(
        "--v4l2 {}: V4L2 cameras exist on Linux only",
        device.display()
    )
}

pub fn run(args: RunArgs) -> Result<()> {
    let config = Config::load(&args.config)?;
    let input = input(&args, &config)?;
    let env = DdsEnv::from_env()?;
    if !(args.delay.is_finite() && args.delay >= 0.0) {
        bail!(
            "--delay {}: must be a number of seconds, 0 or more",
            args.delay
        );
    }
    let options = LiveOptions {
        start_delay: Duration::from_secs_f64(args.delay),
        node_name: args.node_name,
        input_qos: args.qos,
        info_wait: Duration::from_millis(args.info_wait_ms),
        queue_depth: usize::try_from(args.queue_depth).unwrap_or(1),
        ..LiveOptions::default()
    };
    let stop = stop_flag()?;
    stop_after(args.duration, stop)?;
    let summary = skytrack_ros::run_live_from(&config, &env, &options, input, stop)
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
    println!("stage ms p50/p99: {}", summary.stats.latency_summary());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_bad_ones_are_named() {
        assert_eq!(parse_size("1280x720").unwrap(), (1280, 720));
        assert_eq!(parse_size("640X480").unwrap(), (640, 480));
        for bad in ["1280", "0x5", "ax5", "12x"] {
            let e = parse_size(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }
}
