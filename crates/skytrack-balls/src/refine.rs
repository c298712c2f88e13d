//! Sub-pixel centre of a ball's silhouette: the detector's box centre comes from a stride-4 head
//! and is good to a pixel or two; the ball's outline against the carpet is good to a tenth of
//! one. Rays from the box centre find where the carpet's hue rises most steeply near the expected
//! radius (not the strongest colour change: a ball's own shadow, a white line beside it or its
//! patches change colour more than its outline does, and the shadow keeps the carpet's hue),
//! placed to a fraction of a pixel where the colour is half-way between the ball's and the
//! carpet's; an ellipse fitted to those edge points (least squares, outliers dropped) gives the
//! centre. The result is used only when the fit is tight and agrees with the expected size, so
//! occluded or blurred outlines keep the detector's centre.

use nalgebra::{Matrix2, Matrix3, Matrix5, Point2, Vector2, Vector3, Vector5};
use skytrack_image::Image8;

const RAYS: usize = 48;
/// The carpet's [`green_hue`] is above this, lit or in shadow (about 0.4); a ball's, a robot's
/// and a line's are below.
const CARPET_HUE: f64 = 0.2;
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

/// How much greener than grey a colour is (channel 1 is green in RGB and BGR alike).
fn greenness(c: [f64; 3]) -> f64 {
    c[1] - 0.5 * (c[0] + c[2])
}

/// Greenness over brightness: the carpet's hue, the same in its shadows; about 0.4 on green
/// carpet, 0 on white, black and grey, below 0 on orange, yellow or pink.
fn green_hue(c: [f64; 3]) -> f64 {
    greenness(c) / (c[0] + c[1] + c[2] + 30.0)
}

/// Least-squares circle through points (Kasa fit): centre and radius.
fn fit_circle(points: &[Point2<f64>]) -> Option<(Point2<f64>, f64)> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for p in points {
        let row = Vector3::new(p.x, p.y, 1.0);
        a += row * row.transpose();
        b += row * (p.x * p.x + p.y * p.y);
    }
    let s = a.lu().solve(&b)?;
    let (cx, cy) = (s[0] / 2.0, s[1] / 2.0);
    let r2 = s[2] + cx * cx + cy * cy;
    (r2 > 0.0).then(|| (Point2::new(cx, cy), r2.sqrt()))
}

/// An ellipse fitted to points: its centre and each point's distance from it (the conic's
/// value over its gradient, good to first order).
struct EllipseFit {
    centre: Point2<f64>,
    distances: Vec<f64>,
}

/// Least-squares conic a x^2 + b xy + c y^2 + d x + e y + f = 0 with a + c = 1 through points
/// near `origin`, kept when it is an ellipse. An ellipse, not a circle: off the optical axis a
/// sphere's silhouette is stretched outwards (5 % near the image corners here), enough that a
/// circle misses its outline by half a pixel and fails the fit test.
fn fit_ellipse(points: &[Point2<f64>], origin: Point2<f64>) -> Option<EllipseFit> {
    let mut normal = Matrix5::zeros();
    let mut rhs = Vector5::zeros();
    for p in points {
        let (x, y) = (p.x - origin.x, p.y - origin.y);
        let row = Vector5::new(x * x - y * y, x * y, x, y, 1.0);
        normal += row * row.transpose();
        rhs += row * -(y * y);
    }
    let s = normal.lu().solve(&rhs)?;
    let (a, b, c, d, e, f) = (s[0], s[1], 1.0 - s[0], s[2], s[3], s[4]);
    if b * b - 4.0 * a * c >= 0.0 {
        return None;
    }
    let centre = Matrix2::new(2.0 * a, b, b, 2.0 * c)
        .lu()
        .solve(&Vector2::new(-d, -e))?;
    let distances = points
        .iter()
        .map(|p| {
            let (x, y) = (p.x - origin.x, p.y - origin.y);
            let value = a * x * x + b * x * y + c * y * y + d * x + e * y + f;
            let grad = Vector2::new(2.0 * a * x + b * y + d, b * x + 2.0 * c * y + e);
            value / grad.norm().max(1e-12)
        })
        .collect();
    Some(EllipseFit {
        centre: origin + centre,
        distances,
    })
}

