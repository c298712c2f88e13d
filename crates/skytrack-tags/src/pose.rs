//! Planar pose: both IPPE solutions of a square tag, Levenberg-Marquardt refinement through the
//! full camera model, and a covariance from the Jacobian.
//!
//! IPPE (Collins & Bartoli, "Infinitesimal Plane-based Pose Estimation", IJCV 2014) is written
//! here rather than taken from OpenCV to avoid a C++ dependency; it is checked against OpenCV's
//! `SOLVEPNP_IPPE_SQUARE` by an interop test.

use nalgebra::{
    Isometry3, Matrix2, Matrix3, Matrix6, Point2, Point3, Rotation3, SMatrix, SVector,
    Translation3, UnitQuaternion, Vector2, Vector3, Vector6,
};

use crate::TagCamera;

/// One pose hypothesis with its fit to the observed corners.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseCandidate {
    /// Maps tag-frame points (m) into the camera optical frame. In
    /// [`crate::RobotObservation::candidates`] it is a `camera_from_robot`.
    pub camera_from_tag: Isometry3<f64>,
    /// Root-mean-square pixel distance between observed and reprojected corners.
    pub reprojection_rms_px: f64,
}

/// Homography from model (x, y) to image (u, v) through 4 point pairs, with h33 = 1. That
/// normalisation is safe here: it fails only if the model origin projects to infinity.
pub fn homography_from_4(
    model: &[Point2<f64>; 4],
    image: &[Point2<f64>; 4],
) -> Option<Matrix3<f64>> {
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for i in 0..4 {
        let (x, y) = (model[i].x, model[i].y);
        let (u, v) = (image[i].x, image[i].y);
        let r = 2 * i;
        a.fixed_view_mut::<1, 8>(r, 0)
            .copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
        a.fixed_view_mut::<1, 8>(r + 1, 0).copy_from_slice(&[
            0.0,
            0.0,
            0.0,
            x,
            y,
            1.0,
            -v * x,
            -v * y,
        ]);
        b[r] = u;
        b[r + 1] = v;
    }
    let h = a.lu().solve(&b)?;
    let m = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
    m.iter().all(|v| v.is_finite()).then_some(m)
}

/// Both IPPE poses of a square tag of edge `size` from its corners in undistorted normalized
/// coordinates (order as [`crate::Detection::corners`]). Unsorted; `None` for a degenerate quad.
pub fn ippe_square(normalized: &[Point2<f64>; 4], size: f64) -> Option<[Isometry3<f64>; 2]> {
    if !(size.is_finite() && size > 0.0) {
        return None;
    }
    let h = size / 2.0;
    let model = [
        Point2::new(-h, -h),
        Point2::new(h, -h),
        Point2::new(h, h),
        Point2::new(-h, h),
    ];
    // Solve in unit-square coordinates for conditioning, then rescale.
    let unit = model.map(|p| Point2::new(p.x / h, p.y / h));
    let hu = homography_from_4(&unit, normalized)?;
    let hm = hu * Matrix3::new(1.0 / h, 0.0, 0.0, 0.0, 1.0 / h, 0.0, 0.0, 0.0, 1.0);
    // Jacobian of the homography at the model origin, and the origin's image.
    let v = Vector2::new(hm[(0, 2)], hm[(1, 2)]);
    let j = Matrix2::new(
        hm[(0, 0)] - hm[(2, 0)] * v.x,
        hm[(0, 1)] - hm[(2, 1)] * v.x,
        hm[(1, 0)] - hm[(2, 0)] * v.y,
        hm[(1, 1)] - hm[(2, 1)] * v.y,
    );
    let rotations = ippe_rotations(&j, &v)?;
    let model3: Vec<Point3<f64>> = model.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
    let mut out = [Isometry3::identity(); 2];
    for (k, r) in rotations.iter().enumerate() {
        let t = planar_translation(r, &model3, normalized)?;
        out[k] = Isometry3::from_parts(
            Translation3::from(t),
            UnitQuaternion::from_rotation_matrix(r),
        );
    }
    Some(out)
}

