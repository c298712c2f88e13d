//! Sub-pixel centre of a ball's silhouette: the detector's box centre comes from a stride-4 head
//! and is good to a pixel or two; the ball's outline against the carpet is good to a tenth of
//! one. Rays from the box centre find the strongest colour edge near the expected radius; a
//! circle fitted to those edge points (least squares, outliers dropped) gives the centre. The
//! result is used only when the fit is tight and agrees with the expected size, so occluded,
//! blurred or shadowed outlines keep the detector's centre.

use nalgebra::{Matrix3, Point2, Vector3};
use skytrack_image::Image8;

const RAYS: usize = 48;
/// Samples per pixel along a ray.
const STEP: f64 = 0.5;

fn sample(image: &Image8, x: f64, y: f64) -> Option<[f64; 3]> {
    let (x0, y0) = (x.floor(), y.floor());
    if x0 < 0.0 || y0 < 0.0 || x0 + 1.0 >= image.width() as f64 || y0 + 1.0 >= image.height() as f64
    {
        return None;
    }
    let (fx, fy) = (x - x0, y - y0);
    let (xi, yi) = (x0 as u32, y0 as u32);
    let mut out = [0.0; 3];
    for (dy, wy) in [(0, 1.0 - fy), (1, fy)] {
        let row = image.row(yi + dy);
        for (dx, wx) in [(0, 1.0 - fx), (1, fx)] {
            let i = 3 * (xi + dx) as usize;
            for (c, o) in out.iter_mut().enumerate() {
                *o += wy * wx * row[i + c] as f64;
            }
        }
    }
    Some(out)
}

/// Least-squares circle through points (Kasa fit): centre and radius.
fn fit_circle(points: &[Point2<f64>]) -> Option<(Point2<f64>, f64)> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for p in points {
        let row = Vector3::new(p.x, p.y, 1.0);
        let z = p.x * p.x + p.y * p.y;
        a += row * row.transpose();
        b += row * z;
    }
    let s = a.lu().solve(&b)?;
    let (cx, cy) = (s[0] / 2.0, s[1] / 2.0);
    let r2 = s[2] + cx * cx + cy * cy;
    (r2 > 0.0).then(|| (Point2::new(cx, cy), r2.sqrt()))
}

/// Refined silhouette centre for a ball seen around `centre` with an expected silhouette radius
/// `radius` px; `None` when the outline does not give a trustworthy circle.
pub fn refine_centre(image: &Image8, centre: Point2<f64>, radius: f64) -> Option<Point2<f64>> {
    if !(4.0..=200.0).contains(&radius) || !centre.x.is_finite() || !centre.y.is_finite() {
        return None;
    }
    let mut edges = Vec::with_capacity(RAYS);
    for k in 0..RAYS {
        let a = k as f64 / RAYS as f64 * std::f64::consts::TAU;
        let (dx, dy) = (a.cos(), a.sin());
        let (t0, t1) = (0.6 * radius, 1.4 * radius);
        let n = ((t1 - t0) / STEP) as usize;
        let mut colours = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let t = t0 + i as f64 * STEP;
            match sample(image, centre.x + dx * t, centre.y + dy * t) {
                Some(c) => colours.push(c),
                None => break,
            }
        }
        if colours.len() < 5 {
            continue;
        }
        // Colour change between samples one pixel apart, centred.
        let grad: Vec<f64> = (1..colours.len() - 1)
            .map(|i| {
                let (p, q) = (colours[i - 1], colours[i + 1]);
                ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
            })
            .collect();
        let Some((i, &g)) = grad.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
            continue;
        };
        if g < 20.0 {
            continue;
        }
        // Parabola through the peak and its neighbours.
        let off = if i > 0 && i + 1 < grad.len() {
            let (l, r) = (grad[i - 1], grad[i + 1]);
            let den = l - 2.0 * g + r;
            if den < 0.0 {
                (0.5 * (l - r) / den).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        } else {
            0.0
        };
        let t = t0 + (i as f64 + 1.0 + off) * STEP;
        edges.push(Point2::new(centre.x + dx * t, centre.y + dy * t));
    }
    // Twice: fit, drop points off the circle by more than a pixel, refit.
    for _ in 0..2 {
        if edges.len() < RAYS * 2 / 3 {
            return None;
        }
        let (c, r) = fit_circle(&edges)?;
        edges.retain(|p| ((p - c).norm() - r).abs() <= 1.0);
    }
    if edges.len() < RAYS * 2 / 3 {
        return None;
    }
    let (c, r) = fit_circle(&edges)?;
    let rms = (edges
        .iter()
        .map(|p| ((p - c).norm() - r).powi(2))
        .sum::<f64>()
        / edges.len() as f64)
        .sqrt();
    let ok = rms <= 0.5 && (r / radius - 1.0).abs() <= 0.15 && (c - centre).norm() <= 0.3 * radius;
    ok.then_some(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Orange disc of radius 14.3 px at (40.37, 35.81) on green, antialiased by supersampling.
    fn image(occluded: bool) -> Image8 {
        let (cx, cy, r) = (40.37, 35.81, 14.3);
        let mut data = Vec::new();
        for y in 0..72 {
            for x in 0..80 {
                let mut inside = 0.0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let (px, py) = (
                            x as f64 + (sx as f64 - 1.5) / 4.0,
                            y as f64 + (sy as f64 - 1.5) / 4.0,
                        );
                        if (px - cx).hypot(py - cy) < r && !(occluded && px > cx + 5.0) {
                            inside += 1.0 / 16.0;
                        }
                    }
                }
                let mix = |a: f64, b: f64| (a * inside + b * (1.0 - inside)) as u8;
                data.extend_from_slice(&[mix(20.0, 30.0), mix(90.0, 107.0), mix(240.0, 26.0)]);
            }
        }
        Image8::from_vec(80, 72, 3, data).unwrap()
    }

    #[test]
    fn finds_the_outline_centre_to_a_tenth_of_a_pixel() {
        let img = image(false);
        let c = refine_centre(&img, Point2::new(41.5, 34.5), 14.0).unwrap();
        assert!(
            (c.x - 40.37).abs() < 0.1 && (c.y - 35.81).abs() < 0.1,
            "{c}"
        );
    }

    #[test]
    fn a_cut_outline_keeps_the_detector_centre() {
        // A third of the disc hidden by a straight edge: no circle fits, no refinement.
        let img = image(true);
        assert_eq!(refine_centre(&img, Point2::new(40.0, 36.0), 14.0), None);
    }
}
