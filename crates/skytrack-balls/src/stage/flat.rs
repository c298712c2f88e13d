//! The flat-disc check: a lit sphere darkens toward its rim and a patterned ball varies, while a
//! flat disc or sticker of a ball's colour is evenly lit (see
//! [`BallStageConfig::flat_max_contrast`](super::BallStageConfig::flat_max_contrast)).

use skytrack_image::Image8;

use super::BallStage;
use crate::detector::Detection;

impl BallStage {
    /// The flat-disc check (see [`super::BallStageConfig::flat_max_contrast`]).
    pub(super) fn looks_flat(&self, image: &Image8, d: &Detection) -> bool {
        self.config.flat_max_contrast > 0.0
            && shading(image, d).is_some_and(|(contrast, rim_ratio)| {
                contrast < self.config.flat_max_contrast
                    && rim_ratio > self.config.flat_min_rim_ratio
            })
    }
}

/// Brightness inside a box: (standard deviation over mean within 0.85 of its radius, mean of the
/// ring 0.6-0.85 over mean within 0.4). `None` for a box too small to judge or not wholly inside
/// the image (a ball cut by the edge is left to the other checks).
fn shading(image: &Image8, d: &Detection) -> Option<(f64, f64)> {
    let radius = d.width.min(d.height) / 2.0;
    if radius < 5.0 || !radius.is_finite() {
        return None;
    }
    let (x0, y0) = ((d.cx - radius).floor(), (d.cy - radius).floor());
    let (x1, y1) = ((d.cx + radius).ceil(), (d.cy + radius).ceil());
    if x0 < 0.0 || y0 < 0.0 || x1 >= image.width() as f64 || y1 >= image.height() as f64 {
        return None;
    }
    let (mut n, mut sum, mut sum2) = (0.0, 0.0, 0.0);
    let (mut centre, mut nc, mut ring, mut nr) = (0.0, 0.0, 0.0, 0.0);
    for y in y0 as u32..=y1 as u32 {
        let row = image.row(y);
        for x in x0 as u32..=x1 as u32 {
            let rr = (x as f64 - d.cx).hypot(y as f64 - d.cy) / radius;
            if rr >= 0.85 {
                continue;
            }
            let px = &row[3 * x as usize..3 * x as usize + 3];
            let v = (px[0] as f64 + px[1] as f64 + px[2] as f64) / 3.0;
            n += 1.0;
            sum += v;
            sum2 += v * v;
            if rr < 0.4 {
                centre += v;
                nc += 1.0;
            } else if rr >= 0.6 {
                ring += v;
                nr += 1.0;
            }
        }
    }
    if nc < 4.0 || nr < 4.0 || sum <= 0.0 {
        return None;
    }
    let mean = sum / n;
    let sd = (sum2 / n - mean * mean).max(0.0).sqrt();
    let centre = centre / nc;
    let ratio = if centre > 0.0 {
        ring / nr / centre
    } else {
        1.0
    };
    Some((sd / mean, ratio))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(cx: f64, cy: f64, side: f64) -> Detection {
        Detection {
            score: 0.9,
            cx,
            cy,
            width: side,
            height: side,
        }
    }

    /// A 60x60 green image with a 30 px orange disc drawn by `shade(rr)` (rr: radius fraction).
    fn image(shade: impl Fn(f64) -> f64) -> Image8 {
        let mut data = Vec::new();
        for y in 0..60 {
            for x in 0..60 {
                let rr = ((x as f64 - 30.0).hypot(y as f64 - 30.0)) / 15.0;
                if rr < 1.0 {
                    let s = shade(rr);
                    data.extend_from_slice(&[
                        (20.0 * s) as u8,
                        (90.0 * s) as u8,
                        (240.0 * s) as u8,
                    ]);
                } else {
                    data.extend_from_slice(&[30, 107, 26]);
                }
            }
        }
        Image8::from_vec(60, 60, 3, data).unwrap()
    }

    #[test]
    fn shading_tells_a_lit_sphere_from_a_flat_disc() {
        let flat = image(|_| 1.0);
        let (contrast, rim) = shading(&flat, &det(30.0, 30.0, 30.0)).unwrap();
        assert!(contrast < 0.02 && rim > 0.98, "{contrast} {rim}");
        // Lambertian sphere lit from above: brightness = cos of the normal's tilt.
        let sphere = image(|rr| (1.0 - rr * rr).sqrt());
        let (contrast, rim) = shading(&sphere, &det(30.0, 30.0, 30.0)).unwrap();
        assert!(contrast > 0.15 && rim < 0.8, "{contrast} {rim}");
        // Too small, or cut by the image edge: no verdict.
        assert!(shading(&flat, &det(30.0, 30.0, 8.0)).is_none());
        assert!(shading(&flat, &det(2.0, 30.0, 30.0)).is_none());
    }
}
