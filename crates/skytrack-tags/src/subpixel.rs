//! Sub-pixel corner refinement on the raw image: each of the four outer edges of the black
//! border is located at gradient maxima sampled along its normals, the points are undistorted
//! and fitted with a straight line (a tag's edge is straight in undistorted coordinates, not in
//! a distorted image), and adjacent lines are intersected for the corners.
//!
//! The C library fits its quads on a (possibly decimated) image and refines edges in distorted
//! pixels with straight lines, which leaves tenths of a pixel of corner error on small tags and
//! under strong distortion; that error dominates the pose error of a 60-pixel tag.

use nalgebra::{Matrix2, Point2, Vector2, Vector3};

use crate::{GrayView, TagCamera};

/// Refinement parameters; the defaults suit tags of 15 to 300 pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeRefine {
    /// Samples along an edge, per pixel of its length (at least 8 per edge).
    pub samples_per_px: f64,
    /// Share of the edge at each end left out: the corners' neighbourhood bends the gradient.
    pub end_margin: f64,
    /// Step of the intensity profile along a normal, pixels.
    pub step_px: f64,
    /// Weakest accepted gradient, grey levels per pixel.
    pub min_gradient: f64,
    /// A refined corner that moved farther than this from the detector's is not trusted.
    pub max_shift_px: f64,
}

impl Default for EdgeRefine {
    fn default() -> Self {
        Self {
            samples_per_px: 1.0,
            end_margin: 0.12,
            step_px: 0.25,
            min_gradient: 6.0,
            max_shift_px: 2.0,
        }
    }
}

/// Bilinear intensity at a pixel position (OpenCV convention, centres at integers).
fn sample(image: &GrayView<'_>, p: &Point2<f64>) -> Option<f64> {
    if !(p.x.is_finite() && p.y.is_finite()) || p.x < 0.0 || p.y < 0.0 {
        return None;
    }
    let (x0, y0) = (p.x.floor() as usize, p.y.floor() as usize);
    if x0 + 1 >= image.width() || y0 + 1 >= image.height() {
        return None;
    }
    let (fx, fy) = (p.x - x0 as f64, p.y - y0 as f64);
    let data = image.data();
    let s = image.stride();
    let at = |x: usize, y: usize| data.get(y * s + x).map(|&v| f64::from(v));
    let top = at(x0, y0)? * (1.0 - fx) + at(x0 + 1, y0)? * fx;
    let bottom = at(x0, y0 + 1)? * (1.0 - fx) + at(x0 + 1, y0 + 1)? * fx;
    Some(top * (1.0 - fy) + bottom * fy)
}

fn project_normalized(camera: &dyn TagCamera, q: &Point2<f64>) -> Option<Point2<f64>> {
    camera.project(&Vector3::new(q.x, q.y, 1.0))
}

/// Where along `normal` (pointing from the black border out to the white margin) the edge is,
/// within `radius`, from the dark area of the intensity profile; a gradient maximum or a
/// half-level crossing of interpolated samples is biased by up to 0.125 px by the pixel phase,
/// which does not average out along an edge aligned with the pixel grid. Returns the offset and
/// the contrast; None without a clear rise.
fn edge_offset(
    image: &GrayView<'_>,
    p: &Point2<f64>,
    normal: &Vector2<f64>,
    radius: f64,
    params: &EdgeRefine,
) -> Option<(f64, f64)> {
    let h = params.step_px;
    let n = (radius / h).ceil() as i32;
    let profile: Vec<f64> = (-n..=n)
        .map(|k| sample(image, &(p + normal * (f64::from(k) * h))))
        .collect::<Option<_>>()?;
    let len = profile.len();
    let dark = 0.5 * (profile[0] + profile[1]);
    let bright = 0.5 * (profile[len - 1] + profile[len - 2]);
    let contrast = bright - dark;
    if contrast < params.min_gradient * radius {
        return None;
    }
    // The dark area under the profile (trapezoids of the bilinear samples) is where a step
    // from dark to bright lies: unbiased for any pixel phase, since pixels integrate area and
    // blur preserves it.
    let dark_area: f64 = (0..len - 1)
        .map(|i| {
            let a = ((bright - profile[i]) / contrast).clamp(0.0, 1.0);
            let b = ((bright - profile[i + 1]) / contrast).clamp(0.0, 1.0);
            0.5 * (a + b) * h
        })
        .sum();
    let offset = dark_area - f64::from(n) * h;
    (offset.abs() < radius).then_some((offset, contrast))
}

