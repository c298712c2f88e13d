//! Stage wiring. For now the sequential replay the contract's `skytrack replay` needs: every image
//! of a bag, in log-time order, through undistort and the tag stage, into an output MCAP with
//! `/tf`, `/tf_static` and `/detections`, plus the input's ground truth and any kept topics, so an
//! evaluation needs one file. The threaded live pipeline grows from the same per-frame step.

mod camera_source;
mod processor;
mod replay;

pub use camera_source::CameraSource;
pub use processor::{FrameInput, FrameOutput, FrameProcessor, Skipped};
pub use replay::{
    BALLS_TOPIC, DETECTIONS_TOPIC, ReplayOptions, ReplayProgress, ReplaySummary, TF_STATIC_TOPIC,
    TF_TOPIC, replay,
};

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("input {path}: {source}")]
    Input {
        path: String,
        source: skytrack_bag::BagError,
    },
    #[error("output {path}: {source}")]
    Output {
        path: String,
        source: skytrack_bag::BagError,
    },
    #[error(
        "input {path} has no images on {image_topic} (sensor_msgs/msg/Image) or {compressed_topic} (sensor_msgs/msg/CompressedImage); its topics: {topics}"
    )]
    NoImages {
        path: String,
        image_topic: String,
        compressed_topic: String,
        topics: String,
    },
    #[error("camera calibration {path}: {source}")]
    Calibration {
        path: String,
        source: skytrack_camera::CameraError,
    },
    #[error("{0} panicked")]
    StagePanicked(&'static str),
    #[error("ball stage: {0}")]
    Balls(#[from] skytrack_balls::BallError),
    #[error("tag stage: {0}")]
    Tags(#[from] skytrack_tags::TagError),
    #[error("undistort: {0}")]
    Undistort(#[from] skytrack_undistort::UndistortError),
    #[error("input {path}: no usable image: {skipped} images skipped ({reason})")]
    NothingProcessed {
        path: String,
        skipped: u64,
        reason: String,
    },
}
