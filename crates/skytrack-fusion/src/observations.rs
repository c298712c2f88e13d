//! Fusion's inputs and outputs, and their conversion to ROS messages (the conversion from the
//! stages' outputs is the pipeline's: fusion knows no stage).

use nalgebra::{Isometry3, Matrix3, Matrix6, Vector3};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::frames::{FIELD_FRAME, ball_frame_id};
use skytrack_msgs::geometry_msgs::TransformStamped;
use skytrack_msgs::soccer_vision_3d_msgs::{Ball, BallArray};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf::transform_stamped;
use skytrack_msgs::tf2_msgs::TFMessage;

/// One measured pose: a robot (`child` = its name) or a tag that is no robot's (`child` =
/// `tag<digits>:<id>`).
#[derive(Debug, Clone, PartialEq)]
pub struct PoseInput {
    /// The TF child frame: the robot's name, or `tag<digits>:<id>` for a free tag.
    pub child: String,
    /// Maps child-frame points into `field` (metres).
    pub field_from_child: Isometry3<f64>,
    /// Covariance of (tx, ty, tz, rx, ry, rz) in `field`: the child origin's translation and a
    /// small rotation `exp(r) * R` applied on the left (the tag stage's convention, rotated into
    /// `field` by [`field_covariance_from_camera`]).
    pub covariance: Matrix6<f64>,
}

/// One ball seen by one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct BallInput {
    /// The camera's own track number (the ball stage's `ball_<n>`).
    pub track: u32,
    /// The ball's centre in `field`, metres.
    pub position_in_field: Vector3<f64>,
    /// Covariance of `position_in_field`, m²; weighs the merge with other cameras.
    pub covariance: Matrix3<f64>,
    /// The detector's score for the ball.
    pub confidence: f32,
}

/// What one camera measured in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraObservations {
    /// Index of the camera (order of the config's camera list).
    pub camera: usize,
    /// The image's stamp.
    pub stamp: Time,
    /// Robots located by their tags, one per robot name.
    pub robots: Vec<PoseInput>,
    /// Tags on no robot, each under its own `tag<digits>:<id>` frame.
    pub tags: Vec<PoseInput>,
    /// Balls with the camera's own track numbers.
    pub balls: Vec<BallInput>,
}

impl CameraObservations {
    /// An image in which `camera` saw nothing: it still takes part in its moment's join.
    pub fn empty(camera: usize, stamp: Time) -> Self {
        Self {
            camera,
            stamp,
            robots: Vec::new(),
            tags: Vec::new(),
            balls: Vec::new(),
        }
    }
}

/// The tag stage's (t, r) covariance in the camera frame, expressed in `field`: both the origin's
/// translation and the left rotation perturbation rotate with `field_from_camera`'s rotation.
pub fn field_covariance_from_camera(
    field_from_camera: &Isometry3<f64>,
    covariance_in_camera: &Matrix6<f64>,
) -> Matrix6<f64> {
    let r = field_from_camera.rotation.to_rotation_matrix().into_inner();
    let mut j = Matrix6::zeros();
    j.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    j.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    j * covariance_in_camera * j.transpose()
}

/// A fused robot or tag pose.
#[derive(Debug, Clone, PartialEq)]
pub struct FusedPose {
    /// The TF child frame, as in [`PoseInput::child`].
    pub child: String,
    /// The stamp of the image that dominates the estimate (the lowest-covariance one).
    pub stamp: Time,
    /// Maps child-frame points into `field` (metres): the merged, maybe smoothed, pose.
    pub field_from_child: Isometry3<f64>,
    /// Covariance in [`PoseInput::covariance`]'s convention: the inverse of the merged
    /// observations' summed information, or the smoother's (diagonal) one when `smoothed`.
    pub covariance: Matrix6<f64>,
    /// Cameras whose observations went into it.
    pub cameras: Vec<usize>,
    /// Whether [`crate::smoothing`] produced the pose (else it is the measurement).
    pub smoothed: bool,
}

/// A fused ball with its fusion-level number (`ball_<number>` on `/tf`).
#[derive(Debug, Clone, PartialEq)]
pub struct FusedBall {
    /// The `n` of `ball_<n>`, kept while the ball goes from one camera's view into the next.
    pub number: u32,
    /// The moment's stamp ([`FieldState::stamp`]), not a particular camera's.
    pub stamp: Time,
    /// The ball's centre in `field`, metres: the information-weighted mean of the cameras'.
    pub position_in_field: Vector3<f64>,
    /// Covariance of `position_in_field`, m².
    pub covariance: Matrix3<f64>,
    /// The highest confidence of the merged observations.
    pub confidence: f32,
    /// (camera, that camera's track number) of the observations merged.
    pub sources: Vec<(usize, u32)>,
}

