//! Sub-pixel centre of a ball's silhouette: the detector's box centre comes from a stride-4 head
//! and is good to a pixel or two; the ball's outline against the carpet is good to a tenth of
//! one. Rays from the box centre find where the carpet's hue rises most steeply near the expected
//! radius (not the strongest colour change: a ball's own shadow, a white line beside it or its
//! patches change colour more than its outline does, and the shadow keeps the carpet's hue),
//! placed to a fraction of a pixel where the colour is half-way between the ball's and the
//! carpet's; a circle fitted to those edge points in the frame where the ball's expected
//! silhouette (an ellipse off the optical axis) is round (least squares, outliers dropped) gives
//! the centre. The result is used only when the fit is tight and agrees with the expected size, so
//! occluded or blurred outlines keep the detector's centre.

use nalgebra::{Matrix2, Matrix3, Point2, Vector3};
use skytrack_image::Image8;

const RAYS: usize = 48;
/// The carpet's [`green_hue`] is above this, lit or in shadow (about 0.4); a ball's, a robot's
/// and a line's are below.
const CARPET_HUE: f64 = 0.2;
/// How far (a fraction of the radius, plus a pixel) the rim may lie from the expected radius
/// round the detector's centre.
const RIM_BAND: f64 = 0.15;
/// How far (in chromaticity, colour over brightness) a ray's inside may be from the ball's.
const BALL_CHROMA_TOLERANCE: f64 = 0.08;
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

/// Refined silhouette centre for a ball seen around `centre` whose silhouette there has the
/// shape `shape` (the matrix mapping the unit circle onto it, px: [`crate::silhouette_shape`]);
/// `None` when the outline does not give a trustworthy fit.
pub fn refine_centre(
    image: &Image8,
    centre: Point2<f64>,
    shape: &Matrix2<f64>,
) -> Option<Point2<f64>> {
    // Fitted as a circle where the expected silhouette is one: x = centre + unstretch * (p -
    // centre). Three numbers (centre, size), not an ellipse's five, so a few wrong edge points
    // (a line the ball touches) stand out instead of bending the fit.
    let radius = shape.determinant().abs().sqrt();
    if !(4.0..=200.0).contains(&radius) || !centre.x.is_finite() || !centre.y.is_finite() {
        return None;
    }
    let stretch = shape / radius;
    let unstretch = stretch.try_inverse()?;
    let along = RaySpan {
        t0: 0.6 * radius,
        t1: 1.4 * radius,
        radius,
    };
    let rays = cast_rays(image, centre, &along);
    let sides = ball_against_carpet(rays);
    let round: Vec<(usize, Point2<f64>)> = rim_points(sides, centre, along.t0)
        .into_iter()
        .map(|(ray, p)| (ray, centre + unstretch * (p - centre)))
        .collect();
    let c = fit_outline(round, centre, radius)?;
    Some(centre + stretch * (c - centre))
}

/// Where along each ray colours are sampled: from `t0` to `t1` px from the centre, round the
/// expected `radius`.
struct RaySpan {
    t0: f64,
    t1: f64,
    radius: f64,
}

/// One ray out from the detector's centre: its index (of [`RAYS`]) and direction, its colours
/// every [`STEP`] px from [`RaySpan::t0`], and the sample where the carpet's hue rises most
/// steeply near the expected rim, with that rise.
struct Ray {
    index: usize,
    direction: (f64, f64),
    colours: Vec<[f64; 3]>,
    edge: usize,
    rise: f64,
}

/// A ray whose edge has the ball's colour inside and the carpet's outside, with those colours.
struct SidedRay {
    ray: Ray,
    inside: [f64; 3],
    outside: [f64; 3],
}