/// The two rotations whose plane-to-image Jacobian at the origin is `j`, with the origin imaged at
/// `v` (IPPE, section 4).
fn ippe_rotations(j: &Matrix2<f64>, v: &Vector2<f64>) -> Option<[Rotation3<f64>; 2]> {
    let s = Vector3::new(v.x, v.y, 1.0);
    let s_norm = s.norm();
    // Rv turns the viewing ray of the origin onto the optical axis.
    let rv = Rotation3::rotation_between(&(s / s_norm), &Vector3::z())
        .unwrap_or_else(Rotation3::identity);
    let rvm = rv.matrix();
    // Jacobian of the image-plane map induced by Rv, at v: (1/|s|) [I | -u'] Rv[:, 0..2], u' = 0.
    let b = Matrix2::new(rvm[(0, 0)], rvm[(0, 1)], rvm[(1, 0)], rvm[(1, 1)]) / s_norm;
    let a = b * j;
    let svd = a.svd(false, false);
    let gamma = svd.singular_values.max();
    if !(gamma.is_finite() && gamma > 0.0) {
        return None;
    }
    let rt = a / gamma;
    // b b^T = I - Rt^T Rt, rank one; b = (b1, b2) up to sign.
    let c = Matrix2::identity() - rt.transpose() * rt;
    let (c00, c01, c11) = (c[(0, 0)].max(0.0), c[(0, 1)], c[(1, 1)].max(0.0));
    let bvec = if c00 >= c11 {
        let b1 = c00.sqrt();
        Vector2::new(b1, if b1 > 0.0 { c01 / b1 } else { 0.0 })
    } else {
        let b2 = c11.sqrt();
        Vector2::new(if b2 > 0.0 { c01 / b2 } else { 0.0 }, b2)
    };
    let mut out = [Rotation3::identity(); 2];
    for (k, sign) in [1.0, -1.0].into_iter().enumerate() {
        let r1 = Vector3::new(rt[(0, 0)], rt[(1, 0)], sign * bvec.x);
        let r2 = Vector3::new(rt[(0, 1)], rt[(1, 1)], sign * bvec.y);
        let r3 = r1.cross(&r2);
        let rp = Matrix3::from_columns(&[r1, r2, r3]);
        // Re-orthonormalise against rounding before it becomes a rotation.
        let r = Rotation3::from_matrix(&(rv.inverse().matrix() * rp));
        out[k] = r;
    }
    Some(out)
}

/// Least-squares translation given the rotation: x_i (r3.m + tz) = r1.m + tx, and the same for y.
fn planar_translation(
    r: &Rotation3<f64>,
    model: &[Point3<f64>],
    normalized: &[Point2<f64>],
) -> Option<Vector3<f64>> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for (m, u) in model.iter().zip(normalized) {
        let rm = r * m.coords;
        for (row, rhs) in [
            (Vector3::new(1.0, 0.0, -u.x), u.x * rm.z - rm.x),
            (Vector3::new(0.0, 1.0, -u.y), u.y * rm.z - rm.y),
        ] {
            ata += row * row.transpose();
            atb += row * rhs;
        }
    }
    ata.cholesky().map(|c| c.solve(&atb))
}

/// RMS pixel reprojection error of `model` points under `camera_from_model`; `None` if a point
/// does not project.
pub fn reprojection_rms(
    camera: &dyn TagCamera,
    model: &[Point3<f64>],
    pixels: &[Point2<f64>],
    camera_from_model: &Isometry3<f64>,
) -> Option<f64> {
    if model.is_empty() || model.len() != pixels.len() {
        return None;
    }
    let mut sum = 0.0;
    for (m, px) in model.iter().zip(pixels) {
        let p = camera.project(&(camera_from_model * m).coords)?;
        sum += (p - px).norm_squared();
    }
    Some((sum / model.len() as f64).sqrt())
}

/// Result of [`refine`].
#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    /// Maps model points (m) into the camera optical frame, at the optimum.
    pub camera_from_model: Isometry3<f64>,
    /// Root-mean-square pixel distance between observed and reprojected points there.
    pub reprojection_rms_px: f64,
    /// Covariance of (tx, ty, tz, rx, ry, rz): translation of the model origin and a small
    /// rotation `exp(r) * R`, both in the camera optical frame; from `sigma_px^2 (J^T J)^-1`.
    pub covariance: Matrix6<f64>,
    /// Levenberg-Marquardt iterations run (at most 50).
    pub iterations: usize,
}