impl FusedBall {
    /// The ball's TF child frame, `ball_<number>`.
    pub fn frame_name(&self) -> String {
        ball_frame_id(self.number)
    }
}

/// Everything known at one moment: fusion's output.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldState {
    /// The earliest image stamp of the moment (all of them with exact joins).
    pub stamp: Time,
    /// Cameras that contributed an image to this moment, ascending.
    pub cameras: Vec<usize>,
    /// Robots, in order of first appearance (camera order, then each camera's own order).
    pub robots: Vec<FusedPose>,
    /// Tags on no robot, ordered as `robots`.
    pub tags: Vec<FusedPose>,
    /// Balls with their fusion-level numbers.
    pub balls: Vec<FusedBall>,
}

impl FieldState {
    /// `/tf`: robots, then free tags, then balls, each stamped with its image's stamp, parent
    /// `field` (the contract).
    pub fn to_tf_message(&self) -> TFMessage {
        let mut transforms: Vec<TransformStamped> = self
            .robots
            .iter()
            .chain(&self.tags)
            .map(|p| transform_stamped(p.stamp, FIELD_FRAME, &p.child, &p.field_from_child))
            .collect();
        transforms.extend(self.balls.iter().map(|b| {
            transform_stamped(
                b.stamp,
                FIELD_FRAME,
                &b.frame_name(),
                &Isometry3::translation(
                    b.position_in_field.x,
                    b.position_in_field.y,
                    b.position_in_field.z,
                ),
            )
        }));
        TFMessage { transforms }
    }

    /// `/balls` (soccer_vision_3d_msgs/BallArray in `field`), in the order of `balls`.
    pub fn ball_array(&self) -> BallArray {
        BallArray {
            header: Header {
                stamp: self.stamp,
                frame_id: FIELD_FRAME.into(),
            },
            balls: self
                .balls
                .iter()
                .map(|b| Ball::at(b.position_in_field.into(), b.confidence))
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn covariance_rotates_into_field() {
        // Camera looking down: camera z is field -z. Uncertain along camera z only.
        let f_c = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        let mut c = Matrix6::zeros();
        c[(2, 2)] = 4.0;
        c[(5, 5)] = 1.0;
        let f = field_covariance_from_camera(&f_c, &c);
        assert!((f[(2, 2)] - 4.0).abs() < 1e-12 && (f[(5, 5)] - 1.0).abs() < 1e-12);
        assert!(f[(0, 0)].abs() < 1e-12 && f[(1, 1)].abs() < 1e-12);
        // Turned 90 degrees about z: camera x uncertainty becomes field y.
        let yaw = Isometry3::rotation(Vector3::z() * std::f64::consts::FRAC_PI_2);
        let mut cx = Matrix6::zeros();
        cx[(0, 0)] = 9.0;
        let f = field_covariance_from_camera(&yaw, &cx);
        assert!((f[(1, 1)] - 9.0).abs() < 1e-9 && f[(0, 0)].abs() < 1e-9);
    }

    #[test]
    fn tf_message_orders_robots_tags_balls_with_their_stamps() {
        let p = |child: &str, ns: u64| FusedPose {
            child: child.into(),
            stamp: Time::from_nanos(ns),
            field_from_child: Isometry3::translation(1.0, 0.0, 0.0),
            covariance: Matrix6::identity(),
            cameras: vec![0],
            smoothed: false,
        };
        let state = FieldState {
            stamp: Time::from_nanos(10),
            cameras: vec![0],
            robots: vec![p("robot_1", 10)],
            tags: vec![p("tag25h9:7", 11)],
            balls: vec![FusedBall {
                number: 3,
                stamp: Time::from_nanos(12),
                position_in_field: Vector3::new(0.5, -0.5, 0.07),
                covariance: Matrix3::identity(),
                confidence: 0.9,
                sources: vec![(0, 3)],
            }],
        };
        let tf = state.to_tf_message();
        let names: Vec<&str> = tf
            .transforms
            .iter()
            .map(|t| t.child_frame_id.as_str())
            .collect();
        assert_eq!(names, ["robot_1", "tag25h9:7", "ball_3"]);
        assert_eq!(tf.transforms[2].header.stamp, Time::from_nanos(12));
        assert!(tf.transforms.iter().all(|t| t.header.frame_id == "field"));
        assert_eq!(tf.transforms[2].transform.rotation.w, 1.0);
        let balls = state.ball_array();
        assert_eq!(balls.balls.len(), 1);
        assert_eq!(balls.balls[0].center.z, 0.07);
    }
}
