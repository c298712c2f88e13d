//! Covariance consistency: does the robot's stated uncertainty match its actual error?
//!
//! The normalised estimation error squared, `NEES = eᵀ Σ⁻¹ e`, of a consistent estimator follows
//! a χ² distribution with as many degrees of freedom as `e` has components, so its mean is the
//! dof and 95 % of the values lie under χ²(0.95). Robot soccer localization is planar, so `e` is
//! (x, y, yaw) (dof 3), or (x, y) (dof 2) when the estimate states no yaw variance. Bar-Shalom,
//! Li, Kirubarajan, "Estimation with Applications to Tracking and Navigation" (2001), §5.4.

use nalgebra::{Isometry3, Matrix2, Matrix3, Matrix6, Vector2, Vector3};
use serde::Serialize;

/// The 0.95 quantiles of χ² with 2 and 3 degrees of freedom.
const CHI2_95: [f64; 2] = [5.991_464_547_107_979, 7.814_727_903_251_178];

/// `blockdiag(R, R) · Σ · blockdiag(R, R)ᵀ`, position rows scaled by `scale`: a pose
/// covariance moved with the frame its pose is moved by (an alignment, a fixed transform).
pub fn rotate_covariance(c: &[f64; 36], r: &Matrix3<f64>, scale: f64) -> [f64; 36] {
    let sigma = Matrix6::from_row_slice(c);
    let mut j = Matrix6::zeros();
    j.fixed_view_mut::<3, 3>(0, 0).copy_from(&(r * scale));
    j.fixed_view_mut::<3, 3>(3, 3).copy_from(r);
    let out = j * sigma * j.transpose();
    let mut a = [0.0; 36];
    for (k, v) in a.iter_mut().enumerate() {
        *v = out[(k / 6, k % 6)];
    }
    a
}

/// NEES of the pairs that carry a covariance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Nees {
    /// Components of the error: 3 (x, y, yaw) or 2 (x, y; no yaw variance stated).
    pub dof: usize,
    /// Pairs scored.
    pub n: usize,
    /// Pairs with a covariance that is not positive definite in those components (left out).
    pub skipped: usize,
    /// Mean NEES (ANEES): the dof when consistent, larger when the robot is overconfident.
    pub mean: f64,
    /// Median NEES (χ²'s median is 1.39 for dof 2, 2.37 for dof 3).
    pub median: f64,
    /// Share of pairs with NEES under χ²(0.95): about 0.95 when consistent.
    pub within_95: f64,
    /// χ²(0.95) for `dof`.
    pub chi2_95: f64,
    /// The two-sided 95 % interval the mean lies in for a consistent estimator of `n` pairs.
    pub mean_interval_95: [f64; 2],
    /// Whether the mean lies in that interval.
    pub consistent: bool,
    /// Every value, with the estimate stamp it belongs to (for plots; not in the JSON).
    #[serde(skip)]
    pub values: Vec<(f64, f64)>,
}

