//! The `tags:` section of the skytrack config and the robots' tag layout.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::{DetectorConfig, TagError, TagFamily};

/// `tags:` of the contract config plus detector and solver parameters, all with defaults
/// except `size`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TagsConfig {
    pub family: TagFamily,
    /// Edge of the black border square in metres (contract); per-robot tags may override it.
    pub size: f64,
    pub quad_decimate: f32,
    pub quad_sigma: f32,
    pub refine_edges: bool,
    pub decode_sharpening: f64,
    pub nthreads: u32,
    pub max_hamming: u32,
    pub min_decision_margin: f32,
    /// Tags that are not a robot's but are expected (all others are unconfigured).
    pub ids: Vec<u32>,
    /// Drop detections whose id is neither a robot's nor in `ids`.
    pub reject_unconfigured_ids: bool,
    /// Corner noise (pixels, 1 sigma) behind the covariance and the disambiguation costs.
    pub corner_sigma_px: f64,
    /// Prior on which way tags (and robot frames' z) face; `null` disables it.
    pub normal_prior: Option<NormalPrior>,
    /// How far (1 sigma, degrees) a tag or robot is expected to turn between processed frames.
    pub previous_pose_sigma_deg: f64,
    pub tracking: TrackingConfig,
    /// Re-fit the four border edges on the full-resolution image, in undistorted coordinates
    /// (`crate::subpixel`); lowers corner and pose error (docs/bench/tags-accuracy.md).
    pub refine_corners: bool,
}

impl Default for TagsConfig {
    fn default() -> Self {
        let d = DetectorConfig::default();
        Self {
            family: d.family,
            size: 0.0,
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

/// Tags on robot heads face roughly `direction_in_field`, within `sigma_deg` (1 sigma).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NormalPrior {
    pub direction_in_field: [f64; 3],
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
/// tags; scan the whole frame every `full_scan_interval` frames (and whenever a track is lost).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingConfig {
    pub enabled: bool,
    pub full_scan_interval: u32,
    /// Window margin around the predicted corners, in pixels: the prediction error plus the
    /// tag's white border and a few pixels of context (seeds from an older scan get more).
    pub window_margin_px: f64,
    /// [`crate::TagTracker`]: a whole-frame scan handed to the scanner thread at frame k seeds
    /// tracks at frame k + `scan_lag_frames`, waiting for it if it is not done, so the output
    /// depends on the frames alone, never on machine load (0: wait at once, no overlap).
    pub scan_lag_frames: u32,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            full_scan_interval: 10,
            window_margin_px: 24.0,
            scan_lag_frames: 3,
        }
    }
}

fn config_err(field: &str, value: impl ToString, reason: &str) -> TagError {
    TagError::Config {
        field: field.to_owned(),
        value: value.to_string(),
        reason: reason.to_owned(),
    }
}

impl TagsConfig {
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

    pub fn validate(&self) -> Result<(), TagError> {
        self.detector_config().validate()?;
        if !(self.size.is_finite() && self.size > 0.0) {
            return Err(config_err(
                "tags.size",
                self.size,
                "missing or not a positive length in metres",
            ));
        }
        let count = self.family.code_count();
        if let Some(id) = self.ids.iter().find(|&&id| id >= count) {
            return Err(config_err(
                "tags.ids",
                id,
                &format!("{} has ids 0..{count}", self.family),
            ));
        }
        if !(self.corner_sigma_px.is_finite() && self.corner_sigma_px > 0.0) {
            return Err(config_err(
                "tags.corner_sigma_px",
                self.corner_sigma_px,
                "must be > 0",
            ));
        }
        if !(self.previous_pose_sigma_deg.is_finite() && self.previous_pose_sigma_deg > 0.0) {
            return Err(config_err(
                "tags.previous_pose_sigma_deg",
                self.previous_pose_sigma_deg,
                "must be > 0",
            ));
        }
        if let Some(p) = &self.normal_prior {
            let n = Vector3::from(p.direction_in_field).norm();
            if !(n.is_finite() && n > 0.0) {
                return Err(config_err(
                    "tags.normal_prior.direction_in_field",
                    format!("{:?}", p.direction_in_field),
                    "must be a non-zero vector",
                ));
            }
            if !(p.sigma_deg.is_finite() && p.sigma_deg > 0.0) {
                return Err(config_err(
                    "tags.normal_prior.sigma_deg",
                    p.sigma_deg,
                    "must be > 0",
                ));
            }
        }
        let t = &self.tracking;
        if t.full_scan_interval == 0 {
            return Err(config_err(
                "tags.tracking.full_scan_interval",
                0,
                "must be >= 1",
            ));
        }
        if !(t.window_margin_px.is_finite() && t.window_margin_px >= 0.0) {
            return Err(config_err(
                "tags.tracking.window_margin_px",
                t.window_margin_px,
                "must be >= 0",
            ));
        }
        Ok(())
    }
}

