//! The colour scale errors are drawn in.

use plotters::style::RGBColor;

/// Stops of a perceptually ordered scale (viridis' ends and middle): small errors dark blue,
/// large ones yellow, readable on white and by most colour-blind readers.
const STOPS: [(f64, [u8; 3]); 5] = [
    (0.0, [68, 1, 84]),
    (0.25, [59, 82, 139]),
    (0.5, [33, 145, 140]),
    (0.75, [94, 201, 98]),
    (1.0, [253, 231, 37]),
];

/// The colour of `value` on a scale from 0 to `max` (clamped at both ends; NaN as 0).
pub fn error_colour(value: f64, max: f64) -> RGBColor {
    let u = if max > 0.0 && value.is_finite() {
        (value / max).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let k = STOPS
        .windows(2)
        .position(|w| u <= w[1].0)
        .unwrap_or(STOPS.len() - 2);
    let ((u0, c0), (u1, c1)) = (STOPS[k], STOPS[k + 1]);
    let f = (u - u0) / (u1 - u0);
    let mix = |a: u8, b: u8| (f64::from(a) + f * (f64::from(b) - f64::from(a))).round() as u8;
    RGBColor(mix(c0[0], c1[0]), mix(c0[1], c1[1]), mix(c0[2], c1[2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_clamping() {
        assert_eq!(error_colour(0.0, 1.0), RGBColor(68, 1, 84));
        assert_eq!(error_colour(1.0, 1.0), RGBColor(253, 231, 37));
        assert_eq!(error_colour(5.0, 1.0), RGBColor(253, 231, 37));
        assert_eq!(error_colour(f64::NAN, 1.0), RGBColor(68, 1, 84));
        assert_eq!(error_colour(0.5, 0.0), RGBColor(68, 1, 84));
        assert_eq!(error_colour(0.5, 1.0), RGBColor(33, 145, 140));
    }
}