/// The q-quantile of χ² with `k` degrees of freedom by Wilson and Hilferty's cube-root normal
/// approximation (relative error below 1e-3 for k ≥ 10; used only for k = n · dof).
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// NEES of `estimate` (in the truth's frame, aligned) against `truth`, where `covariance`
/// (each in the estimate's own frame) is given; `rotation` and `scale` are the alignment's,
/// applied to the covariance as to the poses. None when no pair has a usable covariance.
pub fn planar_nees(
    truth: &[Isometry3<f64>],
    estimate: &[Isometry3<f64>],
    stamps: &[f64],
    covariance: &[Option<[f64; 36]>],
    rotation: &Matrix3<f64>,
    scale: f64,
    has_orientation: bool,
) -> Option<Nees> {
    let stated: Vec<(usize, [f64; 36])> = covariance
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.map(|c| (i, rotate_covariance(&c, rotation, scale))))
        .filter(|(i, _)| *i < truth.len() && *i < estimate.len() && *i < stamps.len())
        .collect();
    if stated.is_empty() {
        return None;
    }
    let dof = if has_orientation && stated.iter().all(|(_, c)| c[35] > 0.0) {
        3
    } else {
        2
    };
    let mut values = Vec::with_capacity(stated.len());
    let mut skipped = 0;
    for (i, c) in &stated {
        let (t, e) = (&truth[*i], &estimate[*i]);
        let d = e.translation.vector - t.translation.vector;
        let nees = if dof == 3 {
            let sigma = Matrix3::new(c[0], c[1], c[5], c[6], c[7], c[11], c[30], c[31], c[35]);
            let yaw = signed_yaw_error(t, e);
            sigma.cholesky().map(|ch| {
                let v = Vector3::new(d.x, d.y, yaw);
                v.dot(&ch.solve(&v))
            })
        } else {
            let sigma = Matrix2::new(c[0], c[1], c[6], c[7]);
            sigma.cholesky().map(|ch| {
                let v = Vector2::new(d.x, d.y);
                v.dot(&ch.solve(&v))
            })
        };
        match nees {
            Some(v) if v.is_finite() => values.push((stamps[*i], v)),
            _ => skipped += 1,
        }
    }
    let n = values.len();
    if n == 0 {
        return None;
    }
    let nf = n as f64;
    let mut sorted: Vec<f64> = values.iter().map(|v| v.1).collect();
    sorted.sort_by(f64::total_cmp);
    let mean = sorted.iter().sum::<f64>() / nf;
    let median = if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    };
    let chi2_95 = CHI2_95[dof - 2];
    let within_95 = sorted.iter().filter(|v| **v <= chi2_95).count() as f64 / nf;
    let k = nf * dof as f64;
    let z = 1.959_963_984_540_054;
    let mean_interval_95 = [chi2_quantile(k, -z) / nf, chi2_quantile(k, z) / nf];
    Some(Nees {
        dof,
        n,
        skipped,
        mean,
        median,
        within_95,
        chi2_95,
        mean_interval_95,
        consistent: mean >= mean_interval_95[0] && mean <= mean_interval_95[1],
        values,
    })
}

