//! Synthetic ceiling-camera scenes with exact ground truth.
//!
//! Every accuracy number skytrack reports is measured on these scenes, so the renderer is written to
//! be exact rather than pretty: each output pixel's ray comes from the camera model's own
//! `unproject` (so lens distortion is applied per output pixel, not by warping an ideal image),
//! planar objects (field, lines, tags, decoys) are intersected analytically, balls are true spheres
//! with exact silhouettes, and edges are anti-aliased by supersampling every pixel whose corners
//! disagree about what they see. Motion blur averages sub-frames; the sensor effects (vignetting,
//! illumination gradient, defocus, noise, JPEG or Bayer round trip) come after.
//!
//! A ray tracer is hand-written here because no maintained crate renders through an arbitrary
//! calibrated lens model with exact planar textures; it is small (planes, spheres, cylinders).

#![warn(missing_docs)]

mod bag;
mod effects;
mod motion;
mod raycast;
mod render;
mod scene;
mod scenes;

pub use bag::{MULTI_CAMERA_CONFIG, SynthOptions, SynthSummary, write_scene};
pub use effects::SensorEffects;
pub use motion::Trajectory;
pub use render::{FrameRender, ObjectVisibility, render_frame};
pub use scene::{
    Ball, BallPattern, Decoy, DecoyKind, FieldSpec, FreeTag, Robot, Scene, SceneCamera,
};
pub use scenes::{SCENE_NAMES, build_scene};

/// Everything building, rendering or writing a synthetic scene can fail on.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The scene name is none of [`SCENE_NAMES`].
    #[error("unknown scene {name:?}; known scenes: {known}")]
    UnknownScene {
        /// The name asked for.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// The scene cannot be rendered or written as asked: no such camera index, an image
    /// encoding skytrack cannot write, or a bad noise model.
    #[error("scene {scene}: {message}")]
    Scene {
        /// Scene name (`effects` for the noise model).
        scene: String,
        /// What is wrong.
        message: String,
    },
    /// The camera model cannot turn a pixel corner into a ray (a calibration whose distortion
    /// does not invert there).
    #[error("camera {camera}: cannot unproject pixel ({x}, {y}): {message}")]
    Unproject {
        /// Camera name.
        camera: String,
        /// Pixel corner x (px).
        x: f64,
        /// Pixel corner y (px).
        y: f64,
        /// The camera model's error.
        message: String,
    },
    /// A tag family's bitmaps cannot be built.
    #[error(transparent)]
    Tags(#[from] skytrack_tags::TagError),
    /// Creating or writing the output bag failed.
    #[error(transparent)]
    Bag(#[from] skytrack_bag::BagError),
    /// Encoding an image, or its JPEG or Bayer round trip, failed.
    #[error(transparent)]
    Image(#[from] skytrack_image::ImageError),
    /// Writing a `config*.yaml` next to the bag failed.
    #[error("{path}: {source}")]
    Io {
        /// The config file.
        path: std::path::PathBuf,
        /// What the OS reported.
        source: std::io::Error,
    },
}
