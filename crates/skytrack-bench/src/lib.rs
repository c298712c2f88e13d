//! Speed benchmarks of skytrack's stages over rendered sequences with exact ground truth.
//!
//! The sequences come from `skytrack-synth` (exact ray-traced 2048x1536 frames of the thesis
//! camera) and are cached as binary PGM under `target/bench-cache/`, so a bench run spends its
//! time measuring, and the Python reference reads the very same bytes. PGM is written by hand
//! (a 15-byte header) because it is what OpenCV, pupil_apriltags and our reader share with no
//! codec in between.

pub mod bare;
pub mod cpu;
pub mod sequence;

pub use sequence::{Sequence, TAGS10_FRAMES, tags10_scene};

use std::path::PathBuf;

/// Everything the bench library can fail on; each variant names the file or scene.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a binary 8-bit PGM of {width}x{height}: {reason}")]
    Pgm {
        path: PathBuf,
        width: u32,
        height: u32,
        reason: String,
    },
    #[error("scene {scene}: {reason}")]
    Scene { scene: String, reason: String },
    #[error(transparent)]
    Synth(#[from] skytrack_synth::SynthError),
    #[error(transparent)]
    Image(#[from] skytrack_image::ImageError),
    #[error(transparent)]
    Tags(#[from] skytrack_tags::TagError),
}
