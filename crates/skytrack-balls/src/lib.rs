//! The ball stage: "BallNet", a small CenterNet-style (anchor-free, single-shot, one stride-4
//! head) detector trained on skytrack's own synthetic scenes (`models/ball.onnx`, see
//! `models/README.md` and `models/training/train_ball.py`), run by ONNX Runtime through `ort`,
//! balls placed on the plane z = radius in `field` through the full camera model, and tracked.
//!
//! ONNX Runtime is loaded at run time (`ort`'s `load-dynamic`) from the PyPI wheel's library,
//! found without any exported variable: next to the executable, in a `.venv` above it or the
//! current directory, then `ORT_DYLIB_PATH` (see [`runtime`]). Pre- and post-processing
//! (area shrinking, padding, peak picking, NMS) are a few loops over the image and the head,
//! written here rather than pulling an image-processing crate for them. The Kalman filter is
//! four states on `nalgebra`; no tracking crate fits the gate and numbering rules we need. The
//! outline refinement ([`refine`]) is hand-written too: it leans on what a ceiling view of a
//! green field knows (the carpet's hue, the sphere's expected silhouette through this camera),
//! which a generic edge or ellipse detector does not.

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

#[derive(Debug, thiserror::Error)]
pub enum BallError {
    #[error("ONNX Runtime: {0}")]
    Runtime(String),
    #[error("ball model {path}: {message}")]
    Model { path: PathBuf, message: String },
    #[error("ball model contract {path}: {message}")]
    Contract { path: PathBuf, message: String },
    #[error("ball stage config: {0}")]
    Config(String),
    #[error("ball stage input: {0}")]
    Input(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}
