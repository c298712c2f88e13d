//! Aligning the estimate to the truth: Umeyama's least-squares SE(3)/Sim(3) fit of positions,
//! its planar counterpart (yaw + x/y), or the first poses' offset.
//!
//! Umeyama (1991), "Least-squares estimation of transformation parameters between two point
//! patterns": with the cross-covariance `C = 1/n Σ (y_i - ȳ)(x_i - x̄)ᵀ = U D Vᵀ`, the rotation
//! is `R = U S Vᵀ` (`S` flips the last axis when `det U det V < 0`), the scale
//! `c = tr(D S) / σ_x²` and the translation `t = ȳ - c R x̄`.

use nalgebra::{Isometry3, Matrix2, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::error::CompareError;

/// Which alignment is applied to the estimate before scoring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AlignMode {
    /// The estimate is scored as it is (evo without `--align`).
    None,
    /// Rotation and translation (evo `--align`).
    Se3,
    /// Rotation, translation and scale (evo `--align --correct_scale`).
    Sim3,
    /// Scale only (evo `--correct_scale` without `--align`).
    Scale,
    /// Yaw about z and x/y translation: the planar case, z untouched.
    Se2,
    /// The estimate's first pose moved onto the truth's (evo `--align_origin`).
    Origin,
}

/// `truth_from_estimate` as applied: `p' = R (s p) + t`, orientations `R q`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Alignment {
    /// Row-major rotation matrix.
    pub rotation: [[f64; 3]; 3],
    /// `t` in the truth's frame (m).
    pub translation: [f64; 3],
    /// `s`, applied to estimate positions before the rotation; 1 unless Sim(3) or scale.
    pub scale: f64,
}

impl Alignment {
    /// Leaves every pose as it is (R = I, t = 0, s = 1).
    pub fn identity() -> Self {
        Self::new(Matrix3::identity(), Vector3::zeros(), 1.0)
    }

    fn new(r: Matrix3<f64>, t: Vector3<f64>, scale: f64) -> Self {
        let mut rotation = [[0.0; 3]; 3];
        for (i, row) in rotation.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = r[(i, j)];
            }
        }
        Self {
            rotation,
            translation: [t.x, t.y, t.z],
            scale,
        }
    }

    /// `R` as a matrix (poses and covariances are turned by it).
    pub fn rotation_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.rotation[i][j])
    }

    /// Applies the alignment to one estimate pose.
    pub fn apply(&self, field_from_body: &Isometry3<f64>) -> Isometry3<f64> {
        let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            self.rotation_matrix(),
        ));
        let t = Vector3::from(self.translation);
        let p = r * (field_from_body.translation.vector * self.scale) + t;
        Isometry3::from_parts(Translation3::from(p), r * field_from_body.rotation)
    }

    /// The yaw of the rotation, degrees (for the table).
    pub fn yaw_deg(&self) -> f64 {
        self.rotation[1][0].atan2(self.rotation[0][0]).to_degrees()
    }
}

/// Umeyama's fit of `y ≈ c R x + t`; `with_scale` false gives `c = 1`. Refuses a point set
/// that does not fix the rotation (fewer than two independent directions: a point, a line).
pub fn umeyama(
    x: &[Vector3<f64>],
    y: &[Vector3<f64>],
    with_scale: bool,
) -> Result<Alignment, CompareError> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return Err(CompareError::DegenerateAlignment {
            what: "Umeyama SE(3)".into(),
            why: format!("{n} pose pairs; at least 3 not on a line are needed"),
        });
    }
    let nf = n as f64;
    let mean_x = x.iter().sum::<Vector3<f64>>() / nf;
    let mean_y = y.iter().sum::<Vector3<f64>>() / nf;
    let sigma_x = x.iter().map(|p| (p - mean_x).norm_squared()).sum::<f64>() / nf;
    let mut cov = Matrix3::zeros();
    for (px, py) in x.iter().zip(y) {
        cov += (py - mean_y) * (px - mean_x).transpose();
    }
    cov /= nf;
    let svd = cov.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(CompareError::DegenerateAlignment {
            what: "Umeyama SE(3)".into(),
            why: "SVD did not converge".into(),
        });
    };
    let d = svd.singular_values;
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
    // evo refuses only singular values below machine epsilon; a relative floor also catches a
    // straight line whose residual spread is rounding noise.
    if !(d[order[1]] > f64::EPSILON && d[order[1]] > 1e-10 * d[order[0]]) {
        return Err(CompareError::DegenerateAlignment {
            what: "Umeyama SE(3)".into(),
            why: format!(
                "the estimate's positions lie on a line or a point (singular values {:.3e}, {:.3e}, {:.3e}): the rotation is not determined; use --align se2 or no alignment",
                d[order[0]], d[order[1]], d[order[2]]
            ),
        });
    }
    let mut s = Matrix3::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        s[(order[2], order[2])] = -1.0;
    }
    let r = u * s * v_t;
    let c = if with_scale {
        if sigma_x.is_nan() || sigma_x <= 0.0 {
            return Err(CompareError::DegenerateAlignment {
                what: "Umeyama Sim(3)".into(),
                why: "the estimate does not move".into(),
            });
        }
        (Matrix3::from_diagonal(&d) * s).trace() / sigma_x
    } else {
        1.0
    };
    let t = mean_y - c * (r * mean_x);
    Ok(Alignment::new(r, t, c))
}

