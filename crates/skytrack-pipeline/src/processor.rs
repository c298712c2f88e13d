//! One camera's per-frame work, shared by replay and the live node: decode, pair with the
//! calibration, undistort, detect and solve tags, convert to ROS outputs.

use skytrack_balls::{BallReport, BallStage, BallStageConfig};
use skytrack_camera::CameraModel;
use skytrack_config::{Config, UndistortModeConfig};
use skytrack_image::{Image8, Target};
use skytrack_msgs::apriltag_msgs::AprilTagDetectionArray;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::geometry_msgs::Point;
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use skytrack_msgs::soccer_vision_3d_msgs::{Ball, BallArray, Confidence};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;
use skytrack_tags::{GrayView, TagFrame, TagStage};
use skytrack_undistort::{UndistortMode, Undistorter};
use tracing::info;

use crate::{CameraSource, PipelineError};

/// An image as it arrives.
#[derive(Debug, Clone, Copy)]
pub enum FrameInput<'a> {
    Raw(&'a Image),
    Compressed(&'a CompressedImage),
}

impl FrameInput<'_> {
    pub fn stamp(&self) -> Time {
        match self {
            FrameInput::Raw(m) => m.header.stamp,
            FrameInput::Compressed(m) => m.header.stamp,
        }
    }
}

/// What one processed frame produced.
#[derive(Debug, Clone)]
pub struct FrameOutput {
    pub stamp: Time,
    pub tf: TFMessage,
    pub detections: AprilTagDetectionArray,
    pub tags: TagFrame,
    pub balls: Vec<BallReport>,
    /// The balls for `/balls` (soccer_vision_3d_msgs/BallArray, frame `field`).
    pub ball_array: BallArray,
}

/// Why a frame produced nothing; the stream goes on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct Skipped(pub String);

pub struct FrameProcessor {
    camera: CameraSource,
    info_topic: String,
    camera_frame: String,
    mode: UndistortMode,
    undistorter: Option<Undistorter>,
    stage: TagStage,
    /// `None` when balls are disabled; the stage itself is built once a calibration is known.
    ball_config: Option<BallStageConfig>,
    balls: Option<BallStage>,
    field_from_camera: nalgebra::Isometry3<f64>,
}

