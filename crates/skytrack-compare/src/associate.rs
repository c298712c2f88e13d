//! Pairing truth and estimate poses in time.
//!
//! Two ways: evo's (`Association::Evo`, nearest stamp, to reproduce evo's numbers) and ours
//! (`Association::Interpolate`, the truth interpolated at each estimate stamp), which does not
//! depend on which side is denser and never pairs poses that are far apart in time.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::Serialize;

use crate::error::CompareError;
use crate::trajectory::Trajectory;

/// How poses are paired.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Association {
    /// evo's `associate_trajectories`: for each stamp of the shorter trajectory (the estimate when
    /// both are as long) the nearest stamp of the longer one, kept when within `t_max_diff`; one
    /// pose of the longer side may be used more than once.
    Evo {
        /// Largest stamp difference of a pair (s), evo's `--t_max_diff`.
        t_max_diff: f64,
    },
    /// The truth interpolated (translation lerp, rotation slerp) at each estimate stamp; never
    /// across a truth gap longer than `max_gap`, such stamps are counted as uncovered.
    Interpolate {
        /// Longest truth gap (s) interpolated across.
        max_gap: f64,
    },
}

/// The paired poses: `truth[i]` belongs with `estimate[i]`.
#[derive(Debug, Clone)]
pub struct Associated {
    /// Truth poses of the pairs: selected samples (evo) or interpolated at the estimate's
    /// stamps (interpolate; stamped with the estimate's unshifted stamps).
    pub truth: Trajectory,
    /// Estimate poses of the pairs, with their stamps as read (no offset applied).
    pub estimate: Trajectory,
    /// Index in the estimate as read, for each pair.
    pub estimate_ids: Vec<usize>,
    /// Estimate poses left without a truth (outside its time or in one of its gaps).
    pub uncovered: usize,
}

impl Associated {
    /// Only the pairs `keep` names (indices, in order); `uncovered` is unchanged.
    pub fn select(&self, keep: &[usize]) -> Associated {
        Associated {
            truth: self.truth.select(keep),
            estimate: self.estimate.select(keep),
            estimate_ids: keep.iter().map(|&i| self.estimate_ids[i]).collect(),
            uncovered: self.uncovered,
        }
    }
}

/// Pairs `estimate` (its stamps shifted by `t_offset`, as evo's `--t_offset`) with `truth`.
pub fn associate(
    truth: &Trajectory,
    estimate: &Trajectory,
    association: Association,
    t_offset: f64,
) -> Result<Associated, CompareError> {
    let out = match association {
        Association::Evo { t_max_diff } => associate_evo(truth, estimate, t_max_diff, t_offset),
        Association::Interpolate { max_gap } => {
            associate_interpolate(truth, estimate, max_gap, t_offset)
        }
    };
    if out.truth.is_empty() {
        let span = |t: &Trajectory| {
            (
                t.stamps.first().copied().unwrap_or(f64::NAN),
                t.stamps.last().copied().unwrap_or(f64::NAN),
            )
        };
        let (truth_start, truth_end) = span(truth);
        let (estimate_start, estimate_end) = span(estimate);
        return Err(CompareError::NoOverlap {
            estimate: estimate.name.clone(),
            truth_start,
            truth_end,
            estimate_start,
            estimate_end,
            offset: t_offset,
        });
    }
    Ok(out)
}

/// evo's nearest-stamp matching, with its arithmetic: the offset is added to the longer side's
/// stamps when that is the estimate and subtracted from the truth's otherwise; ties go to the
/// earlier stamp (`argmin`).
fn associate_evo(
    truth: &Trajectory,
    estimate: &Trajectory,
    t_max_diff: f64,
    t_offset: f64,
) -> Associated {
    let estimate_longer = estimate.len() > truth.len();
    let (short, long, offset) = if estimate_longer {
        (truth, estimate, t_offset)
    } else {
        (estimate, truth, -t_offset)
    };
    let long_stamps: Vec<f64> = long.stamps.iter().map(|s| s + offset).collect();
    let mut short_ids = Vec::new();
    let mut long_ids = Vec::new();
    for (i, &s) in short.stamps.iter().enumerate() {
        let mut best = 0usize;
        let mut best_diff = f64::INFINITY;
        for (j, &l) in long_stamps.iter().enumerate() {
            let d = (l - s).abs();
            if d < best_diff {
                best_diff = d;
                best = j;
            }
        }
        if best_diff <= t_max_diff {
            short_ids.push(i);
            long_ids.push(best);
        }
    }
    let (truth_ids, estimate_ids) = if estimate_longer {
        (short_ids, long_ids)
    } else {
        (long_ids, short_ids)
    };
    Associated {
        truth: truth.select(&truth_ids),
        estimate: estimate.select(&estimate_ids),
        uncovered: estimate.len() - unique(&estimate_ids),
        estimate_ids,
    }
}

fn unique(ids: &[usize]) -> usize {
    let mut v = ids.to_vec();
    v.sort_unstable();
    v.dedup();
    v.len()
}

fn associate_interpolate(
    truth: &Trajectory,
    estimate: &Trajectory,
    max_gap: f64,
    t_offset: f64,
) -> Associated {
    let mut t = Trajectory::new(truth.name.clone());
    t.has_orientation = truth.has_orientation;
    let mut ids = Vec::new();
    for (i, &s) in estimate.stamps.iter().enumerate() {
        if let Some(p) = interpolate_at(truth, s + t_offset, max_gap) {
            t.push(s, p);
            ids.push(i);
        }
    }
    Associated {
        truth: t,
        estimate: estimate.select(&ids),
        uncovered: estimate.len() - ids.len(),
        estimate_ids: ids,
    }
}

