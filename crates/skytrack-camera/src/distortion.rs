//! Lens distortion models on normalized image coordinates (x/z, y/z), with their Jacobians,
//! their valid domains and their inverses.

use nalgebra::{Matrix2, Vector2};

/// A lens distortion model, with coefficients in ROS (and OpenCV) order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distortion {
    /// An ideal pinhole (a rectified image).
    None,
    /// ROS `plumb_bob`: Brown-Conrady `[k1, k2, p1, p2, k3]`.
    PlumbBob([f64; 5]),
    /// ROS `rational_polynomial`: `[k1, k2, p1, p2, k3, k4, k5, k6]`, radial term
    /// `(1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)`.
    RationalPolynomial([f64; 8]),
    /// ROS `equidistant` (OpenCV `cv::fisheye`): `[k1, k2, k3, k4]`,
    /// `θd = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)` with θ the angle off the optical axis.
    Equidistant([f64; 4]),
}

/// Newton iterations allowed when inverting the distortion.
pub(crate) const MAX_ITERATIONS: u32 = 100;

/// Why an inversion failed, before the model adds the pixel to the error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum InverseFailure {
    /// No solution within the iteration budget (or no preimage at all in the valid domain).
    NotConverged { iterations: u32, residual: f64 },
}

impl Distortion {
    /// The `distortion_model` string ROS uses (`plumb_bob` for [`Distortion::None`], whose
    /// coefficients are all zero).
    pub fn ros_name(&self) -> &'static str {
        match self {
            Distortion::None | Distortion::PlumbBob(_) => "plumb_bob",
            Distortion::RationalPolynomial(_) => "rational_polynomial",
            Distortion::Equidistant(_) => "equidistant",
        }
    }

    /// The coefficients in ROS order (`D` of CameraInfo); five zeros for [`Distortion::None`].
    pub fn coefficients(&self) -> Vec<f64> {
        match self {
            Distortion::None => vec![0.0; 5],
            Distortion::PlumbBob(d) => d.to_vec(),
            Distortion::RationalPolynomial(d) => d.to_vec(),
            Distortion::Equidistant(d) => d.to_vec(),
        }
    }

    /// Whether the model changes any point (all-zero polynomial coefficients do not; an
    /// equidistant model always does, even with zero coefficients).
    pub fn is_distorted(&self) -> bool {
        match self {
            Distortion::None => false,
            Distortion::PlumbBob(d) => d.iter().any(|c| *c != 0.0),
            Distortion::RationalPolynomial(d) => d.iter().any(|c| *c != 0.0),
            Distortion::Equidistant(_) => true,
        }
    }

    fn rational_coefficients(&self) -> Option<[f64; 8]> {
        match *self {
            Distortion::PlumbBob([k1, k2, p1, p2, k3]) => Some([k1, k2, p1, p2, k3, 0.0, 0.0, 0.0]),
            Distortion::RationalPolynomial(d) => Some(d),
            _ => None,
        }
    }

    /// Distorted normalized coordinates of an ideal (undistorted) normalized point.
    pub fn distort(&self, p: &Vector2<f64>) -> Vector2<f64> {
        self.distort_with_jacobian(p).0
    }

    /// Distorted point and d(distorted)/d(undistorted).
    pub fn distort_with_jacobian(&self, p: &Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        match self {
            Distortion::None => (*p, Matrix2::identity()),
            Distortion::Equidistant(k) => equidistant_distort(k, p),
            _ => match self.rational_coefficients() {
                Some(k) => rational_distort(&k, p),
                None => (*p, Matrix2::identity()),
            },
        }
    }

    /// The largest undistorted normalized radius (`sqrt(x² + y²) / z`) up to which the model is
    /// one-to-one. Past it a polynomial folds back onto the image, so points there would project
    /// to plausible but wrong pixels; `INFINITY` when the model never folds.
    pub fn max_radius(&self) -> f64 {
        match self {
            Distortion::None => f64::INFINITY,
            Distortion::Equidistant(k) => {
                let theta = equidistant_max_theta(k);
                if theta >= std::f64::consts::FRAC_PI_2 {
                    f64::INFINITY
                } else {
                    theta.tan()
                }
            }
            _ => match self.rational_coefficients() {
                Some(k) => rational_max_radius(&k),
                None => f64::INFINITY,
            },
        }
    }

    /// The ideal normalized point whose distortion is `distorted`, searched only within
    /// `max_radius` (the value of [`Distortion::max_radius`], passed in because models cache it).
    pub(crate) fn undistort(
        &self,
        distorted: &Vector2<f64>,
        max_radius: f64,
    ) -> Result<Vector2<f64>, InverseFailure> {
        match self {
            Distortion::None => Ok(*distorted),
            Distortion::Equidistant(k) => equidistant_undistort(k, distorted, max_radius),
            _ => match self.rational_coefficients() {
                Some(_) => self.newton_undistort(distorted, max_radius),
                None => Ok(*distorted),
            },
        }
    }

    /// Damped Newton on the 2-D map (tangential terms break the radial symmetry, so a 1-D
    /// search is not enough); steps are halved while they leave the valid domain or fail to
    /// reduce the residual.
    fn newton_undistort(
        &self,
        target: &Vector2<f64>,
        max_radius: f64,
    ) -> Result<Vector2<f64>, InverseFailure> {
        let tolerance = 1e-13 * (1.0 + target.norm());
        let mut x = *target;
        if x.norm() > max_radius {
            x *= 0.99 * max_radius / x.norm();
        }
        let (mut f, mut jac) = self.distort_with_jacobian(&x);
        let mut residual = (f - target).norm();
        for iteration in 0..MAX_ITERATIONS {
            if residual <= tolerance {
                return Ok(x);
            }
            let Some(inverse) = jac.try_inverse() else {
                return Err(InverseFailure::NotConverged {
                    iterations: iteration,
                    residual,
                });
            };
            let step = inverse * (f - target);
            let mut scale = 1.0;
            let mut accepted = false;
            for _ in 0..40 {
                let candidate = x - step * scale;
                if candidate.norm() <= max_radius {
                    let (cf, cj) = self.distort_with_jacobian(&candidate);
                    let cr = (cf - target).norm();
                    if cr.is_finite() && cr < residual {
                        x = candidate;
                        f = cf;
                        jac = cj;
                        residual = cr;
                        accepted = true;
                        break;
                    }
                }
                scale *= 0.5;
            }
            if !accepted {
                return Err(InverseFailure::NotConverged {
                    iterations: iteration + 1,
                    residual,
                });
            }
        }
        if residual <= tolerance {
            Ok(x)
        } else {
            Err(InverseFailure::NotConverged {
                iterations: MAX_ITERATIONS,
                residual,
            })
        }
    }
}

