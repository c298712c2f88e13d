//! The pipeline split into ROS 2 nodes, one process per stage (`skytrack node <stage>`), so the
//! stages can run on different processes or machines (e.g. the detectors on a second computer).
//! Each node runs the same stage code as the composed `skytrack run` / `skytrack replay`, so a
//! split run publishes the same `/tf` for the same frames.
//!
//! Topics, per camera (`<ns>` is the namespace of the camera's `image_topic`, e.g. `/camera` for
//! `/camera/image_raw`; `<camera>` is the camera's name, see [`CameraTopics`]):
//!
//! | stage | subscribes | publishes |
//! |---|---|---|
//! | `undistort` | `image_topic` (+ `/compressed`), `info_topic` | `<ns>/image_rect` (mono8), `<ns>/camera_info_rect` (zero distortion, `K = P = K'`) |
//! | `tags` | remap mode: `<ns>/image_rect`, `<ns>/camera_info_rect`; points mode: `image_topic` (+ `/compressed`), `info_topic` | `/detections`, `/skytrack/<camera>/tag_observations` |
//! | `balls` | `image_topic` (+ `/compressed`), `info_topic` (colour, raw) | `/skytrack/<camera>/ball_observations` |
//! | `fusion` | every camera's `tag_observations` and `ball_observations` | `/tf`, `/tf_static`, `/balls`, `/diagnostics` |
//!
//! In `points` undistort mode no undistort node is needed: the tag stage corrects corner points
//! through the raw camera model, so the tags node reads the raw image (an undistort node started
//! anyway says so and exits successfully). Every node also publishes its own `/diagnostics`.
//!
//! Images and camera_info use sensor-data QoS by default (configurable, as for `skytrack run`);
//! the observation topics are reliable and keep the last 100, so fusion loses no frame a fast
//! detector sent. Observations carry the image's stamp. The fusion node pairs each camera's tag
//! and ball observations by exact stamp (waiting at most `join_wait` for a late detector, not at
//! all for one that already sent a newer stamp, and up to `startup_wait`, default a minute, for
//! one that has sent nothing yet, e.g. while it loads its model), then hands them to
//! `skytrack_fusion::Fusion`, the same join and merge the composed run uses, so with one camera
//! the output is the camera's own. With several cameras the first observations are held until
//! every camera has sent some (at most `startup_wait`), so the first moments are joined like the
//! rest rather than published with whichever camera started first.
//!
//! Cameras: a config with the contract's `camera:` has one camera, named by `--camera` (default:
//! its image topic's namespace); a `cameras:` list names its cameras and `--camera` picks one.
//! The fusion node takes every camera of every `--config` it is given.
//!
//! The per-node loop (poll the readers, pair an image with the CameraInfo of its stamp, keep only
//! the newest waiting image) is written here rather than reusing `skytrack_ros::live`, whose
//! loop is tied to the composed `FrameProcessor`; the endpoint helpers and QoS are its.

#![warn(missing_docs)]

mod convert;
mod fusion;
mod input;
mod ros_node;
mod stages;
mod topics;

pub use convert::{ball_observations, ball_reports, camera_observations, tag_observations};
pub use fusion::run_fusion;
pub use stages::{run_balls, run_tags, run_undistort};
pub use topics::{CameraTopics, camera_name_from_topic};

use std::time::Duration;

use skytrack_ros::{InputQos, RosError};

/// A stage that can run as a node of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Rectifies a camera's images for the tags node (needed in remap undistort mode only).
    Undistort,
    /// A camera's AprilTags: `/detections` and its tag observations.
    Tags,
    /// A camera's balls, from its raw colour image.
    Balls,
    /// Every camera's observations joined and merged into `/tf` and `/balls`.
    Fusion,
}

impl Stage {
    /// Every stage, in pipeline order.
    pub const ALL: [Stage; 4] = [Stage::Undistort, Stage::Tags, Stage::Balls, Stage::Fusion];

    /// The stage as `skytrack node <stage>` spells it; also part of the default node name.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Undistort => "undistort",
            Stage::Tags => "tags",
            Stage::Balls => "balls",
            Stage::Fusion => "fusion",
        }
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Stage {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Stage::ALL
            .into_iter()
            .find(|stage| stage.name() == s)
            .ok_or_else(|| {
                format!("unknown stage {s:?}: expected undistort, tags, balls or fusion")
            })
    }
}

/// How a node is set up; the topics come from the config.
#[derive(Debug, Clone)]
pub struct NodeOptions {
    /// ROS node name; default `skytrack_<stage>_<camera>` (`skytrack_fusion` for fusion).
    pub node_name: Option<String>,
    /// QoS of the image and camera_info readers.
    pub input_qos: InputQos,
    /// How long an image waits for the CameraInfo of its stamp before the newest one is used.
    pub info_wait: Duration,
    /// How long fusion waits for a camera's missing observations of a stamp before it
    /// publishes that stamp without them.
    pub join_wait: Duration,
    /// How long fusion waits for an input that has sent nothing yet (a detector loading its
    /// model) before it publishes without it, and holds the first observations for a camera
    /// that has not spoken yet.
    pub startup_wait: Duration,
    /// How often the node publishes its `/diagnostics`.
    pub diagnostics_period: Duration,
}

