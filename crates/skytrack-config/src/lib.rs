//! The skytrack YAML configuration (see `docs/CONTRACT.md`, "Config", the project's copy of
//! `shared/CONTRACT.md`).
//!
//! One schema, deserialized with serde and `deny_unknown_fields`, then validated, so that a typo in a
//! key or a meaningless value is reported at load time with the key's path, not discovered mid-match.

#![warn(missing_docs)]

use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

pub mod pose;
pub mod tags;

pub use pose::PoseConfig;
pub use tags::{
    DetectorBackend, DetectorConfig, InvalidValue, NormalPrior, TagFamily, TagsConfig,
    TrackingConfig, UnknownTagFamily,
};

/// Why a config could not be loaded; every variant names the file it came from.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read (missing, unreadable, not UTF-8).
    #[error("cannot read config {path}: {source}")]
    Read {
        /// The path as given to [`Config::load`].
        path: PathBuf,
        /// The I/O error behind it.
        source: std::io::Error,
    },
    /// The text is not the schema: YAML syntax, an unknown key, a wrong type or a missing
    /// required key (`field`, `camera`/`cameras`, `tags`, ...).
    #[error("config {origin}: {message}")]
    Parse {
        /// The file's path, or the name given to [`Config::from_yaml`].
        origin: String,
        /// serde_yaml's message; names the key and the line.
        message: String,
    },
    /// The text parsed but a value is meaningless (negative size, non-unit quaternion, duplicate
    /// name or tag, relative topic, ...).
    #[error("config {origin}: {key}: {message}")]
    Invalid {
        /// The file's path, or the name given to [`Config::from_yaml`].
        origin: String,
        /// The rejected key's path, e.g. `robots[1].tag_to_robot`.
        key: String,
        /// What is wrong with the value and what is expected.
        message: String,
    },
}

/// The whole configuration file.
///
/// The file names its camera either as the contract's `camera:` or as a `cameras:` list (each
/// entry a `camera:` plus a `name`, for several cameras feeding one fusion). Either way `camera`
/// holds the first camera, so single-camera callers keep working, and [`Config::camera_list`]
/// gives every camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ConfigFile", into = "ConfigFile")]
pub struct Config {
    /// `field:` (required): the playing area's size.
    pub field: FieldConfig,
    /// The (first) camera: `camera:`, or `cameras[0]` without its name.
    pub camera: CameraConfig,
    /// Every camera when the file has `cameras:` (then `camera` is `cameras[0].camera`); empty
    /// for the contract's single `camera:`.
    pub cameras: Vec<NamedCameraConfig>,
    /// `tags:` (required): family, size, detector and pose-solver parameters.
    pub tags: TagsConfig,
    /// `robots:` (default none): tracked robots, published on `/tf` under their names; a tag
    /// that is no robot's is published as `tag<digits>:<id>`.
    pub robots: Vec<RobotConfig>,
    /// `balls:` (default: enabled, radius 0.07 m, the bundled model).
    pub balls: BallsConfig,
    /// `pipeline:` (default: queue depth 4).
    pub pipeline: PipelineConfig,
    /// `fusion:`: how several cameras' observations are joined; the defaults suit one camera.
    pub fusion: FusionConfig,
}

/// The file as written; [`Config`] is what it means.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    field: FieldConfig,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    camera: Option<CameraConfig>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    cameras: Vec<NamedCameraConfig>,
    tags: TagsConfig,
    #[serde(default)]
    robots: Vec<RobotConfig>,
    #[serde(default)]
    balls: BallsConfig,
    #[serde(default)]
    pipeline: PipelineConfig,
    #[serde(default)]
    fusion: FusionConfig,
}

impl TryFrom<ConfigFile> for Config {
    type Error = String;
    fn try_from(f: ConfigFile) -> Result<Self, String> {
        let camera = match (f.camera, f.cameras.first()) {
            (Some(c), None) => c,
            (None, Some(first)) => first.camera.clone(),
            (Some(_), Some(_)) => {
                return Err("camera and cameras: give one (cameras lists every camera)".into());
            }
            (None, None) => return Err("missing field `camera` (or a `cameras` list)".into()),
        };
        Ok(Config {
            field: f.field,
            camera,
            cameras: f.cameras,
            tags: f.tags,
            robots: f.robots,
            balls: f.balls,
            pipeline: f.pipeline,
            fusion: f.fusion,
        })
    }
}

