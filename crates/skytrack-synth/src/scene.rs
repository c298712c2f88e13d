use nalgebra::{Isometry3, Vector3};
use skytrack_camera::CameraModel;
use skytrack_tags::family::{TagBitmap, TagFamily};

use crate::effects::SensorEffects;
use crate::motion::Trajectory;

/// One camera of a scene: its calibration, its pose and the topics its images go to.
#[derive(Debug, Clone)]
pub struct SceneCamera {
    pub name: String,
    pub image_topic: String,
    pub info_topic: String,
    pub frame_id: String,
    pub model: CameraModel,
    pub field_from_camera: Isometry3<f64>,
}

/// The playing field: carpet, white lines and the floor around it.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldSpec {
    pub length: f64,
    pub width: f64,
    pub line_width: f64,
    pub centre_circle_radius: f64,
    pub goal_area_depth: f64,
    pub goal_area_width: f64,
}

impl FieldSpec {
    pub fn thesis() -> Self {
        Self {
            length: 5.48,
            width: 3.94,
            line_width: 0.05,
            centre_circle_radius: 0.5,
            goal_area_depth: 0.5,
            goal_area_width: 2.0,
        }
    }

    /// RoboCup humanoid KidSize field (9 x 6 m).
    pub fn robocup() -> Self {
        Self {
            length: 9.0,
            width: 6.0,
            line_width: 0.05,
            centre_circle_radius: 0.75,
            goal_area_depth: 1.0,
            goal_area_width: 3.0,
        }
    }
}

/// A robot: a tag on its head, a dark body below it that occludes what is behind it.
#[derive(Debug, Clone)]
pub struct Robot {
    pub name: String,
    pub tag_id: u32,
    pub tag_size: f64,
    /// `field_from_tag` over time (the head's pose, tilt and wobble included).
    pub field_from_tag: Trajectory,
    /// `tag_from_robot`, written to the config as `tag_to_robot`.
    pub tag_from_robot: Isometry3<f64>,
    /// Body: a vertical cylinder under the head, from the ground to `body_top` below the tag.
    pub body_radius: f64,
    pub body_top_below_tag: f64,
}

/// A tag that belongs to no robot (published as `tag<digits>:<id>`).
#[derive(Debug, Clone)]
pub struct FreeTag {
    pub id: u32,
    pub size: f64,
    pub field_from_tag: Trajectory,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BallPattern {
    Orange,
    /// White with black pentagon patches, like a FIFA ball.
    WhiteBlack,
    Yellow,
    Pink,
}

#[derive(Debug, Clone)]
pub struct Ball {
    /// The `n` of `ball_<n>`.
    pub number: u32,
    pub radius: f64,
    pub pattern: BallPattern,
    /// `field_from_ball` (the centre; rotation spins the pattern as it rolls).
    pub field_from_ball: Trajectory,
}

/// Things on the floor that must not be detected.
#[derive(Debug, Clone)]
pub enum DecoyKind {
    /// A square of `n x n` random black and white cells, `size` metres wide.
    Cells { n: u32, cells: Vec<u8>, size: f64 },
    /// A tag-like bitmap that is no code of the family (border intact, bits scrambled).
    FakeTag { bitmap: TagBitmap, size: f64 },
    /// A flat coloured disc or sticker, linear RGB.
    Disc { radius: f64, colour: [f32; 3] },
}

#[derive(Debug, Clone)]
pub struct Decoy {
    pub kind: DecoyKind,
    /// `field_from_decoy`: the decoy lies in its local z = 0 plane, face toward +z.
    pub field_from_decoy: Isometry3<f64>,
}

/// Everything needed to render and describe a scene.
#[derive(Debug, Clone)]
pub struct Scene {
    pub name: String,
    pub cameras: Vec<SceneCamera>,
    pub field: FieldSpec,
    pub family: TagFamily,
    pub default_tag_size: f64,
    pub fps: f64,
    pub frames: u32,
    /// Stamp of frame 0, nanoseconds.
    pub start_time_ns: u64,
    pub robots: Vec<Robot>,
    pub tags: Vec<FreeTag>,
    pub balls: Vec<Ball>,
    pub ball_radius: f64,
    pub decoys: Vec<Decoy>,
    pub effects: SensorEffects,
    /// Direction toward the (distant) main light, in `field`.
    pub light_direction: Vector3<f64>,
}

impl Scene {
    pub fn frame_time(&self, frame: u32) -> f64 {
        frame as f64 / self.fps
    }

    pub fn frame_stamp_ns(&self, frame: u32) -> u64 {
        self.start_time_ns + (self.frame_time(frame) * 1e9).round() as u64
    }

    /// The apriltag_ros frame name of a tag of this scene's family.
    pub fn tag_frame(&self, id: u32) -> String {
        format!("tag{}:{id}", self.family.digits())
    }
}
