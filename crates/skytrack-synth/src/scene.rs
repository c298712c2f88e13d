use nalgebra::{Isometry3, Vector3};
use skytrack_camera::CameraModel;
use skytrack_tags::family::{TagBitmap, TagFamily};

use crate::effects::SensorEffects;
use crate::motion::Trajectory;

/// One camera of a scene: its calibration, its pose and the topics its images go to.
#[derive(Debug, Clone)]
pub struct SceneCamera {
    /// Camera name: its `config_<name>.yaml` and `cameras:` entry, and the visibility
    /// status's `hardware_id`.
    pub name: String,
    /// Topic of its images (`.../image_raw`; `/compressed` is appended for compressed output).
    pub image_topic: String,
    /// Topic of its CameraInfo.
    pub info_topic: String,
    /// Optical frame in the image headers, `<name>_optical`.
    pub frame_id: String,
    /// Calibration every pixel's ray is unprojected through; sets the image size.
    pub model: CameraModel,
    /// Maps camera optical-frame points into the field frame.
    pub field_from_camera: Isometry3<f64>,
}

/// The playing field: carpet, white lines and the floor around it.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldSpec {
    /// Extent along field x, between the goal lines (m).
    pub length: f64,
    /// Extent along field y (m).
    pub width: f64,
    /// Width of the white lines, centred on their nominal position (m).
    pub line_width: f64,
    /// Radius of the centre circle's line centre (m).
    pub centre_circle_radius: f64,
    /// Goal area extent from the goal line toward the centre, along x (m).
    pub goal_area_depth: f64,
    /// Goal area extent along y (m).
    pub goal_area_width: f64,
}

impl FieldSpec {
    /// The lab field of the thesis recordings (5.48 x 3.94 m).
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
    /// Unique robot name; the TF child frame of its pose and its config entry.
    pub name: String,
    /// Id of the tag on its head, in the scene's family.
    pub tag_id: u32,
    /// Edge of the tag's black border square (m).
    pub tag_size: f64,
    /// `field_from_tag` over time (the head's pose, tilt and wobble included).
    pub field_from_tag: Trajectory,
    /// `tag_from_robot`, written to the config as `tag_to_robot`.
    pub tag_from_robot: Isometry3<f64>,
    /// Body: a vertical cylinder under the head, from the ground to `body_top_below_tag` below
    /// the tag; this is its radius (m).
    pub body_radius: f64,
    /// Gap from the tag's centre down to the body's top (m).
    pub body_top_below_tag: f64,
}

/// A tag that belongs to no robot (published as `tag<digits>:<id>`).
#[derive(Debug, Clone)]
pub struct FreeTag {
    /// Tag id in the scene's family; configured in `tags.ids`.
    pub id: u32,
    /// Edge of the black border square (m).
    pub size: f64,
    /// Maps tag-frame points into the field frame, over time.
    pub field_from_tag: Trajectory,
}

/// How a ball is painted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BallPattern {
    /// Uniform orange.
    Orange,
    /// White with black pentagon patches, like a FIFA ball.
    WhiteBlack,
    /// Uniform yellow.
    Yellow,
    /// Uniform pink.
    Pink,
}

/// A ball: a true sphere, possibly rolling.
#[derive(Debug, Clone)]
pub struct Ball {
    /// The `n` of `ball_<n>`.
    pub number: u32,
    /// Sphere radius (m); may differ from [`Scene::ball_radius`], the configured one.
    pub radius: f64,
    /// Its paint; turns with the rotation of `field_from_ball`.
    pub pattern: BallPattern,
    /// `field_from_ball` (the centre; rotation spins the pattern as it rolls).
    pub field_from_ball: Trajectory,
}

/// Things on the floor that must not be detected.
#[derive(Debug, Clone)]
pub enum DecoyKind {
    /// A square of `n x n` random black and white cells, `size` metres wide.
    Cells {
        /// Cells per side.
        n: u32,
        /// `n * n` cells, row-major, 0 = black, 255 = white.
        cells: Vec<u8>,
        /// Edge of the square (m).
        size: f64,
    },
    /// A tag-like bitmap that is no code of the family (border intact, bits scrambled).
    FakeTag {
        /// The scrambled bitmap, laid out as the family's bitmaps are.
        bitmap: TagBitmap,
        /// Edge of its black border square (m), as a tag's size.
        size: f64,
    },
    /// A flat coloured disc or sticker, linear RGB.
    Disc {
        /// Disc radius (m).
        radius: f64,
        /// Linear RGB, 1.0 = full reflectance.
        colour: [f32; 3],
    },
}

/// One decoy and where it lies.
#[derive(Debug, Clone)]
pub struct Decoy {
    /// Its shape and texture.
    pub kind: DecoyKind,
    /// `field_from_decoy`: the decoy lies in its local z = 0 plane, face toward +z.
    pub field_from_decoy: Isometry3<f64>,
}

/// Everything needed to render and describe a scene.
#[derive(Debug, Clone)]
pub struct Scene {
    /// One of [`crate::SCENE_NAMES`].
    pub name: String,
    /// Camera 0 gets `config.yaml`; with several, [`crate::MULTI_CAMERA_CONFIG`] lists all.
    pub cameras: Vec<SceneCamera>,
    /// Field size and line markings.
    pub field: FieldSpec,
    /// Family of every tag of the scene, robots' and free ones.
    pub family: TagFamily,
    /// Tag size written as `tags.size` in the config (m); robots with another size override it.
    pub default_tag_size: f64,
    /// Frame rate (frames/s); frame `k` is at `k / fps` s.
    pub fps: f64,
    /// Number of frames rendered.
    pub frames: u32,
    /// Stamp of frame 0, nanoseconds.
    pub start_time_ns: u64,
    /// Tag-wearing robots, each with its own tag id.
    pub robots: Vec<Robot>,
    /// Tags that belong to no robot.
    pub tags: Vec<FreeTag>,
    /// Balls, numbered for `ball_<n>` in the ground truth.
    pub balls: Vec<Ball>,
    /// Ball radius written to the config (m).
    pub ball_radius: f64,
    /// Things that must not be detected.
    pub decoys: Vec<Decoy>,
    /// Optics and sensor applied to every camera's render.
    pub effects: SensorEffects,
    /// Direction toward the (distant) main light, in `field`.
    pub light_direction: Vector3<f64>,
}

impl Scene {
    /// Time of `frame` since frame 0 (s): the middle of its exposure.
    pub fn frame_time(&self, frame: u32) -> f64 {
        frame as f64 / self.fps
    }

    /// Header stamp of `frame` (ns): `start_time_ns` plus its frame time.
    pub fn frame_stamp_ns(&self, frame: u32) -> u64 {
        self.start_time_ns + (self.frame_time(frame) * 1e9).round() as u64
    }

    /// The apriltag_ros frame name of a tag of this scene's family.
    pub fn tag_frame(&self, id: u32) -> String {
        format!("tag{}:{id}", self.family.digits())
    }
}
