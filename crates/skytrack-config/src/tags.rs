//! The `tags:` section (`docs/CONTRACT.md`, "Config"): the tag family, the detector's parameters
//! and the pose solver's priors.
//!
//! The schema lives here, not in the tag stage, so that reading a config never builds the
//! AprilTag C library. The family's facts the schema needs (code count, minimum Hamming distance,
//! border width) are a table here; `skytrack-tags` checks the table against the C library's own
//! family objects in a test.

use std::fmt;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A config value the stage it is meant for cannot work with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key} = {value}: {reason}")]
pub struct InvalidValue {
    /// The key's full path, e.g. `tags.max_hamming`.
    pub key: String,
    /// The rejected value as written by `Display`/`Debug`.
    pub value: String,
    /// What the value must be, e.g. "must be a number >= 1".
    pub reason: String,
}

fn invalid(key: &str, value: impl ToString, reason: &str) -> InvalidValue {
    InvalidValue {
        key: key.to_owned(),
        value: value.to_string(),
        reason: reason.to_owned(),
    }
}

/// A family name the AprilTag 3 C library does not ship.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown tag family {name:?}; known: {known}")]
pub struct UnknownTagFamily {
    /// The family name as given.
    pub name: String,
    /// Every known name, comma-separated, for the message.
    pub known: String,
}

/// The tag families the AprilTag 3 C library ships.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum TagFamily {
    /// `tag16h5`: 30 codes, minimum distance 5; prone to false positives.
    Tag16h5,
    /// `tag25h9`: 35 codes, minimum distance 9.
    Tag25h9,
    /// `tag36h11`: 587 codes, minimum distance 11; the default.
    Tag36h11,
    /// `tagCircle21h7`: 38 codes, minimum distance 7.
    TagCircle21h7,
    /// `tagCircle49h12`: 65535 codes, minimum distance 12.
    TagCircle49h12,
    /// `tagStandard41h12`: 2115 codes, minimum distance 12.
    TagStandard41h12,
    /// `tagStandard52h13`: 48714 codes, minimum distance 13.
    TagStandard52h13,
    /// `tagCustom48h12`: 42211 codes, minimum distance 12.
    TagCustom48h12,
}

/// (name, number of codes, minimum Hamming distance, cells along the black border square), as
/// the C library's family objects hold them.
struct FamilyFacts {
    name: &'static str,
    code_count: u32,
    min_hamming: u32,
    width_at_border: u32,
}

impl TagFamily {
    /// Every family, in the order the C library's README lists them.
    pub const ALL: [TagFamily; 8] = [
        TagFamily::Tag16h5,
        TagFamily::Tag25h9,
        TagFamily::Tag36h11,
        TagFamily::TagCircle21h7,
        TagFamily::TagCircle49h12,
        TagFamily::TagStandard41h12,
        TagFamily::TagStandard52h13,
        TagFamily::TagCustom48h12,
    ];

    fn facts(&self) -> FamilyFacts {
        let (name, code_count, min_hamming, width_at_border) = match self {
            TagFamily::Tag16h5 => ("tag16h5", 30, 5, 6),
            TagFamily::Tag25h9 => ("tag25h9", 35, 9, 7),
            TagFamily::Tag36h11 => ("tag36h11", 587, 11, 8),
            TagFamily::TagCircle21h7 => ("tagCircle21h7", 38, 7, 5),
            TagFamily::TagCircle49h12 => ("tagCircle49h12", 65535, 12, 5),
            TagFamily::TagStandard41h12 => ("tagStandard41h12", 2115, 12, 5),
            TagFamily::TagStandard52h13 => ("tagStandard52h13", 48714, 13, 6),
            TagFamily::TagCustom48h12 => ("tagCustom48h12", 42211, 12, 6),
        };
        FamilyFacts {
            name,
            code_count,
            min_hamming,
            width_at_border,
        }
    }

    /// Parses the C library's family name (`"tag36h11"`); case-sensitive like apriltag_ros.
    pub fn from_name(name: &str) -> Result<Self, UnknownTagFamily> {
        Self::ALL
            .into_iter()
            .find(|f| f.name() == name)
            .ok_or_else(|| UnknownTagFamily {
                name: name.to_owned(),
                known: Self::ALL.map(|f| f.name()).join(", "),
            })
    }