/// A pose as the config writes it: translation in metres, quaternion x, y, z, w.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    pub translation: [f64; 3],
    pub rotation: [f64; 4],
}

impl Default for PoseConfig {
    fn default() -> Self {
        Self {
            translation: [0.0; 3],
            rotation: [0.0, 0.0, 0.0, 1.0],
        }
    }
}

impl PoseConfig {
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let t = iso.translation.vector;
        let q = iso.rotation.quaternion();
        Self {
            translation: [t.x, t.y, t.z],
            rotation: [q.i, q.j, q.k, q.w],
        }
    }

    /// The pose with its quaternion normalized; for values already validated (see
    /// [`PoseConfig::to_isometry`] for the checking version).
    pub fn isometry(&self) -> Isometry3<f64> {
        let [x, y, z, w] = self.rotation;
        let [tx, ty, tz] = self.translation;
        Isometry3::from_parts(
            Translation3::new(tx, ty, tz),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        )
    }

    /// `field` names the config key in the error.
    pub fn to_isometry(&self, field: &str) -> Result<Isometry3<f64>, TagError> {
        let [x, y, z, w] = self.rotation;
        let q = Quaternion::new(w, x, y, z);
        let n = q.norm();
        if !(n.is_finite() && n > 1e-9) || self.translation.iter().any(|v| !v.is_finite()) {
            return Err(config_err(
                field,
                format!("{self:?}"),
                "needs a finite translation and a non-zero quaternion",
            ));
        }
        Ok(Isometry3::from_parts(
            Translation3::new(
                self.translation[0],
                self.translation[1],
                self.translation[2],
            ),
            UnitQuaternion::from_quaternion(q),
        ))
    }
}

/// One tag on a robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotTagConfig {
    pub id: u32,
    /// Overrides `tags.size`.
    #[serde(default)]
    pub size: Option<f64>,
    /// Pose of the tag in the robot frame (identity when omitted).
    #[serde(default)]
    pub robot_from_tag: PoseConfig,
}

/// A robot and the tags it carries (e.g. a two-tag hat or a cube).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    pub name: String,
    pub tags: Vec<RobotTagConfig>,
}

impl RobotConfig {
    /// The contract's single-tag robot: `{name, tag_id, size, tag_to_robot}`, where
    /// `tag_to_robot` is the robot frame's pose in the tag frame.
    pub fn single(
        name: &str,
        tag_id: u32,
        size: Option<f64>,
        tag_to_robot: Isometry3<f64>,
    ) -> Self {
        let robot_from_tag = tag_to_robot.inverse();
        let q = robot_from_tag.rotation.into_inner();
        let t = robot_from_tag.translation.vector;
        Self {
            name: name.to_owned(),
            tags: vec![RobotTagConfig {
                id: tag_id,
                size,
                robot_from_tag: PoseConfig {
                    translation: [t.x, t.y, t.z],
                    rotation: [q.i, q.j, q.k, q.w],
                },
            }],
        }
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
    fn robot_with_two_tags_parses() {
        let y = "name: r1\ntags:\n  - {id: 3}\n  - {id: 4, size: 0.1, robot_from_tag: {translation: [-0.05, 0, 0], rotation: [0, 0, 1, 0]}}\n";
        let r: RobotConfig = serde_yaml::from_str(y).unwrap();
        assert_eq!(r.tags.len(), 2);
        let p = r.tags[1]
            .robot_from_tag
            .to_isometry("robots[0].tags[1].robot_from_tag")
            .unwrap();
        assert!((p.rotation.angle() - std::f64::consts::PI).abs() < 1e-12);
        let bad = PoseConfig {
            translation: [0.0; 3],
            rotation: [0.0; 4],
        };
        assert!(
            bad.to_isometry("x.robot_from_tag")
                .unwrap_err()
                .to_string()
                .contains("x.robot_from_tag")
        );
    }
}