/// Levenberg-Marquardt on the pixel reprojection error through the full camera model.
pub fn refine(
    camera: &dyn TagCamera,
    model: &[Point3<f64>],
    pixels: &[Point2<f64>],
    initial: &Isometry3<f64>,
    sigma_px: f64,
) -> Option<Refined> {
    const MAX_ITER: usize = 50;
    if model.len() < 3 || model.len() != pixels.len() {
        return None;
    }
    let mut pose = *initial;
    let mut lambda = 1e-3;
    let (mut jtj, mut jtr, mut cost) = normal_equations(camera, model, pixels, &pose)?;
    let mut iterations = 0;
    for _ in 0..MAX_ITER {
        iterations += 1;
        let mut damped = jtj;
        for i in 0..6 {
            damped[(i, i)] += lambda * jtj[(i, i)].max(1e-9);
        }
        let Some(delta) = damped.cholesky().map(|c| -c.solve(&jtr)) else {
            lambda *= 10.0;
            continue;
        };
        let candidate = apply_delta(&pose, &delta);
        match normal_equations(camera, model, pixels, &candidate) {
            Some((j2, r2, c2)) if c2 <= cost => {
                let converged = (cost - c2) <= 1e-14 * cost.max(1e-30) || delta.norm() < 1e-12;
                pose = candidate;
                (jtj, jtr, cost) = (j2, r2, c2);
                lambda = (lambda / 10.0).max(1e-12);
                if converged {
                    break;
                }
            }
            _ => {
                lambda *= 10.0;
                if lambda > 1e12 {
                    break;
                }
            }
        }
    }
    let covariance = jtj.try_inverse()? * (sigma_px * sigma_px);
    Some(Refined {
        camera_from_model: pose,
        reprojection_rms_px: (cost / model.len() as f64).sqrt(),
        covariance,
        iterations,
    })
}

/// The pose moved by delta = (translation, rotation), rotation applied on the left.
fn apply_delta(pose: &Isometry3<f64>, delta: &Vector6<f64>) -> Isometry3<f64> {
    let dr = UnitQuaternion::from_scaled_axis(Vector3::new(delta[3], delta[4], delta[5]));
    Isometry3::from_parts(
        Translation3::from(pose.translation.vector + Vector3::new(delta[0], delta[1], delta[2])),
        dr * pose.rotation,
    )
}