    /// The C library's name of the family, also used in `/tf` child frames (`tag36h11:7`).
    pub fn name(&self) -> &'static str {
        self.facts().name
    }

    /// The digits of the name as apriltag_ros uses them in frame names ("36h11").
    pub fn digits(&self) -> &'static str {
        let name = self.name();
        let start = name.find(|c: char| c.is_ascii_digit()).unwrap_or(0);
        &name[start..]
    }

    /// Number of codes (valid ids are `0..code_count()`).
    pub fn code_count(&self) -> u32 {
        self.facts().code_count
    }

    /// Minimum Hamming distance between codes, the `h` of the name.
    pub fn min_hamming(&self) -> u32 {
        self.facts().min_hamming
    }

    /// Cells along the edge of the black border square: the contract's tag size spans these.
    pub fn width_at_border(&self) -> u32 {
        self.facts().width_at_border
    }
}

impl fmt::Display for TagFamily {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TagFamily {
    type Err = UnknownTagFamily;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s)
    }
}

impl TryFrom<String> for TagFamily {
    type Error = UnknownTagFamily;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        Self::from_name(&s)
    }
}

impl From<TagFamily> for String {
    fn from(f: TagFamily) -> String {
        f.name().to_owned()
    }
}

/// Which detector finds the tags' quads and decodes them (`tags.detector.backend`). One today;
/// the seam exists so that a faster detector can be chosen by config and measured beside it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectorBackend {
    /// The AprilTag 3 C library (`apriltag-sys`).
    #[default]
    Apriltag3,
}

/// Parameters of the C detector plus our acceptance filter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// The one family decoded (default `tag36h11`).
    pub family: TagFamily,
    /// Quad detection on an image decimated by this factor (1 = full resolution). Decoding and
    /// edge refinement always use the full-resolution image. >= 1, default 2.0.
    pub quad_decimate: f32,
    /// Gaussian blur (positive) or sharpening (negative) before quad detection, in pixels.
    /// Within -10..=10, default 0.
    pub quad_sigma: f32,
    /// Snap quad edges to strong gradients; cheap and needed for sub-pixel corners at decimate > 1.
    /// Default true.
    pub refine_edges: bool,
    /// Sharpening of the sampled bits before decoding (helps small tags). >= 0, default 0.25.
    pub decode_sharpening: f64,
    /// Worker threads of the C detector, 1..=64, default 1.
    pub nthreads: u32,
    /// Bit errors the decoder corrects (at most 3 and at most (h - 1) / 2 of the family; each
    /// more costs memory and false positives). Default 1.
    pub max_hamming: u32,
    /// Detections whose decision margin is below this are dropped: true tags in our scenes are above
    /// 100, false tag16h5 reports below 25. >= 0, default 40.
    pub min_decision_margin: f32,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            family: TagFamily::Tag36h11,
            quad_decimate: 2.0,
            quad_sigma: 0.0,
            refine_edges: true,
            decode_sharpening: 0.25,
            nthreads: 1,
            max_hamming: 1,
            min_decision_margin: 40.0,
        }
    }
}

impl DetectorConfig {
    /// Checks every value the C library would misbehave on; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        if !(self.quad_decimate.is_finite() && self.quad_decimate >= 1.0) {
            return Err(invalid(
                "tags.quad_decimate",
                self.quad_decimate,
                "must be a number >= 1",
            ));
        }
        if !(self.quad_sigma.is_finite() && self.quad_sigma.abs() <= 10.0) {
            return Err(invalid(
                "tags.quad_sigma",
                self.quad_sigma,
                "must be a number in [-10, 10]",
            ));
        }
        if !(self.decode_sharpening.is_finite() && self.decode_sharpening >= 0.0) {
            return Err(invalid(
                "tags.decode_sharpening",
                self.decode_sharpening,
                "must be a number >= 0",
            ));
        }
        if !(1..=64).contains(&self.nthreads) {
            return Err(invalid("tags.nthreads", self.nthreads, "must be in 1..=64"));
        }
        let max_bits = 3.min(self.family.min_hamming().saturating_sub(1) / 2);
        if self.max_hamming > max_bits {
            return Err(invalid(
                "tags.max_hamming",
                self.max_hamming,
                &format!(
                    "{} with minimum distance {} corrects at most {max_bits} bits",
                    self.family,
                    self.family.min_hamming()
                ),
            ));
        }
        if !(self.min_decision_margin.is_finite() && self.min_decision_margin >= 0.0) {
            return Err(invalid(
                "tags.min_decision_margin",
                self.min_decision_margin,
                "must be a number >= 0",
            ));
        }
        Ok(())
    }
}

