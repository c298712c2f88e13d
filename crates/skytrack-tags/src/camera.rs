//! What the tag stage needs from a camera model: pixels to undistorted normalized coordinates,
//! and projection with its Jacobian. `skytrack_camera::CameraModel` provides both; `Pinhole` is
//! here for rectified images and tests.

use nalgebra::{Matrix2x3, Point2, Vector3};

/// A camera model in the OpenCV/ROS pixel convention (pixel centres at integers).
pub trait TagCamera {
    /// The undistorted normalized image point (x/z, y/z) of a pixel; `None` where the model
    /// cannot invert (outside its valid area).
    fn pixel_to_normalized(&self, pixel: &Point2<f64>) -> Option<Point2<f64>>;
    /// The pixel of a point in the camera optical frame and d(pixel)/d(point); `None` behind the
    /// camera or outside the model's valid area.
    fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<(Point2<f64>, Matrix2x3<f64>)>;
    /// The pixel of a point in the camera optical frame, without the Jacobian; `None` as for
    /// [`TagCamera::project_with_jacobian`].
    fn project(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        self.project_with_jacobian(p).map(|(px, _)| px)
    }
}

/// The project's camera model: corners are undistorted through its full distortion model and
/// poses refined through it, so raw (distorted) images need no rectification for tags.
impl TagCamera for skytrack_camera::CameraModel {
    fn pixel_to_normalized(&self, pixel: &Point2<f64>) -> Option<Point2<f64>> {
        self.undistort_to_normalized(pixel).ok()
    }

    fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
        skytrack_camera::CameraModel::project_with_jacobian(self, p)
    }

    fn project(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        skytrack_camera::CameraModel::project(self, p)
    }
}

/// An ideal pinhole camera (a rectified image).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    /// Focal length along x, px (0 makes every pixel unprojectable).
    pub fx: f64,
    /// Focal length along y, px.
    pub fy: f64,
    /// Principal point x, px (pixel centres at integers).
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
}

impl TagCamera for Pinhole {
    fn pixel_to_normalized(&self, p: &Point2<f64>) -> Option<Point2<f64>> {
        if self.fx == 0.0 || self.fy == 0.0 {
            return None;
        }
        Some(Point2::new(
            (p.x - self.cx) / self.fx,
            (p.y - self.cy) / self.fy,
        ))
    }

    fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
        if p.z.is_nan() || p.z <= 1e-12 {
            return None;
        }
        let iz = 1.0 / p.z;
        let (x, y) = (p.x * iz, p.y * iz);
        let px = Point2::new(self.fx * x + self.cx, self.fy * y + self.cy);
        let j = Matrix2x3::new(
            self.fx * iz,
            0.0,
            -self.fx * x * iz,
            0.0,
            self.fy * iz,
            -self.fy * y * iz,
        );
        Some((px, j))
    }
}
