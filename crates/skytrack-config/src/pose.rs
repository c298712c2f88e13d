//! Poses as the config writes them.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::tags::InvalidValue;

/// A rigid pose: translation in metres, rotation as a quaternion `[x, y, z, w]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    /// `[x, y, z]` in metres, in the parent frame.
    pub translation: [f64; 3],
    /// Quaternion `[x, y, z, w]` (w last); the loader requires unit norm within 1e-3.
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
    /// The pose as the file writes it; the inverse of [`PoseConfig::isometry`].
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

    /// The checked pose; `key` names the config key in the error.
    pub fn to_isometry(&self, key: &str) -> Result<Isometry3<f64>, InvalidValue> {
        let [x, y, z, w] = self.rotation;
        let n = Quaternion::new(w, x, y, z).norm();
        if !(n.is_finite() && n > 1e-9) || self.translation.iter().any(|v| !v.is_finite()) {
            return Err(InvalidValue {
                key: key.to_owned(),
                value: format!("{self:?}"),
                reason: "needs a finite translation and a non-zero quaternion".to_owned(),
            });
        }
        Ok(self.isometry())
    }
}
