use std::path::PathBuf;
use std::time::Instant;

use skytrack_bag::{BagReader, BagWriter, RawMessage, WriterOptions};
use skytrack_config::Config;
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use tracing::warn;

use crate::PipelineError;
use crate::processor::{FrameInput, FrameProcessor, Skipped};

pub const TF_TOPIC: &str = "/tf";
pub const TF_STATIC_TOPIC: &str = "/tf_static";
pub const DETECTIONS_TOPIC: &str = "/detections";
pub const BALLS_TOPIC: &str = "/balls";
/// Input topics that are always carried into the output when present.
const ALWAYS_KEPT: &[&str] = &["/ground_truth/tf", "/ground_truth/visibility"];

#[derive(Debug, Clone)]
pub struct ReplayOptions {
    pub input: PathBuf,
    pub output: PathBuf,
    /// Further input topics to copy into the output unchanged.
    pub keep: Vec<String>,
}

#[derive(Debug, Clone, Copy)]
pub struct ReplayProgress {
    pub frames_done: u64,
    pub frames_total: u64,
}

#[derive(Debug, Clone, Default)]
pub struct ReplaySummary {
    pub frames: u64,
    pub skipped: u64,
    pub dropped: u64,
    pub seconds: f64,
    pub tag_reports: u64,
    pub robot_reports: u64,
    pub ball_reports: u64,
    pub kept_messages: u64,
    /// Robot names and tag frames seen at least once.
    pub tracked: Vec<String>,
}

impl ReplaySummary {
    pub fn rate(&self) -> f64 {
        if self.seconds > 0.0 {
            self.frames as f64 / self.seconds
        } else {
            0.0
        }
    }
}

/// Processes every image of the input in log-time order and writes the outputs.
pub fn replay(
    config: &Config,
    options: &ReplayOptions,
    mut progress: impl FnMut(ReplayProgress),
) -> Result<ReplaySummary, PipelineError> {
    let in_path = options.input.display().to_string();
    let out_path = options.output.display().to_string();
    let input = BagReader::open(&options.input).map_err(|source| PipelineError::Input {
        path: in_path.clone(),
        source,
    })?;
    let image_topic = config.camera.image_topic.clone();
    let compressed_topic = format!("{image_topic}/compressed");
    let topics = input.topics();
    let frames_total: u64 = topics
        .iter()
        .filter(|t| t.name == image_topic || t.name == compressed_topic)
        .map(|t| t.message_count)
        .sum();
    if frames_total == 0 {
        return Err(PipelineError::NoImages {
            path: in_path,
            image_topic,
            compressed_topic,
            topics: topics
                .iter()
                .map(|t| format!("{} ({})", t.name, t.type_name))
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let mut kept: Vec<String> = ALWAYS_KEPT
        .iter()
        .filter(|k| topics.iter().any(|t| t.name == **k))
        .map(|k| k.to_string())
        .collect();
    for k in &options.keep {
        if !topics.iter().any(|t| &t.name == k) {
            warn!("--keep {k}: the input has no such topic");
        } else if !kept.contains(k) {
            kept.push(k.clone());
        }
    }
    let mut wanted: Vec<&str> = vec![&image_topic, &compressed_topic, &config.camera.info_topic];
    wanted.extend(kept.iter().map(String::as_str));
    wanted.retain(|w| topics.iter().any(|t| t.name == *w));

    let mut processor = FrameProcessor::new(config)?;
    let mut writer =
        BagWriter::create(&options.output, WriterOptions::default()).map_err(|source| {
            PipelineError::Output {
                path: out_path.clone(),
                source,
            }
        })?;
    let out_err = |source| PipelineError::Output {
        path: out_path.clone(),
        source,
    };

    let mut summary = ReplaySummary::default();
    let mut last_skip_reason = String::new();
    let mut wrote_static = false;
    let start = Instant::now();
    let messages = input
        .messages(Some(&wanted))
        .map_err(|source| PipelineError::Input {
            path: in_path.clone(),
            source,
        })?;
    for message in messages {
        let message = match message {
            Ok(m) => m,
            Err(e) => {
                // A damaged tail: what was read and written so far stays valid.
                warn!("input {in_path}: {e}; stopping here, output keeps everything before");
                break;
            }
        };
        if message.topic == config.camera.info_topic {
            match message.decode::<CameraInfo>() {
                Ok(info) => processor.push_camera_info(&info),
                Err(e) => warn!("skipping CameraInfo: {e}"),
            }
            continue;
        }
        if kept.contains(&message.topic) {
            copy_raw(&mut writer, &input, &message).map_err(out_err)?;
            summary.kept_messages += 1;
            continue;
        }
        let result =
            if message.type_name == <CompressedImage as skytrack_msgs::RosMessage>::TYPE_NAME {
                message
                    .decode::<CompressedImage>()
                    .map_err(|e| e.to_string())
                    .map(|m| processor.process(&message.topic, FrameInput::Compressed(&m)))
            } else {
                message
                    .decode::<Image>()
                    .map_err(|e| e.to_string())
                    .map(|m| processor.process(&message.topic, FrameInput::Raw(&m)))
            };
        let output = match result {
            Ok(Ok(Ok(output))) => output,
            Ok(Err(e)) => return Err(e),
            Err(reason) | Ok(Ok(Err(Skipped(reason)))) => {
                warn!(
                    "skipping image on {} at log time {}: {reason}",
                    message.topic, message.log_time
                );
                summary.skipped += 1;
                last_skip_reason = reason;
                progress(ReplayProgress {
                    frames_done: summary.frames + summary.skipped,
                    frames_total,
                });
                continue;
            }
        };
        if !wrote_static {
            writer
                .write(
                    TF_STATIC_TOPIC,
                    message.log_time,
                    &processor.tf_static(output.stamp),
                )
                .map_err(out_err)?;
            wrote_static = true;
        }
        for t in &output.tf.transforms {
            if !summary.tracked.contains(&t.child_frame_id) {
                summary.tracked.push(t.child_frame_id.clone());
            }
        }
        summary.robot_reports += output.tags.robots.len() as u64;
        summary.tag_reports += output.tags.observations.len() as u64;
        summary.ball_reports += output.balls.len() as u64;
        writer
            .write(TF_TOPIC, message.log_time, &output.tf)
            .map_err(out_err)?;
        writer
            .write(DETECTIONS_TOPIC, message.log_time, &output.detections)
            .map_err(out_err)?;
        writer
            .write(BALLS_TOPIC, message.log_time, &output.ball_array)
            .map_err(out_err)?;
        summary.frames += 1;
        progress(ReplayProgress {
            frames_done: summary.frames + summary.skipped,
            frames_total,
        });
    }
    writer.finish().map_err(out_err)?;
    summary.seconds = start.elapsed().as_secs_f64();
    summary.tracked.sort();
    if summary.frames == 0 {
        return Err(PipelineError::NothingProcessed {
            path: in_path,
            skipped: summary.skipped,
            reason: last_skip_reason,
        });
    }
    Ok(summary)
}

/// Copies a message unchanged, with the input's own schema text (or ours for a known type).
fn copy_raw(
    writer: &mut BagWriter,
    input: &BagReader,
    message: &RawMessage,
) -> Result<(), skytrack_bag::BagError> {
    let schema = match input.schema_text(&message.type_name) {
        Some(text) if !text.is_empty() => text.to_string(),
        _ => skytrack_msgs::known_schema(&message.type_name).unwrap_or_default(),
    };
    writer.write_raw_with_times(
        &message.topic,
        &message.type_name,
        &schema,
        message.log_time,
        message.publish_time,
        &message.data,
    )
}