/// Weighted total-least-squares line through normalized points: (a, b, c) with a x + b y + c = 0
/// and (a, b) a unit normal; None when the points do not determine a line.
fn fit_line(points: &[(Point2<f64>, f64)]) -> Option<Vector3<f64>> {
    let w: f64 = points.iter().map(|(_, w)| w).sum();
    if points.len() < 4 || w <= 0.0 {
        return None;
    }
    let c = points
        .iter()
        .fold(Vector2::zeros(), |acc, (p, wi)| acc + p.coords * *wi)
        / w;
    let mut m = Matrix2::zeros();
    for (p, wi) in points {
        let d = p.coords - c;
        m += d * d.transpose() * *wi;
    }
    let eig = m.symmetric_eigen();
    let (small, large) = if eig.eigenvalues[0] <= eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    if eig.eigenvalues[large] <= 0.0 {
        return None;
    }
    let normal: Vector2<f64> = eig.eigenvectors.column(small).into_owned();
    Some(Vector3::new(normal.x, normal.y, -normal.dot(&c)))
}

/// Edge points of the edge from corner `a` to corner `b` (pixels), in normalized coordinates
/// with their gradient as weight.
fn edge_points(
    image: &GrayView<'_>,
    camera: &dyn TagCamera,
    a: &Point2<f64>,
    b: &Point2<f64>,
    centre: &Point2<f64>,
    params: &EdgeRefine,
) -> Option<Vec<(Point2<f64>, f64)>> {
    let na = camera.pixel_to_normalized(a)?;
    let nb = camera.pixel_to_normalized(b)?;
    let len = (b - a).norm();
    // A third of a border cell (the family's border is at least 6 cells wide) keeps the search
    // off the data bits next to the border.
    let radius = (len / 18.0).clamp(1.0, 3.0);
    let count = ((len * params.samples_per_px) as usize).max(8);
    let mut out = Vec::with_capacity(count);
    let span = 1.0 - 2.0 * params.end_margin;
    for i in 0..count {
        let s = params.end_margin + span * (i as f64 + 0.5) / count as f64;
        let q = na + (nb - na) * s;
        let ds = 0.5 / count as f64;
        let p = project_normalized(camera, &q)?;
        let p0 = project_normalized(camera, &(na + (nb - na) * (s - ds)))?;
        let p1 = project_normalized(camera, &(na + (nb - na) * (s + ds)))?;
        let Some(dir) = (p1 - p0).try_normalize(1e-12) else {
            continue;
        };
        let mut normal = Vector2::new(-dir.y, dir.x);
        if normal.dot(&(p - centre)) < 0.0 {
            normal = -normal;
        }
        let Some((t, g)) = edge_offset(image, &p, &normal, radius, params) else {
            continue;
        };
        if let Some(e) = camera.pixel_to_normalized(&(p + normal * t)) {
            out.push((e, g));
        }
    }
    Some(out)
}

