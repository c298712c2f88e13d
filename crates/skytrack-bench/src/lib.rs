//! Speed benchmarks of skytrack's stages over rendered sequences with exact ground truth.
//!
//! The sequences come from `skytrack-synth` (exact ray-traced 2048x1536 frames of the thesis
//! camera) and are cached as binary PGM under `target/bench-cache/`, so a bench run spends its
//! time measuring, and the Python reference reads the very same bytes. PGM is written by hand
//! (a 15-byte header) because it is what OpenCV, pupil_apriltags and our reader share with no
//! codec in between.

#![warn(missing_docs)]

pub mod bare;
pub mod cpu;
pub mod sequence;

pub use sequence::{Sequence, TAGS10_FRAMES, tags10_scene};

use std::path::PathBuf;

/// Everything the bench library can fail on; each variant names the file or scene.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// Creating the cache folder, or reading or writing a cached PGM frame, failed.
    #[error("{path}: {source}")]
    Io {
        /// The cache folder or frame file.
        path: PathBuf,
        /// What the OS reported.
        source: std::io::Error,
    },
    /// A cached frame has another header or pixel count than the scene's camera expects; the
    /// sequence re-renders such a frame instead of failing.
    #[error("{path}: not a binary 8-bit PGM of {width}x{height}: {reason}")]
    Pgm {
        /// The cached frame file.
        path: PathBuf,
        /// Expected width (px).
        width: u32,
        /// Expected height (px).
        height: u32,
        /// What differs: the header, or the number of pixel bytes found.
        reason: String,
    },
    /// The scene cannot serve the benchmark: no seed gives 10 robots, it has no camera, the
    /// bare C baseline does not support its tag family, or the C library returned null.
    #[error("scene {scene}: {reason}")]
    Scene {
        /// Scene name (or the tag family's name for the bare baseline).
        scene: String,
        /// Why the scene does not fit.
        reason: String,
    },
    /// Building, rendering or post-processing a synthetic frame failed.
    #[error(transparent)]
    Synth(#[from] skytrack_synth::SynthError),
    /// Wrapping the pixels read from a PGM in an [`skytrack_image::Image8`] failed.
    #[error(transparent)]
    Image(#[from] skytrack_image::ImageError),
    /// The AprilTag stage, tracker or detector under test failed.
    #[error(transparent)]
    Tags(#[from] skytrack_tags::TagError),
}