fn rational_radial(k: &[f64; 8], r2: f64) -> (f64, f64, f64) {
    let num = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
    let den = 1.0 + r2 * (k[5] + r2 * (k[6] + r2 * k[7]));
    let dnum = k[0] + r2 * (2.0 * k[1] + 3.0 * r2 * k[4]);
    let dden = k[5] + r2 * (2.0 * k[6] + 3.0 * r2 * k[7]);
    // radial factor, its derivative with respect to r², and the denominator (sign matters)
    (num / den, (dnum * den - num * dden) / (den * den), den)
}

fn rational_distort(k: &[f64; 8], p: &Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
    let (x, y) = (p.x, p.y);
    let (p1, p2) = (k[2], k[3]);
    let r2 = x * x + y * y;
    let (radial, dradial, _) = rational_radial(k, r2);
    let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    let dxdx = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x;
    let dxdy = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    let dydx = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    let dydy = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x;
    (Vector2::new(xd, yd), Matrix2::new(dxdx, dxdy, dydx, dydy))
}

/// First radius where `r * radial(r²)` stops increasing or the denominator reaches zero,
/// found on a geometric scan (1e-4 .. 1e4, about 0.1 % steps) and refined by bisection.
fn rational_max_radius(k: &[f64; 8]) -> f64 {
    let ok = |r: f64| {
        let (radial, dradial, den) = rational_radial(k, r * r);
        den > 0.0 && radial + 2.0 * r * r * dradial > 0.0
    };
    let mut previous = 0.0;
    let mut r = 1e-4;
    while r < 1e4 {
        if !ok(r) {
            let (mut lo, mut hi) = (previous, r);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if ok(mid) { lo = mid } else { hi = mid }
            }
            return lo;
        }
        previous = r;
        r *= 1.001;
    }
    f64::INFINITY
}

