//! `skytrack play`: a bag onto DDS at recorded speed, like `ros2 bag play`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;
use skytrack_ros::{DdsEnv, PlayOptions};

use crate::run_cmd::stop_flag;

#[derive(Args)]
pub struct PlayArgs {
    /// A rosbag2 directory or a bare .mcap file.
    bag: PathBuf,
    /// Speed factor: 2 plays twice as fast as recorded.
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Seconds to wait before the first message, so that subscribers discover the writers first.
    #[arg(long, default_value_t = 1.0)]
    delay: f64,
    /// Play again from the start when the bag ends (until Ctrl-C).
    #[arg(long = "loop")]
    repeat: bool,
    /// Only these topics, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    topics: Vec<String>,
}

pub fn run(args: PlayArgs) -> Result<()> {
    if !(args.delay.is_finite() && args.delay >= 0.0) {
        bail!(
            "--delay {}: must be a number of seconds, 0 or more",
            args.delay
        );
    }
    let env = DdsEnv::from_env()?;
    let options = PlayOptions {
        rate: args.rate,
        delay: Duration::from_secs_f64(args.delay),
        repeat: args.repeat,
        topics: args.topics,
    };
    let stop = stop_flag()?;
    let summary = skytrack_ros::play(&args.bag, &env, &options, stop)
        .with_context(|| format!("skytrack play {}", args.bag.display()))?;
    let topics: Vec<String> = summary
        .per_topic
        .iter()
        .map(|(t, n)| format!("{t} {n}"))
        .collect();
    println!(
        "played {} messages in {:.2} s (max lag {:.1} ms): {}",
        summary.messages,
        summary.seconds,
        summary.max_lag * 1e3,
        topics.join(", ")
    );
    Ok(())
}
