//! From an image box to a ball centre in `field`: the ray through the box centre meets the plane
//! z = radius; the point is then moved until the box of its sphere's exact projected silhouette
//! (distortion included) is centred where the detector's box is, because a sphere's silhouette
//! is not centred on the projection of its centre away from the optical axis.

use nalgebra::{Isometry3, Matrix2, Matrix3, Point2, Vector2, Vector3};
use skytrack_camera::CameraModel;

/// Box `[x0, y0, x1, y1]` of a sphere's silhouette: the circle where rays from the camera
/// graze the sphere, projected through the camera model at 64 points. `None` when the sphere
/// encloses the camera or any of the circle falls outside the model's domain.
pub fn silhouette_box(
    model: &CameraModel,
    centre_in_camera: &Vector3<f64>,
    radius: f64,
) -> Option<[f64; 4]> {
    Some(box_of(&silhouette_outline(
        model,
        centre_in_camera,
        radius,
    )?))
}

fn box_of(outline: &[Point2<f64>]) -> [f64; 4] {
    outline
        .iter()
        .fold([f64::MAX, f64::MAX, f64::MIN, f64::MIN], |b, p| {
            [b[0].min(p.x), b[1].min(p.y), b[2].max(p.x), b[3].max(p.y)]
        })
}

/// The grazing circle of a sphere (where rays from the camera touch it) projected through the
/// camera model at 64 points: its silhouette's outline. `None` when the sphere encloses the
/// camera or any point falls outside the model's domain.
fn silhouette_outline(
    model: &CameraModel,
    centre_in_camera: &Vector3<f64>,
    radius: f64,
) -> Option<Vec<Point2<f64>>> {
    let d = centre_in_camera.norm();
    if d.is_nan() || d <= radius {
        return None;
    }
    let axis = centre_in_camera / d;
    let k = 1.0 - radius * radius / (d * d);
    let circle_centre = centre_in_camera * k;
    let rho = radius * k.sqrt();
    let u = axis
        .cross(&Vector3::x())
        .try_normalize(1e-9)
        .or_else(|| axis.cross(&Vector3::y()).try_normalize(1e-9))?;
    let v = axis.cross(&u);
    const N: usize = 64;
    (0..N)
        .map(|s| {
            let a = s as f64 / N as f64 * std::f64::consts::TAU;
            model.project(&(circle_centre + (u * a.cos() + v * a.sin()) * rho))
        })
        .collect()
}

/// The shape of a sphere's silhouette: the symmetric matrix that maps the unit circle onto it
/// (its semi-axes and their directions), from the outline's second moments (points evenly
/// spread round an ellipse m + A (cos, sin) have covariance A A^T / 2). Off the optical axis
/// the silhouette is stretched outwards, a few per cent near this lens's corners.
pub fn silhouette_shape(
    model: &CameraModel,
    centre_in_camera: &Vector3<f64>,
    radius: f64,
) -> Option<Matrix2<f64>> {
    shape_of(&silhouette_outline(model, centre_in_camera, radius)?)
}

fn shape_of(outline: &[Point2<f64>]) -> Option<Matrix2<f64>> {
    let n = outline.len() as f64;
    let mean = outline
        .iter()
        .fold(Vector2::zeros(), |acc, p| acc + p.coords)
        / n;
    let covariance = outline.iter().fold(Matrix2::zeros(), |acc, p| {
        let d = p.coords - mean;
        acc + d * d.transpose()
    }) / n;
    let eigen = (covariance * 2.0).symmetric_eigen();
    if eigen.eigenvalues.iter().any(|l| l.is_nan() || *l <= 0.0) {
        return None;
    }
    let root = Matrix2::from_diagonal(&eigen.eigenvalues.map(f64::sqrt));
    Some(eigen.eigenvectors * root * eigen.eigenvectors.transpose())
}

/// A ball placed on the field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Ball centre in `field`, m (on the plane z = radius).
    pub position_in_field: Vector3<f64>,
    /// 3x3 covariance of the position, m^2 (z is fixed by the plane: tiny).
    pub covariance: Matrix3<f64>,
    /// Mean side of the box a ball of the configured radius would have there, px.
    pub expected_size_px: f64,
    /// The silhouette such a ball has there ([`silhouette_shape`]), px.
    pub silhouette_shape: Matrix2<f64>,
}

/// The point where the ray through `pixel` meets the plane z = `height` in `field`.
pub fn ray_to_plane(
    model: &CameraModel,
    field_from_camera: &Isometry3<f64>,
    pixel: &Point2<f64>,
    height: f64,
) -> Option<Vector3<f64>> {
    let ray = field_from_camera.rotation * model.unproject(pixel).ok()?;
    let origin = field_from_camera.translation.vector;
    if ray.z.abs() < 1e-9 {
        return None;
    }
    let t = (height - origin.z) / ray.z;
    (t > 0.0).then(|| origin + ray * t)
}

