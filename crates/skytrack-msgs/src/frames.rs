//! The frame names and topic names of the contract (`docs/CONTRACT.md`), defined once.
//!
//! A frame name typed by hand in several crates is how a frame mix-up starts; every crate takes
//! them from here.

/// The field frame: origin at the field centre on the ground, x along the length, z up.
pub const FIELD_FRAME: &str = "field";

/// The frame of a tag that is no robot's, as apriltag_ros names it: `tag36h11:7`, from the
/// family's digits (`"36h11"`).
pub fn tag_frame_id(family_digits: &str, id: u32) -> String {
    format!("tag{family_digits}:{id}")
}

/// The frame of ball track `number`: `ball_<n>`.
pub fn ball_frame_id(number: u32) -> String {
    format!("ball_{number}")
}

/// Output and ground-truth topics.
pub mod topics {
    /// `TFMessage`s: each tracked robot, free tag and ball in `field`, stamped with its image.
    pub const TF: &str = "/tf";
    /// `TFMessage`s: `field` to each camera's optical frame, as configured.
    pub const TF_STATIC: &str = "/tf_static";
    /// `AprilTagDetectionArray`s, per camera and image, in that image's pixels.
    pub const DETECTIONS: &str = "/detections";
    /// soccer_vision_3d_msgs `BallArray`s, ball centres in `field` (m).
    pub const BALLS: &str = "/balls";
    /// `DiagnosticArray`s once a second, live only.
    pub const DIAGNOSTICS: &str = "/diagnostics";
    /// Exact poses of a synthetic scene (`skytrack synth`), scored by `skytrack eval`.
    pub const GROUND_TRUTH_TF: &str = "/ground_truth/tf";
    /// Which objects a synthetic scene's camera saw in each frame.
    pub const GROUND_TRUTH_VISIBILITY: &str = "/ground_truth/visibility";

    /// Where image_transport publishes the compressed form of `image_topic`:
    /// `<image_topic>/compressed` (a trailing `/` of the image topic is dropped).
    pub fn compressed(image_topic: &str) -> String {
        format!("{}/compressed", image_topic.trim_end_matches('/'))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_contracts() {
        assert_eq!(tag_frame_id("36h11", 7), "tag36h11:7");
        assert_eq!(ball_frame_id(3), "ball_3");
        assert_eq!(
            topics::compressed("/camera/image_raw"),
            "/camera/image_raw/compressed"
        );
        assert_eq!(
            topics::compressed("/camera/image_raw/"),
            "/camera/image_raw/compressed"
        );
    }
}
