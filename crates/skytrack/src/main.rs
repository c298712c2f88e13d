//! The `skytrack` command line: a thin layer over the library crates.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

mod compare_balls_cmd;
mod compare_cmd;
mod eval_cmd;
mod node_cmd;
mod play_cmd;
mod replay_cmd;
mod report;
mod run_cmd;
mod synth_cmd;

#[derive(Parser)]
#[command(
    name = "skytrack",
    version,
    about = "Ground truth for robot soccer from a ceiling camera"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect bags (rosbag2 directories or bare .mcap files).
    Bag {
        #[command(subcommand)]
        command: BagCommand,
    },
    /// Render a synthetic scene with exact ground truth into a rosbag2 directory.
    Synth(synth_cmd::SynthArgs),
    /// Process every image of a bag, as fast as possible, into an output MCAP with /tf, /tf_static, /detections.
    Replay(replay_cmd::ReplayArgs),
    /// Score an output bag's /tf against its ground truth: recall, false reports, pose errors.
    Eval(eval_cmd::EvalArgs),
    /// Score trajectory estimates against a truth: APE/RPE as evo, interpolation, SE(2), offsets, flips.
    Compare(compare_cmd::CompareArgs),
    /// Live ROS 2 node on DDS: camera topics in; /tf, /tf_static, /detections, /diagnostics out.
    Run(run_cmd::RunArgs),
    /// Publish a bag's messages onto DDS at recorded speed, like `ros2 bag play`.
    Play(play_cmd::PlayArgs),
    /// One pipeline stage (undistort, tags, balls, fusion) as its own ROS 2 node, for a split pipeline.
    Node(node_cmd::NodeArgs),
}

#[derive(Subcommand)]
enum BagCommand {
    /// Topics, types, message counts and duration, like `ros2 bag info`.
    Info { bag: PathBuf },
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,rustdds=error,ros2_client=warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the reason and its causes, each once.
            eprintln!("skytrack: {}", report::one_line(&e));
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Bag {
            command: BagCommand::Info { bag },
        } => {
            let reader = skytrack_bag::BagReader::open(&bag)
                .with_context(|| format!("cannot open bag {}", bag.display()))?;
            let info = reader
                .info()
                .with_context(|| format!("cannot read bag {}", bag.display()))?;
            print!("{info}");
            Ok(())
        }
        Command::Synth(args) => synth_cmd::run(args),
        Command::Replay(args) => replay_cmd::run(args),
        Command::Eval(args) => eval_cmd::run(args),
        Command::Compare(args) => compare_cmd::run(args),
        Command::Run(args) => run_cmd::run(args),
        Command::Play(args) => play_cmd::run(args),
        Command::Node(args) => node_cmd::run(args),
    }
}