fn box_centre(b: &[f64; 4]) -> Point2<f64> {
    Point2::new((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0)
}

/// Places a ball whose silhouette box is centred at `centre` (px). `pixel_sigma` is the
/// standard deviation of the box centre in pixels, propagated to the covariance.
pub fn place_ball(
    model: &CameraModel,
    field_from_camera: &Isometry3<f64>,
    centre: &Point2<f64>,
    radius: f64,
    pixel_sigma: f64,
) -> Option<Placement> {
    let camera_from_field = field_from_camera.inverse();
    let outline_at = |p: &Vector3<f64>| {
        silhouette_outline(
            model,
            &(camera_from_field * nalgebra::Point3::from(*p)).coords,
            radius,
        )
    };
    let mut pixel = *centre;
    let mut position = ray_to_plane(model, field_from_camera, &pixel, radius)?;
    let mut outline = outline_at(&position)?;
    let mut b = box_of(&outline);
    for _ in 0..4 {
        let err = centre - box_centre(&b);
        if err.norm() < 1e-4 {
            break;
        }
        pixel += err;
        position = ray_to_plane(model, field_from_camera, &pixel, radius)?;
        outline = outline_at(&position)?;
        b = box_of(&outline);
    }
    // d(position)/d(pixel) by central differences, half a pixel each way.
    let h = 0.5;
    let mut jac = nalgebra::Matrix3x2::zeros();
    for (col, step) in [(0, Point2::new(h, 0.0)), (1, Point2::new(0.0, h))] {
        let plus = ray_to_plane(model, field_from_camera, &(pixel + step.coords), radius)?;
        let minus = ray_to_plane(model, field_from_camera, &(pixel - step.coords), radius)?;
        jac.set_column(col, &((plus - minus) / (2.0 * h)));
    }
    let mut covariance = jac * jac.transpose() * (pixel_sigma * pixel_sigma);
    // The plane fixes z up to the ball's real radius tolerance (about 1 mm).
    covariance[(2, 2)] += 1e-6;
    Some(Placement {
        position_in_field: position,
        covariance,
        expected_size_px: ((b[2] - b[0]) + (b[3] - b[1])) / 2.0,
        silhouette_shape: shape_of(&outline)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3 as M3, Translation3, UnitQuaternion};
    use skytrack_camera::Distortion;

    fn camera() -> (CameraModel, Isometry3<f64>) {
        let k = M3::new(1160.57, 0.0, 1053.60, 0.0, 1161.45, 754.44, 0.0, 0.0, 1.0);
        let model = CameraModel::new(
            2048,
            1536,
            k,
            Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0]),
        );
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 3.37),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.0, 1.0, 0.0, 0.0)),
        );
        (model, pose)
    }

    #[test]
    fn silhouette_centre_round_trips_to_the_ball_centre() {
        let (model, field_from_camera) = camera();
        let r = 0.0725;
        for truth in [
            Vector3::new(0.0, 0.0, r),
            Vector3::new(2.5, 1.8, r),
            Vector3::new(-2.6, -1.9, r),
        ] {
            let c = (field_from_camera.inverse() * nalgebra::Point3::from(truth)).coords;
            let b = silhouette_box(&model, &c, r).unwrap();
            let p = place_ball(&model, &field_from_camera, &box_centre(&b), r, 0.5).unwrap();
            let err = (p.position_in_field - truth).norm();
            assert!(err < 1e-4, "{truth:?}: error {err}");
            // Naive: the ray through the box centre is off away from the optical axis
            // (perspective and distortion skew the silhouette).
            let naive = ray_to_plane(&model, &field_from_camera, &box_centre(&b), r).unwrap();
            if truth.x != 0.0 {
                assert!(
                    (naive - truth).norm() > 2e-5,
                    "{truth:?}: {}",
                    (naive - truth).norm()
                );
            }
            assert!(p.covariance[(0, 0)] > 0.0 && p.covariance[(0, 0)] < 1e-4);
            assert!(p.expected_size_px > 30.0 && p.expected_size_px < 60.0);
            // The shape spans the box: its extent along x and y is the box's half sides.
            let half = |row: usize| p.silhouette_shape.row(row).norm();
            assert!((2.0 * half(0) - (b[2] - b[0])).abs() < 0.05, "{truth:?}");
            assert!((2.0 * half(1) - (b[3] - b[1])).abs() < 0.05, "{truth:?}");
        }
    }
}
