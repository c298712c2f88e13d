//! The camera model of skytrack: a pinhole with ROS's distortion models (plumb_bob,
//! rational_polynomial, equidistant), read from sensor_msgs/CameraInfo or a ROS
//! camera_calibration YAML file.
//!
//! Projection comes with Jacobians for pose refinement; unprojection iterates to convergence and
//! reports failure instead of returning an approximate pixel; each model knows the radius up
//! to which it is one-to-one, so a point past a polynomial's fold is refused rather than
//! projected onto a wrong pixel. The math is hand-written rather than taken from OpenCV
//! bindings so the library stays pure Rust; the integration tests check it against OpenCV.

mod distortion;
mod model;
mod rectify;
mod ros;

use std::path::PathBuf;

pub use distortion::Distortion;
pub use model::CameraModel;
pub use rectify::RectifyMap;

/// Errors of the camera model.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A calibration field is missing, malformed or out of range.
    #[error("{origin}: field {field}: {reason}")]
    InvalidField {
        origin: String,
        field: String,
        reason: String,
    },
    /// The calibration YAML does not parse (the message names the key and line).
    #[error("{origin}: {message}")]
    Yaml { origin: String, message: String },
    /// The calibration file cannot be read.
    #[error("cannot read calibration file {path}: {source}", path = path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Undistortion found no ideal point for this pixel within the model's one-to-one domain.
    #[error(
        "undistorting pixel ({u}, {v}) did not converge after {iterations} iterations (residual {residual:e})"
    )]
    NotConverged {
        u: f64,
        v: f64,
        iterations: u32,
        residual: f64,
    },
    /// The pixel's ray cannot be seen in the target (rectified) camera.
    #[error("pixel ({u}, {v}) is not visible in the rectified camera")]
    NotVisible { u: f64, v: f64 },
}