/// Per ray: its direction, its colours and where (and how steeply) the hue rises most; rays that
/// leave the image before any edge are left out.
fn cast_rays(image: &Image8, centre: Point2<f64>, along: &RaySpan) -> Vec<Ray> {
    let RaySpan { t0, t1, radius } = *along;
    let mut rays = Vec::with_capacity(RAYS);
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
        // shadow's, is found. Only as far from the expected rim as the detector's centre may
        // be off: beyond, the far side of a line the ball lies on would pass for its rim.
        let near_rim = |i: usize| (t0 + i as f64 * STEP - radius).abs() <= RIM_BAND * radius + 1.0;
        let Some((edge, rise)) = (1..colours.len().saturating_sub(1))
            .filter(|&i| near_rim(i))
            .map(|i| (i, green_hue(colours[i + 1]) - green_hue(colours[i - 1])))
            .max_by(|a, b| a.1.total_cmp(&b.1))
        else {
            continue;
        };
        rays.push(Ray {
            index: k,
            direction: (dx, dy),
            colours,
            edge,
            rise,
        });
    }
    rays
}

/// The rays whose edge rises steeply enough for this ball and separates a non-carpet inside from
/// carpet outside, with the colours either side.
fn ball_against_carpet(rays: Vec<Ray>) -> Vec<SidedRay> {
    // A yellow ball's hue is nearer the carpet's than an orange one's: the threshold follows
    // the ball's own rim (rays across a robot, a line or nothing fall below it).
    let mut rises: Vec<f64> = rays.iter().map(|r| r.rise).collect();
    rises.sort_by(f64::total_cmp);
    let median = rises.get(rises.len() / 2).copied().unwrap_or(0.0);
    let min_rise = (0.5 * median).max(0.04);
    // Per ray that passes: its direction, colours, edge and the colours either side of it.
    let mut sides = Vec::with_capacity(RAYS);
    for ray in rays {
        let (colours, k) = (&ray.colours, ray.edge);
        if ray.rise < min_rise || k < 5 || k + 6 > colours.len() {
            continue;
        }
        let mean = |range: std::ops::Range<usize>| {
            let n = range.len() as f64;
            range.fold([0.0; 3], |acc, i| {
                [0, 1, 2].map(|c| acc[c] + colours[i][c] / n)
            })
        };
        // The ball's colour 1.5-2 px inside the edge, the carpet's 2-2.5 px outside.
        let (inside, outside) = (mean(k - 5..k - 3), mean(k + 4..k + 6));
        // Ball against carpet (lit or shadowed) only: not the edge of a robot hiding part of
        // the ball, nor a line or a disc it lies on.
        if green_hue(outside) < CARPET_HUE || green_hue(inside) >= CARPET_HUE {
            continue;
        }
        sides.push(SidedRay {
            ray,
            inside,
            outside,
        });
    }
    sides
}

/// The sub-pixel rim point of every ray whose inside has the ball's colour, with the ray's index.
fn rim_points(sides: Vec<SidedRay>, centre: Point2<f64>, t0: f64) -> Vec<(usize, Point2<f64>)> {
    // Rays whose inside is not the ball's colour (the ball's median chromaticity): where a
    // coloured ball lies on a white line, the line's far side is no rim of the ball.
    let chroma = |c: [f64; 3]| {
        let sum = c[0] + c[1] + c[2] + 30.0;
        c.map(|v| v / sum)
    };
    let ball_chroma: [f64; 3] = [0, 1, 2].map(|i| {
        let mut v: Vec<f64> = sides.iter().map(|s| chroma(s.inside)[i]).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    });
    let mut points = Vec::with_capacity(RAYS);
    for SidedRay {
        ray,
        inside,
        outside,
    } in sides
    {
        let c = chroma(inside);
        let off: f64 = (0..3).map(|i| (c[i] - ball_chroma[i]).powi(2)).sum();
        if off > BALL_CHROMA_TOLERANCE * BALL_CHROMA_TOLERANCE {
            continue;
        }
        let Some(t) = half_way(&ray.colours, ray.edge, inside, outside) else {
            continue;
        };
        let t = t0 + t * STEP;
        let (dx, dy) = ray.direction;
        points.push((ray.index, Point2::new(centre.x + dx * t, centre.y + dy * t)));
    }
    points
}