/// Refines the four corners (order as [`crate::Detection::corners`], pixels of `image` as
/// `camera` models it); None when an edge gives too few points or a corner moved too far, in
/// which case the detector's corners should be kept.
pub fn refine_corners(
    image: &GrayView<'_>,
    camera: &dyn TagCamera,
    corners: &[Point2<f64>; 4],
    params: &EdgeRefine,
) -> Option<[Point2<f64>; 4]> {
    let centre = Point2::from(corners.iter().map(|c| c.coords).sum::<Vector2<f64>>() / 4.0);
    let mut lines = [Vector3::zeros(); 4];
    for i in 0..4 {
        let a = &corners[i];
        let b = &corners[(i + 1) % 4];
        let mut pts = edge_points(image, camera, a, b, &centre, params)?;
        let min_points = 6.max(((b - a).norm() * params.samples_per_px * 0.4) as usize);
        if pts.len() < min_points {
            return None;
        }
        let mut line = fit_line(&pts)?;
        // One pass of outlier rejection: points off the line by more than 3 median deviations
        // (a data bit or a shadow touching the edge).
        let mut dev: Vec<f64> = pts
            .iter()
            .map(|(p, _)| (line.x * p.x + line.y * p.y + line.z).abs())
            .collect();
        dev.sort_by(f64::total_cmp);
        let limit = 3.0 * dev[dev.len() / 2] + 1e-9;
        pts.retain(|(p, _)| (line.x * p.x + line.y * p.y + line.z).abs() <= limit);
        if pts.len() >= min_points {
            line = fit_line(&pts)?;
        }
        lines[i] = line;
    }
    let mut out = *corners;
    for i in 0..4 {
        // Corner i starts edge i and ends edge i - 1.
        let x = lines[(i + 3) % 4].cross(&lines[i]);
        if x.z.abs() < 1e-12 {
            return None;
        }
        let q = Point2::new(x.x / x.z, x.y / x.z);
        let p = project_normalized(camera, &q)?;
        let shift = (p - corners[i]).norm();
        if shift.is_nan() || shift > params.max_shift_px {
            return None;
        }
        out[i] = p;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pinhole;

    /// An anti-aliased dark square (value 20 inside, 220 outside) with corners `c`, rendered by
    /// 8 x 8 supersampling of the convex polygon.
    fn render(w: usize, h: usize, c: &[Point2<f64>; 4]) -> Vec<u8> {
        let side = |i: usize, x: f64, y: f64| {
            let a = c[i];
            let b = c[(i + 1) % 4];
            (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x)
        };
        let inside = |x: f64, y: f64| {
            (0..4).all(|i| side(i, x, y) >= 0.0) || (0..4).all(|i| side(i, x, y) <= 0.0)
        };
        let mut img = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut n = 0;
                for sy in 0..8 {
                    for sx in 0..8 {
                        let px = x as f64 - 0.5 + (sx as f64 + 0.5) / 8.0;
                        let py = y as f64 - 0.5 + (sy as f64 + 0.5) / 8.0;
                        n += usize::from(inside(px, py));
                    }
                }
                let v = 220.0 - 200.0 * n as f64 / 64.0;
                img[y * w + x] = v.round() as u8;
            }
        }
        img
    }

    #[test]
    fn recovers_exact_corners_from_perturbed_ones() {
        let truth = [
            Point2::new(30.3, 70.6),
            Point2::new(71.1, 68.2),
            Point2::new(73.7, 28.9),
            Point2::new(32.2, 31.4),
        ];
        let img = render(100, 100, &truth);
        let view = GrayView::new(&img, 100, 100, 100).unwrap();
        let camera = Pinhole {
            fx: 500.0,
            fy: 500.0,
            cx: 50.0,
            cy: 50.0,
        };
        // Axis-aligned edges at one pixel phase: no averaging of phase errors along them
        // (positions on the 1/8 px grid of the 8 x 8 supersampling, so the image is exact).
        let square = [
            Point2::new(30.375, 70.125),
            Point2::new(70.125, 70.125),
            Point2::new(70.125, 30.375),
            Point2::new(30.375, 30.375),
        ];
        let img2 = render(100, 100, &square);
        let view2 = GrayView::new(&img2, 100, 100, 100).unwrap();
        let start = square.map(|c| c + Vector2::new(0.3, -0.2));
        let refined = refine_corners(&view2, &camera, &start, &EdgeRefine::default()).unwrap();
        for (r, t) in refined.iter().zip(&square) {
            assert!((r - t).norm() < 0.02, "{r} vs {t}");
        }
        let noisy = [
            truth[0] + Vector2::new(0.4, -0.3),
            truth[1] + Vector2::new(-0.3, -0.4),
            truth[2] + Vector2::new(0.2, 0.5),
            truth[3] + Vector2::new(-0.5, 0.2),
        ];
        let refined = refine_corners(&view, &camera, &noisy, &EdgeRefine::default()).unwrap();
        let errors: Vec<f64> = refined
            .iter()
            .zip(&truth)
            .map(|(r, t)| (r - t).norm())
            .collect();
        // From 0.5 px off to well under a tenth of a pixel.
        assert!(errors.iter().all(|&e| e < 0.08), "{errors:?}");
    }

    #[test]
    fn gives_up_on_a_flat_image() {
        let img = vec![128u8; 100 * 100];
        let view = GrayView::new(&img, 100, 100, 100).unwrap();
        let camera = Pinhole {
            fx: 500.0,
            fy: 500.0,
            cx: 50.0,
            cy: 50.0,
        };
        let c = [
            Point2::new(30.0, 70.0),
            Point2::new(70.0, 70.0),
            Point2::new(70.0, 30.0),
            Point2::new(30.0, 30.0),
        ];
        assert!(refine_corners(&view, &camera, &c, &EdgeRefine::default()).is_none());
        // Corners at the image border: samples fall outside, no panic.
        let c = [
            Point2::new(-5.0, 99.5),
            Point2::new(99.5, 99.5),
            Point2::new(99.5, -5.0),
            Point2::new(-5.0, -5.0),
        ];
        assert!(refine_corners(&view, &camera, &c, &EdgeRefine::default()).is_none());
    }
}
