//! What the stage reports: one [`BallReport`] per tracked ball (a still ball at the mean of its
//! track's recent outline measurements), the timings of the last frame, and the contract's
//! `/tf` entries for the reports.

use nalgebra::{Matrix3, Vector3};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::geometry_msgs::{
    Quaternion, Transform, TransformStamped, Vector3 as RosVector3,
};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;

use super::BallStage;
use super::placing::PlacedBox;
use crate::detector::Detection;

/// One ball measured in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct BallReport {
    /// The `n` of `ball_<n>`.
    pub number: u32,
    /// Ball centre in `field`, m; x, y from the track's smoothed place when it has one.
    pub position_in_field: Vector3<f64>,
    /// Covariance of `position_in_field`, m^2.
    pub covariance: Matrix3<f64>,
    /// The detector's score of the box, 0..1.
    pub confidence: f32,
    /// The box the ball was measured from, in the image's pixels.
    pub detection: Detection,
}

impl BallReport {
    /// The ball's `/tf` child frame, `ball_<n>`.
    pub fn frame_name(&self) -> String {
        format!("ball_{}", self.number)
    }
}

/// Timings of the last `process` call.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimings {
    /// The worker's time for the whole-frame pass whose proposals this frame used.
    pub full_frame_ms: Option<f64>,
    /// Time this frame's caller waited for that pass (0 when it was done in time).
    pub full_frame_wait_ms: f64,
    /// The caller's time running this frame's crops through the network.
    pub crop_ms: f64,
    /// Crops run on this frame (tracked, proposed, and second crops for cut boxes).
    pub crops: usize,
    /// Crops run on kept earlier frames to follow newly proposed balls to this frame.
    pub catch_up_crops: usize,
    /// The caller's time in `process`.
    pub total_ms: f64,
}

impl BallStage {
    /// The reports of the placed boxes the tracker numbered (`numbers`, one per box), by
    /// number. A ball's place is its track's smoothed one where the track has it: a ball at rest
    /// is the mean of its recent frames, not one frame's scatter.
    pub(super) fn reports(
        &self,
        placed: Vec<PlacedBox>,
        numbers: Vec<Option<u32>>,
    ) -> Vec<BallReport> {
        let mut reports: Vec<BallReport> = placed
            .into_iter()
            .zip(numbers)
            .filter_map(|(b, n)| {
                let number = n?;
                let p = b.placement;
                // The track's smoothed place: a ball at rest is the mean of its recent frames.
                let (mut position_in_field, mut covariance) = (p.position_in_field, p.covariance);
                if let Some((xy, xy_cov)) = self.tracker.track(number).and_then(|t| t.smoothed()) {
                    position_in_field.x = xy.x;
                    position_in_field.y = xy.y;
                    covariance.fixed_view_mut::<2, 2>(0, 0).copy_from(&xy_cov);
                }
                Some(BallReport {
                    number,
                    position_in_field,
                    covariance,
                    confidence: b.detection.score,
                    detection: b.detection,
                })
            })
            .collect();
        reports.sort_by_key(|r| r.number);
        reports
    }
}

/// The contract's `/tf` entries for ball reports: parent `field`, child `ball_<n>`, identity
/// rotation, stamp of the image.
pub fn to_transforms(
    reports: &[BallReport],
    stamp_ns: u64,
    field_frame: &str,
) -> Vec<TransformStamped> {
    reports
        .iter()
        .map(|r| TransformStamped {
            header: Header {
                stamp: Time::from_nanos(stamp_ns),
                frame_id: field_frame.to_string(),
            },
            child_frame_id: r.frame_name(),
            transform: Transform {
                translation: RosVector3 {
                    x: r.position_in_field.x,
                    y: r.position_in_field.y,
                    z: r.position_in_field.z,
                },
                rotation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                },
            },
        })
        .collect()
}

/// [`to_transforms`] in one `/tf` message, parent [`skytrack_msgs::frames::FIELD_FRAME`].
pub fn to_tf_message(reports: &[BallReport], stamp_ns: u64) -> TFMessage {
    TFMessage {
        transforms: to_transforms(reports, stamp_ns, skytrack_msgs::frames::FIELD_FRAME),
    }
}
