//! The joint pose of several tags rigidly fixed in one frame, from all their corners at once.
//!
//! A multi-tag robot (the tags' poses in the robot frame) and a camera calibrated against a
//! measured field layout (the tags' poses in the field frame) are the same problem: find
//! `camera_from_model` that best reprojects every visible corner through the full camera model.
//! The tag stage uses it for robots; `skytrack calibrate` is meant to use it for the field.

use nalgebra::{Isometry3, Point2, Point3};

use crate::TagCamera;
use crate::pose::{Refined, refine};
use crate::render::tag_corners;

/// One tag of the rigid set, as seen in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct TagInModel {
    /// The tag's pose in the model frame (`robot_from_tag`, `field_from_tag`).
    pub model_from_tag: Isometry3<f64>,
    /// Edge of the black border square, metres.
    pub size: f64,
    /// Its corners in the image, in the tag frame's order (`crate::render::tag_corners`).
    pub corners_px: [Point2<f64>; 4],
    /// Poses of this tag alone to start from (e.g. both IPPE solutions), `camera_from_tag`.
    pub camera_from_tag_starts: Vec<Isometry3<f64>>,
}

/// The distinct local minima of the joint reprojection error reached from every tag's start,
/// best (lowest RMS) first; empty when no start converged. With several tags the wrong minima
/// fit far worse, so the caller usually takes the first, or weighs them against priors.
pub fn solve_joint(camera: &dyn TagCamera, tags: &[TagInModel], sigma_px: f64) -> Vec<Refined> {
    let mut model: Vec<Point3<f64>> = Vec::with_capacity(4 * tags.len());
    let mut pixels = Vec::with_capacity(4 * tags.len());
    let mut starts = Vec::new();
    for tag in tags {
        model.extend(tag_corners(tag.size).iter().map(|c| tag.model_from_tag * c));
        pixels.extend_from_slice(&tag.corners_px);
        let tag_from_model = tag.model_from_tag.inverse();
        starts.extend(
            tag.camera_from_tag_starts
                .iter()
                .map(|camera_from_tag| camera_from_tag * tag_from_model),
        );
    }
    let mut found: Vec<Refined> = Vec::new();
    for start in &starts {
        if let Some(r) = refine(camera, &model, &pixels, start, sigma_px)
            && !found
                .iter()
                .any(|f| same_pose(&f.camera_from_model, &r.camera_from_model))
        {
            found.push(r);
        }
    }
    found.sort_by(|a, b| a.reprojection_rms_px.total_cmp(&b.reprojection_rms_px));
    found
}

/// Two minima closer than this are the same one, reached from two starts.
pub(crate) fn same_pose(a: &Isometry3<f64>, b: &Isometry3<f64>) -> bool {
    a.rotation.angle_to(&b.rotation) < 1e-4
        && (a.translation.vector - b.translation.vector).norm()
            < 1e-5 * (1.0 + a.translation.vector.norm())
}

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    use super::*;
    use crate::Pinhole;

    fn camera() -> Pinhole {
        Pinhole {
            fx: 1400.0,
            fy: 1400.0,
            cx: 1024.0,
            cy: 768.0,
        }
    }

    #[test]
    fn four_tags_on_the_floor_give_back_the_cameras_pose() {
        // The calibration case: tags at measured poses in `field`, camera 3 m above, tilted.
        let camera_from_field = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 3.0),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI + 0.05, 0.03, 0.4),
        );
        let cam = camera();
        let tags: Vec<TagInModel> = [(-1.0, -0.8), (1.2, -0.7), (1.1, 0.9), (-0.9, 1.0)]
            .iter()
            .map(|&(x, y)| {
                let field_from_tag = Isometry3::translation(x, y, 0.0);
                let camera_from_tag = camera_from_field * field_from_tag;
                let corners_px = tag_corners(0.176).map(|c| {
                    let p = camera_from_tag * c;
                    Point2::new(cam.fx * p.x / p.z + cam.cx, cam.fy * p.y / p.z + cam.cy)
                });
                // A start a few centimetres and a degree off, as a single-tag solve gives.
                let start = Isometry3::new(Vector3::new(0.03, -0.02, 0.05), Vector3::x() * 0.02)
                    * camera_from_tag;
                TagInModel {
                    model_from_tag: field_from_tag,
                    size: 0.176,
                    corners_px,
                    camera_from_tag_starts: vec![start],
                }
            })
            .collect();
        let found = solve_joint(&cam, &tags, 0.2);
        let best = found.first().expect("a solution");
        let error = camera_from_field.inverse() * best.camera_from_model;
        assert!(error.translation.vector.norm() < 1e-7, "{error:?}");
        assert!(error.rotation.angle() < 1e-8);
        assert!(best.reprojection_rms_px < 1e-6);
    }

    #[test]
    fn no_tags_no_solution() {
        assert!(solve_joint(&camera(), &[], 0.2).is_empty());
    }
}
