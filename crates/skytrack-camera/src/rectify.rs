//! Rectified camera matrices and dense raw-from-rectified pixel maps.

use nalgebra::{Matrix3, Point2, Vector3};

use crate::CameraModel;

/// For every pixel of a rectified image, the raw pixel it samples (OpenCV's
/// `initUndistortRectifyMap` with `CV_32FC1` maps). Entries are NaN where the rectified pixel
/// looks behind the raw camera or outside its distortion's domain.
#[derive(Debug, Clone, PartialEq)]
pub struct RectifyMap {
    /// Width of the rectified image.
    pub width: u32,
    /// Height of the rectified image.
    pub height: u32,
    /// Raw x for each rectified pixel, row-major.
    pub map_x: Vec<f32>,
    /// Raw y for each rectified pixel, row-major.
    pub map_y: Vec<f32>,
}

impl RectifyMap {
    /// The raw pixel for rectified pixel `(u, v)`, if inside the map and valid.
    pub fn get(&self, u: u32, v: u32) -> Option<(f32, f32)> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let i = v as usize * self.width as usize + u as usize;
        let (x, y) = (*self.map_x.get(i)?, *self.map_y.get(i)?);
        (x.is_finite() && y.is_finite()).then_some((x, y))
    }
}

impl CameraModel {
    /// The dense map from pixels of `rectified` (usually from [`CameraModel::rectified`]) to
    /// this camera's raw pixels, through this camera's `R`.
    pub fn rectify_map(&self, rectified: &CameraModel) -> RectifyMap {
        let (w, h) = (rectified.width(), rectified.height());
        let n = w as usize * h as usize;
        let mut map_x = Vec::with_capacity(n);
        let mut map_y = Vec::with_capacity(n);
        let raw_from_rectified = self.r().transpose();
        let undistorted_target = !rectified.is_distorted();
        let k_inv = rectified.k().try_inverse().unwrap_or_else(Matrix3::zeros);
        for v in 0..h {
            for u in 0..w {
                let pixel = Point2::new(f64::from(u), f64::from(v));
                let ray = if undistorted_target {
                    Some(k_inv * Vector3::new(pixel.x, pixel.y, 1.0))
                } else {
                    rectified.unproject(&pixel).ok()
                };
                let raw = ray.and_then(|ray| self.project(&(raw_from_rectified * ray)));
                match raw {
                    Some(p) => {
                        map_x.push(p.x as f32);
                        map_y.push(p.y as f32);
                    }
                    None => {
                        map_x.push(f32::NAN);
                        map_y.push(f32::NAN);
                    }
                }
            }
        }
        RectifyMap {
            width: w,
            height: h,
            map_x,
            map_y,
        }
    }
}

/// OpenCV's `getOptimalNewCameraMatrix` (`centerPrincipalPoint = false`): undistort a 9x9 grid
/// over the image, take the rectangle inscribed in the border points (alpha 0) and the one
/// around all of them (alpha 1), map each onto the new image and interpolate.
pub(crate) fn optimal_new_camera_matrix(
    model: &CameraModel,
    alpha: f64,
    width: u32,
    height: u32,
) -> Matrix3<f64> {
    const N: u32 = 9;
    let (mut ix0, mut ix1, mut iy0, mut iy1) = (f64::MIN, f64::MAX, f64::MIN, f64::MAX);
    let (mut ox0, mut ox1, mut oy0, mut oy1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let mut failed = 0;
    for y in 0..N {
        for x in 0..N {
            let pixel = Point2::new(
                f64::from(x) * (f64::from(model.width()) - 1.0) / f64::from(N - 1),
                f64::from(y) * (f64::from(model.height()) - 1.0) / f64::from(N - 1),
            );
            let p = match model.undistort_to_normalized(&pixel) {
                Ok(p) => p,
                Err(e) => {
                    failed += 1;
                    tracing::debug!("rectified camera matrix: border point left out: {e}");
                    continue;
                }
            };
            ox0 = ox0.min(p.x);
            ox1 = ox1.max(p.x);
            oy0 = oy0.min(p.y);
            oy1 = oy1.max(p.y);
            if x == 0 {
                ix0 = ix0.max(p.x);
            }
            if x == N - 1 {
                ix1 = ix1.min(p.x);
            }
            if y == 0 {
                iy0 = iy0.max(p.y);
            }
            if y == N - 1 {
                iy1 = iy1.min(p.y);
            }
        }
    }
    if failed > 0 {
        tracing::warn!(
            failed,
            "rectified camera matrix: {failed} of {} border points could not be undistorted",
            N * N
        );
    }
    let (w1, h1) = (f64::from(width) - 1.0, f64::from(height) - 1.0);
    let inner_ok = ix1 > ix0 && iy1 > iy0;
    let outer_ok = ox1 > ox0 && oy1 > oy0;
    if !(inner_ok && outer_ok) {
        tracing::warn!(
            "rectified camera matrix: border does not undistort to a rectangle; keeping K"
        );
        return *model.k();
    }
    let (fx0, fy0) = (w1 / (ix1 - ix0), h1 / (iy1 - iy0));
    let (cx0, cy0) = (-fx0 * ix0, -fy0 * iy0);
    let (fx1, fy1) = (w1 / (ox1 - ox0), h1 / (oy1 - oy0));
    let (cx1, cy1) = (-fx1 * ox0, -fy1 * oy0);
    let lerp = |a: f64, b: f64| a * (1.0 - alpha) + b * alpha;
    Matrix3::new(
        lerp(fx0, fx1),
        0.0,
        lerp(cx0, cx1),
        0.0,
        lerp(fy0, fy1),
        lerp(cy0, cy1),
        0.0,
        0.0,
        1.0,
    )
}