/// Slack on `max_gap` comparisons, seconds.
const GAP_SLACK_S: f64 = 1e-6;

/// The pose at `t` between the two samples around it (translation lerp, rotation slerp on the
/// shorter arc); `None` outside the trajectory's time or across a gap longer than `max_gap`.
/// A stamp equal to a sample's gives that sample.
pub fn interpolate_at(traj: &Trajectory, t: f64, max_gap: f64) -> Option<Isometry3<f64>> {
    let s = &traj.stamps;
    let k = s.partition_point(|&x| x < t);
    if k < s.len() && s[k] == t {
        return Some(traj.frame_from_body[k]);
    }
    if k == 0 || k == s.len() {
        return None;
    }
    let (t0, t1) = (s[k - 1], s[k]);
    // 1 µs of slack: stamps written in decimal (10 Hz as 0.1, 0.2, 0.30000000000000004) must not
    // make a gap of exactly `max_gap` count as longer.
    if (t1 - t0).partial_cmp(&(max_gap + GAP_SLACK_S)) == Some(std::cmp::Ordering::Greater)
        || max_gap.is_nan()
    {
        return None;
    }
    let a = (t - t0) / (t1 - t0);
    Some(interpolate(
        &traj.frame_from_body[k - 1],
        &traj.frame_from_body[k],
        a,
    ))
}

/// `a` of the way from `p0` to `p1` (0 gives `p0`).
pub fn interpolate(p0: &Isometry3<f64>, p1: &Isometry3<f64>, a: f64) -> Isometry3<f64> {
    let v = p0.translation.vector.lerp(&p1.translation.vector, a);
    let q0 = p0.rotation;
    let mut q1 = p1.rotation;
    if q0.coords.dot(&q1.coords) < 0.0 {
        q1 = UnitQuaternion::new_unchecked(-q1.into_inner());
    }
    let q = q0
        .try_slerp(&q1, a, 1e-12)
        .unwrap_or(if a < 0.5 { q0 } else { q1 });
    Isometry3::from_parts(Translation3::from(v), q)
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;

    fn line(stamps: &[f64]) -> Trajectory {
        let mut t = Trajectory::new("line");
        for &s in stamps {
            t.push(
                s,
                Isometry3::new(
                    Vector3::new(s, 2.0 * s, 0.0),
                    Vector3::new(0.0, 0.0, 0.5 * s),
                ),
            );
        }
        t
    }

    #[test]
    fn interpolation_of_a_constant_twist_is_exact() {
        let truth = line(&[0.0, 1.0, 2.0, 4.0]);
        let p = interpolate_at(&truth, 0.25, 1.5).unwrap();
        assert!((p.translation.vector - Vector3::new(0.25, 0.5, 0.0)).norm() < 1e-15);
        assert!((p.rotation.angle() - 0.125).abs() < 1e-15);
        // exact stamps, ends, and the 2 s gap
        assert_eq!(
            interpolate_at(&truth, 2.0, 0.0),
            Some(truth.frame_from_body[2])
        );
        assert!(interpolate_at(&truth, -0.1, 1.5).is_none());
        assert!(interpolate_at(&truth, 4.1, 1.5).is_none());
        assert!(interpolate_at(&truth, 3.0, 1.5).is_none());
        assert!(interpolate_at(&truth, 3.0, 2.0).is_some());
    }

    #[test]
    fn slerp_takes_the_short_way_across_the_quaternion_sign() {
        let a = Isometry3::rotation(Vector3::new(0.0, 0.0, 3.0));
        let mut b = Isometry3::rotation(Vector3::new(0.0, 0.0, -3.0));
        b.rotation = UnitQuaternion::new_unchecked(-b.rotation.into_inner());
        let m = interpolate(&a, &b, 0.5);
        assert!((m.rotation.angle() - std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn uncovered_stamps_are_counted() {
        let truth = line(&[0.0, 0.1, 0.2, 1.0, 1.1]);
        let est = line(&[0.05, 0.15, 0.5, 1.05, 2.0]);
        let a = associate(
            &truth,
            &est,
            Association::Interpolate { max_gap: 0.15 },
            0.0,
        )
        .unwrap();
        assert_eq!(a.estimate_ids, vec![0, 1, 3]);
        assert_eq!(a.uncovered, 2);
    }

    #[test]
    fn evo_association_queries_from_the_shorter_side() {
        let truth = line(&[0.0, 0.1, 0.2, 0.3]);
        let est = line(&[0.001, 0.004, 0.101, 0.25]);
        // equal lengths: the estimate queries the truth; 0.004 and 0.001 both take stamp 0.0
        let a = associate(&truth, &est, Association::Evo { t_max_diff: 0.01 }, 0.0).unwrap();
        assert_eq!(a.estimate_ids, vec![0, 1, 2]);
        assert_eq!(a.truth.stamps, vec![0.0, 0.0, 0.1]);
        let e = associate(&truth, &est, Association::Evo { t_max_diff: 0.01 }, 10.0).unwrap_err();
        assert!(e.to_string().contains("no overlapping time"), "{e}");
    }
}
