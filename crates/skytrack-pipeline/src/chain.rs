//! The per-camera pieces both [`crate::FrameProcessor`] and [`crate::Runtime`] run, so that the
//! sequential and the threaded pipeline compute the same thing: decode + calibration pairing +
//! undistort ([`CameraChain`]), the tag stage in either mode ([`TagWorker`]), and the ball stage.

use nalgebra::Isometry3;
use skytrack_balls::{BallStage, BallStageConfig, FullFrameTiming};
use skytrack_camera::CameraModel;
use skytrack_config::{CameraConfig, Config, UndistortModeConfig};
use skytrack_image::{Image8, Target};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::CameraInfo;
use skytrack_tags::{GrayView, ScanTiming, TagFrame, TagStage, TagTracker};
use skytrack_undistort::{UndistortMode, Undistorter};
use tracing::info;

use crate::processor::Skipped;
use crate::{CameraSource, PipelineError};
use skytrack_image::ImageMessage;

/// One decoded, calibrated and undistorted image, ready for the detectors.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The image's stamp.
    pub stamp: Time,
    /// As decoded: colour (BGR) when balls are enabled, else gray. The ball stage's input.
    pub decoded: Image8,
    /// The tag stage's input: gray, rectified in `remap` mode.
    pub tag_image: Image8,
    /// The camera model of `tag_image`'s pixels.
    pub tag_model: CameraModel,
    /// The model of the raw image (the ball stage's).
    pub raw_model: CameraModel,
    /// The calibration changed with this image (or it is the first): stages restart.
    pub recalibrated: bool,
}

/// Decode, pairing with the calibration, and undistortion for one camera.
pub struct CameraChain {
    camera: CameraSource,
    info_topic: String,
    mode: UndistortMode,
    undistorter: Option<Undistorter>,
    target: Target,
}

impl CameraChain {
    /// The chain of `camera`, decoding to colour when `balls` (the ball stage needs it), else to
    /// gray; fails when the camera's `calibration_file` cannot be loaded.
    pub fn new(camera: &CameraConfig, balls: bool) -> Result<Self, PipelineError> {
        let source = match &camera.calibration_file {
            Some(path) => {
                CameraSource::fixed(CameraModel::load_calibration_file(path).map_err(|source| {
                    PipelineError::Calibration {
                        path: path.display().to_string(),
                        source,
                    }
                })?)
            }
            None => CameraSource::from_topic(&camera.info_topic),
        };
        let mode = match camera.undistort.mode {
            UndistortModeConfig::Points => UndistortMode::Points,
            UndistortModeConfig::Remap => UndistortMode::Remap {
                alpha: camera.undistort.alpha,
            },
        };
        Ok(Self {
            camera: source,
            info_topic: camera.info_topic.clone(),
            mode,
            undistorter: None,
            // Balls need colour; tags take the luma of the same decode.
            target: if balls { Target::Bgr } else { Target::Gray },
        })
    }

    /// Takes a CameraInfo for the images of its stamp (ignored with a `calibration_file`).
    pub fn push_camera_info(&mut self, info: &CameraInfo) {
        self.camera.push_info(info);
    }

    /// `Ok(Err(Skipped))` for an image that cannot be used; `Err` for a failing stage.
    pub fn prepare(
        &mut self,
        topic: &str,
        input: &ImageMessage,
    ) -> Result<Result<Prepared, Skipped>, PipelineError> {
        let stamp = input.stamp();
        let decoded = match input.decode(topic, self.target) {
            Ok(g) => g,
            Err(e) => return Ok(Err(Skipped(e.to_string()))),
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
        let mut recalibrated = false;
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
            }
            self.undistorter = Some(Undistorter::new(self.mode, model)?);
            recalibrated = true;
        }
        let Some(undistort) = self.undistorter.as_ref() else {
            return Ok(Err(Skipped("no undistort stage".into())));
        };
        let (tag_image, tag_model) = undistort.process(&gray)?;
        Ok(Ok(Prepared {
            stamp,
            decoded,
            tag_image,
            tag_model: tag_model.clone(),
            raw_model: undistort.raw_camera().clone(),
            recalibrated,
        }))
    }
}

/// The tag stage: whole-frame detection every frame, or tracking mode
/// (`tags.tracking.enabled`: [`TagTracker`], windows plus a background scan used as
/// [`BackgroundTiming`] says: at a fixed lag in replay, so its output does not depend on load
/// either, or when done in a live run).
pub enum TagWorker {
    /// Whole-frame detection on every frame (`tags.tracking.enabled` off).
    FullFrame(Box<TagStage>),
    /// Windows around the tracked tags every frame, plus background whole-frame scans.
    Tracking(Box<TagTracker>),
}

/// When the detectors' background whole-frame searches (the tag tracker's scans, the ball
/// stage's whole-frame pass) are used: at fixed lags in frames, so that the output depends only
/// on the input (replay), or as soon as they are done, at a lower OS priority, never holding a
/// frame up (live). See [`ScanTiming`] and [`FullFrameTiming`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackgroundTiming {
    /// Used a fixed number of frames after they start: output depends on the input alone
    /// (replay).
    #[default]
    FixedLag,
    /// Used as soon as they are done, at a lower OS priority (live).
    WhenReady,
}