/// `tags:` of the contract config plus detector and solver parameters, all with defaults
/// except `size`.
///
/// The detector's parameters may be written flat (`tags.quad_decimate`, as the contract's first
/// configs did) or in a `tags.detector:` section beside the backend's name; a key given in both
/// places is an error. The file is always written flat, so older readers keep working.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TagsFile", into = "TagsFile")]
pub struct TagsConfig {
    /// The one family detected (default `tag36h11`); robots' ids are ids of this family.
    pub family: TagFamily,
    /// Edge of the black border square in metres (contract); per-robot tags may override it.
    /// Required, > 0.
    pub size: f64,
    /// `tags.detector.backend` (default `apriltag3`).
    pub backend: DetectorBackend,
    /// As [`DetectorConfig::quad_decimate`]; default 2.0.
    pub quad_decimate: f32,
    /// As [`DetectorConfig::quad_sigma`]; default 0.
    pub quad_sigma: f32,
    /// As [`DetectorConfig::refine_edges`]; default true.
    pub refine_edges: bool,
    /// As [`DetectorConfig::decode_sharpening`]; default 0.25.
    pub decode_sharpening: f64,
    /// As [`DetectorConfig::nthreads`]; default 1 (tracking windows always run on 1).
    pub nthreads: u32,
    /// As [`DetectorConfig::max_hamming`]; default 1.
    pub max_hamming: u32,
    /// As [`DetectorConfig::min_decision_margin`]; default 40.
    pub min_decision_margin: f32,
    /// Tags that are not a robot's but are expected (all others are unconfigured). Each below
    /// the family's code count; default empty.
    pub ids: Vec<u32>,
    /// Drop detections whose id is neither a robot's nor in `ids`. Default false (the
    /// contract's behaviour: every tag of the family is published).
    pub reject_unconfigured_ids: bool,
    /// Corner noise (pixels, 1 sigma) behind the covariance and the disambiguation costs.
    /// Must be > 0; default 0.2.
    pub corner_sigma_px: f64,
    /// Prior on which way tags (and robot frames' z) face; `null` disables it. Default: up,
    /// 30 degrees.
    pub normal_prior: Option<NormalPrior>,
    /// How far (1 sigma, degrees) a tag or robot is expected to turn between processed frames.
    /// Must be > 0; default 20.
    pub previous_pose_sigma_deg: f64,
    /// `tags.tracking:` windowed detection around predicted tags (default off).
    pub tracking: TrackingConfig,
    /// Re-fit the four border edges on the full-resolution image, in undistorted coordinates
    /// (the tag stage's `subpixel` module); lowers corner and pose error. Default true.
    pub refine_corners: bool,
}

impl Default for TagsConfig {
    fn default() -> Self {
        let d = DetectorConfig::default();
        Self {
            family: d.family,
            size: 0.0,
            backend: DetectorBackend::default(),
            quad_decimate: d.quad_decimate,
            quad_sigma: d.quad_sigma,
            refine_edges: d.refine_edges,
            decode_sharpening: d.decode_sharpening,
            nthreads: d.nthreads,
            max_hamming: d.max_hamming,
            min_decision_margin: d.min_decision_margin,
            ids: Vec::new(),
            reject_unconfigured_ids: false,
            corner_sigma_px: 0.2,
            normal_prior: Some(NormalPrior::default()),
            previous_pose_sigma_deg: 20.0,
            tracking: TrackingConfig::default(),
            refine_corners: true,
        }
    }
}

