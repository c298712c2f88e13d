//! The ball stage: "BallNet", a small CenterNet-style (anchor-free, single-shot, one stride-4
//! head) detector trained on skytrack's own synthetic scenes (`models/ball.onnx`, see
//! `models/README.md` and `models/training/train_ball.py`), run by ONNX Runtime through `ort`,
//! balls placed on the plane z = radius in `field` through the full camera model, and tracked.
//!
//! ONNX Runtime is loaded at run time (`ort`'s `load-dynamic`) from the PyPI wheel's library,
//! found without any exported variable: next to the executable, in a `.venv` above it or the
//! current directory, then `ORT_DYLIB_PATH` (see [`onnx_runtime`]). Pre- and post-processing
//! (area shrinking, padding, peak picking, NMS) are a few loops over the image and the head,
//! written here rather than pulling an image-processing crate for them. The Kalman filter is
//! four states on `nalgebra`; no tracking crate fits the gate and numbering rules we need. The
//! outline refinement ([`refine`]) is hand-written too: it leans on what a ceiling view of a
//! green field knows (the carpet's hue, the sphere's expected silhouette through this camera),
//! which a generic edge or ellipse detector does not.

#![warn(missing_docs)]

pub mod detector;
pub mod onnx_runtime;
pub mod placement;
pub mod refine;
pub mod stage;
pub mod tracker;

pub use detector::{BallDetector, DecodeOptions, Detection, ModelContract, Region};
pub use placement::{Placement, place_ball, silhouette_box, silhouette_shape};
pub use stage::{
    BallReport, BallStage, BallStageConfig, FullFrameTiming, StageTimings, default_model_path,
    to_tf_message, to_transforms,
};
pub use tracker::{Measurement, Track, Tracker, TrackerOptions};

use std::path::PathBuf;

/// Why the ball stage could not start or could not process a frame.
#[derive(Debug, thiserror::Error)]
pub enum BallError {
    /// The ONNX Runtime library was not found or failed to load, or the whole-frame worker
    /// thread could not start or has stopped.
    #[error("ONNX Runtime: {0}")]
    Runtime(String),
    /// The `.onnx` file is missing, ONNX Runtime rejects it, its graph's names or shapes differ
    /// from the contract, or a run failed.
    #[error("ball model {path}: {message}")]
    Model {
        /// The `.onnx` file.
        path: PathBuf,
        /// What is wrong, from ONNX Runtime or the graph check.
        message: String,
    },
    /// The model's `.json` contract is not valid JSON of the schema, or declares a format,
    /// layout, channel list or stride this crate does not support.
    #[error("ball model contract {path}: {message}")]
    Contract {
        /// The `.json` file next to the model.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A [`BallStageConfig`] value the stage cannot work with (radius not positive, crops
    /// below 16 px).
    #[error("ball stage config: {0}")]
    Config(String),
    /// An image or tensor the stage cannot use: not 3-channel BGR, not the camera model's size,
    /// a region outside the image, a tensor of the wrong length.
    #[error("ball stage input: {0}")]
    Input(String),
    /// A file (the model's contract) could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file that could not be read.
        path: PathBuf,
        /// The I/O error behind it.
        source: std::io::Error,
    },
}
