//! One camera's per-frame work on the caller's thread: decode, pair with the calibration,
//! undistort, tags and balls (in parallel), ROS outputs. The threaded [`crate::Runtime`] runs the
//! same pieces (`chain`) on stage threads; this stays for callers that want one call per frame.

use skytrack_balls::BallReport;
use skytrack_config::{CameraConfig, Config};
use skytrack_image::ImageMessage;
use skytrack_msgs::apriltag_msgs::AprilTagDetectionArray;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::CameraInfo;
use skytrack_msgs::soccer_vision_3d_msgs::{Ball, BallArray};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;
use skytrack_tags::TagFrame;

use crate::PipelineError;
use crate::chain::{BallWorker, CameraChain, TagWorker};

/// What one processed frame produced.
#[derive(Debug, Clone)]
pub struct FrameOutput {
    /// The image's stamp.
    pub stamp: Time,
    /// `/tf` of the frame: robots, free tags (`tag<digits>:<id>`) and balls, parent `field`.
    pub tf: TFMessage,
    /// `/detections`, in the camera's optical frame.
    pub detections: AprilTagDetectionArray,
    /// The tag stage's output, poses in the camera frame.
    pub tags: TagFrame,
    /// The ball stage's reports (empty when balls are disabled).
    pub balls: Vec<BallReport>,
    /// The balls for `/balls` (soccer_vision_3d_msgs/BallArray, frame `field`).
    pub ball_array: BallArray,
}

/// Why a frame produced nothing; the stream goes on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct Skipped(pub String);

/// One camera's whole per-frame work in one call on the caller's thread (tags and balls in
/// parallel): the same pieces as [`crate::Runtime`]'s camera threads, without fusion.
pub struct FrameProcessor {
    chain: CameraChain,
    camera_frame: String,
    tags: TagWorker,
    /// `None` when balls are disabled.
    balls: Option<BallWorker>,
    field_from_camera: nalgebra::Isometry3<f64>,
}

impl FrameProcessor {
    /// The processor of the config's (first) camera.
    pub fn new(config: &Config) -> Result<Self, PipelineError> {
        Self::for_camera(config, &config.camera)
    }

    /// The processor of one camera of the config (see [`Config::camera_list`]).
    pub fn for_camera(config: &Config, camera: &CameraConfig) -> Result<Self, PipelineError> {
        let field_from_camera = camera.pose_in_field.isometry();
        Ok(Self {
            chain: CameraChain::new(camera, config.balls.enabled)?,
            camera_frame: camera.frame_id.clone(),
            tags: TagWorker::new(config, field_from_camera)?,
            balls: BallWorker::new(config, field_from_camera),
            field_from_camera,
        })
    }

    /// Takes a CameraInfo for the images of its stamp (ignored with a `calibration_file`).
    pub fn push_camera_info(&mut self, info: &CameraInfo) {
        self.chain.push_camera_info(info);
    }

    /// `field` -> camera optical frame, for `/tf_static`.
    pub fn tf_static(&self, stamp: Time) -> TFMessage {
        TFMessage {
            transforms: vec![skytrack_msgs::tf::transform_stamped(
                stamp,
                skytrack_msgs::frames::FIELD_FRAME,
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
        input: &ImageMessage,
    ) -> Result<Result<FrameOutput, Skipped>, PipelineError> {
        let frame = match self.chain.prepare(topic, input)? {
            Ok(f) => f,
            Err(skipped) => return Ok(Err(skipped)),
        };
        let stamp = frame.stamp;
        // Tags and balls on the same frame in parallel: tags on the (rectified) gray image,
        // balls on the raw colour image with the raw model (placement undistorts points).
        let tag_worker = &mut self.tags;
        let ball_worker = self.balls.as_mut();
        let frame_ref = &frame;
        let (tags, balls) = std::thread::scope(|scope| {
            let balls = ball_worker.map(|w| scope.spawn(move || w.process(frame_ref)));
            let tags = tag_worker.process(frame_ref);
            let balls = match balls.map(|h| h.join()) {
                None => Ok(Vec::new()),
                Some(Ok(result)) => result,
                Some(Err(_)) => Err(PipelineError::StagePanicked("ball stage")),
            };
            (tags, balls)
        });
        let (tags, balls) = (tags?, balls?);
        Ok(Ok(frame_output(
            stamp,
            tags,
            balls,
            &self.field_from_camera,
            &self.camera_frame,
        )))
    }
}

/// The ROS outputs of one camera's frame (what replay wrote before fusion existed, and what a
/// single-camera fusion reproduces exactly).
pub(crate) fn frame_output(
    stamp: Time,
    tags: TagFrame,
    balls: Vec<BallReport>,
    field_from_camera: &nalgebra::Isometry3<f64>,
    camera_frame: &str,
) -> FrameOutput {
    let mut tf = skytrack_tags::ros::to_tf_message(&tags, stamp, field_from_camera);
    tf.transforms.extend(skytrack_balls::to_transforms(
        &balls,
        stamp.as_nanos(),
        skytrack_msgs::frames::FIELD_FRAME,
    ));
    let detections = skytrack_tags::ros::to_detection_array(&tags, stamp, camera_frame);
    let ball_array = BallArray {
        header: Header {
            stamp,
            frame_id: skytrack_msgs::frames::FIELD_FRAME.into(),
        },
        balls: balls
            .iter()
            .map(|b| Ball::at(b.position_in_field.into(), b.confidence))
            .collect(),
    };
    FrameOutput {
        stamp,
        tf,
        detections,
        tags,
        balls,
        ball_array,
    }
}