/// `tags.detector:`: the backend and, optionally, its parameters (instead of the flat keys).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct DetectorSection {
    backend: DetectorBackend,
    #[serde(skip_serializing_if = "Option::is_none")]
    quad_decimate: Option<f32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    quad_sigma: Option<f32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    refine_edges: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    decode_sharpening: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    nthreads: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_hamming: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    min_decision_margin: Option<f32>,
}

/// `tags:` as written. Field order is the order the file is written in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct TagsFile {
    family: TagFamily,
    size: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    detector: Option<DetectorSection>,
    quad_decimate: Option<f32>,
    quad_sigma: Option<f32>,
    refine_edges: Option<bool>,
    decode_sharpening: Option<f64>,
    nthreads: Option<u32>,
    max_hamming: Option<u32>,
    min_decision_margin: Option<f32>,
    ids: Vec<u32>,
    reject_unconfigured_ids: bool,
    corner_sigma_px: f64,
    normal_prior: Option<NormalPrior>,
    previous_pose_sigma_deg: f64,
    tracking: TrackingConfig,
    refine_corners: bool,
}

impl Default for TagsFile {
    fn default() -> Self {
        let d = TagsConfig::default();
        Self {
            family: d.family,
            size: d.size,
            detector: None,
            quad_decimate: None,
            quad_sigma: None,
            refine_edges: None,
            decode_sharpening: None,
            nthreads: None,
            max_hamming: None,
            min_decision_margin: None,
            ids: d.ids,
            reject_unconfigured_ids: d.reject_unconfigured_ids,
            corner_sigma_px: d.corner_sigma_px,
            normal_prior: d.normal_prior,
            previous_pose_sigma_deg: d.previous_pose_sigma_deg,
            tracking: d.tracking,
            refine_corners: d.refine_corners,
        }
    }
}

/// The one value of a detector key given flat, in `tags.detector:`, or neither (the default).
fn one_of<T: Copy>(
    key: &str,
    flat: Option<T>,
    section: Option<T>,
    default: T,
) -> Result<T, String> {
    match (flat, section) {
        (Some(_), Some(_)) => Err(format!(
            "tags.{key} and tags.detector.{key} are both given; use one"
        )),
        (Some(v), None) | (None, Some(v)) => Ok(v),
        (None, None) => Ok(default),
    }
}

impl TryFrom<TagsFile> for TagsConfig {
    type Error = String;
    fn try_from(f: TagsFile) -> Result<Self, String> {
        let d = DetectorConfig::default();
        let s = f.detector.unwrap_or_default();
        Ok(Self {
            family: f.family,
            size: f.size,
            backend: s.backend,
            quad_decimate: one_of(
                "quad_decimate",
                f.quad_decimate,
                s.quad_decimate,
                d.quad_decimate,
            )?,
            quad_sigma: one_of("quad_sigma", f.quad_sigma, s.quad_sigma, d.quad_sigma)?,
            refine_edges: one_of(
                "refine_edges",
                f.refine_edges,
                s.refine_edges,
                d.refine_edges,
            )?,
            decode_sharpening: one_of(
                "decode_sharpening",
                f.decode_sharpening,
                s.decode_sharpening,
                d.decode_sharpening,
            )?,
            nthreads: one_of("nthreads", f.nthreads, s.nthreads, d.nthreads)?,
            max_hamming: one_of("max_hamming", f.max_hamming, s.max_hamming, d.max_hamming)?,
            min_decision_margin: one_of(
                "min_decision_margin",
                f.min_decision_margin,
                s.min_decision_margin,
                d.min_decision_margin,
            )?,
            ids: f.ids,
            reject_unconfigured_ids: f.reject_unconfigured_ids,
            corner_sigma_px: f.corner_sigma_px,
            normal_prior: f.normal_prior,
            previous_pose_sigma_deg: f.previous_pose_sigma_deg,
            tracking: f.tracking,
            refine_corners: f.refine_corners,
        })
    }
}