impl From<Config> for ConfigFile {
    fn from(c: Config) -> Self {
        let single = c.cameras.is_empty();
        ConfigFile {
            field: c.field,
            camera: single.then_some(c.camera),
            cameras: c.cameras,
            tags: c.tags,
            robots: c.robots,
            balls: c.balls,
            pipeline: c.pipeline,
            fusion: c.fusion,
        }
    }
}

/// One entry of `cameras:`: a `camera:` section plus the camera's name (used in diagnostics and
/// logs; its frame is still `frame_id`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "NamedCameraFile", into = "NamedCameraFile")]
pub struct NamedCameraConfig {
    /// `cameras[i].name` (required): non-empty, no whitespace, unique among the cameras.
    pub name: String,
    /// The entry's other keys, exactly those of `camera:`.
    pub camera: CameraConfig,
}

/// `NamedCameraConfig` as written: the camera keys spelled out, because serde's `flatten` cannot
/// be combined with `deny_unknown_fields` and a typo must stay an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NamedCameraFile {
    name: String,
    #[serde(default = "default_image_topic")]
    image_topic: String,
    #[serde(default = "default_info_topic")]
    info_topic: String,
    #[serde(default = "default_camera_frame")]
    frame_id: String,
    pose_in_field: PoseConfig,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    calibration_file: Option<PathBuf>,
    #[serde(default)]
    undistort: UndistortConfig,
}

impl From<NamedCameraFile> for NamedCameraConfig {
    fn from(f: NamedCameraFile) -> Self {
        Self {
            name: f.name,
            camera: CameraConfig {
                image_topic: f.image_topic,
                info_topic: f.info_topic,
                frame_id: f.frame_id,
                pose_in_field: f.pose_in_field,
                calibration_file: f.calibration_file,
                undistort: f.undistort,
            },
        }
    }
}

impl From<NamedCameraConfig> for NamedCameraFile {
    fn from(c: NamedCameraConfig) -> Self {
        Self {
            name: c.name,
            image_topic: c.camera.image_topic,
            info_topic: c.camera.info_topic,
            frame_id: c.camera.frame_id,
            pose_in_field: c.camera.pose_in_field,
            calibration_file: c.camera.calibration_file,
            undistort: c.camera.undistort,
        }
    }
}

/// How the threaded runtime is wired (`skytrack-pipeline`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineConfig {
    /// Frames that may wait at each stage's input; bounds memory (each frame holds its pixels).
    /// 1..=64, default 4.
    pub queue_depth: usize,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self { queue_depth: 4 }
    }
}

/// How per-camera observations become the published state (`skytrack-fusion`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FusionConfig {
    /// Observations whose stamps differ by at most this many seconds are one moment (0: exact
    /// stamps, for triggered cameras; half a frame period for free-running ones). >= 0,
    /// default 0.
    pub join_tolerance_s: f64,
    /// Live only: a moment is published without a camera whose newest frame is this many
    /// seconds older than another camera's (a stalled camera must not stall the output).
    /// Must be > 0; default 0.5.
    pub camera_timeout_s: f64,
    /// Balls of different cameras within this distance (metres) are the same ball. > 0,
    /// default 0.3.
    pub ball_gate_m: f64,
    /// A fused ball number is forgotten after this many seconds without an observation. >= 0,
    /// default 1.0.
    pub ball_keep_s: f64,
    /// `fusion.smoothing:` (default off).
    pub smoothing: SmoothingConfig,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self {
            join_tolerance_s: 0.0,
            camera_timeout_s: 0.5,
            ball_gate_m: 0.3,
            ball_keep_s: 1.0,
            smoothing: SmoothingConfig::default(),
        }
    }
}

/// Per-robot constant-velocity smoothing; off by default because ground truth must not lag.
/// The filter is causal: the output at a stamp uses observations up to that stamp only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmoothingConfig {
    /// Default false: robots are published as measured in each moment.
    pub enabled: bool,
    /// Expected linear acceleration, m/s^2 (1 sigma): higher follows faster, smooths less.
    /// Must be > 0; default 3.0.
    pub acceleration_sigma: f64,
    /// Expected angular acceleration, rad/s^2 (1 sigma). > 0, default 10.0.
    pub angular_acceleration_sigma: f64,
    /// A track older than this (seconds) restarts from the next observation. > 0, default 0.5.
    pub reset_after_s: f64,
}

impl Default for SmoothingConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            acceleration_sigma: 3.0,
            angular_acceleration_sigma: 10.0,
            reset_after_s: 0.5,
        }
    }
}

/// One camera as the pipeline uses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraRef<'a> {
    /// `cameras[i].name`, or "camera" for the contract's single `camera:`.
    pub name: &'a str,
    /// The camera's keys (`camera:` or the list entry's).
    pub config: &'a CameraConfig,
}

