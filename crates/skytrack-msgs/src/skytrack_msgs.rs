//! skytrack's own messages: the per-camera observations a split pipeline sends from the tag and
//! ball nodes to the fusion node (`skytrack node <stage>`). Full `.msg` definitions, so rosbag2,
//! MCAP tools and Python `rosbags` can record and read them like any other type.
//!
//! Poses keep the camera frame they were measured in (with `field_from_camera` beside them), so
//! fusion can weigh observations of several cameras by their own covariances; balls are already
//! placed on the field by the ball stage.
use serde::{Deserialize, Serialize};

use crate::geometry_msgs::{Point, Pose, PoseWithCovariance};
use crate::std_msgs::Header;
use crate::{MessageDefinition, RosMessage, dedup, definition_of, with_dependencies};

/// skytrack_msgs/msg/TagObservation: one detected tag of one image.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TagObservation {
    /// Family name as the AprilTag library spells it, e.g. `tag36h11`.
    pub family: String,
    /// Tag number within `family`.
    pub id: u32,
    /// Bits the decoder corrected (0: the exact code word).
    pub hamming: u32,
    /// AprilTag's decision margin: mean distance of the data bits' intensity from the
    /// threshold; higher is a surer decode.
    pub decision_margin: f32,
    /// Edge length of the black border square, metres.
    pub size: f64,
    /// Corners in the pixels of the image the tag was found in (x0, y0, .., x3, y3).
    pub corners: [f64; 8],
    /// The configured robot this tag belongs to; empty for a free tag.
    pub robot: String,
    /// Reprojection RMS of the better over the worse planar-ambiguity solution, 0..=1: near 1
    /// both fit alike (the pose may flip); 0 when only one solution exists.
    pub ambiguity_ratio: f64,
    /// Pose of the tag in the camera optical frame; covariance over (x, y, z, rot x, rot y,
    /// rot z), rotation as a small rotation applied in the camera frame.
    pub camera_from_tag: PoseWithCovariance,
}

/// skytrack_msgs/msg/RobotObservation: a robot solved from all of its visible tags.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotObservation {
    /// The configured robot's name; its child frame on `/tf`.
    pub name: String,
    /// IDs of the robot's tags seen in this image, whose corners the pose was solved from.
    pub tag_ids: Vec<u32>,
    /// RMS reprojection error of those corners at the solved pose (px).
    pub reprojection_rms_px: f64,
    /// Pose of the robot frame in the camera optical frame, covariance as in TagObservation.
    pub camera_from_robot: PoseWithCovariance,
}

/// skytrack_msgs/msg/TagObservations: what the tag stage saw in one image of one camera.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TagObservations {
    /// Stamp of the image; frame_id = the camera's optical frame.
    pub header: Header,
    /// Camera name (the `<camera>` of the observation topics).
    pub camera: String,
    /// Pose of the camera optical frame in `field`, as configured.
    pub field_from_camera: Pose,
    /// Whether the whole image was searched (false: only tracking windows).
    pub full_scan: bool,
    /// The image's tags that got a pose, robots' tags included (repeated IDs keep one).
    pub tags: Vec<TagObservation>,
    /// The configured robots whose pose could be solved from `tags`.
    pub robots: Vec<RobotObservation>,
}

/// skytrack_msgs/msg/BallObservation: one ball measured in one image.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BallObservation {
    /// Track number: the `n` of `ball_<n>`.
    pub number: u32,
    /// Ball centre in `field`.
    pub position: Point,
    /// Row-major 3x3 covariance of `position`, m^2.
    pub covariance: [f64; 9],
    /// What `/balls` reports (fusion takes the highest over cameras); the ball stage sets it
    /// to `score`.
    pub confidence: f32,
    /// Detector score of the image box.
    pub score: f32,
    /// Image box (centre x, centre y, width, height) in the raw image's pixels.
    pub box_center_x: f64,
    /// Box centre row (px, down).
    pub box_center_y: f64,
    /// Box width (px).
    pub box_width: f64,
    /// Box height (px).
    pub box_height: f64,
}

/// skytrack_msgs/msg/BallObservations: the balls of one image of one camera.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BallObservations {
    /// Stamp of the image; frame_id = `field`.
    pub header: Header,
    /// Camera name (the `<camera>` of the observation topics).
    pub camera: String,
    /// The balls of this image that have a track number, ordered by number.
    pub balls: Vec<BallObservation>,
}

impl RosMessage for TagObservation {
    const TYPE_NAME: &'static str = "skytrack_msgs/msg/TagObservation";
    const DEFINITION: &'static str = "# One detected tag of one image.\n\
string family\n\
uint32 id\n\
uint32 hamming\n\
float32 decision_margin\n\
# Edge length of the black border square, metres.\n\
float64 size\n\
# Corners in pixels of the image the tag was found in: x0, y0, .., x3, y3.\n\
float64[8] corners\n\
# Robot this tag belongs to; empty for a free tag.\n\
string robot\n\
float64 ambiguity_ratio\n\
# In the camera optical frame; covariance over (x, y, z, rot x, rot y, rot z).\n\
geometry_msgs/PoseWithCovariance camera_from_tag\n";
    fn dependencies() -> Vec<MessageDefinition> {
        with_dependencies::<PoseWithCovariance>()
    }
}

