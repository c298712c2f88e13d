//! The camera model of skytrack: a pinhole with ROS's distortion models (plumb_bob,
//! rational_polynomial, equidistant), read from sensor_msgs/CameraInfo or a ROS
//! camera_calibration YAML file.
//!
//! Projection comes with Jacobians for pose refinement; unprojection iterates to convergence and
//! reports failure instead of returning an approximate pixel; each model knows the radius up
//! to which it is one-to-one, so a point past a polynomial's fold is refused rather than
//! projected onto a wrong pixel. The math is hand-written rather than taken from OpenCV
//! bindings so the library stays pure Rust; the integration tests check it against OpenCV.

#![warn(missing_docs)]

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
        /// Where the calibration came from: the YAML file's name, or `"CameraInfo"`.
        origin: String,
        /// The offending field, spelt as in the source (CameraInfo field or YAML key).
        field: String,
        /// What is wrong with it, e.g. "must be positive, got 0".
        reason: String,
    },
    /// The calibration YAML does not parse (the message names the key and line).
    #[error("{origin}: {message}")]
    Yaml {
        /// The YAML file's name (as passed to `from_calibration_yaml`).
        origin: String,
        /// serde_yaml's error text.
        message: String,
    },
    /// The calibration file cannot be read.
    #[error("cannot read calibration file {path}: {source}", path = path.display())]
    Io {
        /// The calibration file that was asked for.
        path: PathBuf,
        /// Why reading it failed.
        source: std::io::Error,
    },
    /// Undistortion found no ideal point for this pixel within the model's one-to-one domain.
    #[error(
        "undistorting pixel ({u}, {v}) did not converge after {iterations} iterations (residual {residual:e})"
    )]
    NotConverged {
        /// The pixel's column (px); may be non-finite, which fails at once.
        u: f64,
        /// The pixel's row (px).
        v: f64,
        /// Iterations done before giving up: at most 100, fewer when the search stalled, 0
        /// for a non-finite pixel or one past the equidistant fold.
        iterations: u32,
        /// Distance left between the re-distorted estimate and the pixel, in normalized image
        /// coordinates (θ_d in rad for equidistant); NaN for a non-finite pixel.
        residual: f64,
    },
    /// The pixel's ray cannot be seen in the target (rectified) camera.
    #[error("pixel ({u}, {v}) is not visible in the rectified camera")]
    NotVisible {
        /// The raw pixel's column (px).
        u: f64,
        /// The raw pixel's row (px).
        v: f64,
    },
}