/// Field dimensions in metres (the playing area, lines included).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldConfig {
    /// Extent along the field frame's x axis, metres, > 0; required.
    pub length: f64,
    /// Extent along the field frame's y axis, metres, > 0; required.
    pub width: f64,
}

/// `camera:` (or one `cameras:` entry): where a camera's images come from and where it hangs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Absolute ROS topic of the raw images (default `/camera/image_raw`);
    /// `<image_topic>/compressed` is read too.
    #[serde(default = "default_image_topic")]
    pub image_topic: String,
    /// Absolute ROS topic of the CameraInfo messages (default `/camera/camera_info`).
    #[serde(default = "default_info_topic")]
    pub info_topic: String,
    /// Name of the camera's optical frame on `/tf_static` and in outputs (default
    /// `ceiling_camera_optical`); unique among the cameras.
    #[serde(default = "default_camera_frame")]
    pub frame_id: String,
    /// `field_from_camera`: the pose of the camera optical frame in the field frame (required).
    pub pose_in_field: PoseConfig,
    /// A ROS camera_calibration YAML file, used instead of CameraInfo messages when given
    /// (relative paths are relative to the config file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration_file: Option<PathBuf>,
    /// `undistort:` (default: `points` mode).
    #[serde(default)]
    pub undistort: UndistortConfig,
}

impl CameraConfig {
    /// `<image_topic>/compressed`, where image_transport publishes the compressed images.
    pub fn compressed_topic(&self) -> String {
        skytrack_msgs::frames::topics::compressed(&self.image_topic)
    }
}

/// How images are undistorted before detection (see `skytrack-undistort`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct UndistortConfig {
    /// `points` (default) or `remap`.
    #[serde(default)]
    pub mode: UndistortModeConfig,
    /// Only for `remap`: 0 keeps only valid pixels, 1 keeps every source pixel. Within 0..=1,
    /// default 0.
    #[serde(default)]
    pub alpha: f64,
}

/// `undistort.mode`, written in lowercase: where the lens distortion is removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UndistortModeConfig {
    /// Detect on the raw image, undistort only the detected points (exact, no resampling).
    #[default]
    Points,
    /// Resample each image through a precomputed table, detect on the rectified image.
    Remap,
}

/// The file being checked, for the errors' origin.
struct Check<'a> {
    origin: &'a str,
}

impl Check<'_> {
    fn invalid(&self, key: &str, message: String) -> ConfigError {
        ConfigError::Invalid {
            origin: self.origin.into(),
            key: key.into(),
            message,
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<(), ConfigError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.invalid(key, format!("must be a positive number of metres, got {v}")))
        }
    }
}

/// Checks a pose from the file: finite numbers and a unit quaternion `[x, y, z, w]`.
fn validate_pose(pose: &PoseConfig, origin: &str, key: &str) -> Result<(), ConfigError> {
    let invalid = |message: String| ConfigError::Invalid {
        origin: origin.into(),
        key: key.into(),
        message,
    };
    if pose
        .translation
        .iter()
        .chain(pose.rotation.iter())
        .any(|v| !v.is_finite())
    {
        return Err(invalid("values must be finite numbers".into()));
    }
    let norm = pose.rotation.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(invalid(format!(
            "rotation {:?} is not a unit quaternion [x, y, z, w] (norm {norm:.6})",
            pose.rotation
        )));
    }
    Ok(())
}

/// One robot. The contract's form names a single tag (`tag_id`, `size`, `tag_to_robot`); robots
/// with several tags (a two-tag hat, a cube) list them under `tags` instead, and their pose is then
/// solved jointly from all visible corners.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Unique robot name, the robot's TF child frame: non-empty, no whitespace, not `field`.
    pub name: String,
    /// The contract's single tag, an id of `tags.family`; `None` when `tags` lists the tags.
    /// A tag is worn by one robot only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tag_id: Option<u32>,
    /// Overrides `tags.size` for this robot's tag (metres, > 0); only with `tag_id`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<f64>,
    /// The pose of the robot frame in the tag frame (identity when omitted). The contract's key
    /// is `tag_to_robot`; `tag_from_robot`, the name that says which way it maps, is read too.
    #[serde(
        default,
        rename = "tag_to_robot",
        alias = "tag_from_robot",
        skip_serializing_if = "Option::is_none"
    )]
    pub tag_from_robot: Option<PoseConfig>,
    /// Several tags, each with its own `tag_from_robot` (extension of the contract).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tags: Vec<RobotTagConfig>,
}