impl BackgroundTiming {
    fn scan(self) -> ScanTiming {
        match self {
            BackgroundTiming::FixedLag => ScanTiming::FixedLag,
            BackgroundTiming::WhenReady => ScanTiming::WhenReady,
        }
    }

    fn full_frame(self) -> FullFrameTiming {
        match self {
            BackgroundTiming::FixedLag => FullFrameTiming::FixedLag,
            BackgroundTiming::WhenReady => FullFrameTiming::WhenReady,
        }
    }
}

impl TagWorker {
    /// The config's tag stage for a camera at `field_from_camera`, with
    /// [`BackgroundTiming::FixedLag`].
    pub fn new(config: &Config, field_from_camera: Isometry3<f64>) -> Result<Self, PipelineError> {
        Self::with_timing(config, field_from_camera, BackgroundTiming::FixedLag)
    }

    /// As [`TagWorker::new`], tracking scans used as `timing` says; fails when the config's
    /// tag settings cannot make a stage.
    pub fn with_timing(
        config: &Config,
        field_from_camera: Isometry3<f64>,
        timing: BackgroundTiming,
    ) -> Result<Self, PipelineError> {
        let robots = skytrack_tags::stage_robots(config);
        Ok(if config.tags.tracking.enabled {
            TagWorker::Tracking(Box::new(TagTracker::with_timing(
                config.tags.clone(),
                &robots,
                field_from_camera,
                timing.scan(),
            )?))
        } else {
            TagWorker::FullFrame(Box::new(TagStage::new(
                config.tags.clone(),
                &robots,
                field_from_camera,
            )?))
        })
    }

    /// Forgets tracks and previous poses (a new calibration, a seek).
    pub fn reset(&mut self) {
        match self {
            TagWorker::FullFrame(s) => s.reset(),
            TagWorker::Tracking(t) => t.reset(),
        }
    }

    /// The tags of a prepared frame, resetting first when it brought a new calibration.
    pub fn process(&mut self, frame: &Prepared) -> Result<TagFrame, PipelineError> {
        if frame.recalibrated {
            self.reset();
        }
        self.process_gray(&frame.tag_image, &frame.tag_model)
    }

    /// The tags of a gray image seen through `model` (the split tags node's path, whose input
    /// is already undistorted; the caller resets on a new calibration).
    pub fn process_gray(
        &mut self,
        gray: &Image8,
        model: &CameraModel,
    ) -> Result<TagFrame, PipelineError> {
        Ok(match self {
            TagWorker::FullFrame(s) => s.process(&GrayView::from_image8(gray)?, model)?,
            TagWorker::Tracking(t) => t.process(gray, model)?.tags,
        })
    }
}

/// The ball stage of one camera, rebuilt whenever the calibration changes.
pub struct BallWorker {
    config: BallStageConfig,
    field_from_camera: Isometry3<f64>,
    stage: Option<BallStage>,
}

/// The ball stage's settings from the config's `balls:` section (the composed run and the split
/// balls node build their stage from the same function).
pub fn ball_stage_config(config: &Config) -> BallStageConfig {
    let model = config
        .balls
        .model
        .clone()
        .unwrap_or_else(skytrack_balls::default_model_path);
    let mut stage_config = BallStageConfig::new(config.balls.radius, model);
    stage_config.full_frame_interval = config.balls.full_frame_interval;
    stage_config.full_frame_lag = config.balls.full_frame_interval;
    stage_config
}

impl BallWorker {
    /// `None` when balls are disabled.
    pub fn new(config: &Config, field_from_camera: Isometry3<f64>) -> Option<Self> {
        Self::with_timing(config, field_from_camera, BackgroundTiming::FixedLag)
    }

    /// As [`BallWorker::new`], the whole-frame pass used as `timing` says.
    pub fn with_timing(
        config: &Config,
        field_from_camera: Isometry3<f64>,
        timing: BackgroundTiming,
    ) -> Option<Self> {
        config.balls.enabled.then(|| {
            let mut stage_config = ball_stage_config(config);
            stage_config.full_frame_timing = timing.full_frame();
            Self {
                config: stage_config,
                field_from_camera,
                stage: None,
            }
        })
    }

    /// The balls of a prepared frame's colour image; the stage is built with the raw model at
    /// the first frame and rebuilt on a new calibration (loading the model can fail).
    pub fn process(
        &mut self,
        frame: &Prepared,
    ) -> Result<Vec<skytrack_balls::BallReport>, PipelineError> {
        if frame.recalibrated || self.stage.is_none() {
            self.stage = Some(BallStage::new(
                self.config.clone(),
                &frame.raw_model,
                self.field_from_camera,
            )?);
        }
        match self.stage.as_mut() {
            Some(stage) => Ok(stage.process(&frame.decoded, frame.stamp.as_nanos())?),
            None => Ok(Vec::new()),
        }
    }
}
