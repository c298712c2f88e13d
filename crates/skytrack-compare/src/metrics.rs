//! APE and RPE with evo's definitions.
//!
//! APE: for each pair the error pose `E_i = truth_i⁻¹ · estimate_i`. RPE: for each index pair
//! `(i, j)`, `E_ij = (truth_i⁻¹ truth_j)⁻¹ · (estimate_i⁻¹ estimate_j)`. A pose relation turns
//! `E` into one number.

use nalgebra::{Isometry3, Matrix3, Matrix4, Vector3};
use serde::Serialize;

use crate::error::CompareError;

/// How an error pose becomes a number; names as evo's `--pose_relation`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseRelation {
    /// `‖E - I‖_F` of the 4x4 matrix.
    Full,
    /// `‖t_E‖`.
    TransPart,
    /// `‖R_E - I‖_F`.
    RotPart,
    /// The rotation angle of `R_E`, degrees, in [0, 180].
    AngleDeg,
    /// The same in radians.
    AngleRad,
    /// APE: the distance between the positions. RPE: `|‖Δp_est‖ - ‖Δp_truth‖|`, the difference
    /// of the distances travelled (what evo computes).
    PointDistance,
    /// Not evo's: the heading (yaw about field z) difference, wrapped to [0, 180] degrees; the
    /// number a robot's planar localisation is judged by.
    YawDeg,
}

impl PoseRelation {
    /// Every relation, in the order an unknown-relation error lists them.
    pub const ALL: [Self; 7] = [
        Self::Full,
        Self::TransPart,
        Self::RotPart,
        Self::AngleDeg,
        Self::AngleRad,
        Self::PointDistance,
        Self::YawDeg,
    ];

    /// evo's `--pose_relation` spelling (`yaw_deg` is ours); the key in the report's JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::Full => "full",
            Self::TransPart => "trans_part",
            Self::RotPart => "rot_part",
            Self::AngleDeg => "angle_deg",
            Self::AngleRad => "angle_rad",
            Self::PointDistance => "point_distance",
            Self::YawDeg => "yaw_deg",
        }
    }

    /// The relation of a [`Self::name`]; an unknown one is [`CompareError::Invalid`] listing all.
    pub fn parse(s: &str) -> Result<Self, CompareError> {
        Self::ALL
            .into_iter()
            .find(|r| r.name() == s)
            .ok_or_else(|| {
                CompareError::Invalid(format!(
                    "unknown pose relation {s:?} (one of: {})",
                    Self::ALL.map(Self::name).join(", ")
                ))
            })
    }

    /// Whether the number depends on orientations (refused for position-only sources).
    pub fn needs_orientation(self) -> bool {
        !matches!(self, Self::TransPart | Self::PointDistance)
    }

    /// Unit of the errors: `m`, `deg`, `rad`, or empty for the unitless matrix norms.
    pub fn unit(self) -> &'static str {
        match self {
            Self::TransPart | Self::PointDistance => "m",
            Self::AngleDeg | Self::YawDeg => "deg",
            Self::AngleRad => "rad",
            Self::Full | Self::RotPart => "",
        }
    }
}

/// The rotation angle in radians, from the quaternion with `atan2` (accurate near zero, where
/// `acos` of the scalar part loses half the digits).
fn angle_rad(e: &Isometry3<f64>) -> f64 {
    let q = e.rotation.quaternion();
    2.0 * q.imag().norm().atan2(q.w.abs())
}

fn yaw(p: &Isometry3<f64>) -> f64 {
    let r = p.rotation.to_rotation_matrix();
    r[(1, 0)].atan2(r[(0, 0)])
}

/// The heading difference wrapped to [0, π].
pub fn yaw_error(truth: &Isometry3<f64>, estimate: &Isometry3<f64>) -> f64 {
    let d = yaw(estimate) - yaw(truth);
    d.sin().atan2(d.cos()).abs()
}

fn error_of_pose(relation: PoseRelation, e: &Isometry3<f64>) -> f64 {
    match relation {
        PoseRelation::Full => (e.to_homogeneous() - Matrix4::identity()).norm(),
        PoseRelation::TransPart => e.translation.vector.norm(),
        PoseRelation::RotPart => {
            (e.rotation.to_rotation_matrix().into_inner() - Matrix3::identity()).norm()
        }
        PoseRelation::AngleDeg => angle_rad(e).to_degrees(),
        PoseRelation::AngleRad => angle_rad(e),
        // Handled by the callers, which see both poses.
        PoseRelation::PointDistance | PoseRelation::YawDeg => f64::NAN,
    }
}

/// APE errors of paired poses.
pub fn ape(
    relation: PoseRelation,
    truth: &[Isometry3<f64>],
    estimate: &[Isometry3<f64>],
) -> Vec<f64> {
    truth
        .iter()
        .zip(estimate)
        .map(|(t, e)| match relation {
            PoseRelation::PointDistance => (e.translation.vector - t.translation.vector).norm(),
            PoseRelation::YawDeg => yaw_error(t, e).to_degrees(),
            r => error_of_pose(r, &(t.inverse() * e)),
        })
        .collect()
}

