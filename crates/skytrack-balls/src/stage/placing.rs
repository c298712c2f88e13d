//! From a crop's boxes to measurements on the field: the score gate (lower near a track), the
//! flat-disc check, placement on z = radius, the size check, and the outline refinement.

use nalgebra::{Matrix2, Point2, Vector2};
use skytrack_image::Image8;

use super::BallStage;
use crate::detector::Detection;
use crate::placement::{Placement, place_ball};
use crate::refine::refine_centre;
use crate::tracker::Measurement;

/// A box that passed every check, placed on the field.
pub(super) struct PlacedBox {
    /// The box, its centre moved to the outline's where that was refined.
    pub(super) detection: Detection,
    pub(super) placement: Placement,
    /// Whether the centre is the refined outline's (only those join a track's still window).
    pub(super) outline: bool,
}

impl BallStage {
    /// The boxes that pass the checks, placed, in their order. `centres` are the tracks' and the
    /// proposals' crop centres: a box near one is kept from the lower threshold.
    pub(super) fn place_detections(
        &self,
        image: &Image8,
        detections: Vec<Detection>,
        centres: &[Point2<f64>],
    ) -> Vec<PlacedBox> {
        detections
            .into_iter()
            .filter_map(|d| self.place_detection(image, d, centres))
            .collect()
    }

    fn place_detection(
        &self,
        image: &Image8,
        d: Detection,
        centres: &[Point2<f64>],
    ) -> Option<PlacedBox> {
        let near_track = || {
            let gate = d.width.max(d.height);
            centres
                .iter()
                .any(|c| (c - Point2::new(d.cx, d.cy)).norm() <= gate)
        };
        if d.score < self.config.score_threshold && !near_track() {
            return None;
        }
        if self.looks_flat(image, &d) {
            tracing::debug!(
                x = d.cx,
                y = d.cy,
                "ball box rejected: evenly lit like a flat disc"
            );
            return None;
        }
        let size = (d.width + d.height) / 2.0;
        let sigma = 0.25 + 0.02 * size;
        let p = place_ball(
            &self.camera,
            &self.field_from_camera,
            &Point2::new(d.cx, d.cy),
            self.config.radius,
            sigma,
        )?;
        if !self.has_ball_size(&d, &p) {
            return None;
        }
        Some(self.refine(image, d, p))
    }

    /// Whether the box is the size a ball has at its place, within `size_tolerance`.
    fn has_ball_size(&self, d: &Detection, p: &Placement) -> bool {
        // A ball cut by the image edge has a smaller box; judge it on its longer side.
        let seen = d.width.max(d.height);
        let ratio = seen / p.expected_size_px;
        let tol = self.config.size_tolerance;
        if ratio.is_nan() || ratio > tol || ratio < 1.0 / tol {
            tracing::debug!(
                x = d.cx,
                y = d.cy,
                size = seen,
                expected = p.expected_size_px,
                "ball box rejected: size disagrees with a ball at that place"
            );
            return false;
        }
        true
    }

    /// The box with its centre moved to the outline's and placed again from there, where the
    /// outline is clean; else the box as it is.
    fn refine(&self, image: &Image8, d: Detection, p: Placement) -> PlacedBox {
        // The outline's centre, where it is clean, beats the head's box centre.
        let refined = self
            .config
            .refine_centre
            .then(|| refine_centre(image, Point2::new(d.cx, d.cy), &p.silhouette_shape))
            .flatten()
            .and_then(|c| {
                let q = place_ball(
                    &self.camera,
                    &self.field_from_camera,
                    &c,
                    self.config.radius,
                    0.15,
                )?;
                Some((c, q))
            });
        match refined {
            Some((c, q)) => PlacedBox {
                detection: Detection {
                    cx: c.x,
                    cy: c.y,
                    ..d
                },
                placement: q,
                outline: true,
            },
            None => PlacedBox {
                detection: d,
                placement: p,
                outline: false,
            },
        }
    }
}

/// The tracker's measurements of the placed boxes: position and covariance on the field plane.
pub(super) fn measurements(placed: &[PlacedBox]) -> Vec<Measurement> {
    placed
        .iter()
        .map(|b| {
            let p = &b.placement;
            Measurement {
                position: Vector2::new(p.position_in_field.x, p.position_in_field.y),
                covariance: Matrix2::new(
                    p.covariance[(0, 0)],
                    p.covariance[(0, 1)],
                    p.covariance[(1, 0)],
                    p.covariance[(1, 1)],
                ),
                score: b.detection.score,
                outline: b.outline,
            }
        })
        .collect()
}
