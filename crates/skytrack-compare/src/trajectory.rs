//! A stamped trajectory: the one representation every source is read into.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Poses of a body in a fixed frame (`frame_from_body`), ascending stamps in seconds.
///
/// Stamps are `f64` seconds, as evo keeps them, so that association decisions (nearest stamp,
/// `--t-max-diff`) are made on the same numbers evo sees.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// What it was read from, for messages and tables.
    pub name: String,
    /// Stamp of each pose (s); ascending once [`Self::sort`]ed.
    pub stamps: Vec<f64>,
    /// Maps body-frame points into the fixed frame, one per stamp (m).
    pub frame_from_body: Vec<Isometry3<f64>>,
    /// False when the source carries positions only (PointStamped): orientations are identity
    /// and relations that need them are refused.
    pub has_orientation: bool,
    /// Per pose, the row-major 6x6 covariance over (x, y, z, rotation about x, y, z) in the
    /// fixed frame, as ROS's PoseWithCovariance; None where the source gives none. As long as
    /// `stamps`.
    pub covariance: Vec<Option<[f64; 36]>>,
}

impl Trajectory {
    /// An empty trajectory with orientations.
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            stamps: Vec::new(),
            frame_from_body: Vec::new(),
            has_orientation: true,
            covariance: Vec::new(),
        }
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.stamps.len()
    }

    /// No pose at all.
    pub fn is_empty(&self) -> bool {
        self.stamps.is_empty()
    }

    /// Appends a pose at `stamp` (s) without re-sorting; call [`Self::sort`] after out-of-order
    /// pushes.
    pub fn push(&mut self, stamp: f64, pose: Isometry3<f64>) {
        self.push_with_covariance(stamp, pose, None);
    }

    /// [`Self::push`] with the pose's covariance (see [`Self::covariance`]).
    pub fn push_with_covariance(
        &mut self,
        stamp: f64,
        pose: Isometry3<f64>,
        covariance: Option<[f64; 36]>,
    ) {
        self.stamps.push(stamp);
        self.frame_from_body.push(pose);
        self.covariance.push(covariance);
    }

    /// Whether any pose carries a covariance.
    pub fn has_covariance(&self) -> bool {
        self.covariance.iter().any(Option::is_some)
    }

    /// Sorts by stamp (stable: messages with equal stamps keep their order).
    pub fn sort(&mut self) {
        let mut idx: Vec<usize> = (0..self.len()).collect();
        idx.sort_by(|&a, &b| self.stamps[a].total_cmp(&self.stamps[b]));
        self.stamps = idx.iter().map(|&i| self.stamps[i]).collect();
        self.frame_from_body = idx.iter().map(|&i| self.frame_from_body[i]).collect();
        self.covariance = idx.iter().map(|&i| self.covariance_at(i)).collect();
    }

    /// The covariance of pose `i` (None also past the end, for trajectories whose fields were
    /// filled by hand).
    pub fn covariance_at(&self, i: usize) -> Option<[f64; 36]> {
        self.covariance.get(i).copied().flatten()
    }

    /// The subset at `ids`, in that order.
    pub fn select(&self, ids: &[usize]) -> Self {
        Self {
            name: self.name.clone(),
            stamps: ids.iter().map(|&i| self.stamps[i]).collect(),
            frame_from_body: ids.iter().map(|&i| self.frame_from_body[i]).collect(),
            has_orientation: self.has_orientation,
            covariance: ids.iter().map(|&i| self.covariance_at(i)).collect(),
        }
    }

    /// The body's origin in the fixed frame at each stamp (m).
    pub fn positions(&self) -> Vec<Vector3<f64>> {
        self.frame_from_body
            .iter()
            .map(|p| p.translation.vector)
            .collect()
    }

    /// Path length: the sum of distances between consecutive positions.
    pub fn path_length(&self) -> f64 {
        self.frame_from_body
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .sum()
    }
}

/// A pose from a translation and a quaternion in ROS order (x, y, z, w), normalised; `None` for
/// a non-finite value or a zero quaternion (the message is skipped, never guessed).
pub fn pose_from_parts(t: [f64; 3], q_xyzw: [f64; 4]) -> Option<Isometry3<f64>> {
    let [x, y, z, w] = q_xyzw;
    let q = nalgebra::Quaternion::new(w, x, y, z);
    let n = q.norm();
    if !(n.is_finite() && n > 1e-12 && t.iter().all(|v| v.is_finite())) {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}