fn equidistant_theta_d(k: &[f64; 4], theta: f64) -> (f64, f64) {
    let t2 = theta * theta;
    let poly = 1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])));
    let dpoly = 1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])));
    (theta * poly, dpoly)
}

/// First angle where θd(θ) stops increasing, capped at 90° (the model needs z > 0).
fn equidistant_max_theta(k: &[f64; 4]) -> f64 {
    let limit = std::f64::consts::FRAC_PI_2;
    let steps = 20_000;
    let mut previous = 0.0;
    for i in 1..=steps {
        let theta = limit * f64::from(i) / f64::from(steps);
        if equidistant_theta_d(k, theta).1 <= 0.0 {
            let (mut lo, mut hi) = (previous, theta);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if equidistant_theta_d(k, mid).1 > 0.0 {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            return lo;
        }
        previous = theta;
    }
    limit
}

fn equidistant_distort(k: &[f64; 4], p: &Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
    let r = p.norm();
    if r < 1e-10 {
        // scale = θd/r -> 1 and its derivative -> 0 at the axis
        return (*p, Matrix2::identity());
    }
    let theta = r.atan();
    let (theta_d, dtheta_d) = equidistant_theta_d(k, theta);
    let scale = theta_d / r;
    let dtheta_dr = 1.0 / (1.0 + r * r);
    let dscale_dr = (dtheta_d * dtheta_dr * r - theta_d) / (r * r);
    let (ux, uy) = (p.x / r, p.y / r);
    let jac = Matrix2::new(
        scale + p.x * dscale_dr * ux,
        p.x * dscale_dr * uy,
        p.y * dscale_dr * ux,
        scale + p.y * dscale_dr * uy,
    );
    (p * scale, jac)
}

/// The model is radial, so inversion is a 1-D problem in θ on `[0, θmax]` where θd(θ) is
/// increasing: a bracketed Newton search always converges there, and a θd beyond θd(θmax)
/// has no preimage, which is reported rather than clamped.
fn equidistant_undistort(
    k: &[f64; 4],
    distorted: &Vector2<f64>,
    max_radius: f64,
) -> Result<Vector2<f64>, InverseFailure> {
    let theta_d = distorted.norm();
    if theta_d < 1e-14 {
        return Ok(*distorted);
    }
    let theta_max = if max_radius.is_finite() {
        max_radius.atan()
    } else {
        std::f64::consts::FRAC_PI_2
    };
    let top = equidistant_theta_d(k, theta_max).0;
    if theta_d.is_nan() || theta_d >= top {
        return Err(InverseFailure::NotConverged {
            iterations: 0,
            residual: theta_d - top,
        });
    }
    let (mut lo, mut hi) = (0.0, theta_max);
    let mut theta = theta_d.min(0.5 * theta_max);
    let mut residual = f64::INFINITY;
    for _ in 0..MAX_ITERATIONS {
        let (value, slope) = equidistant_theta_d(k, theta);
        let error = value - theta_d;
        residual = error.abs();
        if residual <= 1e-15 * (1.0 + theta_d) {
            if theta >= std::f64::consts::FRAC_PI_2 {
                break;
            }
            let r = theta.tan();
            return Ok(distorted * (r / theta_d));
        }
        if error > 0.0 {
            hi = theta
        } else {
            lo = theta
        }
        let mut next = theta - error / slope;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if next == theta {
            break;
        }
        theta = next;
    }
    // a bracket narrowed to adjacent floats is as converged as f64 allows
    if (hi - lo) <= 4.0 * f64::EPSILON * hi && theta < std::f64::consts::FRAC_PI_2 {
        return Ok(distorted * (theta.tan() / theta_d));
    }
    Err(InverseFailure::NotConverged {
        iterations: MAX_ITERATIONS,
        residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn numeric_jacobian(d: &Distortion, p: &Vector2<f64>) -> Matrix2<f64> {
        let h = 1e-6;
        let mut j = Matrix2::zeros();
        for c in 0..2 {
            let mut a = *p;
            let mut b = *p;
            a[c] += h;
            b[c] -= h;
            let diff = (d.distort(&a) - d.distort(&b)) / (2.0 * h);
            j.set_column(c, &diff);
        }
        j
    }

    fn models() -> Vec<Distortion> {
        vec![
            Distortion::None,
            Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0]),
            Distortion::RationalPolynomial([1.8, 0.55, 0.0008, -0.0011, 0.012, 2.05, 1.05, 0.09]),
            Distortion::Equidistant([-0.013, 0.021, -0.012, 0.003]),
        ]
    }

    #[test]
    fn distortion_jacobian_matches_finite_differences() {
        for d in models() {
            for &(x, y) in &[
                (0.0, 0.0),
                (0.3, -0.2),
                (-0.8, 0.6),
                (1.1, 0.9),
                (1e-12, 0.0),
            ] {
                let p = Vector2::new(x, y);
                let analytic = d.distort_with_jacobian(&p).1;
                let numeric = numeric_jacobian(&d, &p);
                assert!(
                    (analytic - numeric).abs().max() < 1e-6,
                    "{d:?} at {p:?}: {analytic} vs {numeric}"
                );
            }
        }
    }

    #[test]
    fn undistort_inverts_distort() {
        for d in models() {
            let max = d.max_radius();
            for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.8, 0.6), (1.1, 0.9)] {
                let p = Vector2::new(x, y);
                let back = d.undistort(&d.distort(&p), max).expect("in domain");
                assert!((back - p).norm() < 1e-11, "{d:?}: {p:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn folding_polynomial_has_finite_domain() {
        // f(r) = r (1 - 0.5 r²) peaks at r = sqrt(2/3)
        let d = Distortion::PlumbBob([-0.5, 0.0, 0.0, 0.0, 0.0]);
        assert!((d.max_radius() - (2.0f64 / 3.0).sqrt()).abs() < 1e-9);
        assert_eq!(
            Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0]).max_radius(),
            f64::INFINITY
        );
        // θd' = 1 - 3 θ² vanishes at θ = 1/sqrt(3)
        let f = Distortion::Equidistant([-1.0, 0.0, 0.0, 0.0]);
        assert!((f.max_radius().atan() - (1.0f64 / 3.0).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn no_preimage_is_reported() {
        let d = Distortion::PlumbBob([-0.5, 0.0, 0.0, 0.0, 0.0]);
        let max = d.max_radius();
        // the fold peaks at f = 0.544; 0.7 has no preimage on the one-to-one branch
        assert!(matches!(
            d.undistort(&Vector2::new(0.7, 0.0), max),
            Err(InverseFailure::NotConverged { .. })
        ));
        let f = Distortion::Equidistant([-1.0, 0.0, 0.0, 0.0]);
        assert!(
            f.undistort(&Vector2::new(0.9, 0.0), f.max_radius())
                .is_err()
        );
    }
}