/// The sub-pixel place of the edge near sample `k`, in samples: where the colour is half-way
/// from the ball's (`inside`) to the carpet's (`outside`), along the line between the two in
/// RGB. Linear in the colour, so a pixel mixing the two sides says how much of each it sees, and
/// the half-way point is the edge whatever the two colours and however blurred. `None` for too
/// little contrast or no crossing.
fn half_way(colours: &[[f64; 3]], k: usize, inside: [f64; 3], outside: [f64; 3]) -> Option<f64> {
    let across = [0, 1, 2].map(|c| outside[c] - inside[c]);
    let contrast = across.iter().map(|v| v * v).sum::<f64>();
    if contrast < 30.0 * 30.0 {
        return None;
    }
    let share = |i: usize| {
        (0..3)
            .map(|c| (colours[i][c] - inside[c]) * across[c])
            .sum::<f64>()
            / contrast
    };
    (k - 3..k + 3).find_map(|i| {
        let (p, q) = (share(i), share(i + 1));
        (p < 0.5 && q >= 0.5).then(|| i as f64 + (0.5 - p) / (q - p))
    })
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

/// Fits a circle twice to edge points (each with its ray), dropping points more than a pixel
/// off between fits, and keeps the centre when what remains is enough of the rim all round the
/// ball (part of it may be hidden by a robot's foot or the image edge), the fit is tight and its
/// size is the expected one.
fn fit_outline(
    mut edges: Vec<(usize, Point2<f64>)>,
    centre: Point2<f64>,
    radius: f64,
) -> Option<Point2<f64>> {
    let points = |e: &[(usize, Point2<f64>)]| e.iter().map(|(_, p)| *p).collect::<Vec<_>>();
    let enough = |e: &[(usize, Point2<f64>)]| {
        let rays: Vec<usize> = e.iter().map(|(k, _)| *k).collect();
        e.len() >= RAYS / 2 && widest_gap(&rays) <= RAYS * 2 / 5
    };
    for _ in 0..2 {
        if !enough(&edges) {
            return None;
        }
        let (c, r) = fit_circle(&points(&edges))?;
        edges.retain(|(_, p)| ((p - c).norm() - r).abs() <= 1.0);
    }
    if !enough(&edges) {
        return None;
    }
    let edges = points(&edges);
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

    /// The ball's true centre and radius in every test image, px.
    const CX: f64 = 40.37;
    const CY: f64 = 35.81;
    const R: f64 = 14.3;
    const ORANGE: [f64; 3] = [20.0, 90.0, 240.0];
    const CARPET: [f64; 3] = [30.0, 107.0, 26.0];

    /// An 80x72 BGR image of `colour(x, y)` (x, y relative to the ball's centre), antialiased by
    /// averaging 4x4 samples per pixel.
    fn render(colour: impl Fn(f64, f64) -> [f64; 3]) -> Image8 {
        let mut data = Vec::new();
        for y in 0..72 {
            for x in 0..80 {
                let mut acc = [0.0; 3];
                for sy in 0..4 {
                    for sx in 0..4 {
                        let px = x as f64 + (sx as f64 - 1.5) / 4.0 - CX;
                        let py = y as f64 + (sy as f64 - 1.5) / 4.0 - CY;
                        for (a, v) in acc.iter_mut().zip(colour(px, py)) {
                            *a += v / 16.0;
                        }
                    }
                }
                data.extend(acc.map(|v| v as u8));
            }
        }
        Image8::from_vec(80, 72, 3, data).unwrap()
    }

    /// The shape of a round silhouette of radius `r` px.
    fn round(r: f64) -> Matrix2<f64> {
        Matrix2::identity() * r
    }

    fn assert_centre(c: Option<Point2<f64>>, tolerance: f64, what: &str) {
        let c = c.unwrap_or_else(|| panic!("{what}: no refinement"));
        assert!(
            (c.x - CX).abs() < tolerance && (c.y - CY).abs() < tolerance,
            "{what}: {c}"
        );
    }

    #[test]
    fn finds_the_outline_centre_to_a_tenth_of_a_pixel() {
        let img = render(|x, y| if x.hypot(y) < R { ORANGE } else { CARPET });
        let c = refine_centre(&img, Point2::new(41.5, 34.5), &round(14.0));
        assert_centre(c, 0.1, "orange on carpet");
    }

    #[test]
    fn a_shadow_and_a_white_line_beside_the_ball_leave_its_outline_found() {
        // Orange in a deep shadow; white with a black patch in a light one; yellow, as green
        // as the carpet but of another hue. Last, orange touching an 8 px white line and lying
        // across it: there rays find the line's far side, white inside, which is no rim of an
        // orange ball.
        for (ball, patch, shadow, gap) in [
            (ORANGE, false, 0.35, 4.0),
            ([230.0; 3], true, 0.6, 4.0),
            ([30.0, 200.0, 220.0], false, 0.5, 4.0),
            (ORANGE, false, 0.35, 0.0),
            (ORANGE, false, 0.35, -6.0),
        ] {
            let img = render(|x, y| {
                if x.hypot(y) < R {
                    if patch && (x - 3.0).hypot(y + 4.0) < 5.0 {
                        [25.0; 3]
                    } else {
                        ball
                    }
                } else if (x + 4.0).hypot(y - 3.0) < R + 1.0 {
                    CARPET.map(|v| v * shadow)
                } else if ((x + y) / std::f64::consts::SQRT_2 - R - gap - 4.0).abs() < 4.0 {
                    [235.0; 3]
                } else {
                    CARPET
                }
            });
            let c = refine_centre(&img, Point2::new(41.5, 34.5), &round(14.0));
            assert_centre(c, 0.1, &format!("{ball:?}, line {gap} px off"));
        }
    }

    #[test]
    fn a_stretched_silhouette_is_fitted_in_its_expected_shape() {
        // Semi-axes 15.7 and 14.3 px, the long one at 35 degrees (a ball far off the optical
        // axis of a wide lens): a circle misses this outline by 0.7 px at its ends.
        let (a, b, angle) = (15.7, 14.3, 0.61_f64);
        let img = render(|x, y| {
            let u = x * angle.cos() + y * angle.sin();
            let v = -x * angle.sin() + y * angle.cos();
            if (u / a).powi(2) + (v / b).powi(2) < 1.0 {
                ORANGE
            } else {
                CARPET
            }
        });
        let rotation = nalgebra::Rotation2::new(angle).into_inner();
        let shape = rotation * Matrix2::new(a, 0.0, 0.0, b) * rotation.transpose();
        let c = refine_centre(&img, Point2::new(41.5, 34.5), &shape);
        assert_centre(c, 0.1, "stretched");
    }

    #[test]
    fn a_ball_partly_behind_a_robot_is_fitted_on_its_visible_rim() {
        // Everything right of 6 px past the centre (130 degrees of the rim) under a dark robot:
        // the robot's edge is no rim point, the rest of the rim gives the circle.
        let img = render(|x, y| {
            if x > 6.0 {
                [45.0, 40.0, 40.0]
            } else if x.hypot(y) < R {
                ORANGE
            } else {
                CARPET
            }
        });
        let c = refine_centre(&img, Point2::new(39.5, 36.5), &round(14.0));
        assert_centre(c, 0.15, "behind a robot");
    }

    #[test]
    fn a_cut_outline_keeps_the_detector_centre() {
        // The disc cut by a straight edge 2 px right of its centre: 164 degrees of its rim gone,
        // too little left all round to place a circle; no refinement.
        let img = render(|x, y| {
            if x.hypot(y) < R && x <= 2.0 {
                ORANGE
            } else {
                CARPET
            }
        });
        assert_eq!(
            refine_centre(&img, Point2::new(40.0, 36.0), &round(14.0)),
            None
        );
    }
}
