//! The camera model: intrinsics, distortion, rectification and projection.

use nalgebra::{Matrix2, Matrix2x3, Matrix3, Matrix3x4, Point2, Vector2, Vector3};

use crate::CameraError;
use crate::distortion::{Distortion, InverseFailure};

/// A calibrated camera as ROS describes it in CameraInfo: image size, intrinsics `K`,
/// lens distortion, rectification rotation `R` (rectified frame from camera frame) and the
/// projection matrix `P` of the rectified image.
///
/// Pixel convention: OpenCV/ROS, pixel centres at integer coordinates. Optical frame: x right,
/// y down, z forward.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraModel {
    width: u32,
    height: u32,
    k: Matrix3<f64>,
    distortion: Distortion,
    r: Matrix3<f64>,
    p: Matrix3x4<f64>,
    /// Cached [`Distortion::max_radius`].
    max_radius: f64,
}

impl CameraModel {
    /// A camera with `R = I` and `P = [K | 0]`. `k` is taken as given; the ROS constructors
    /// validate their input, this one trusts the caller.
    pub fn new(width: u32, height: u32, k: Matrix3<f64>, distortion: Distortion) -> Self {
        let mut p = Matrix3x4::zeros();
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&k);
        Self::with_rectification(width, height, k, distortion, Matrix3::identity(), p)
    }

    /// A camera with an explicit rectification rotation and projection matrix.
    pub fn with_rectification(
        width: u32,
        height: u32,
        k: Matrix3<f64>,
        distortion: Distortion,
        r: Matrix3<f64>,
        p: Matrix3x4<f64>,
    ) -> Self {
        let max_radius = distortion.max_radius();
        Self {
            width,
            height,
            k,
            distortion,
            r,
            p,
            max_radius,
        }
    }

    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Intrinsic matrix `K`.
    pub fn k(&self) -> &Matrix3<f64> {
        &self.k
    }

    /// Lens distortion.
    pub fn distortion(&self) -> &Distortion {
        &self.distortion
    }

    /// Rectification rotation `R`: a point in the rectified frame is `R *` the point in the
    /// camera frame (identity for a monocular calibration).
    pub fn r(&self) -> &Matrix3<f64> {
        &self.r
    }

    /// Projection matrix `P` of the rectified image.
    pub fn p(&self) -> &Matrix3x4<f64> {
        &self.p
    }

    /// Focal lengths and principal point `(fx, fy, cx, cy)`.
    pub fn intrinsics(&self) -> (f64, f64, f64, f64) {
        (
            self.k[(0, 0)],
            self.k[(1, 1)],
            self.k[(0, 2)],
            self.k[(1, 2)],
        )
    }

    /// The largest undistorted normalized radius the model accepts (see
    /// [`Distortion::max_radius`]).
    pub fn max_normalized_radius(&self) -> f64 {
        self.max_radius
    }

    /// Whether pixels of this camera need undistorting.
    pub fn is_distorted(&self) -> bool {
        self.distortion.is_distorted()
    }

    /// Whether a pixel lies inside the image (pixel centres at integers, so the image covers
    /// `[-0.5, width - 0.5) x [-0.5, height - 0.5)`).
    pub fn contains(&self, pixel: &Point2<f64>) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x < f64::from(self.width) - 0.5
            && pixel.y < f64::from(self.height) - 0.5
    }

    fn in_domain(&self, normalized: &Vector2<f64>) -> bool {
        normalized.x.is_finite() && normalized.y.is_finite() && normalized.norm() <= self.max_radius
    }

    fn apply_k(&self, d: &Vector2<f64>) -> Point2<f64> {
        let k = &self.k;
        Point2::new(
            k[(0, 0)] * d.x + k[(0, 1)] * d.y + k[(0, 2)],
            k[(1, 1)] * d.y + k[(1, 2)],
        )
    }

    fn k_2x2(&self) -> Matrix2<f64> {
        Matrix2::new(self.k[(0, 0)], self.k[(0, 1)], 0.0, self.k[(1, 1)])
    }

    /// Distorted normalized coordinates of a pixel (`K⁻¹` only).
    pub fn pixel_to_distorted_normalized(&self, pixel: &Point2<f64>) -> Vector2<f64> {
        let (fx, fy, cx, cy) = self.intrinsics();
        let y = (pixel.y - cy) / fy;
        let x = (pixel.x - cx - self.k[(0, 1)] * y) / fx;
        Vector2::new(x, y)
    }

    /// Distorted pixel of a point in the optical frame; `None` when `z <= 0` or the point lies
    /// outside the distortion's one-to-one domain (where it would fold onto a wrong pixel).
    pub fn project(&self, point_in_camera: &Vector3<f64>) -> Option<Point2<f64>> {
        if point_in_camera.z.is_nan() || point_in_camera.z <= 0.0 {
            return None;
        }
        self.normalized_to_pixel(&Point2::new(
            point_in_camera.x / point_in_camera.z,
            point_in_camera.y / point_in_camera.z,
        ))
    }

    /// Pixel and d(pixel)/d(point) (2x3), for pose refinement.
    pub fn project_with_jacobian(
        &self,
        point_in_camera: &Vector3<f64>,
    ) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
        let z = point_in_camera.z;
        if z.is_nan() || z <= 0.0 {
            return None;
        }
        let normalized = Vector2::new(point_in_camera.x / z, point_in_camera.y / z);
        if !self.in_domain(&normalized) {
            return None;
        }
        let (distorted, d_distorted) = self.distortion.distort_with_jacobian(&normalized);
        let d_normalized = Matrix2x3::new(
            1.0 / z,
            0.0,
            -normalized.x / z,
            0.0,
            1.0 / z,
            -normalized.y / z,
        );
        Some((
            self.apply_k(&distorted),
            self.k_2x2() * d_distorted * d_normalized,
        ))
    }

    /// Distorted pixel of ideal normalized coordinates (x/z, y/z); `None` outside the domain.
    pub fn normalized_to_pixel(&self, normalized: &Point2<f64>) -> Option<Point2<f64>> {
        let n = normalized.coords;
        if !self.in_domain(&n) {
            return None;
        }
        Some(self.apply_k(&self.distortion.distort(&n)))
    }

    /// Ideal normalized coordinates (x/z, y/z) of a distorted pixel, by iterating to
    /// convergence (not a fixed iteration count): errors instead of an approximate answer.
    pub fn undistort_to_normalized(&self, pixel: &Point2<f64>) -> Result<Point2<f64>, CameraError> {
        if !(pixel.x.is_finite() && pixel.y.is_finite()) {
            return Err(CameraError::NotConverged {
                u: pixel.x,
                v: pixel.y,
                iterations: 0,
                residual: f64::NAN,
            });
        }
        let distorted = self.pixel_to_distorted_normalized(pixel);
        match self.distortion.undistort(&distorted, self.max_radius) {
            Ok(n) => Ok(Point2::from(n)),
            Err(InverseFailure::NotConverged {
                iterations,
                residual,
            }) => Err(CameraError::NotConverged {
                u: pixel.x,
                v: pixel.y,
                iterations,
                residual,
            }),
        }
    }

    /// Unit ray in the optical frame through a distorted pixel.
    pub fn unproject(&self, pixel: &Point2<f64>) -> Result<Vector3<f64>, CameraError> {
        let n = self.undistort_to_normalized(pixel)?;
        Ok(Vector3::new(n.x, n.y, 1.0).normalize())
    }

    /// This camera's raw pixel that sees what `rectified` sees at `rectified_pixel`, the
    /// rectified frame being `R *` this camera's frame (what `initUndistortRectifyMap`
    /// tabulates). `None` behind the camera or outside the domain.
    pub fn unrectify_point(
        &self,
        rectified: &CameraModel,
        rectified_pixel: &Point2<f64>,
    ) -> Option<Point2<f64>> {
        let ray_in_rectified = rectified.unproject(rectified_pixel).ok()?;
        self.project(&(self.r.transpose() * ray_in_rectified))
    }

    /// The pixel of `rectified` that sees what this camera sees at raw `pixel` (what
    /// `undistortPoints(K, D, R, P)` returns).
    pub fn rectify_point(
        &self,
        rectified: &CameraModel,
        pixel: &Point2<f64>,
    ) -> Result<Point2<f64>, CameraError> {
        let ray = self.unproject(pixel)?;
        rectified
            .project(&(self.r * ray))
            .ok_or(CameraError::NotVisible {
                u: pixel.x,
                v: pixel.y,
            })
    }

    /// A distortion-free pinhole of the same size for rectified images, with the camera matrix
    /// OpenCV's `getOptimalNewCameraMatrix` would choose: `alpha = 0` keeps only valid pixels,
    /// `alpha = 1` keeps all source pixels. Unlike OpenCV, the image border is undistorted to
    /// convergence (OpenCV's fixed 5 iterations move the result by up to a few pixels on
    /// strongly distorted lenses). Border points that cannot be undistorted are left out.
    pub fn rectified(&self, alpha: f64) -> CameraModel {
        self.rectified_with_size(alpha, self.width, self.height)
    }

    /// [`CameraModel::rectified`] for a rectified image of another size.
    pub fn rectified_with_size(&self, alpha: f64, width: u32, height: u32) -> CameraModel {
        let new_k = crate::rectify::optimal_new_camera_matrix(self, alpha, width, height);
        CameraModel::new(width, height, new_k, Distortion::None)
    }

    /// The distortion-free model of images rectified with this camera's own `P` (what ROS
    /// `image_proc` produces): `K = P[:, :3]`.
    pub fn rectified_by_projection(&self) -> CameraModel {
        let k: Matrix3<f64> = self.p.fixed_view::<3, 3>(0, 0).into_owned();
        CameraModel::new(self.width, self.height, k, Distortion::None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis() -> CameraModel {
        let k = Matrix3::new(1160.57, 0.0, 1053.60, 0.0, 1161.45, 754.44, 0.0, 0.0, 1.0);
        CameraModel::new(
            2048,
            1536,
            k,
            Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0]),
        )
    }

    fn models() -> Vec<CameraModel> {
        let k = Matrix3::new(1160.57, 0.3, 1053.60, 0.0, 1161.45, 754.44, 0.0, 0.0, 1.0);
        let fk = Matrix3::new(1000.0, 0.0, 1020.0, 0.0, 1001.0, 770.0, 0.0, 0.0, 1.0);
        vec![
            thesis(),
            CameraModel::new(2048, 1536, k, Distortion::None),
            CameraModel::new(
                2048,
                1536,
                k,
                Distortion::RationalPolynomial([
                    1.8, 0.55, 0.0008, -0.0011, 0.012, 2.05, 1.05, 0.09,
                ]),
            ),
            CameraModel::new(
                2048,
                1536,
                fk,
                Distortion::Equidistant([-0.013, 0.021, -0.012, 0.003]),
            ),
        ]
    }

    #[test]
    fn project_jacobian_matches_finite_differences() {
        for model in models() {
            for point in [
                Vector3::new(0.1, -0.2, 1.5),
                Vector3::new(-0.9, 0.6, 1.2),
                Vector3::new(0.0, 0.0, 3.0),
            ] {
                let (pixel, jac) = model.project_with_jacobian(&point).expect("visible");
                assert_eq!(Some(pixel), model.project(&point));
                let h = 1e-6;
                for c in 0..3 {
                    let mut a = point;
                    let mut b = point;
                    a[c] += h;
                    b[c] -= h;
                    let pa = model.project(&a).expect("visible");
                    let pb = model.project(&b).expect("visible");
                    let numeric = (pa - pb) / (2.0 * h);
                    let analytic = jac.column(c);
                    assert!(
                        (numeric - analytic).norm() < 1e-4 * (1.0 + analytic.norm()),
                        "{model:?} {point:?} column {c}: {numeric} vs {analytic}"
                    );
                }
            }
        }
    }

    #[test]
    fn project_unproject_round_trip_over_the_image() {
        for model in models() {
            let mut worst: f64 = 0.0;
            for v in (0..model.height()).step_by(37) {
                for u in (0..model.width()).step_by(41) {
                    let pixel = Point2::new(f64::from(u) + 0.25, f64::from(v) - 0.25);
                    let ray = model
                        .unproject(&pixel)
                        .unwrap_or_else(|e| panic!("{model:?}: {e}"));
                    assert!((ray.norm() - 1.0).abs() < 1e-12);
                    let back = model.project(&(ray * 2.5)).expect("visible");
                    worst = worst.max((back - pixel).norm());
                }
            }
            assert!(
                worst < 1e-8,
                "{:?}: worst round trip {worst} px",
                model.distortion()
            );
        }
    }

    #[test]
    fn behind_the_camera_does_not_project() {
        let model = thesis();
        assert_eq!(model.project(&Vector3::new(0.0, 0.0, -1.0)), None);
        assert_eq!(model.project(&Vector3::new(1.0, 0.0, 0.0)), None);
        assert_eq!(model.project(&Vector3::new(f64::NAN, 0.0, 1.0)), None);
        assert!(
            model
                .project_with_jacobian(&Vector3::new(0.0, 0.0, 0.0))
                .is_none()
        );
    }

    #[test]
    fn absurd_coefficients_report_non_convergence() {
        let k = Matrix3::new(1000.0, 0.0, 1000.0, 0.0, 1000.0, 750.0, 0.0, 0.0, 1.0);
        let model = CameraModel::new(
            2000,
            1500,
            k,
            Distortion::PlumbBob([-5.0, 0.0, 0.0, 0.0, 0.0]),
        );
        // the polynomial folds at r = 0.258 where it reaches 0.172: the corner has no preimage
        let err = model
            .unproject(&Point2::new(0.0, 0.0))
            .expect_err("corner cannot be undistorted");
        assert!(matches!(err, CameraError::NotConverged { .. }), "{err}");
        assert!(err.to_string().contains("(0, 0)"), "{err}");
        // and points past the fold do not project onto the image
        assert_eq!(model.project(&Vector3::new(0.5, 0.0, 1.0)), None);
        assert!(model.unproject(&Point2::new(1000.0, 750.0)).is_ok());
        assert!(model.unproject(&Point2::new(f64::NAN, 750.0)).is_err());
        let fisheye = CameraModel::new(
            2000,
            1500,
            k,
            Distortion::Equidistant([-3.0, 0.0, 0.0, 0.0]),
        );
        assert!(fisheye.unproject(&Point2::new(0.0, 0.0)).is_err());
    }

    #[test]
    fn rectify_point_inverts_unrectify_point() {
        for model in models() {
            let rectified = model.rectified(0.0);
            assert!(!rectified.is_distorted());
            for pixel in [
                Point2::new(10.0, 20.0),
                Point2::new(1024.0, 768.0),
                Point2::new(2000.0, 1500.0),
            ] {
                let r = model
                    .rectify_point(&rectified, &pixel)
                    .expect("rectifiable");
                let back = model.unrectify_point(&rectified, &r).expect("visible");
                assert!((back - pixel).norm() < 1e-8, "{pixel} -> {r} -> {back}");
            }
        }
    }
}
