//! Shared scene helpers: a ceiling camera 3 m above the field centre looking straight down.
#![allow(dead_code)]

use nalgebra::{Isometry3, Matrix2x3, Point2, Translation3, UnitQuaternion, Vector3};
use skytrack_tags::render::{PlacedTag, render};
use skytrack_tags::{Pinhole, TagBitmap, TagCamera};

pub const W: usize = 800;
pub const H: usize = 600;

pub fn pinhole() -> Pinhole {
    Pinhole {
        fx: 700.0,
        fy: 700.0,
        cx: 399.5,
        cy: 299.5,
    }
}

/// Camera optical frame in the field: x along field x, y along -field y, z down.
pub fn field_from_camera() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 3.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

/// A face-up tag at field (x, y, z) turned by `yaw` about field z, tilted by `tilt` about its x.
pub fn field_from_tag(x: f64, y: f64, z: f64, yaw: f64, tilt: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt),
    )
}

pub fn scene(camera: &dyn TagCamera, tags: &[(&TagBitmap, f64, Isometry3<f64>)]) -> Vec<u8> {
    let c_from_f = field_from_camera().inverse();
    let placed: Vec<PlacedTag<'_>> = tags
        .iter()
        .map(|(b, size, f_from_t)| PlacedTag {
            bitmap: b,
            size: *size,
            camera_from_tag: c_from_f * f_from_t,
        })
        .collect();
    // 6 x 6 samples a pixel: with 3 x 3, an axis-aligned edge renders up to 1/6 px off its
    // true place, which the sub-pixel corner refinement then measures faithfully (8.6 mm at 2.7 m).
    render(camera, W, H, 150, 6, &placed)
}

/// A pinhole with one radial coefficient, x_d = x (1 + k r^2): a raw, distorted image.
pub struct Radial {
    pub pinhole: Pinhole,
    pub k1: f64,
}

impl TagCamera for Radial {
    fn pixel_to_normalized(&self, p: &Point2<f64>) -> Option<Point2<f64>> {
        let d = self.pinhole.pixel_to_normalized(p)?;
        let mut u = d.coords;
        for _ in 0..100 {
            u = d.coords / (1.0 + self.k1 * u.norm_squared());
        }
        Some(Point2::from(u))
    }
    fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
        if p.z <= 1e-9 {
            return None;
        }
        let (x, y) = (p.x / p.z, p.y / p.z);
        let r2 = x * x + y * y;
        let s = 1.0 + self.k1 * r2;
        let (fx, fy) = (self.pinhole.fx, self.pinhole.fy);
        let px = Point2::new(fx * x * s + self.pinhole.cx, fy * y * s + self.pinhole.cy);
        // d(xd, yd)/d(x, y), then d(x, y)/d(p).
        let dxd = nalgebra::Matrix2::new(
            s + 2.0 * self.k1 * x * x,
            2.0 * self.k1 * x * y,
            2.0 * self.k1 * x * y,
            s + 2.0 * self.k1 * y * y,
        );
        let dn = Matrix2x3::new(1.0 / p.z, 0.0, -x / p.z, 0.0, 1.0 / p.z, -y / p.z);
        let k = nalgebra::Matrix2::new(fx, 0.0, 0.0, fy);
        Some((px, k * dxd * dn))
    }
}

pub fn rotation_error_deg(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    a.rotation.angle_to(&b.rotation).to_degrees()
}

pub fn translation_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.translation.vector - b.translation.vector).norm()
}
