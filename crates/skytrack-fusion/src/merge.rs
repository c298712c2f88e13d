//! Merging what several cameras saw of one object at one moment.
//!
//! Poses: the covariance-weighted (information-weighted) mean on the pose manifold, i.e. the
//! maximum-likelihood pose for independent Gaussian measurements. It is preferred over keeping the
//! lower-covariance observation because two cameras looking at a tag from different sides are
//! uncertain in different directions (depth along each line of sight), so the mean is better than
//! either; its covariance is the inverse of the summed information. The mean is taken in the
//! tangent space of the most certain observation and re-linearised twice (Gauss-Newton), which
//! is exact to far below a millimetre for the differences two calibrated cameras disagree by.
//!
//! Two observations that disagree beyond [`POSE_GATE_M`] / [`POSE_GATE_RAD`] are not averaged
//! (one is wrong, typically the other solution of the planar ambiguity, and a mean of a right and a
//! wrong pose is wrong too): the lower-covariance one is kept.

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};

use crate::PoseInput;

/// Translation disagreement beyond which two observations are not averaged.
pub const POSE_GATE_M: f64 = 0.10;
/// Rotation disagreement beyond which two observations are not averaged (10 degrees).
pub const POSE_GATE_RAD: f64 = 0.1745;

/// The merged pose and covariance of observations of one object (at least one); the index of
/// the dominant (lowest covariance trace) observation comes with it.
pub fn merge_poses(observations: &[&PoseInput]) -> Option<(Isometry3<f64>, Matrix6<f64>, usize)> {
    let best = (0..observations.len()).min_by(|&a, &b| {
        observations[a]
            .covariance
            .trace()
            .total_cmp(&observations[b].covariance.trace())
    })?;
    let reference = observations[best];
    if observations.len() == 1 {
        return Some((reference.field_from_child, reference.covariance, best));
    }
    let consistent: Vec<&PoseInput> = observations
        .iter()
        .copied()
        .filter(|o| {
            let dt = (o.field_from_child.translation.vector
                - reference.field_from_child.translation.vector)
                .norm();
            let dr = o
                .field_from_child
                .rotation
                .angle_to(&reference.field_from_child.rotation);
            dt <= POSE_GATE_M && dr <= POSE_GATE_RAD
        })
        .collect();
    let infos: Option<Vec<Matrix6<f64>>> = consistent
        .iter()
        .map(|o| symmetric(&o.covariance).try_inverse())
        .collect();
    let Some(infos) = infos else {
        // A singular covariance carries no usable weights: keep the most certain observation.
        return Some((reference.field_from_child, reference.covariance, best));
    };
    let total: Matrix6<f64> = infos.iter().sum();
    let Some(covariance) = total.try_inverse() else {
        return Some((reference.field_from_child, reference.covariance, best));
    };
    let mut rotation = reference.field_from_child.rotation;
    let mut translation = Vector3::zeros();
    for _ in 0..3 {
        let mut weighted = Vector6::zeros();
        for (o, w) in consistent.iter().zip(&infos) {
            let r = (o.field_from_child.rotation * rotation.inverse()).scaled_axis();
            let x = Vector6::new(
                o.field_from_child.translation.x,
                o.field_from_child.translation.y,
                o.field_from_child.translation.z,
                r.x,
                r.y,
                r.z,
            );
            weighted += w * x;
        }
        let mean = covariance * weighted;
        translation = mean.fixed_rows::<3>(0).into_owned();
        rotation =
            UnitQuaternion::from_scaled_axis(mean.fixed_rows::<3>(3).into_owned()) * rotation;
    }
    Some((
        Isometry3::from_parts(Translation3::from(translation), rotation),
        symmetric(&covariance),
        best,
    ))
}