/// RPE errors over index pairs.
pub fn rpe(
    relation: PoseRelation,
    truth: &[Isometry3<f64>],
    estimate: &[Isometry3<f64>],
    pairs: &[(usize, usize)],
) -> Vec<f64> {
    pairs
        .iter()
        .map(|&(i, j)| {
            let truth_rel = truth[i].inverse() * truth[j];
            let est_rel = estimate[i].inverse() * estimate[j];
            match relation {
                PoseRelation::PointDistance => {
                    (est_rel.translation.vector.norm() - truth_rel.translation.vector.norm()).abs()
                }
                PoseRelation::YawDeg => yaw_error(&truth_rel, &est_rel).to_degrees(),
                r => error_of_pose(r, &(truth_rel.inverse() * est_rel)),
            }
        })
        .collect()
}

/// Unit of the RPE `--delta`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum DeltaUnit {
    /// Poses (frames).
    #[serde(rename = "f")]
    Frames,
    /// Metres travelled.
    #[serde(rename = "m")]
    Meters,
    /// Degrees turned (the rotation angle between consecutive poses, summed).
    #[serde(rename = "d")]
    Degrees,
    /// Radians turned.
    #[serde(rename = "r")]
    Radians,
}

/// The RPE index pairs, as evo forms them from one trajectory's positions.
///
/// Frames: consecutive `(k·δ, (k+1)·δ)`, or with `all_pairs` every `(i, i+δ)`. Metres: without
/// `all_pairs`, walk the path and start a new segment each time the distance accumulated since
/// the last one reaches δ; with `all_pairs`, from every pose the later pose whose path distance
/// from it is nearest δ, kept when within `tol · δ` of it (evo's `--delta_tol` is relative).
/// Degrees/radians: as metres without `all_pairs`, with the angle turned between consecutive
/// poses in place of the distance (all pairs: the direct angle between the two poses, as evo).
pub fn rpe_pairs(
    poses: &[Isometry3<f64>],
    delta: f64,
    unit: DeltaUnit,
    tol: f64,
    all_pairs: bool,
) -> Result<Vec<(usize, usize)>, CompareError> {
    let n = poses.len();
    let pairs = match unit {
        DeltaUnit::Frames => frame_pairs(n, delta, all_pairs)?,
        DeltaUnit::Meters => {
            if delta.is_nan() || delta <= 0.0 {
                return Err(CompareError::Invalid(format!(
                    "--delta {delta} with --delta-unit m: a positive distance is needed"
                )));
            }
            let positions: Vec<Vector3<f64>> = poses.iter().map(|p| p.translation.vector).collect();
            if all_pairs {
                all_pairs_by_distance(&positions, delta, tol)
            } else {
                segment_pairs(positions.windows(2).map(|w| (w[1] - w[0]).norm()), delta)
            }
        }
        DeltaUnit::Degrees | DeltaUnit::Radians => {
            if delta.is_nan() || delta <= 0.0 {
                return Err(CompareError::Invalid(format!(
                    "--delta {delta} with an angle unit: a positive angle is needed"
                )));
            }
            let to_unit = if unit == DeltaUnit::Degrees {
                f64::to_degrees
            } else {
                |a: f64| a
            };
            let half_turn = to_unit(std::f64::consts::PI);
            if delta > half_turn {
                return Err(CompareError::Invalid(format!(
                    "--delta {delta} with an angle unit: a rotation angle lies in [0, {half_turn}]"
                )));
            }
            if all_pairs {
                return nonempty(
                    all_pairs_by_angle(poses, delta, tol, to_unit),
                    n,
                    delta,
                    unit,
                );
            }
            let turns = poses
                .windows(2)
                .map(|w| to_unit(angle_rad(&(w[0].inverse() * w[1]))));
            segment_pairs(turns, delta)
        }
    };
    nonempty(pairs, n, delta, unit)
}

/// `pairs`, or the error saying which knob to turn when there is none.
fn nonempty(
    pairs: Vec<(usize, usize)>,
    n: usize,
    delta: f64,
    unit: DeltaUnit,
) -> Result<Vec<(usize, usize)>, CompareError> {
    if pairs.is_empty() {
        return Err(no_pairs_error(n, delta, unit));
    }
    Ok(pairs)
}

/// Every pair (i, j > i) whose direct rotation between the two poses (not the angle turned on
/// the way) lies within δ ± `tol · δ` (δ in the unit `to_unit` gives; the tolerance relative, as
/// for distances and as evo's). O(n²) angle evaluations.
fn all_pairs_by_angle(
    poses: &[Isometry3<f64>],
    delta: f64,
    tol: f64,
    to_unit: fn(f64) -> f64,
) -> Vec<(usize, usize)> {
    let (lo, hi) = (delta - tol * delta, delta + tol * delta);
    let mut out = Vec::new();
    for (i, pi) in poses.iter().enumerate() {
        let inv = pi.rotation.inverse();
        for (j, pj) in poses.iter().enumerate().skip(i + 1) {
            let q = (inv * pj.rotation).into_inner();
            let a = to_unit(2.0 * q.imag().norm().atan2(q.w.abs()));
            if (lo..=hi).contains(&a) {
                out.push((i, j));
            }
        }
    }
    out
}