impl From<TagsConfig> for TagsFile {
    fn from(c: TagsConfig) -> Self {
        let detector = (c.backend != DetectorBackend::default()).then(|| DetectorSection {
            backend: c.backend,
            ..DetectorSection::default()
        });
        Self {
            family: c.family,
            size: c.size,
            detector,
            quad_decimate: Some(c.quad_decimate),
            quad_sigma: Some(c.quad_sigma),
            refine_edges: Some(c.refine_edges),
            decode_sharpening: Some(c.decode_sharpening),
            nthreads: Some(c.nthreads),
            max_hamming: Some(c.max_hamming),
            min_decision_margin: Some(c.min_decision_margin),
            ids: c.ids,
            reject_unconfigured_ids: c.reject_unconfigured_ids,
            corner_sigma_px: c.corner_sigma_px,
            normal_prior: c.normal_prior,
            previous_pose_sigma_deg: c.previous_pose_sigma_deg,
            tracking: c.tracking,
            refine_corners: c.refine_corners,
        }
    }
}

/// Tags on robot heads face roughly `direction_in_field`, within `sigma_deg` (1 sigma).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NormalPrior {
    /// Expected facing direction in the field frame; any non-zero length. Default `[0, 0, 1]`
    /// (up).
    pub direction_in_field: [f64; 3],
    /// Allowed deviation from it, degrees (1 sigma), > 0; default 30.
    pub sigma_deg: f64,
}

impl Default for NormalPrior {
    fn default() -> Self {
        Self {
            direction_in_field: [0.0, 0.0, 1.0],
            sigma_deg: 30.0,
        }
    }
}

/// Tracking mode: every frame, detect at full resolution only in windows around the predicted
/// tags; search the whole frame every `full_scan_interval` frames (and whenever a track is lost).
///
/// The YAML key stays the contract's `full_scan_interval`; `full_frame_interval`, the name
/// `balls.full_frame_interval` uses for the same idea, is read too, and is the Rust field's name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingConfig {
    /// Default false: every frame is searched whole.
    pub enabled: bool,
    /// Key `full_scan_interval` (also read as `full_frame_interval`): frames between
    /// whole-frame scans, >= 1, default 10.
    #[serde(rename = "full_scan_interval", alias = "full_frame_interval")]
    pub full_frame_interval: u32,
    /// Window margin around the predicted corners, in pixels: the prediction error plus the
    /// tag's white border and a few pixels of context (seeds from an older scan get more).
    /// Must be >= 0; default 24.
    pub window_margin_px: f64,
    /// The tag tracker: a whole-frame scan handed to the scanner thread at frame k seeds
    /// tracks at frame k + `scan_lag_frames`, waiting for it if it is not done, so the output
    /// depends on the frames alone, never on machine load (0: wait at once, no overlap).
    /// Default 3.
    pub scan_lag_frames: u32,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            full_frame_interval: 10,
            window_margin_px: 24.0,
            scan_lag_frames: 3,
        }
    }
}

impl TagsConfig {
    /// The detector's share of the section.
    pub fn detector_config(&self) -> DetectorConfig {
        DetectorConfig {
            family: self.family,
            quad_decimate: self.quad_decimate,
            quad_sigma: self.quad_sigma,
            refine_edges: self.refine_edges,
            decode_sharpening: self.decode_sharpening,
            nthreads: self.nthreads,
            max_hamming: self.max_hamming,
            min_decision_margin: self.min_decision_margin,
        }
    }