impl FrameProcessor {
    pub fn new(config: &Config) -> Result<Self, PipelineError> {
        let camera = match &config.camera.calibration_file {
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
        let stage = TagStage::new(
            config.tags.clone(),
            &config.stage_robots(),
            field_from_camera,
        )?;
        let ball_config = config.balls.enabled.then(|| {
            let model = config
                .balls
                .model
                .clone()
                .unwrap_or_else(skytrack_balls::default_model_path);
            BallStageConfig::new(config.balls.radius, model)
        });
        Ok(Self {
            camera,
            info_topic: config.camera.info_topic.clone(),
            camera_frame: config.camera.frame_id.clone(),
            mode,
            undistorter: None,
            stage,
            ball_config,
            balls: None,
            field_from_camera,
        })
    }

    pub fn push_camera_info(&mut self, info: &CameraInfo) {
        self.camera.push_info(info);
    }

    /// `field` -> camera optical frame, for `/tf_static`.
    pub fn tf_static(&self, stamp: Time) -> TFMessage {
        TFMessage {
            transforms: vec![skytrack_tags::ros::transform_stamped(
                stamp,
                "field",
                &self.camera_frame,
                &self.field_from_camera,
            )],
        }
    }

    /// Processes one image; `Ok(Err(Skipped))` for a frame that cannot be used (bad pixels, no
    /// calibration yet, size mismatch), `Err` only for failures of the stages themselves.
    pub fn process(
        &mut self,
        topic: &str,
        input: FrameInput<'_>,
    ) -> Result<Result<FrameOutput, Skipped>, PipelineError> {
        let stamp = input.stamp();
        // Balls need colour; tags take the luma of the same decode.
        let target = if self.ball_config.is_some() {
            Target::Bgr
        } else {
            Target::Gray
        };
        let decoded = match decode(topic, input, target) {
            Ok(g) => g,
            Err(reason) => return Ok(Err(Skipped(reason))),
        };
        let gray = if decoded.channels() == 1 {
            decoded.clone()
        } else {
            skytrack_image::to_gray(&decoded)
        };
        let Some(model) = self.camera.model_for(topic, stamp) else {
            return Ok(Err(Skipped(format!(
                "no CameraInfo on {} before it",
                self.info_topic
            ))));
        };
        if (gray.width(), gray.height()) != (model.width(), model.height()) {
            return Ok(Err(Skipped(format!(
                "image is {}x{} but its CameraInfo on {} says {}x{}",
                gray.width(),
                gray.height(),
                self.info_topic,
                model.width(),
                model.height()
            ))));
        }
        if self
            .undistorter
            .as_ref()
            .is_none_or(|u| u.raw_camera() != model)
        {
            if self.undistorter.is_some() {
                info!(
                    "camera calibration changed at {:.9}; rebuilding the undistort stage",
                    stamp.as_secs_f64()
                );
                self.stage.reset();
            }
            self.undistorter = Some(Undistorter::new(self.mode, model)?);
            if let Some(cfg) = &self.ball_config {
                self.balls = Some(BallStage::new(cfg.clone(), model, self.field_from_camera)?);
            }
        }
        let Some(undistort) = self.undistorter.as_ref() else {
            return Ok(Err(Skipped("no undistort stage".into())));
        };
        // Tags and balls on the same frame in parallel: tags on the (rectified) gray image,
        // balls on the raw colour image with the raw model (placement undistorts points).
        let tag_stage = &mut self.stage;
        let ball_stage = self.balls.as_mut();
        let (tags, balls) = std::thread::scope(|scope| {
            let balls =
                ball_stage.map(|stage| scope.spawn(|| stage.process(&decoded, stamp.as_nanos())));
            let tags = undistort
                .process(&gray)
                .map_err(PipelineError::from)
                .and_then(|(image, image_model)| {
                    let view = GrayView::from_image8(&image)?;
                    Ok(tag_stage.process(&view, image_model)?)
                });
            let balls = match balls.map(|h| h.join()) {
                None => Ok(Vec::new()),
                Some(Ok(result)) => result.map_err(PipelineError::from),
                Some(Err(_)) => Err(PipelineError::StagePanicked("ball stage")),
            };
            (tags, balls)
        });
        let (tags, balls) = (tags?, balls?);
        let mut tf = skytrack_tags::ros::to_tf_message(&tags, stamp, &self.field_from_camera);
        tf.transforms.extend(skytrack_balls::to_transforms(
            &balls,
            stamp.as_nanos(),
            "field",
        ));
        let detections = skytrack_tags::ros::to_detection_array(&tags, stamp, &self.camera_frame);
        let ball_array = BallArray {
            header: Header {
                stamp,
                frame_id: "field".into(),
            },
            balls: balls
                .iter()
                .map(|b| Ball {
                    center: Point {
                        x: b.position_in_field.x,
                        y: b.position_in_field.y,
                        z: b.position_in_field.z,
                    },
                    confidence: Confidence {
                        confidence: b.confidence,
                    },
                })
                .collect(),
        };
        Ok(Ok(FrameOutput {
            stamp,
            tf,
            detections,
            tags,
            balls,
            ball_array,
        }))
    }
}

fn decode(topic: &str, input: FrameInput<'_>, target: Target) -> Result<Image8, String> {
    match input {
        FrameInput::Raw(msg) => {
            skytrack_image::decode_image(msg, topic, target).map_err(|e| e.to_string())
        }
        FrameInput::Compressed(msg) => {
            skytrack_image::decode_compressed(msg, topic, target).map_err(|e| e.to_string())
        }
    }
}
