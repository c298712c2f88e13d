use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Args)]
pub struct SynthArgs {
    /// Scene name: thesis, grid, tilt, match, decoys, fullfield.
    #[arg(long)]
    scene: String,
    /// Output rosbag2 directory (must not exist).
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of frames (default: the scene's own length).
    #[arg(long)]
    frames: Option<u32>,
    /// sensor_msgs/Image encoding of the images (bgr8, mono8, bayer_rggb8, yuv422, ...).
    #[arg(long, default_value = "bgr8")]
    encoding: String,
    /// Write sensor_msgs/CompressedImage on <image_topic>/compressed instead: `jpeg`, `jpeg:QUALITY` or `png`.
    #[arg(long, value_parser = parse_compressed)]
    compressed: Option<skytrack_image::CompressedFormat>,
}

fn parse_compressed(text: &str) -> Result<skytrack_image::CompressedFormat, String> {
    use skytrack_image::CompressedFormat;
    match text.split_once(':') {
        None if text == "png" => Ok(CompressedFormat::Png),
        None if text == "jpeg" => Ok(CompressedFormat::Jpeg { quality: 90 }),
        Some(("jpeg", q)) => match q.parse::<u8>() {
            Ok(quality @ 1..=100) => Ok(CompressedFormat::Jpeg { quality }),
            _ => Err(format!("jpeg quality {q:?} must be 1..100")),
        },
        _ => Err(format!("{text:?}: expected jpeg, jpeg:QUALITY or png")),
    }
}

pub fn run(args: SynthArgs) -> Result<()> {
    let options = skytrack_synth::SynthOptions {
        scene: args.scene.clone(),
        out_dir: args.out.clone(),
        seed: args.seed,
        frames: args.frames,
        encoding: args.encoding,
        compressed: args.compressed,
    };
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} frames {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(format!("synth {}", args.scene));
    let start = Instant::now();
    let summary = skytrack_synth::write_scene(&options, |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })
    .with_context(|| format!("synth --scene {} --out {}", args.scene, args.out.display()))?;
    bar.finish_and_clear();
    println!(
        "wrote {} ({} frames, {} images) in {:.1} s; config: {}",
        args.out.display(),
        summary.frames,
        summary.images,
        start.elapsed().as_secs_f64(),
        summary
            .config_paths
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
