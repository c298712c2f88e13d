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

#![warn(missing_docs)]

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

/// Why the pipeline could not be set up, or why a run or replay ended early.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The input bag could not be opened or read.
    #[error("input {path}: {source}")]
    Input {
        /// The input bag (rosbag2 directory or `.mcap` file).
        path: String,
        /// What the bag reader reported.
        source: skytrack_bag::BagError,
    },
    /// The output bag could not be created, written or finished.
    #[error("output {path}: {source}")]
    Output {
        /// The output bag.
        path: String,
        /// What the bag writer reported.
        source: skytrack_bag::BagError,
    },
    /// No camera of the config has a message in the input, raw or compressed (usually a topic
    /// name that differs between the config and the bag).
    #[error(
        "input {path} has no images on {image_topic} (sensor_msgs/msg/Image) or {compressed_topic} (sensor_msgs/msg/CompressedImage); its topics: {topics}"
    )]
    NoImages {
        /// The input bag.
        path: String,
        /// Every camera's image topic, comma-separated.
        image_topic: String,
        /// Every camera's compressed image topic, comma-separated.
        compressed_topic: String,
        /// Every topic of the input as `name (type)`, comma-separated.
        topics: String,
    },
    /// A camera's `calibration_file` could not be loaded.
    #[error("camera calibration {path}: {source}")]
    Calibration {
        /// The config's `calibration_file`.
        path: String,
        /// Why reading or parsing it failed.
        source: skytrack_camera::CameraError,
    },
    /// The named stage's thread panicked inside [`FrameProcessor::process`].
    #[error("{0} panicked")]
    StagePanicked(&'static str),
    /// A runtime stage returned an error, which ended the run.
    #[error("stage {stage} failed: {source}")]
    Stage {
        /// `<camera>/decode`, `<camera>/tags`, `<camera>/balls` or `fusion` (which runs the
        /// sink, so a sink's error comes as fusion's).
        stage: String,
        /// The stage's error.
        source: Box<PipelineError>,
    },
    /// A runtime stage's thread panicked (or the fusion thread ended without its sink), which
    /// ended the run.
    #[error("stage {stage} panicked: {message}")]
    StagePanic {
        /// The stage, named as in [`PipelineError::Stage`].
        stage: String,
        /// The panic's message.
        message: String,
    },
    /// The OS would not start a stage's thread (or a [`NonBlocking`] sink's, `sink-<name>`).
    #[error("cannot start the thread of stage {stage}: {reason}")]
    Thread {
        /// The stage whose thread it was.
        stage: String,
        /// The OS error.
        reason: String,
    },
    /// A push after a stage failed (a failure closes every camera's entry).
    #[error("the pipeline has stopped: {reason}")]
    Stopped {
        /// The first stage failure's message.
        reason: String,
    },
    /// A push named a camera index beyond the config's camera list.
    #[error("camera {camera} does not exist (the config has {cameras})")]
    UnknownCamera {
        /// The index pushed to.
        camera: usize,
        /// The number of cameras in the config.
        cameras: usize,
    },
    /// A sink failed; the message is the sink's (for sinks without an error type of their own).
    #[error("sink: {0}")]
    Sink(String),
    /// The ball stage could not be built for a calibration, or failed on an image.
    #[error("ball stage: {0}")]
    Balls(#[from] skytrack_balls::BallError),
    /// The tag stage could not be built from the config, or failed on an image.
    #[error("tag stage: {0}")]
    Tags(#[from] skytrack_tags::TagError),
    /// The undistort stage could not be built for a calibration, or failed on an image.
    #[error("undistort: {0}")]
    Undistort(#[from] skytrack_undistort::UndistortError),
    /// A replay ran through its input without one usable image: every image was skipped.
    #[error("input {path}: no usable image: {skipped} images skipped ({reason})")]
    NothingProcessed {
        /// The input bag.
        path: String,
        /// Images skipped (undecodable, no calibration, wrong size).
        skipped: u64,
        /// Why the last one was skipped.
        reason: String,
    },
}
