//! The AprilTag stage of skytrack: tag detection, 6-DoF tag pose and multi-tag robots.
//!
//! Detection goes through the AprilTag 3 C library via `apriltag-sys` 0.4 (C 3.4.5, vendored and
//! statically built). We bind `apriltag-sys` directly rather than the `apriltag` crate because that
//! crate pins `apriltag-sys` 0.3 (C 3.2.0), copies every image, and hides the family tables we need
//! for exact bitmaps.

#![warn(missing_docs)]

pub mod backend;
pub mod camera;
pub mod config;
pub mod detector;
pub mod error;
pub mod family;
pub mod image;
pub mod joint;
pub mod pose;
pub mod render;
pub mod ros;
pub mod stage;
pub mod subpixel;
pub mod tracker;

pub use backend::{TagDetectorBackend, detector_backend};
pub use camera::{Pinhole, TagCamera};
pub use config::{RobotConfig, RobotTagConfig, stage_robots};
pub use detector::{Detection, DetectorConfig, TagDetector};
pub use error::TagError;
pub use family::{FamilyBitmap, TagBitmap, TagFamily};
pub use image::GrayView;
pub use joint::{TagInModel, solve_joint};
pub use skytrack_config::{NormalPrior, PoseConfig, TagsConfig, TrackingConfig};
pub use stage::Search;
pub use stage::{
    Choice, ChoiceReason, CostTerms, DuplicateReport, RobotObservation, Solution, TagFrame,
    TagObservation, TagStage,
};
pub use tracker::{ScanTiming, TagTracker, TrackerFrame, TrackerStats};
