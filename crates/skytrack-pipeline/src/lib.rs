//! Stage wiring: the threaded [`Runtime`] (per camera: decode+undistort, tags and balls on their
//! own threads over the same shared frame; one fusion thread joining by stamp; bounded queues;
//! `Block` or `DropOldest` entry; per-stage statistics for `/diagnostics`), the replay of a bag
//! on it ([`replay`], the contract's `skytrack replay`), and [`FrameProcessor`], the same
//! per-camera work as one call on the caller's thread.
//!
//! Live use (the DDS node) in short; see [`runtime`] for the whole example:
//!
//! ```no_run
//! # fn demo(config: &skytrack_config::Config) -> Result<(), skytrack_pipeline::PipelineError> {
//! use skytrack_pipeline::{EntryPolicy, Runtime, RuntimeOptions, SinkEvent};
//! let runtime = Runtime::start(config, RuntimeOptions::new(EntryPolicy::DropOldest), |e: SinkEvent| {
//!     // publish e's /tf, /detections, /balls here
//!     Ok(())
//! })?;
//! // runtime.push_camera_info(..), runtime.push_image(..) from the ingest thread;
//! // runtime.stats().to_diagnostics(..) once a second
//! runtime.finish()?;
//! # Ok(()) }
//! ```

mod camera_source;
pub mod chain;
mod observations;
pub mod pairing;
mod processor;
mod queue;
mod replay;
pub mod runtime;
pub mod sink;
mod stats;
pub mod throttle;

pub use camera_source::CameraSource;
pub use chain::{BackgroundTiming, ball_stage_config};
pub use observations::camera_observations;
pub use pairing::{CalibrationPairing, Pairing};
pub use processor::{FrameOutput, FrameProcessor, Skipped};
pub use queue::EntryPolicy;
pub use replay::{
    BALLS_TOPIC, DETECTIONS_TOPIC, ReplayOptions, ReplayProgress, ReplaySummary, TF_STATIC_TOPIC,
    TF_TOPIC, replay, replay_with_sinks,
};
pub use runtime::{
    CameraResult, CameraSpec, ImageMessage, Runtime, RuntimeOptions, RuntimeOutput, Sink,
    SinkEvent, SkippedFrame, StatsReader,
};
pub use sink::{FanOut, NonBlocking, NonBlockingCounters};
pub use stats::{Latency, StageSnapshot, StatsSnapshot};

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
    #[error("stage {stage} failed: {source}")]
    Stage {
        stage: String,
        source: Box<PipelineError>,
    },
    #[error("stage {stage} panicked: {message}")]
    StagePanic { stage: String, message: String },
    #[error("cannot start the thread of stage {stage}: {reason}")]
    Thread { stage: String, reason: String },
    #[error("the pipeline has stopped: {reason}")]
    Stopped { reason: String },
    #[error("camera {camera} does not exist (the config has {cameras})")]
    UnknownCamera { camera: usize, cameras: usize },
    #[error("sink: {0}")]
    Sink(String),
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
