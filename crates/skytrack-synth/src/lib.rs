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

#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("unknown scene {name:?}; known scenes: {known}")]
    UnknownScene { name: String, known: String },
    #[error("scene {scene}: {message}")]
    Scene { scene: String, message: String },
    #[error("camera {camera}: cannot unproject pixel ({x}, {y}): {message}")]
    Unproject {
        camera: String,
        x: f64,
        y: f64,
        message: String,
    },
    #[error(transparent)]
    Tags(#[from] skytrack_tags::TagError),
    #[error(transparent)]
    Bag(#[from] skytrack_bag::BagError),
    #[error(transparent)]
    Image(#[from] skytrack_image::ImageError),
    #[error("{path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
}