/// The information-weighted mean of ball positions (at least one) and its covariance.
pub fn merge_points(
    points: &[(Vector3<f64>, Matrix3<f64>)],
) -> Option<(Vector3<f64>, Matrix3<f64>)> {
    let first = points.first()?;
    if points.len() == 1 {
        return Some(*first);
    }
    let mut info = Matrix3::zeros();
    let mut weighted = Vector3::zeros();
    for (p, c) in points {
        let Some(w) = symmetric3(c).try_inverse() else {
            // No weights: the plain mean, with the first covariance.
            let mean = points.iter().map(|(p, _)| p).sum::<Vector3<f64>>() / points.len() as f64;
            return Some((mean, first.1));
        };
        info += w;
        weighted += w * p;
    }
    let covariance = info.try_inverse()?;
    Some((covariance * weighted, symmetric3(&covariance)))
}

fn symmetric(m: &Matrix6<f64>) -> Matrix6<f64> {
    (m + m.transpose()) * 0.5
}

fn symmetric3(m: &Matrix3<f64>) -> Matrix3<f64> {
    (m + m.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(x: f64, yaw: f64, sigma_t: [f64; 3], sigma_r: f64) -> PoseInput {
        let mut c = Matrix6::zeros();
        for i in 0..3 {
            c[(i, i)] = sigma_t[i] * sigma_t[i];
            c[(i + 3, i + 3)] = sigma_r * sigma_r;
        }
        PoseInput {
            child: "robot_1".into(),
            field_from_child: Isometry3::from_parts(
                Translation3::new(x, 1.0, 0.5),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
            ),
            covariance: c,
        }
    }

    #[test]
    fn equal_covariances_give_the_midpoint_and_half_the_variance() {
        let (a, b) = (
            obs(1.00, 0.10, [0.01; 3], 0.01),
            obs(1.02, 0.12, [0.01; 3], 0.01),
        );
        let (pose, cov, _) = merge_poses(&[&a, &b]).unwrap();
        assert!((pose.translation.x - 1.01).abs() < 1e-9, "{pose}");
        let yaw = pose.rotation.euler_angles().2;
        assert!((yaw - 0.11).abs() < 1e-9, "{yaw}");
        assert!((cov[(0, 0)] - 0.5e-4).abs() < 1e-12);
    }

    #[test]
    fn each_axis_follows_the_camera_that_is_sure_of_it() {
        // a is sure of x, unsure of y; b the other way round (two lines of sight).
        let mut a = obs(1.00, 0.0, [0.001, 0.05, 0.01], 0.01);
        let mut b = obs(1.03, 0.0, [0.05, 0.001, 0.01], 0.01);
        a.field_from_child.translation.y = 1.03;
        b.field_from_child.translation.y = 1.00;
        let (pose, cov, _) = merge_poses(&[&a, &b]).unwrap();
        assert!((pose.translation.x - 1.0).abs() < 1e-4, "{pose}");
        assert!((pose.translation.y - 1.0).abs() < 1e-4, "{pose}");
        assert!(cov[(0, 0)] < 1.01e-6 && cov[(1, 1)] < 1.01e-6);
    }

    #[test]
    fn inconsistent_observations_keep_the_more_certain_one() {
        let a = obs(1.0, 0.0, [0.002; 3], 0.01);
        let b = obs(1.0, 0.6, [0.001; 3], 0.005); // 34 degrees off: a flipped solution
        let (pose, cov, best) = merge_poses(&[&a, &b]).unwrap();
        assert_eq!(best, 1);
        assert_eq!(pose, b.field_from_child);
        assert_eq!(cov, b.covariance);
    }

    #[test]
    fn one_observation_passes_through_unchanged() {
        let a = obs(1.0, 0.3, [0.002; 3], 0.01);
        let (pose, cov, best) = merge_poses(&[&a]).unwrap();
        assert_eq!((pose, cov, best), (a.field_from_child, a.covariance, 0));
        assert!(merge_poses(&[]).is_none());
    }

    #[test]
    fn points_merge_by_information() {
        let c1 = Matrix3::identity() * 1e-4;
        let c2 = Matrix3::identity() * 4e-4;
        let (p, c) = merge_points(&[
            (Vector3::new(0.0, 0.0, 0.07), c1),
            (Vector3::new(0.05, 0.0, 0.07), c2),
        ])
        .unwrap();
        assert!((p.x - 0.01).abs() < 1e-12, "{p}");
        assert!((c[(0, 0)] - 0.8e-4).abs() < 1e-12);
    }
}