/// The planar fit: rotation about z and x/y translation minimising the x/y distances.
pub fn se2(x: &[Vector3<f64>], y: &[Vector3<f64>]) -> Result<Alignment, CompareError> {
    let n = x.len();
    if n < 2 || y.len() != n {
        return Err(CompareError::DegenerateAlignment {
            what: "SE(2)".into(),
            why: format!("{n} pose pairs; at least 2 apart are needed"),
        });
    }
    let nf = n as f64;
    let mean_x = x.iter().map(|p| p.xy()).sum::<nalgebra::Vector2<f64>>() / nf;
    let mean_y = y.iter().map(|p| p.xy()).sum::<nalgebra::Vector2<f64>>() / nf;
    let mut cov = Matrix2::zeros();
    for (px, py) in x.iter().zip(y) {
        cov += (py.xy() - mean_y) * (px.xy() - mean_x).transpose();
    }
    // The optimal angle maximises tr(R C): atan2(C10 - C01, C00 + C11).
    let (sin, cos) = (cov[(1, 0)] - cov[(0, 1)], cov[(0, 0)] + cov[(1, 1)]);
    let strength = sin.hypot(cos);
    if strength.is_nan() || strength <= 1e-12 * (1.0 + cov.norm()) || cov.norm() == 0.0 {
        return Err(CompareError::DegenerateAlignment {
            what: "SE(2)".into(),
            why: "the estimate's positions are all at one x/y point: the yaw is not determined"
                .into(),
        });
    }
    let yaw = sin.atan2(cos);
    let r = *Rotation3::from_axis_angle(&Vector3::z_axis(), yaw).matrix();
    let r2 = r.fixed_view::<2, 2>(0, 0).into_owned();
    let t = mean_y - r2 * mean_x;
    Ok(Alignment::new(r, Vector3::new(t.x, t.y, 0.0), 1.0))
}

/// The rigid motion that puts the estimate's first pose on the truth's.
pub fn origin(truth0: &Isometry3<f64>, estimate0: &Isometry3<f64>) -> Alignment {
    let m = truth0 * estimate0.inverse();
    Alignment::new(
        *m.rotation.to_rotation_matrix().matrix(),
        m.translation.vector,
        1.0,
    )
}

/// Scale only: Umeyama's scale, applied without its rotation and translation (as evo does).
pub fn scale_only(x: &[Vector3<f64>], y: &[Vector3<f64>]) -> Result<Alignment, CompareError> {
    let a = umeyama(x, y, true)?;
    Ok(Alignment::new(
        Matrix3::identity(),
        Vector3::zeros(),
        a.scale,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud() -> Vec<Vector3<f64>> {
        (0..20)
            .map(|i| {
                let t = i as f64 * 0.3;
                Vector3::new(t.cos() * 2.0, t.sin(), 0.1 * t * t)
            })
            .collect()
    }

    #[test]
    fn umeyama_recovers_a_similarity() {
        let x = cloud();
        let r = Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        let t = Vector3::new(1.0, -2.0, 0.5);
        let y: Vec<_> = x.iter().map(|p| r * (p * 1.7) + t).collect();
        let a = umeyama(&x, &y, true).unwrap();
        assert!((a.scale - 1.7).abs() < 1e-12);
        for (p, q) in x.iter().zip(&y) {
            let back = a.apply(&Isometry3::translation(p.x, p.y, p.z));
            assert!((back.translation.vector - q).norm() < 1e-12);
        }
    }

    #[test]
    fn a_straight_line_is_degenerate() {
        let x: Vec<_> = (0..10)
            .map(|i| Vector3::new(i as f64, 2.0 * i as f64, 0.0))
            .collect();
        let e = umeyama(&x, &x, false).unwrap_err();
        assert!(e.to_string().contains("degenerate alignment"), "{e}");
        assert!(e.to_string().contains("line"), "{e}");
    }

    #[test]
    fn se2_recovers_yaw_and_xy_and_leaves_z() {
        let x = cloud();
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 2.5);
        let y: Vec<_> = x
            .iter()
            .map(|p| r * p + Vector3::new(0.4, -1.0, 0.0))
            .collect();
        let a = se2(&x, &y).unwrap();
        assert!((a.yaw_deg() - 2.5f64.to_degrees()).abs() < 1e-9);
        assert!((a.translation[0] - 0.4).abs() < 1e-12 && (a.translation[1] + 1.0).abs() < 1e-12);
        assert_eq!(a.translation[2], 0.0);
        // a straight line still fixes a planar alignment
        let line: Vec<_> = (0..5).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
        let turned: Vec<_> = line.iter().map(|p| r * p).collect();
        assert!((se2(&line, &turned).unwrap().yaw_deg() - 2.5f64.to_degrees()).abs() < 1e-9);
        let point = vec![Vector3::new(1.0, 1.0, 0.0); 4];
        assert!(se2(&point, &point).is_err());
    }
}