impl RosMessage for RobotObservation {
    const TYPE_NAME: &'static str = "skytrack_msgs/msg/RobotObservation";
    const DEFINITION: &'static str = "# A robot solved from all of its visible tags.\n\
string name\n\
uint32[] tag_ids\n\
float64 reprojection_rms_px\n\
geometry_msgs/PoseWithCovariance camera_from_robot\n";
    fn dependencies() -> Vec<MessageDefinition> {
        with_dependencies::<PoseWithCovariance>()
    }
}

impl RosMessage for TagObservations {
    const TYPE_NAME: &'static str = "skytrack_msgs/msg/TagObservations";
    const DEFINITION: &'static str = "# What the tag stage saw in one image of one camera.\n\
# stamp: the image's; frame_id: the camera's optical frame.\n\
std_msgs/Header header\n\
string camera\n\
geometry_msgs/Pose field_from_camera\n\
bool full_scan\n\
skytrack_msgs/TagObservation[] tags\n\
skytrack_msgs/RobotObservation[] robots\n";
    fn dependencies() -> Vec<MessageDefinition> {
        let mut d = with_dependencies::<Header>();
        d.extend(with_dependencies::<Pose>());
        d.extend(with_dependencies::<TagObservation>());
        d.extend(with_dependencies::<RobotObservation>());
        dedup(d)
    }
}

impl RosMessage for BallObservation {
    const TYPE_NAME: &'static str = "skytrack_msgs/msg/BallObservation";
    const DEFINITION: &'static str = "# One ball measured in one image.\n\
# Track number: the n of ball_<n>.\n\
uint32 number\n\
# Ball centre in field.\n\
geometry_msgs/Point position\n\
# Row-major 3x3 covariance of position, m^2.\n\
float64[9] covariance\n\
float32 confidence\n\
float32 score\n\
# Image box in the raw image's pixels.\n\
float64 box_center_x\n\
float64 box_center_y\n\
float64 box_width\n\
float64 box_height\n";
    fn dependencies() -> Vec<MessageDefinition> {
        vec![definition_of::<Point>()]
    }
}

impl RosMessage for BallObservations {
    const TYPE_NAME: &'static str = "skytrack_msgs/msg/BallObservations";
    const DEFINITION: &'static str = "# The balls of one image of one camera.\n\
# stamp: the image's; frame_id: field.\n\
std_msgs/Header header\n\
string camera\n\
skytrack_msgs/BallObservation[] balls\n";
    fn dependencies() -> Vec<MessageDefinition> {
        let mut d = with_dependencies::<Header>();
        d.extend(with_dependencies::<BallObservation>());
        dedup(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin_interfaces::Time;
    use crate::geometry_msgs::Quaternion;
    use crate::{decode, encode};

    fn sample() -> TagObservations {
        let mut cov = [0.0; 36];
        for (i, c) in cov.iter_mut().enumerate() {
            *c = i as f64 * 0.5;
        }
        TagObservations {
            header: Header {
                stamp: Time {
                    sec: 12,
                    nanosec: 345,
                },
                frame_id: "ceiling_camera_optical".into(),
            },
            camera: "camera".into(),
            field_from_camera: Pose {
                position: Point {
                    x: 0.1,
                    y: -0.2,
                    z: 3.0,
                },
                orientation: Quaternion {
                    x: 1.0,
                    y: 0.0,
                    z: 0.0,
                    w: 0.0,
                },
            },
            full_scan: true,
            tags: vec![TagObservation {
                family: "tag36h11".into(),
                id: 7,
                hamming: 1,
                decision_margin: 55.5,
                size: 0.176,
                corners: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0],
                robot: String::new(),
                ambiguity_ratio: 0.25,
                camera_from_tag: PoseWithCovariance {
                    pose: Pose::default(),
                    covariance: cov,
                },
            }],
            robots: vec![RobotObservation {
                name: "robot_1".into(),
                tag_ids: vec![0, 3],
                reprojection_rms_px: 0.125,
                camera_from_robot: PoseWithCovariance::default(),
            }],
        }
    }

    #[test]
    fn observations_round_trip_through_cdr() {
        let m = sample();
        let back: TagObservations = decode(&encode(&m).unwrap()).unwrap();
        assert_eq!(back, m);
        let balls = BallObservations {
            header: Header::default(),
            camera: "c".into(),
            balls: vec![BallObservation {
                number: 3,
                covariance: [1.0; 9],
                confidence: 0.5,
                box_width: 4.0,
                ..BallObservation::default()
            }],
        };
        let back: BallObservations = decode(&encode(&balls).unwrap()).unwrap();
        assert_eq!(back, balls);
    }

    #[test]
    fn schemas_list_every_dependency_once() {
        let text = TagObservations::schema_text();
        for t in [
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
            "MSG: geometry_msgs/Pose\n",
            "MSG: geometry_msgs/PoseWithCovariance",
            "MSG: skytrack_msgs/TagObservation",
            "MSG: skytrack_msgs/RobotObservation",
        ] {
            assert_eq!(text.matches(t).count(), 1, "{t} in\n{text}");
        }
        let text = BallObservations::schema_text();
        assert_eq!(text.matches("MSG: geometry_msgs/Point").count(), 1);
        assert!(crate::known_schema(TagObservations::TYPE_NAME).is_some());
        assert!(crate::known_schema(BallObservations::TYPE_NAME).is_some());
    }
}