/// One tag of a multi-tag robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotTagConfig {
    /// Tag id of `tags.family`; worn by no other robot.
    pub id: u32,
    /// Overrides `tags.size` for this tag (metres, > 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<f64>,
    /// `tag_from_robot` for this tag (identity when omitted); key `tag_to_robot` or
    /// `tag_from_robot`.
    #[serde(
        default,
        rename = "tag_to_robot",
        alias = "tag_from_robot",
        skip_serializing_if = "Option::is_none"
    )]
    pub tag_from_robot: Option<PoseConfig>,
}

impl RobotConfig {
    /// The contract's single-tag robot.
    pub fn single(
        name: &str,
        tag_id: u32,
        size: Option<f64>,
        tag_from_robot: Option<PoseConfig>,
    ) -> Self {
        Self {
            name: name.into(),
            tag_id: Some(tag_id),
            size,
            tag_from_robot,
            tags: Vec::new(),
        }
    }

    /// Every tag of the robot as (id, size override, tag_from_robot).
    pub fn tag_list(&self) -> Vec<(u32, Option<f64>, PoseConfig)> {
        let mut out: Vec<_> = self
            .tag_id
            .map(|id| (id, self.size, self.tag_from_robot.unwrap_or_default()))
            .into_iter()
            .collect();
        out.extend(
            self.tags
                .iter()
                .map(|t| (t.id, t.size, t.tag_from_robot.unwrap_or_default())),
        );
        out
    }
}

/// `balls:`: the ball detector and tracker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BallsConfig {
    /// Ball radius in metres (> 0, default 0.07): balls are placed on the plane z = radius.
    #[serde(default = "default_ball_radius")]
    pub radius: f64,
    /// Path to an ONNX model; the bundled `models/ball.onnx` when omitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
    /// Run the ball detector at all (extension; a tag-only set-up saves the CPU). Default true.
    #[serde(default = "default_true")]
    pub enabled: bool,
    /// The whole frame is searched every this many frames (on the ball stage's worker thread);
    /// in between only crops around tracked balls are. Higher saves CPU, lower finds a ball that
    /// appears out of nowhere sooner. >= 1, default 8.
    #[serde(default = "default_full_frame_interval")]
    pub full_frame_interval: u32,
}

fn default_true() -> bool {
    true
}

fn default_full_frame_interval() -> u32 {
    8
}

impl Default for BallsConfig {
    fn default() -> Self {
        Self {
            radius: default_ball_radius(),
            model: None,
            enabled: true,
            full_frame_interval: default_full_frame_interval(),
        }
    }
}

fn default_image_topic() -> String {
    "/camera/image_raw".into()
}
fn default_info_topic() -> String {
    "/camera/camera_info".into()
}
fn default_camera_frame() -> String {
    "ceiling_camera_optical".into()
}
fn default_ball_radius() -> f64 {
    0.07
}

