use std::path::PathBuf;
use std::time::Instant;

use skytrack_bag::{BagReader, BagWriter, RawMessage, WriterOptions};
use skytrack_camera::CameraModel;
use skytrack_config::{Config, UndistortModeConfig};
use skytrack_image::{Image8, Target};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use skytrack_msgs::tf2_msgs::TFMessage;
use skytrack_tags::{GrayView, TagStage};
use skytrack_undistort::{UndistortMode, Undistorter};
use tracing::{info, warn};

use crate::{CameraSource, PipelineError};

pub const TF_TOPIC: &str = "/tf";
pub const TF_STATIC_TOPIC: &str = "/tf_static";
pub const DETECTIONS_TOPIC: &str = "/detections";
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

    let mut camera = match &config.camera.calibration_file {
        Some(path) => {
            CameraSource::fixed(CameraModel::load_calibration_file(path).map_err(|source| {
                PipelineError::Calibration {
                    path: path.display().to_string(),
                    source,
                }
            })?)
        }
        None => CameraSource::from_topic(&config.camera.info_topic),
    };
    let mode = match config.camera.undistort.mode {
        UndistortModeConfig::Points => UndistortMode::Points,
        UndistortModeConfig::Remap => UndistortMode::Remap {
            alpha: config.camera.undistort.alpha,
        },
    };
    let field_from_camera = config.field_from_camera();
    let mut stage = TagStage::new(
        config.tags.clone(),
        &config.stage_robots(),
        field_from_camera,
    )?;
    let mut undistorter: Option<Undistorter> = None;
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
                Ok(info) => camera.push_info(&info),
                Err(e) => warn!("skipping CameraInfo: {e}"),
            }
            continue;
        }
        if kept.contains(&message.topic) {
            copy_raw(&mut writer, &message).map_err(out_err)?;
            summary.kept_messages += 1;
            continue;
        }
        let decoded = decode_gray(&message);
        let (stamp, gray) = match decoded {
            Ok(v) => v,
            Err(reason) => {
                warn!(
                    "skipping image on {} at log time {}: {reason}",
                    message.topic, message.log_time
                );
                summary.skipped += 1;
                last_skip_reason = reason;
                continue;
            }
        };
        let Some(model) = camera.model_for(&message.topic, stamp) else {
            let reason = format!("no CameraInfo on {} before it", config.camera.info_topic);
            warn!(
                "skipping image on {} at {:.9}: {reason}",
                message.topic,
                stamp.as_secs_f64()
            );
            summary.skipped += 1;
            last_skip_reason = reason;
            continue;
        };
        if undistorter.as_ref().is_none_or(|u| u.raw_camera() != model) {
            if undistorter.is_some() {
                info!(
                    "camera calibration changed at {:.9}; rebuilding the undistort stage",
                    stamp.as_secs_f64()
                );
                stage.reset();
            }
            undistorter = Some(Undistorter::new(mode, model)?);
        }
        let Some(undistort) = undistorter.as_ref() else {
            continue;
        };
        if (gray.width(), gray.height()) != (model.width(), model.height()) {
            let reason = format!(
                "image is {}x{} but its CameraInfo says {}x{}",
                gray.width(),
                gray.height(),
                model.width(),
                model.height()
            );
            warn!(
                "skipping image on {} at {:.9}: {reason}",
                message.topic,
                stamp.as_secs_f64()
            );
            summary.skipped += 1;
            last_skip_reason = reason;
            continue;
        }
        let (image, image_model) = undistort.process(&gray)?;
        let view = GrayView::from_image8(&image)?;
        let frame = stage.process(&view, image_model)?;
        if !wrote_static {
            let tf_static = TFMessage {
                transforms: vec![skytrack_tags::ros::transform_stamped(
                    stamp,
                    "field",
                    &config.camera.frame_id,
                    &field_from_camera,
                )],
            };
            writer
                .write(TF_STATIC_TOPIC, message.log_time, &tf_static)
                .map_err(out_err)?;
            wrote_static = true;
        }
        let tf = skytrack_tags::ros::to_tf_message(&frame, stamp, &field_from_camera);
        for t in &tf.transforms {
            if !summary.tracked.contains(&t.child_frame_id) {
                summary.tracked.push(t.child_frame_id.clone());
            }
        }
        summary.robot_reports += frame.robots.len() as u64;
        summary.tag_reports += frame.observations.len() as u64;
        writer
            .write(TF_TOPIC, message.log_time, &tf)
            .map_err(out_err)?;
        let detections =
            skytrack_tags::ros::to_detection_array(&frame, stamp, &config.camera.frame_id);
        writer
            .write(DETECTIONS_TOPIC, message.log_time, &detections)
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

/// Decodes an Image or CompressedImage message to gray; the error names the topic and reason.
fn decode_gray(message: &RawMessage) -> Result<(Time, Image8), String> {
    if message.type_name == <CompressedImage as skytrack_msgs::RosMessage>::TYPE_NAME {
        let msg: CompressedImage = message.decode().map_err(|e| e.to_string())?;
        let image = skytrack_image::decode_compressed(&msg, &message.topic, Target::Gray)
            .map_err(|e| e.to_string())?;
        Ok((msg.header.stamp, image))
    } else {
        let msg: Image = message.decode().map_err(|e| e.to_string())?;
        let image = skytrack_image::decode_image(&msg, &message.topic, Target::Gray)
            .map_err(|e| e.to_string())?;
        Ok((msg.header.stamp, image))
    }
}

fn copy_raw(writer: &mut BagWriter, message: &RawMessage) -> Result<(), skytrack_bag::BagError> {
    let schema = skytrack_msgs::known_schema(&message.type_name).unwrap_or_default();
    writer.write_raw_with_times(
        &message.topic,
        &message.type_name,
        &schema,
        message.log_time,
        message.publish_time,
        &message.data,
    )
}