/// J^T J, J^T r and the squared-error sum at `pose`.
fn normal_equations(
    camera: &dyn TagCamera,
    model: &[Point3<f64>],
    pixels: &[Point2<f64>],
    pose: &Isometry3<f64>,
) -> Option<(Matrix6<f64>, Vector6<f64>, f64)> {
    let mut jtj = Matrix6::zeros();
    let mut jtr = Vector6::zeros();
    let mut cost = 0.0;
    for (m, px) in model.iter().zip(pixels) {
        let rm = pose.rotation * m.coords;
        let pc = rm + pose.translation.vector;
        let (proj, jp) = camera.project_with_jacobian(&pc)?;
        let r = proj - px;
        // d pc / d(t, w) = [I | -[R m]x]
        let mut dpc = SMatrix::<f64, 3, 6>::zeros();
        dpc.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        dpc.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-rm.cross_matrix()));
        let j = jp * dpc;
        jtj += j.transpose() * j;
        jtr += j.transpose() * r;
        cost += r.norm_squared();
    }
    cost.is_finite().then_some((jtj, jtr, cost))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pinhole;
    use crate::render::tag_corners;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn cam() -> Pinhole {
        Pinhole {
            fx: 800.0,
            fy: 810.0,
            cx: 640.0,
            cy: 480.0,
        }
    }

    fn pose(axis: Vector3<f64>, angle: f64, t: Vector3<f64>) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(t),
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle),
        )
    }

    fn project_all(camera: &Pinhole, p: &Isometry3<f64>, size: f64) -> [Point2<f64>; 4] {
        tag_corners(size).map(|c| camera.project(&(p * c).coords).unwrap())
    }

    fn normalized(camera: &Pinhole, px: &[Point2<f64>; 4]) -> [Point2<f64>; 4] {
        px.map(|p| camera.pixel_to_normalized(&p).unwrap())
    }

    fn angle_between(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
        a.rotation.angle_to(&b.rotation)
    }

    #[test]
    fn ippe_recovers_exact_pose_as_one_of_its_two_solutions() {
        let c = cam();
        let size = 0.16;
        let cases = [
            pose(Vector3::x(), 3.0, Vector3::new(0.1, 0.2, 2.0)),
            pose(
                Vector3::new(1.0, 0.3, 0.1),
                2.6,
                Vector3::new(-0.5, 0.3, 2.5),
            ),
            pose(
                Vector3::new(0.2, 1.0, 0.0),
                0.4,
                Vector3::new(0.0, 0.0, 1.0),
            ),
        ];
        for truth in cases {
            let n = normalized(&c, &project_all(&c, &truth, size));
            let sols = ippe_square(&n, size).unwrap();
            let best = sols
                .iter()
                .map(|s| {
                    (
                        angle_between(s, &truth),
                        (s.translation.vector - truth.translation.vector).norm(),
                    )
                })
                .fold((f64::MAX, f64::MAX), |a, b| if b.0 < a.0 { b } else { a });
            assert!(best.0 < 1e-9 && best.1 < 1e-9, "{truth:?}: {best:?}");
            // Both solutions reproduce the image exactly in the noise-free case only if they coincide;
            // at least the true one must.
            let errs: Vec<f64> = sols
                .iter()
                .map(|s| {
                    reprojection_rms(&c, &tag_corners(size), &project_all(&c, &truth, size), s)
                        .unwrap()
                })
                .collect();
            assert!(
                errs.iter().cloned().fold(f64::MAX, f64::min) < 1e-8,
                "{errs:?}"
            );
        }
    }

    /// Brute force: LM started from many random rotations finds only local minima that are the
    /// (refined) IPPE solutions.
    #[test]
    fn ippe_solutions_are_the_only_local_minima() {
        let c = cam();
        let size = 0.16;
        let truth = pose(
            Vector3::new(1.0, 0.1, 0.0),
            2.9,
            Vector3::new(0.3, -0.2, 2.8),
        );
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.3).unwrap();
        let px = project_all(&c, &truth, size)
            .map(|p| p + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)));
        let model = tag_corners(size);
        let sols = ippe_square(&normalized(&c, &px), size).unwrap();
        let refined: Vec<Isometry3<f64>> = sols
            .iter()
            .map(|s| refine(&c, &model, &px, s, 0.3).unwrap().camera_from_model)
            .collect();
        assert!(
            angle_between(&refined[0], &refined[1]) > 0.05,
            "the two solutions should differ here"
        );
        let mut found = 0;
        for _ in 0..200 {
            let axis = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let start = Isometry3::from_parts(
                truth.translation,
                UnitQuaternion::from_axis_angle(
                    &nalgebra::Unit::new_normalize(axis),
                    rng.random_range(0.0..3.1),
                ),
            );
            let Some(r) = refine(&c, &model, &px, &start, 0.3) else {
                continue;
            };
            // Only minima that face the camera and fit well are relevant (others are behind/degenerate).
            if r.reprojection_rms_px > 2.0 || (r.camera_from_model.rotation * Vector3::z()).z > 0.0
            {
                continue;
            }
            found += 1;
            let d = refined
                .iter()
                .map(|s| angle_between(s, &r.camera_from_model))
                .fold(f64::MAX, f64::min);
            assert!(
                d < 1e-4,
                "LM from a random start found a minimum {d} rad from both IPPE solutions"
            );
        }
        assert!(found > 20, "too few random starts converged: {found}");
    }

    #[test]
    fn refine_reduces_reprojection_error_through_distortion() {
        // A camera with strong radial distortion, which IPPE on normalized points cannot see.
        struct Radial(Pinhole, f64);
        impl TagCamera for Radial {
            fn pixel_to_normalized(&self, p: &Point2<f64>) -> Option<Point2<f64>> {
                let d = self.0.pixel_to_normalized(p)?;
                // Fixed-point inversion of x_d = x (1 + k r^2).
                let mut u = d.coords;
                for _ in 0..50 {
                    u = d.coords / (1.0 + self.1 * u.norm_squared());
                }
                Some(Point2::from(u))
            }
            fn project_with_jacobian(
                &self,
                p: &Vector3<f64>,
            ) -> Option<(Point2<f64>, nalgebra::Matrix2x3<f64>)> {
                let h = 1e-7;
                let f = |q: &Vector3<f64>| -> Option<Point2<f64>> {
                    let (x, y) = (q.x / q.z, q.y / q.z);
                    let s = 1.0 + self.1 * (x * x + y * y);
                    self.0.project(&Vector3::new(x * s, y * s, 1.0))
                };
                let p0 = f(p)?;
                let mut j = nalgebra::Matrix2x3::zeros();
                for k in 0..3 {
                    let mut q = *p;
                    q[k] += h;
                    let d = (f(&q)? - p0) / h;
                    j[(0, k)] = d.x;
                    j[(1, k)] = d.y;
                }
                Some((p0, j))
            }
        }
        let camera = Radial(cam(), -0.2);
        let size = 0.2;
        let truth = pose(
            Vector3::new(1.0, 0.2, 0.1),
            2.8,
            Vector3::new(0.6, 0.4, 1.5),
        );
        let model = tag_corners(size);
        let px = model.map(|m| camera.project(&(truth * m).coords).unwrap());
        let n = px.map(|p| camera.pixel_to_normalized(&p).unwrap());
        let sols = ippe_square(&n, size).unwrap();
        let start = sols
            .iter()
            .min_by(|a, b| {
                reprojection_rms(&camera, &model, &px, a)
                    .unwrap()
                    .total_cmp(&reprojection_rms(&camera, &model, &px, b).unwrap())
            })
            .unwrap();
        // Perturb so that the refinement has work to do.
        let start = apply_delta(start, &Vector6::new(0.01, -0.01, 0.03, 0.02, -0.01, 0.02));
        let before = reprojection_rms(&camera, &model, &px, &start).unwrap();
        let r = refine(&camera, &model, &px, &start, 0.2).unwrap();
        assert!(before > 1.0, "perturbation too small: {before}");
        assert!(
            r.reprojection_rms_px < 1e-6,
            "{before} -> {}",
            r.reprojection_rms_px
        );
        assert!((r.camera_from_model.translation.vector - truth.translation.vector).norm() < 1e-7);
    }

    #[test]
    fn covariance_matches_monte_carlo_scatter() {
        let c = cam();
        let size = 0.16;
        let sigma = 0.25;
        let truth = pose(
            Vector3::new(1.0, 0.1, 0.05),
            2.7,
            Vector3::new(0.2, 0.1, 2.0),
        );
        let model = tag_corners(size);
        let clean = project_all(&c, &truth, size);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let noise = Normal::new(0.0, sigma).unwrap();
        let mut samples = Vec::new();
        let mut predicted = None;
        for _ in 0..400 {
            let px =
                clean.map(|p| p + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)));
            let r = refine(&c, &model, &px, &truth, sigma).unwrap();
            samples.push(r.camera_from_model.translation.vector - truth.translation.vector);
            predicted.get_or_insert(r.covariance);
        }
        let predicted = predicted.unwrap();
        for axis in 0..3 {
            let var: f64 =
                samples.iter().map(|d| d[axis] * d[axis]).sum::<f64>() / samples.len() as f64;
            let ratio = var / predicted[(axis, axis)];
            assert!(
                (0.6..1.6).contains(&ratio),
                "axis {axis}: empirical {var:e} predicted {:e}",
                predicted[(axis, axis)]
            );
        }
    }

    #[test]
    fn degenerate_input_gives_none_not_a_panic() {
        let p = Point2::new(0.1, 0.1);
        assert!(ippe_square(&[p; 4], 0.1).is_none());
        assert!(ippe_square(&[p, p, p, p], f64::NAN).is_none());
        let nan = Point2::new(f64::NAN, 0.0);
        assert!(ippe_square(&[nan, p, p, p], 0.1).is_none());
    }
}