impl Config {
    /// Loads and validates a config file; relative paths inside it are resolved against its folder.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut config = Self::from_yaml(&text, &path.display().to_string())?;
        let base = path.parent().unwrap_or(Path::new("."));
        for camera in std::iter::once(&mut config.camera)
            .chain(config.cameras.iter_mut().map(|c| &mut c.camera))
        {
            if let Some(file) = &camera.calibration_file
                && file.is_relative()
            {
                camera.calibration_file = Some(base.join(file));
            }
        }
        if let Some(model) = &config.balls.model
            && model.is_relative()
        {
            config.balls.model = Some(base.join(model));
        }
        Ok(config)
    }

    /// Parses and validates YAML text; `origin` names it in errors.
    pub fn from_yaml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let config: Config = serde_yaml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.into(),
            message: describe_yaml_error(&e),
        })?;
        config.validate(origin)?;
        Ok(config)
    }

    /// The config as YAML in the contract's spelling (flat `tags` keys, `tag_to_robot`,
    /// `camera:` for one camera); [`Config::from_yaml`] reads it back unchanged.
    pub fn to_yaml(&self) -> String {
        // Serializing plain data structs to YAML cannot fail.
        serde_yaml::to_string(self).unwrap_or_default()
    }

    /// Every check; each step below covers one section and names the key it rejects.
    fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let check = Check { origin };
        self.validate_sizes(&check)?;
        self.validate_cameras(&check)?;
        self.validate_pipeline_and_fusion(&check)?;
        self.tags
            .validate()
            .map_err(|e| check.invalid(&e.key, format!("{}, got {}", e.reason, e.value)))?;
        self.validate_robots(&check)
    }

    /// Lengths in metres and the ball schedule.
    fn validate_sizes(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        check.positive("field.length", self.field.length)?;
        check.positive("field.width", self.field.width)?;
        check.positive("tags.size", self.tags.size)?;
        check.positive("balls.radius", self.balls.radius)?;
        if self.balls.full_frame_interval == 0 {
            return Err(check.invalid(
                "balls.full_frame_interval",
                "must be at least 1 (frames between whole-frame searches)".into(),
            ));
        }
        Ok(())
    }

    /// Poses, topics and undistortion of every camera; names, topics and frames unique.
    fn validate_cameras(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        let single = [("camera".to_string(), &self.camera)];
        let listed: Vec<(String, &CameraConfig)> = self
            .cameras
            .iter()
            .enumerate()
            .map(|(i, c)| (format!("cameras[{i}]"), &c.camera))
            .collect();
        let all: &[(String, &CameraConfig)] = if listed.is_empty() { &single } else { &listed };
        for (key, camera) in all {
            validate_pose(
                &camera.pose_in_field,
                check.origin,
                &format!("{key}.pose_in_field"),
            )?;
            for topic in [
                ("image_topic", &camera.image_topic),
                ("info_topic", &camera.info_topic),
            ] {
                if !topic.1.starts_with('/') || topic.1.contains(char::is_whitespace) {
                    return Err(check.invalid(
                        &format!("{key}.{}", topic.0),
                        format!("{:?} is not an absolute ROS topic name", topic.1),
                    ));
                }
            }
            if !(0.0..=1.0).contains(&camera.undistort.alpha) {
                return Err(check.invalid(
                    &format!("{key}.undistort.alpha"),
                    format!("must be within 0..1, got {}", camera.undistort.alpha),
                ));
            }
        }
        for (i, c) in self.cameras.iter().enumerate() {
            let key = format!("cameras[{i}]");
            if c.name.is_empty() || c.name.contains(char::is_whitespace) {
                return Err(check.invalid(
                    &format!("{key}.name"),
                    format!("{:?} is not a usable camera name", c.name),
                ));
            }
            for (j, earlier) in self.cameras[..i].iter().enumerate() {
                for (what, a, b) in [
                    ("name", &c.name, &earlier.name),
                    (
                        "image_topic",
                        &c.camera.image_topic,
                        &earlier.camera.image_topic,
                    ),
                    ("frame_id", &c.camera.frame_id, &earlier.camera.frame_id),
                ] {
                    if a == b {
                        return Err(check.invalid(
                            &format!("{key}.{what}"),
                            format!("{a:?} is already used by cameras[{j}]"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Queue depth, fusion and smoothing parameters.
    fn validate_pipeline_and_fusion(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        if self.pipeline.queue_depth == 0 || self.pipeline.queue_depth > 64 {
            return Err(check.invalid(
                "pipeline.queue_depth",
                format!("must be within 1..64, got {}", self.pipeline.queue_depth),
            ));
        }
        let f = &self.fusion;
        let s = &f.smoothing;
        for (key, v, zero_ok) in [
            ("fusion.join_tolerance_s", f.join_tolerance_s, true),
            ("fusion.camera_timeout_s", f.camera_timeout_s, false),
            ("fusion.ball_gate_m", f.ball_gate_m, false),
            ("fusion.ball_keep_s", f.ball_keep_s, true),
            (
                "fusion.smoothing.acceleration_sigma",
                s.acceleration_sigma,
                false,
            ),
            (
                "fusion.smoothing.angular_acceleration_sigma",
                s.angular_acceleration_sigma,
                false,
            ),
            ("fusion.smoothing.reset_after_s", s.reset_after_s, false),
        ] {
            if !(v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0))) {
                let want = if zero_ok { ">= 0" } else { "> 0" };
                return Err(check.invalid(key, format!("must be a number {want}, got {v}")));
            }
        }
        Ok(())
    }

    /// Names usable as frames and unique; one form of tag list; sizes, poses; each tag worn once.
    fn validate_robots(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        let mut worn: Vec<(u32, usize)> = Vec::new();
        for (i, robot) in self.robots.iter().enumerate() {
            let key = format!("robots[{i}]");
            if robot.name.is_empty()
                || robot.name.contains(char::is_whitespace)
                || robot.name == skytrack_msgs::frames::FIELD_FRAME
            {
                return Err(check.invalid(
                    &format!("{key}.name"),
                    format!("{:?} is not a usable frame name", robot.name),
                ));
            }
            if let Some(other) = self.robots[..i].iter().position(|r| r.name == robot.name) {
                return Err(check.invalid(
                    &format!("{key}.name"),
                    format!("{:?} is already used by robots[{other}]", robot.name),
                ));
            }
            match (robot.tag_id.is_some(), robot.tags.is_empty()) {
                (false, true) => {
                    return Err(check.invalid(&key, "needs a tag_id (or a list of tags)".into()));
                }
                (true, false) => {
                    return Err(check.invalid(&key, "has both tag_id and tags; use one".into()));
                }
                _ => {}
            }
            if robot.tag_id.is_none() && (robot.size.is_some() || robot.tag_from_robot.is_some()) {
                return Err(check.invalid(
                    &key,
                    "size and tag_to_robot go with tag_id; with tags, give them per tag".into(),
                ));
            }
            for (j, (id, size, pose)) in robot.tag_list().into_iter().enumerate() {
                let tag_key = if robot.tag_id.is_some() {
                    key.clone()
                } else {
                    format!("{key}.tags[{j}]")
                };
                if let Some(size) = size {
                    check.positive(&format!("{tag_key}.size"), size)?;
                }
                validate_pose(&pose, check.origin, &format!("{tag_key}.tag_to_robot"))?;
                let count = self.tags.family.code_count();
                if id >= count {
                    let id_key = if robot.tag_id.is_some() {
                        format!("{key}.tag_id")
                    } else {
                        format!("{tag_key}.id")
                    };
                    return Err(check.invalid(
                        &id_key,
                        format!("{id}: {} has ids 0..{count}", self.tags.family),
                    ));
                }
                if let Some(&(_, other)) = worn.iter().find(|(w, _)| *w == id) {
                    return Err(check.invalid(
                        &format!("{tag_key}.tag_id"),
                        format!(
                            "tag {id} is already worn by robots[{other}] ({})",
                            self.robots[other].name
                        ),
                    ));
                }
                worn.push((id, i));
            }
        }
        Ok(())
    }

    /// `field_from_camera` of the (first) camera as an isometry.
    pub fn field_from_camera(&self) -> Isometry3<f64> {
        self.camera.pose_in_field.isometry()
    }

    /// Every camera, in the order of the file (one, named "camera", for the contract's form).
    pub fn camera_list(&self) -> Vec<CameraRef<'_>> {
        if self.cameras.is_empty() {
            vec![CameraRef {
                name: "camera",
                config: &self.camera,
            }]
        } else {
            self.cameras
                .iter()
                .map(|c| CameraRef {
                    name: &c.name,
                    config: &c.camera,
                })
                .collect()
        }
    }
}

fn describe_yaml_error(e: &serde_yaml::Error) -> String {
    e.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    const CONTRACT_EXAMPLE: &str = r#"
field: {length: 9.0, width: 6.0}
camera:
  image_topic: /camera/image_raw
  info_topic: /camera/camera_info
  pose_in_field: {translation: [0.0, 0.0, 3.0], rotation: [1.0, 0.0, 0.0, 0.0]}
tags: {family: tag25h9, size: 0.176}
robots:
  - {name: robot_1, tag_id: 0}
  - name: robot_2
    tag_id: 5
    size: 0.16
    tag_to_robot: {translation: [0.0, 0.0, -0.05], rotation: [0.0, 0.0, 0.0, 1.0]}
balls: {radius: 0.07}
"#;

    #[test]
    fn contract_example_loads() {
        let c = Config::from_yaml(CONTRACT_EXAMPLE, "example").unwrap();
        assert_eq!(c.robots.len(), 2);
        assert_eq!(c.robots[1].size, Some(0.16));
        assert_eq!(c.tags.family, TagFamily::Tag25h9);
        let tags = c.robots[1].tag_list();
        assert_eq!(tags[0].0, 5);
        assert!((tags[0].2.translation[2] + 0.05).abs() < 1e-12);
        let renamed = CONTRACT_EXAMPLE.replace("tag_to_robot", "tag_from_robot");
        assert_eq!(Config::from_yaml(&renamed, "renamed").unwrap(), c);
        assert_eq!(c.camera.frame_id, "ceiling_camera_optical");
        // rotation [1,0,0,0] is 180 degrees about x: camera z (forward) points down the field's -z.
        let down = c.field_from_camera().rotation * nalgebra::Vector3::z();
        assert!((down - nalgebra::Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        let again = Config::from_yaml(&c.to_yaml(), "round trip").unwrap();
        assert_eq!(again, c);
    }

    #[test]
    fn unknown_key_is_named() {
        let text = CONTRACT_EXAMPLE.replace("tag_id: 5", "tag_id: 5\n    colour: red");
        let err = Config::from_yaml(&text, "bad.yaml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("colour") && err.contains("bad.yaml"), "{err}");
    }

    #[test]
    fn invalid_values_are_named() {
        let cases = [
            (
                CONTRACT_EXAMPLE.replace("length: 9.0", "length: -1"),
                "field.length",
            ),
            (
                CONTRACT_EXAMPLE.replace("[1.0, 0.0, 0.0, 0.0]", "[2.0, 0.0, 0.0, 0.0]"),
                "camera.pose_in_field",
            ),
            (
                CONTRACT_EXAMPLE.replace("tag_id: 5", "tag_id: 0"),
                "robots[1].tag_id",
            ),
            (
                CONTRACT_EXAMPLE.replace("name: robot_2", "name: robot_1"),
                "robots[1].name",
            ),
            (
                CONTRACT_EXAMPLE.replace("size: 0.16", "size: 0"),
                "robots[1].size",
            ),
            (
                CONTRACT_EXAMPLE.replace(
                    "balls: {radius: 0.07}",
                    "balls: {radius: 0.07, full_frame_interval: 0}",
                ),
                "balls.full_frame_interval",
            ),
            (
                CONTRACT_EXAMPLE.replace("image_topic: /camera/image_raw", "image_topic: camera"),
                "camera.image_topic",
            ),
        ];
        for (text, key) in cases {
            let err = Config::from_yaml(&text, "x.yaml").unwrap_err().to_string();
            assert!(err.contains(key), "expected {key} in: {err}");
        }
    }

    #[test]
    fn relative_paths_resolve_against_the_config_folder() {
        let dir = tempfile::tempdir().unwrap();
        let text = CONTRACT_EXAMPLE.replace(
            "balls: {radius: 0.07}",
            "balls: {radius: 0.07, model: m/ball.onnx}",
        );
        let path = dir.path().join("c.yaml");
        std::fs::write(&path, text).unwrap();
        let c = Config::load(&path).unwrap();
        assert_eq!(c.balls.model.unwrap(), dir.path().join("m/ball.onnx"));
        let missing = Config::load(&dir.path().join("nope.yaml"))
            .unwrap_err()
            .to_string();
        assert!(missing.contains("nope.yaml"), "{missing}");
    }
}

#[cfg(test)]
mod multi_tag_tests {
    use super::*;

    #[test]
    fn a_robot_tag_id_outside_the_family_is_refused_at_load() {
        let text = |robots: &str| {
            format!(
                "field: {{length: 9.0, width: 6.0}}
camera:
  pose_in_field: {{translation: [0.0, 0.0, 3.0], rotation: [1.0, 0.0, 0.0, 0.0]}}
tags: {{family: tag25h9, size: 0.1}}
robots:
{robots}"
            )
        };
        let e = Config::from_yaml(&text("  - {name: r, tag_id: 35}\n"), "r.yaml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("robots[0].tag_id") && e.contains("tag25h9 has ids 0..35"),
            "{e}"
        );
        let e = Config::from_yaml(
            &text("  - name: hat\n    tags: [{id: 1}, {id: 40}]\n"),
            "hat.yaml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("robots[0].tags[1].id"), "{e}");
        Config::from_yaml(&text("  - {name: r, tag_id: 34}\n"), "ok.yaml")
            .expect("34 is tag25h9's last id");
    }

    #[test]
    fn multi_tag_robot_loads_and_ids_stay_unique() {
        let text = r#"
field: {length: 9.0, width: 6.0}
camera:
  pose_in_field: {translation: [0.0, 0.0, 3.0], rotation: [1.0, 0.0, 0.0, 0.0]}
tags: {family: tag36h11, size: 0.1}
robots:
  - name: hat
    tags:
      - {id: 3, tag_to_robot: {translation: [0.0, 0.0, -0.5], rotation: [0.0, 0.0, 0.0, 1.0]}}
      - {id: 4, size: 0.08}
  - {name: solo, tag_id: 4}
"#;
        let err = Config::from_yaml(text, "hat.yaml").unwrap_err().to_string();
        assert!(err.contains("robots[1]") && err.contains("tag 4"), "{err}");
        let ok = Config::from_yaml(&text.replace("tag_id: 4", "tag_id: 5"), "hat.yaml").unwrap();
        let tags = ok.robots[0].tag_list();
        assert_eq!(tags.len(), 2);
        assert_eq!(tags[1].1, Some(0.08));
    }
}

#[cfg(test)]
mod camera_list_tests {
    use super::*;

    const TWO: &str = r#"
field: {length: 12.0, width: 9.0}
cameras:
  - name: left
    image_topic: /camera_left/image_raw
    info_topic: /camera_left/camera_info
    frame_id: ceiling_camera_left
    pose_in_field: {translation: [-2.25, 0.0, 4.0], rotation: [1.0, 0.0, 0.0, 0.0]}
  - name: right
    image_topic: /camera_right/image_raw
    info_topic: /camera_right/camera_info
    frame_id: ceiling_camera_right
    pose_in_field: {translation: [2.25, 0.0, 4.0], rotation: [1.0, 0.0, 0.0, 0.0]}
tags: {family: tag25h9, size: 0.176}
fusion: {join_tolerance_s: 0.02, smoothing: {enabled: true}}
pipeline: {queue_depth: 2}
"#;

    #[test]
    fn cameras_list_loads_and_first_is_camera() {
        let c = Config::from_yaml(TWO, "two.yaml").unwrap();
        let list = c.camera_list();
        assert_eq!(list.len(), 2);
        assert_eq!((list[0].name, list[1].name), ("left", "right"));
        assert_eq!(c.camera, c.cameras[0].camera);
        assert!((c.field_from_camera().translation.x + 2.25).abs() < 1e-12);
        assert!(c.fusion.smoothing.enabled && c.fusion.join_tolerance_s == 0.02);
        assert_eq!(c.pipeline.queue_depth, 2);
        let again = Config::from_yaml(&c.to_yaml(), "round trip").unwrap();
        assert_eq!(again, c);
        assert!(!c.to_yaml().contains("\ncamera:"), "{}", c.to_yaml());
    }

    #[test]
    fn single_camera_defaults() {
        let text = r#"
field: {length: 9.0, width: 6.0}
camera: {pose_in_field: {translation: [0.0, 0.0, 3.0], rotation: [1.0, 0.0, 0.0, 0.0]}}
tags: {family: tag25h9, size: 0.176}
"#;
        let c = Config::from_yaml(text, "one.yaml").unwrap();
        assert!(c.cameras.is_empty());
        assert_eq!(c.camera_list().len(), 1);
        assert_eq!(c.camera_list()[0].name, "camera");
        assert_eq!(c.fusion, FusionConfig::default());
        assert!(
            !c.fusion.smoothing.enabled,
            "smoothing must be off by default"
        );
        assert_eq!(c.pipeline.queue_depth, 4);
        let missing = Config::from_yaml(&text.replace("camera:", "kamera:"), "one.yaml")
            .unwrap_err()
            .to_string();
        assert!(missing.contains("kamera"), "{missing}");
    }

    #[test]
    fn camera_list_errors_name_the_key() {
        let cases = [
            (TWO.replace("name: right", "name: left"), "cameras[1].name"),
            (
                TWO.replace("/camera_right/image_raw", "/camera_left/image_raw"),
                "cameras[1].image_topic",
            ),
            (
                TWO.replace("ceiling_camera_right", "ceiling_camera_left"),
                "cameras[1].frame_id",
            ),
            (
                TWO.replace("[2.25, 0.0, 4.0], rotation: [1.0", "[2.25, 0.0, 4.0], rotation: [3.0"),
                "cameras[1].pose_in_field",
            ),
            (TWO.replace("queue_depth: 2", "queue_depth: 0"), "pipeline.queue_depth"),
            (
                TWO.replace("join_tolerance_s: 0.02", "join_tolerance_s: -1"),
                "fusion.join_tolerance_s",
            ),
            (TWO.replace("enabled: true", "enabled: true, lag: 1"), "lag"),
            (TWO.replace("name: right", "name: right\n    colour: red"), "colour"),
            (
                TWO.replace("field: {length: 12.0, width: 9.0}", "field: {length: 12.0, width: 9.0}\ncamera: {pose_in_field: {translation: [0.0, 0.0, 3.0], rotation: [1.0, 0.0, 0.0, 0.0]}}"),
                "camera and cameras",
            ),
        ];
        for (text, key) in cases {
            let err = Config::from_yaml(&text, "x.yaml").unwrap_err().to_string();
            assert!(err.contains(key), "expected {key} in: {err}");
        }
    }
}

#[cfg(test)]
mod example_file_tests {
    /// config/example.yaml documents every key: it must stay loadable.
    #[test]
    fn example_config_loads() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/example.yaml");
        let c = super::Config::load(&path).unwrap();
        assert_eq!(c.robots.len(), 3);
        assert_eq!(c.robots[2].tag_list().len(), 2);
    }
}