/// Refined silhouette centre for a ball seen around `centre` with an expected silhouette radius
/// `radius` px; `None` when the outline does not give a trustworthy circle.
pub fn refine_centre(image: &Image8, centre: Point2<f64>, radius: f64) -> Option<Point2<f64>> {
    if !(4.0..=200.0).contains(&radius) || !centre.x.is_finite() || !centre.y.is_finite() {
        return None;
    }
    // Per ray: its direction, its colours and where (and how steeply) the hue rises most.
    let mut rays = Vec::with_capacity(RAYS);
    let (t0, t1) = (0.6 * radius, 1.4 * radius);
    for k in 0..RAYS {
        let a = k as f64 / RAYS as f64 * std::f64::consts::TAU;
        let (dx, dy) = (a.cos(), a.sin());
        let n = ((t1 - t0) / STEP) as usize;
        let mut colours = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let t = t0 + i as f64 * STEP;
            match sample(image, centre.x + dx * t, centre.y + dy * t) {
                Some(c) => colours.push(c),
                None => break,
            }
        }
        // Where the carpet's hue rises most steeply outwards (samples one pixel apart,
        // centred): a shadow darkens the carpet but keeps its hue, so the ball's rim, not the
        // shadow's, is found.
        let Some((edge, rise)) = (1..colours.len().saturating_sub(1))
            .map(|i| (i, green_hue(colours[i + 1]) - green_hue(colours[i - 1])))
            .max_by(|a, b| a.1.total_cmp(&b.1))
        else {
            continue;
        };
        rays.push((k, (dx, dy), colours, edge, rise));
    }
    // A yellow ball's hue is nearer the carpet's than an orange one's: the threshold follows
    // the ball's own rim (rays across a robot, a line or nothing fall below it).
    let mut rises: Vec<f64> = rays.iter().map(|r| r.4).collect();
    rises.sort_by(f64::total_cmp);
    let median = rises.get(rises.len() / 2).copied().unwrap_or(0.0);
    let min_rise = (0.5 * median).max(0.04);
    let mut edges = Vec::with_capacity(RAYS);
    let mut rays_used = Vec::with_capacity(RAYS);
    for (ray, (dx, dy), colours, k, rise) in rays {
        if rise < min_rise || k < 5 || k + 6 > colours.len() {
            continue;
        }
        // The sub-pixel place: where the colour is half-way from the ball's (1.5-2 px inside)
        // to the carpet's (2-2.5 px outside), along the line between the two in RGB. Linear
        // in the colour, so a pixel mixing the two sides says how much of each it sees, and
        // the half-way point is the edge whatever the two colours and however blurred.
        let mean = |range: std::ops::Range<usize>| {
            let n = range.len() as f64;
            range.fold([0.0; 3], |acc, i| {
                [0, 1, 2].map(|c| acc[c] + colours[i][c] / n)
            })
        };
        let (inside, outside) = (mean(k - 5..k - 3), mean(k + 4..k + 6));
        // Ball against carpet (lit or shadowed) only: not the edge of a robot hiding part of
        // the ball, nor a line or a disc it lies on.
        if green_hue(outside) < CARPET_HUE || green_hue(inside) >= CARPET_HUE {
            continue;
        }
        let across = [0, 1, 2].map(|c| outside[c] - inside[c]);
        let contrast = across.iter().map(|v| v * v).sum::<f64>();
        if contrast < 30.0 * 30.0 {
            continue;
        }
        let share = |i: usize| {
            (0..3)
                .map(|c| (colours[i][c] - inside[c]) * across[c])
                .sum::<f64>()
                / contrast
        };
        let Some(t) = (k - 3..k + 3).find_map(|i| {
            let (p, q) = (share(i), share(i + 1));
            (p < 0.5 && q >= 0.5).then(|| i as f64 + (0.5 - p) / (q - p))
        }) else {
            continue;
        };
        let t = t0 + t * STEP;
        rays_used.push(ray);
        edges.push(Point2::new(centre.x + dx * t, centre.y + dy * t));
    }
    if edges.len() >= RAYS * 2 / 3 {
        fit_outline(edges, centre, radius, RAYS * 2 / 3, |e| {
            fit_ellipse(e, centre).map(|f| (f.centre, f.distances))
        })
    } else if edges.len() >= RAYS / 2 && widest_gap(&rays_used) <= RAYS * 2 / 5 {
        // Part of the rim hidden (a robot's foot, the image edge), the rest all round the
        // ball: too little for an ellipse's five numbers, enough for a circle's three.
        fit_outline(edges, centre, radius, RAYS / 2, |e| {
            fit_circle(e).map(|(c, r)| (c, e.iter().map(|p| (p - c).norm() - r).collect()))
        })
    } else {
        None
    }
}