/// Frame deltas must be whole: a fractional step has no pose to land on.
fn frame_pairs(n: usize, delta: f64, all_pairs: bool) -> Result<Vec<(usize, usize)>, CompareError> {
    if delta < 1.0 || delta.fract() != 0.0 {
        return Err(CompareError::Invalid(format!(
            "--delta {delta} with --delta-unit f: a whole number of frames >= 1 is needed"
        )));
    }
    let d = delta as usize;
    Ok(if all_pairs {
        (0..n).filter(|i| i + d < n).map(|i| (i, i + d)).collect()
    } else {
        let ids: Vec<usize> = (0..n).step_by(d).collect();
        ids.windows(2).map(|w| (w[0], w[1])).collect()
    })
}

/// evo's segmenting walk, shared by distance and angle: `steps[i]` is what was covered from
/// pose `i` to `i + 1`; a new segment starts each time the amount accumulated reaches δ.
fn segment_pairs(steps: impl Iterator<Item = f64>, delta: f64) -> Vec<(usize, usize)> {
    let mut ids = vec![0usize];
    let mut covered = 0.0;
    for (i, step) in (1..).zip(steps) {
        covered += step;
        if covered >= delta {
            ids.push(i);
            covered = 0.0;
        }
    }
    ids.windows(2).map(|w| (w[0], w[1])).collect()
}

/// From every pose, the later pose whose path distance is nearest δ; evo's tolerance is
/// relative to δ, so a pair is kept only when it misses by at most `tol · δ`.
fn all_pairs_by_distance(positions: &[Vector3<f64>], delta: f64, tol: f64) -> Vec<(usize, usize)> {
    let n = positions.len();
    let mut travelled = vec![0.0; n];
    for i in 1..n {
        travelled[i] = travelled[i - 1] + (positions[i] - positions[i - 1]).norm();
    }
    let mut out = Vec::new();
    for i in 0..n.saturating_sub(1) {
        let mut best = i + 1;
        let mut best_diff = f64::INFINITY;
        for (j, d) in travelled.iter().enumerate().skip(i + 1) {
            let diff = ((d - travelled[i]) - delta).abs();
            if diff < best_diff {
                best_diff = diff;
                best = j;
            }
        }
        if best_diff <= tol * delta {
            out.push((i, best));
        }
    }
    out
}

/// An empty pair list would give empty statistics; saying which knob to turn helps more.
fn no_pairs_error(n: usize, delta: f64, unit: DeltaUnit) -> CompareError {
    CompareError::Invalid(format!(
        "RPE: no pose pair {delta} {} apart among {n} poses (try a smaller --delta or a larger --delta-tol)",
        match unit {
            DeltaUnit::Frames => "frames",
            DeltaUnit::Meters => "m",
            DeltaUnit::Degrees => "deg",
            DeltaUnit::Radians => "rad",
        }
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ape_relations_of_a_known_error() {
        let truth = Isometry3::new(Vector3::new(1.0, 2.0, 0.0), Vector3::new(0.0, 0.0, 0.3));
        let est = truth * Isometry3::new(Vector3::new(0.3, 0.4, 0.0), Vector3::new(0.0, 0.0, 0.2));
        let one = |r| ape(r, &[truth], &[est])[0];
        assert!((one(PoseRelation::TransPart) - 0.5).abs() < 1e-12);
        assert!((one(PoseRelation::PointDistance) - 0.5).abs() < 1e-12);
        assert!((one(PoseRelation::AngleRad) - 0.2).abs() < 1e-12);
        assert!((one(PoseRelation::AngleDeg) - 0.2f64.to_degrees()).abs() < 1e-10);
        assert!((one(PoseRelation::YawDeg) - 0.2f64.to_degrees()).abs() < 1e-10);
        // ‖R - I‖_F = 2√2 sin(θ/2) for a rotation by θ
        assert!((one(PoseRelation::RotPart) - 2.0 * 2f64.sqrt() * 0.1f64.sin()).abs() < 1e-12);
    }

    #[test]
    fn yaw_error_wraps() {
        let a = Isometry3::rotation(Vector3::new(0.0, 0.0, 3.1));
        let b = Isometry3::rotation(Vector3::new(0.0, 0.0, -3.1));
        assert!((yaw_error(&a, &b) - (2.0 * std::f64::consts::PI - 6.2)).abs() < 1e-12);
    }

    #[test]
    fn frame_pairs() {
        let p = vec![Isometry3::identity(); 7];
        assert_eq!(
            rpe_pairs(&p, 2.0, DeltaUnit::Frames, 0.0, false).unwrap(),
            vec![(0, 2), (2, 4), (4, 6)]
        );
        assert_eq!(
            rpe_pairs(&p, 5.0, DeltaUnit::Frames, 0.0, true).unwrap(),
            vec![(0, 5), (1, 6)]
        );
        assert!(rpe_pairs(&p, 7.0, DeltaUnit::Frames, 0.0, true).is_err());
    }
}
