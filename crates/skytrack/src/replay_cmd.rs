use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

#[derive(Args)]
pub struct ReplayArgs {
    /// skytrack config (YAML).
    #[arg(long)]
    config: PathBuf,
    /// Input bag: a rosbag2 directory or a bare .mcap file.
    #[arg(long)]
    input: PathBuf,
    /// Output MCAP file (rosbag2-compatible, ros2 profile).
    #[arg(long)]
    output: PathBuf,
    /// Further input topics to copy into the output, comma-separated (ground truth is always kept).
    #[arg(long, value_delimiter = ',')]
    keep: Vec<String>,
}

pub fn run(args: ReplayArgs) -> Result<()> {
    let config = skytrack_config::Config::load(&args.config)?;
    let options = skytrack_pipeline::ReplayOptions {
        input: args.input.clone(),
        output: args.output.clone(),
        keep: args.keep,
    };
    let bar = ProgressBar::new(0);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("replay [{bar:30}] {pos}/{len} frames {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let summary = skytrack_pipeline::replay(&config, &options, |p| {
        bar.set_length(p.frames_total);
        bar.set_position(p.frames_done);
    })
    .with_context(|| format!("replay of {}", args.input.display()))?;
    bar.finish_and_clear();
    println!(
        "replayed {} frames in {:.2} s ({:.1} frames/s), skipped {}, dropped {}; reported {} robot poses, {} tag poses, {} balls; kept {} messages -> {}",
        summary.frames,
        summary.seconds,
        summary.rate(),
        summary.skipped,
        summary.dropped,
        summary.robot_reports,
        summary.tag_reports,
        summary.ball_reports,
        summary.kept_messages,
        args.output.display()
    );
    println!(
        "tracked: {}",
        if summary.tracked.is_empty() {
            "nothing".to_string()
        } else {
            summary.tracked.join(", ")
        }
    );
    println!("stage ms p50/p99: {}", summary.stats.latency_summary());
    if let Some(rate) = summary.steady_rate() {
        println!(
            "steady state: {} outputs in {:.2} s after the first ({rate:.1} per second)",
            summary.outputs.saturating_sub(1),
            summary.steady_seconds
        );
    }
    Ok(())
}