/// The largest run of rays (of [`RAYS`] round the ball) without an edge between used ones.
fn widest_gap(used: &[usize]) -> usize {
    let mut gap = 0;
    for (i, &k) in used.iter().enumerate() {
        let next = used.get(i + 1).copied().unwrap_or(used[0] + RAYS);
        gap = gap.max(next - k - 1);
    }
    if used.is_empty() { RAYS } else { gap }
}

/// Fits `fit` twice, dropping edge points more than a pixel off between fits, and keeps the
/// centre when at least `min_points` remain, the fit is tight and its size is the expected one.
fn fit_outline(
    mut edges: Vec<Point2<f64>>,
    centre: Point2<f64>,
    radius: f64,
    min_points: usize,
    fit: impl Fn(&[Point2<f64>]) -> Option<(Point2<f64>, Vec<f64>)>,
) -> Option<Point2<f64>> {
    for _ in 0..2 {
        if edges.len() < min_points {
            return None;
        }
        let (_, distances) = fit(&edges)?;
        let mut off = distances.iter();
        edges.retain(|_| off.next().is_some_and(|d| d.abs() <= 1.0));
    }
    if edges.len() < min_points {
        return None;
    }
    let (c, distances) = fit(&edges)?;
    let n = edges.len() as f64;
    let rms = (distances.iter().map(|d| d * d).sum::<f64>() / n).sqrt();
    let r = edges.iter().map(|p| (p - c).norm()).sum::<f64>() / n;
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

    /// A disc of colour `ball` (with a black patch when `patch`) of [`image`]'s size and place,
    /// its shadow (the carpet at `shadow` of its brightness) falling left of it, and a white
    /// line 4 px past its outline below-right, as in the `match` and `balls_discs` scenes.
    fn image_with_shadow_and_line(ball: [f64; 3], patch: bool, shadow: f64) -> Image8 {
        let (cx, cy, r) = (40.37, 35.81, 14.3);
        let carpet = [30.0, 107.0, 26.0];
        let mut data = Vec::new();
        for y in 0..72 {
            for x in 0..80 {
                let mut acc = [0.0; 3];
                for sy in 0..4 {
                    for sx in 0..4 {
                        let (px, py) = (
                            x as f64 + (sx as f64 - 1.5) / 4.0,
                            y as f64 + (sy as f64 - 1.5) / 4.0,
                        );
                        let c = if (px - cx).hypot(py - cy) < r {
                            if patch && (px - cx - 3.0).hypot(py - cy + 4.0) < 5.0 {
                                [25.0, 25.0, 25.0]
                            } else {
                                ball
                            }
                        } else if (px - cx + 4.0).hypot(py - cy - 3.0) < r + 1.0 {
                            carpet.map(|v| v * shadow)
                        } else if ((px + py - cx - cy) / std::f64::consts::SQRT_2 - r - 8.0).abs()
                            < 4.0
                        {
                            [235.0, 235.0, 235.0]
                        } else {
                            carpet
                        };
                        for (a, v) in acc.iter_mut().zip(c) {
                            *a += v / 16.0;
                        }
                    }
                }
                data.extend(acc.map(|v| v as u8));
            }
        }
        Image8::from_vec(80, 72, 3, data).unwrap()
    }

    #[test]
    fn a_shadow_and_a_white_line_beside_the_ball_leave_its_outline_found() {
        // Orange in a deep shadow; white with a black patch in a light one; yellow, as green
        // as the carpet but of another hue.
        for (ball, patch, shadow) in [
            ([20.0, 90.0, 240.0], false, 0.35),
            ([230.0; 3], true, 0.6),
            ([30.0, 200.0, 220.0], false, 0.5),
        ] {
            let img = image_with_shadow_and_line(ball, patch, shadow);
            let c = refine_centre(&img, Point2::new(41.5, 34.5), 14.0).unwrap();
            assert!(
                (c.x - 40.37).abs() < 0.1 && (c.y - 35.81).abs() < 0.1,
                "{ball:?}: {c}"
            );
        }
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
    fn a_stretched_silhouette_is_fitted_as_an_ellipse() {
        // Semi-axes 15.7 and 14.3 px, the long one at 35 degrees (a ball far off the optical
        // axis of a wide lens): a circle misses this outline by 0.7 px at its ends.
        let (cx, cy, a, b, angle) = (40.37_f64, 35.81_f64, 15.7, 14.3, 0.61_f64);
        let mut data = Vec::new();
        for y in 0..72 {
            for x in 0..80 {
                let mut inside = 0.0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let (px, py) = (
                            x as f64 + (sx as f64 - 1.5) / 4.0 - cx,
                            y as f64 + (sy as f64 - 1.5) / 4.0 - cy,
                        );
                        let u = px * angle.cos() + py * angle.sin();
                        let v = -px * angle.sin() + py * angle.cos();
                        if (u / a).powi(2) + (v / b).powi(2) < 1.0 {
                            inside += 1.0 / 16.0;
                        }
                    }
                }
                let mix = |p: f64, q: f64| (p * inside + q * (1.0 - inside)) as u8;
                data.extend_from_slice(&[mix(20.0, 30.0), mix(90.0, 107.0), mix(240.0, 26.0)]);
            }
        }
        let img = Image8::from_vec(80, 72, 3, data).unwrap();
        let c = refine_centre(&img, Point2::new(41.5, 34.5), 15.0).unwrap();
        assert!(
            (c.x - 40.37).abs() < 0.1 && (c.y - 35.81).abs() < 0.1,
            "{c}"
        );
    }

    #[test]
    fn a_ball_partly_behind_a_robot_is_fitted_on_its_visible_rim() {
        // [`image`]'s disc with everything right of cx + 6 px (130 degrees of its rim) under a
        // dark robot: the robot's edge is no rim point, the rest of the rim gives the circle.
        let (cx, cy, r) = (40.37, 35.81, 14.3);
        let mut data = Vec::new();
        for y in 0..72 {
            for x in 0..80 {
                let mut acc = [0.0; 3];
                for sy in 0..4 {
                    for sx in 0..4 {
                        let (px, py) = (
                            x as f64 + (sx as f64 - 1.5) / 4.0,
                            y as f64 + (sy as f64 - 1.5) / 4.0,
                        );
                        let c = if px > cx + 6.0 {
                            [45.0, 40.0, 40.0]
                        } else if (px - cx).hypot(py - cy) < r {
                            [20.0, 90.0, 240.0]
                        } else {
                            [30.0, 107.0, 26.0]
                        };
                        for (a, v) in acc.iter_mut().zip(c) {
                            *a += v / 16.0;
                        }
                    }
                }
                data.extend(acc.map(|v| v as u8));
            }
        }
        let img = Image8::from_vec(80, 72, 3, data).unwrap();
        let c = refine_centre(&img, Point2::new(39.5, 36.5), 14.0).unwrap();
        assert!(
            (c.x - 40.37).abs() < 0.15 && (c.y - 35.81).abs() < 0.15,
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