/// Estimate yaw minus truth yaw, wrapped into (-π, π], with its sign (the NEES needs it; the
/// metrics' yaw error is unsigned).
fn signed_yaw_error(t: &Isometry3<f64>, e: &Isometry3<f64>) -> f64 {
    let yaw = |p: &Isometry3<f64>| {
        let r = p.rotation.to_rotation_matrix();
        r[(1, 0)].atan2(r[(0, 0)])
    };
    let d = yaw(e) - yaw(t);
    d.sin().atan2(d.cos())
}

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    use super::*;

    fn pose(x: f64, y: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, 0.4),
            UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw),
        )
    }

    fn diagonal(sx: f64, sy: f64, syaw: f64) -> [f64; 36] {
        let mut c = [0.0; 36];
        c[0] = sx * sx;
        c[7] = sy * sy;
        c[14] = 1e-6;
        c[21] = 1e-6;
        c[28] = 1e-6;
        c[35] = syaw * syaw;
        c
    }

    /// Noise drawn with (sx, sy, syaw) in the estimate's frame, which is the truth's turned by
    /// `turn`; returns (truth, estimate in its own frame, stamps).
    fn noisy(
        n: usize,
        (sx, sy, syaw): (f64, f64, f64),
        turn: f64,
        seed: u64,
    ) -> (Vec<Isometry3<f64>>, Vec<Isometry3<f64>>, Vec<f64>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let g = |s: f64| Normal::new(0.0, s).unwrap();
        let est_from_truth = pose(0.0, 0.0, -turn);
        let (mut truth, mut est, mut stamps) = (vec![], vec![], vec![]);
        for k in 0..n {
            let a = k as f64 * 0.01;
            let t = pose(2.0 * a.cos(), 1.5 * a.sin(), a);
            let in_est = est_from_truth * t;
            let noisy = pose(
                in_est.translation.x + g(sx).sample(&mut rng),
                in_est.translation.y + g(sy).sample(&mut rng),
                in_est.rotation.euler_angles().2 + g(syaw).sample(&mut rng),
            );
            truth.push(t);
            est.push(noisy);
            stamps.push(k as f64 * 0.033);
        }
        (truth, est, stamps)
    }

    #[test]
    fn a_consistent_estimate_has_mean_nees_near_its_dof() {
        let s = (0.02, 0.02, 1f64.to_radians());
        let (truth, est, stamps) = noisy(3000, s, 0.0, 1);
        let cov = vec![Some(diagonal(s.0, s.1, s.2)); est.len()];
        let n = planar_nees(&truth, &est, &stamps, &cov, &Matrix3::identity(), 1.0, true).unwrap();
        assert_eq!((n.dof, n.n, n.skipped), (3, 3000, 0));
        assert!((n.mean - 3.0).abs() < 0.15, "{n:?}");
        assert!((n.within_95 - 0.95).abs() < 0.012, "{n:?}");
        assert!(n.consistent, "{n:?}");
        // The interval of a consistent mean over 3000 pairs: 3 ± 1.96 sqrt(2 * 3 / 3000).
        let half = 1.959964 * (6.0f64 / 3000.0).sqrt();
        assert!((n.mean_interval_95[0] - (3.0 - half)).abs() < 0.01, "{n:?}");
        assert!((n.mean_interval_95[1] - (3.0 + half)).abs() < 0.01, "{n:?}");
    }

    #[test]
    fn an_overconfident_estimate_is_inconsistent() {
        let s = (0.02, 0.02, 1f64.to_radians());
        let (truth, est, stamps) = noisy(3000, s, 0.0, 2);
        // It states half its real standard deviation: NEES four times the dof.
        let cov = vec![Some(diagonal(s.0 / 2.0, s.1 / 2.0, s.2 / 2.0)); est.len()];
        let n = planar_nees(&truth, &est, &stamps, &cov, &Matrix3::identity(), 1.0, true).unwrap();
        assert!((n.mean - 12.0).abs() < 0.6, "{n:?}");
        assert!(!n.consistent && n.within_95 < 0.6, "{n:?}");
    }

    /// An anisotropic covariance (5 cm along the estimate's x, 1 cm along its y) stated in a
    /// map turned 90° from the truth's frame: only with the covariance turned as the poses are
    /// does the NEES come out right.
    #[test]
    fn the_covariance_turns_with_the_alignment() {
        let s = (0.05, 0.01, 1f64.to_radians());
        let turn = std::f64::consts::FRAC_PI_2;
        let (truth, est_in_map, stamps) = noisy(3000, s, turn, 3);
        let truth_from_map = pose(0.0, 0.0, turn);
        let aligned: Vec<_> = est_in_map.iter().map(|p| truth_from_map * p).collect();
        let cov = vec![Some(diagonal(s.0, s.1, s.2)); aligned.len()];
        let r = *truth_from_map.rotation.to_rotation_matrix().matrix();
        let n = planar_nees(&truth, &aligned, &stamps, &cov, &r, 1.0, true).unwrap();
        assert!((n.mean - 3.0).abs() < 0.15, "turned: {n:?}");
        let wrong = planar_nees(
            &truth,
            &aligned,
            &stamps,
            &cov,
            &Matrix3::identity(),
            1.0,
            true,
        )
        .unwrap();
        assert!(wrong.mean > 10.0, "not turned: {wrong:?}");
    }

    #[test]
    fn no_yaw_variance_gives_two_dof_and_bad_covariances_are_skipped() {
        let s = (0.02, 0.02, 0.0);
        let (truth, est, stamps) = noisy(2000, s, 0.0, 4);
        let mut cov = vec![Some(diagonal(s.0, s.1, 0.0)); est.len()];
        cov[0] = Some([0.0; 36]);
        cov[1] = None;
        let n = planar_nees(
            &truth,
            &est,
            &stamps,
            &cov,
            &Matrix3::identity(),
            1.0,
            false,
        )
        .unwrap();
        assert_eq!((n.dof, n.n, n.skipped), (2, 1998, 1));
        assert!((n.mean - 2.0).abs() < 0.15, "{n:?}");
        assert_eq!(
            planar_nees(
                &truth,
                &est,
                &stamps,
                &[None, None],
                &Matrix3::identity(),
                1.0,
                true
            ),
            None
        );
    }

    #[test]
    fn wilson_hilferty_matches_tabulated_quantiles() {
        // χ²(0.975) with 100 dof is 129.561; χ²(0.025) is 74.222.
        assert!((chi2_quantile(100.0, 1.959964) - 129.561).abs() < 0.05);
        assert!((chi2_quantile(100.0, -1.959964) - 74.222).abs() < 0.05);
    }
}