impl Default for NodeOptions {
    fn default() -> Self {
        Self {
            node_name: None,
            input_qos: InputQos::default(),
            info_wait: Duration::from_millis(100),
            join_wait: Duration::from_millis(1000),
            startup_wait: Duration::from_secs(60),
            diagnostics_period: Duration::from_secs(1),
        }
    }
}

/// What a node did, for the summary line of `skytrack node`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NodeSummary {
    /// Images (or, for fusion, observation messages) received.
    pub received: u64,
    /// Images whose outputs were published; for fusion, moments published on `/tf`.
    pub processed: u64,
    /// Images left out (undecodable, wrong size, no CameraInfo at all); for fusion, observations
    /// that came after their stamp was published.
    pub skipped: u64,
    /// Images whose stage returned an error; for fusion, undecodable samples and observations
    /// fusion refused.
    pub failed: u64,
    /// Waiting inputs replaced by newer ones (back-pressure), or for fusion stamps published
    /// without every camera's observations.
    pub dropped: u64,
    /// Images without a CameraInfo of the same stamp.
    pub unpaired: u64,
    /// Wall-clock time the node ran, s.
    pub seconds: f64,
}

/// Why a node could not start or had to stop; per-image failures inside the loop are counted in
/// [`NodeSummary::failed`] and logged instead.
#[derive(Debug, thiserror::Error)]
pub enum NodesError {
    /// The ROS 2 layer failed: creating the node, a reader or a writer.
    #[error("{0}")]
    Ros(#[from] RosError),
    /// `--camera` names no camera of the config's `cameras:` list.
    #[error("camera {name:?} is not in the config (its cameras: {available})")]
    UnknownCamera {
        /// The `--camera` value.
        name: String,
        /// The config's camera names, comma-separated.
        available: String,
    },
    /// The config has several cameras and no `--camera` picked one.
    #[error("the config has several cameras ({available}): pick one with --camera NAME")]
    CameraRequired {
        /// The config's camera names, comma-separated.
        available: String,
    },
    /// [`skytrack_fusion::Fusion`] refused observations.
    #[error("fusion: {0}")]
    Fusion(#[from] skytrack_fusion::FusionError),
    /// A camera name (from `--camera`, the config's `cameras:` list or the image topic) cannot
    /// be part of a ROS topic name.
    #[error("invalid camera name {name:?}: {reason}")]
    CameraName {
        /// The refused name.
        name: String,
        /// Which topic-name rule it breaks.
        reason: String,
    },
    /// The camera's `calibration_file` could not be loaded.
    #[error("camera calibration {path}: {source}")]
    Calibration {
        /// The config's `calibration_file`.
        path: String,
        /// Why reading or parsing it failed.
        source: skytrack_camera::CameraError,
    },
    /// Two cameras given to the fusion node have the same name, so their observations would
    /// mix on one topic.
    #[error("fusion: cameras {first} and {second} would publish on the same topic {topic}")]
    DuplicateCamera {
        /// The camera subscribed first.
        first: String,
        /// The later camera with the same topic.
        second: String,
        /// The shared `tag_observations` topic.
        topic: String,
    },
    /// The fusion node was given no `--config`.
    #[error("fusion needs at least one config")]
    NoConfig,
    /// The tag stage failed.
    #[error("tag stage: {0}")]
    Tags(#[from] skytrack_tags::TagError),
    /// The tags node's worker could not be built from the config, or failed on an image.
    #[error(transparent)]
    Pipeline(#[from] skytrack_pipeline::PipelineError),
    /// The ball stage could not be built for the calibration, or failed on an image.
    #[error("ball stage: {0}")]
    Balls(#[from] skytrack_balls::BallError),
    /// The undistort stage could not be built for the calibration, or failed on an image.
    #[error("undistort: {0}")]
    Undistort(#[from] skytrack_undistort::UndistortError),
    /// A rectified image could not be encoded as a ROS image.
    #[error("image: {0}")]
    Image(#[from] skytrack_image::ImageError),
    /// Creating, registering with or waiting on the readers' poll failed (an interrupted wait
    /// is retried, not an error).
    #[error("cannot poll the DDS readers: {0}")]
    Poll(std::io::Error),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_parse_and_print() {
        for s in Stage::ALL {
            assert_eq!(s.name().parse::<Stage>(), Ok(s));
            assert_eq!(s.to_string(), s.name());
        }
        let e = "detect".parse::<Stage>().unwrap_err();
        assert!(e.contains("detect") && e.contains("fusion"), "{e}");
    }
}