    /// Checks every value; the error names the key (`tags.…`).
    pub fn validate(&self) -> Result<(), InvalidValue> {
        self.detector_config().validate()?;
        let positive = |key: &str, v: f64, reason: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(key, v, reason))
            }
        };
        positive(
            "tags.size",
            self.size,
            "missing or not a positive length in metres",
        )?;
        let count = self.family.code_count();
        if let Some(id) = self.ids.iter().find(|&&id| id >= count) {
            return Err(invalid(
                "tags.ids",
                id,
                &format!("{} has ids 0..{count}", self.family),
            ));
        }
        positive("tags.corner_sigma_px", self.corner_sigma_px, "must be > 0")?;
        positive(
            "tags.previous_pose_sigma_deg",
            self.previous_pose_sigma_deg,
            "must be > 0",
        )?;
        if let Some(p) = &self.normal_prior {
            let n = Vector3::from(p.direction_in_field).norm();
            if !(n.is_finite() && n > 0.0) {
                return Err(invalid(
                    "tags.normal_prior.direction_in_field",
                    format!("{:?}", p.direction_in_field),
                    "must be a non-zero vector",
                ));
            }
            positive("tags.normal_prior.sigma_deg", p.sigma_deg, "must be > 0")?;
        }
        let t = &self.tracking;
        if t.full_frame_interval == 0 {
            return Err(invalid(
                "tags.tracking.full_scan_interval",
                0,
                "must be >= 1",
            ));
        }
        if !(t.window_margin_px.is_finite() && t.window_margin_px >= 0.0) {
            return Err(invalid(
                "tags.tracking.window_margin_px",
                t.window_margin_px,
                "must be >= 0",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contract_example_parses_with_defaults() {
        let c: TagsConfig = serde_yaml::from_str("{family: tag25h9, size: 0.176}").unwrap();
        assert_eq!(c.family, TagFamily::Tag25h9);
        assert_eq!(c.size, 0.176);
        assert_eq!(c.min_decision_margin, 40.0);
        assert_eq!(c.backend, DetectorBackend::Apriltag3);
        c.validate().unwrap();
    }

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let e = serde_yaml::from_str::<TagsConfig>("{size: 0.1, quad_decimat: 2}")
            .unwrap_err()
            .to_string();
        assert!(e.contains("quad_decimat"), "{e}");
        let e = serde_yaml::from_str::<TagsConfig>("{size: 0.1, tracking: {enable: true}}")
            .unwrap_err()
            .to_string();
        assert!(e.contains("enable"), "{e}");
        let c: TagsConfig =
            serde_yaml::from_str("{family: tag16h5, size: 0.1, max_hamming: 3}").unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("tags.max_hamming") && e.contains("tag16h5"),
            "{e}"
        );
        let e = TagsConfig::default().validate().unwrap_err().to_string();
        assert!(e.contains("tags.size"), "{e}");
        let c: TagsConfig = serde_yaml::from_str("{size: 0.1, ids: [587]}").unwrap();
        assert!(c.validate().unwrap_err().to_string().contains("tags.ids"));
    }

    #[test]
    fn detector_keys_are_read_flat_or_from_the_detector_section_never_both() {
        let flat: TagsConfig = serde_yaml::from_str("{size: 0.1, quad_decimate: 1.5}").unwrap();
        let section: TagsConfig =
            serde_yaml::from_str("{size: 0.1, detector: {backend: apriltag3, quad_decimate: 1.5}}")
                .unwrap();
        assert_eq!(flat, section);
        assert_eq!(flat.quad_decimate, 1.5);
        let e = serde_yaml::from_str::<TagsConfig>(
            "{size: 0.1, quad_decimate: 1.5, detector: {quad_decimate: 2}}",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("tags.quad_decimate") && e.contains("tags.detector.quad_decimate"),
            "{e}"
        );
        let e = serde_yaml::from_str::<TagsConfig>("{size: 0.1, detector: {backend: fast}}")
            .unwrap_err()
            .to_string();
        assert!(e.contains("fast") && e.contains("apriltag3"), "{e}");
    }

    #[test]
    fn written_flat_and_read_back_the_same() {
        let c: TagsConfig = serde_yaml::from_str(
            "{size: 0.1, detector: {nthreads: 2}, tracking: {full_frame_interval: 4}}",
        )
        .unwrap();
        assert_eq!(c.tracking.full_frame_interval, 4);
        let text = serde_yaml::to_string(&c).unwrap();
        assert!(
            !text.contains("detector") && text.contains("nthreads: 2"),
            "{text}"
        );
        assert!(text.contains("full_scan_interval: 4"), "{text}");
        let back: TagsConfig = serde_yaml::from_str(&text).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn family_names_round_trip_and_unknown_is_named() {
        for f in TagFamily::ALL {
            assert_eq!(TagFamily::from_name(f.name()).unwrap(), f);
        }
        let err = TagFamily::from_name("tag36h12").unwrap_err().to_string();
        assert!(
            err.contains("tag36h12") && err.contains("tag36h11"),
            "{err}"
        );
        assert_eq!(TagFamily::Tag36h11.digits(), "36h11");
        assert_eq!(TagFamily::TagStandard41h12.digits(), "41h12");
    }
}
