//! `skytrack synth`: render a scene into a rosbag2 directory with exact ground truth and the
//! config that processes it.

use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use skytrack_bag::{BagWriter, WriterOptions};
use skytrack_config::{
    BallsConfig, CameraConfig, Config, FieldConfig, NamedCameraConfig, PoseConfig, RobotConfig,
    TagsConfig, UndistortConfig,
};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;

use skytrack_msgs::tf::transform_stamped;

use crate::SynthError;
use crate::render::{CameraRays, ObjectVisibility, TagTextures, render_with};
use crate::scene::{Scene, SceneCamera};
use crate::scenes::build_scene;

pub use skytrack_msgs::frames::topics::{
    GROUND_TRUTH_TF as GROUND_TRUTH_TOPIC, GROUND_TRUTH_VISIBILITY as VISIBILITY_TOPIC,
};

/// What `skytrack synth` renders and where it writes it.
#[derive(Debug, Clone)]
pub struct SynthOptions {
    /// One of [`crate::SCENE_NAMES`].
    pub scene: String,
    /// The rosbag2 directory to create; the configs are written inside it.
    pub out_dir: PathBuf,
    /// Seeds the scene's random layout and motion and every frame's sensor noise.
    pub seed: u64,
    /// Number of frames; None for the scene's own length.
    pub frames: Option<u32>,
    /// sensor_msgs/Image encoding of the written images.
    pub encoding: String,
    /// Write sensor_msgs/CompressedImage on `<image_topic>/compressed` instead of raw images.
    pub compressed: Option<skytrack_image::CompressedFormat>,
}

/// What [`write_scene`] wrote.
#[derive(Debug, Clone)]
pub struct SynthSummary {
    /// Frames rendered (each with one ground-truth and one visibility message).
    pub frames: u32,
    /// Images written: frames times cameras.
    pub images: u32,
    /// The configs written, `config.yaml` first.
    pub config_paths: Vec<PathBuf>,
}

/// Renders the scene and writes the bag directory plus one `config*.yaml` per camera inside it.
pub fn write_scene(
    options: &SynthOptions,
    mut progress: impl FnMut(u32, u32),
) -> Result<SynthSummary, SynthError> {
    let scene = build_scene(&options.scene, options.seed, options.frames)?;
    check_encoding(&scene, &options.encoding)?;
    let mut writer = BagWriter::create(&options.out_dir, WriterOptions::default())?;
    let textures = TagTextures::new(&scene)?;
    let rays: Vec<CameraRays> = scene
        .cameras
        .iter()
        .map(CameraRays::new)
        .collect::<Result<_, _>>()?;
    let mut images = 0;
    for frame in 0..scene.frames {
        let stamp_ns = scene.frame_stamp_ns(frame);
        let stamp = Time::from_nanos(stamp_ns);
        let mut visibility = DiagnosticArray {
            header: Header {
                stamp,
                frame_id: skytrack_msgs::frames::FIELD_FRAME.into(),
            },
            status: Vec::new(),
        };
        for (c, cam) in scene.cameras.iter().enumerate() {
            let mut render = render_with(&scene, &rays[c], &textures, frame);
            let image = scene.effects.apply(
                render.width,
                render.height,
                &mut render.rgb,
                sensor_seed(options.seed, frame, c),
            )?;
            write_camera_frame(&mut writer, options, cam, stamp_ns, &image)?;
            images += 1;
            for v in render.visibility {
                visibility.status.push(visibility_status(cam, &v));
            }
        }
        writer.write(GROUND_TRUTH_TOPIC, stamp_ns, &ground_truth(&scene, frame))?;
        writer.write(VISIBILITY_TOPIC, stamp_ns, &visibility)?;
        progress(frame + 1, scene.frames);
    }
    writer.finish()?;
    let config_paths = write_configs(&scene, &options.out_dir)?;
    Ok(SynthSummary {
        frames: scene.frames,
        images,
        config_paths,
    })
}

/// Refuses an encoding skytrack cannot write before any rendering starts.
fn check_encoding(scene: &Scene, encoding: &str) -> Result<(), SynthError> {
    if !skytrack_image::SUPPORTED_ENCODINGS.contains(&encoding) {
        return Err(SynthError::Scene {
            scene: scene.name.clone(),
            message: format!(
                "unsupported --encoding {:?}; supported: {}",
                encoding,
                skytrack_image::SUPPORTED_ENCODINGS.join(", ")
            ),
        });
    }
    Ok(())
}

/// The sensor noise seed of one camera's frame: different for every image, and the same on
/// every run with the same `--seed`.
fn sensor_seed(seed: u64, frame: u32, camera: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9)
        .wrapping_add(frame as u64 * 131 + camera as u64)
}

/// Writes the camera's CameraInfo and its image (raw, or compressed when asked) at `stamp_ns`.
fn write_camera_frame(
    writer: &mut BagWriter,
    options: &SynthOptions,
    cam: &SceneCamera,
    stamp_ns: u64,
    image: &skytrack_image::Image8,
) -> Result<(), SynthError> {
    let header = Header {
        stamp: Time::from_nanos(stamp_ns),
        frame_id: cam.frame_id.clone(),
    };
    writer.write(
        &cam.info_topic,
        stamp_ns,
        &cam.model.to_camera_info(header.clone()),
    )?;
    match options.compressed {
        Some(format) => {
            let mut msg = skytrack_image::encode_compressed(image, format)?;
            msg.header = header;
            writer.write(
                &skytrack_msgs::frames::topics::compressed(&cam.image_topic),
                stamp_ns,
                &msg,
            )?;
        }
        None => {
            let mut msg = skytrack_image::encode_image(image, &options.encoding)?;
            msg.header = header;
            writer.write(&cam.image_topic, stamp_ns, &msg)?;
        }
    }
    Ok(())
}

/// One tracked object's visibility in one camera, as a diagnostic status of that camera.
fn visibility_status(cam: &SceneCamera, v: &ObjectVisibility) -> DiagnosticStatus {
    DiagnosticStatus {
        level: DiagnosticStatus::LEVEL_OK,
        name: v.frame_name.clone(),
        message: format!("{:.3} visible", v.visible_fraction()),
        hardware_id: cam.name.clone(),
        values: vec![
            KeyValue {
                key: "visible_pixels".into(),
                value: v.visible_pixels.to_string(),
            },
            KeyValue {
                key: "unoccluded_pixels".into(),
                value: v.unoccluded_pixels.to_string(),
            },
            KeyValue {
                key: "visible_fraction".into(),
                value: format!("{:.6}", v.visible_fraction()),
            },
        ],
    }
}

/// Exact poses at the frame's stamp (mid-exposure), named as skytrack names its output.
pub fn ground_truth(scene: &Scene, frame: u32) -> TFMessage {
    let t = scene.frame_time(frame);
    let stamp = Time::from_nanos(scene.frame_stamp_ns(frame));
    let mut transforms = Vec::new();
    for r in &scene.robots {
        let field_from_robot = r.field_from_tag.at(t) * r.tag_from_robot;
        transforms.push(transform_stamped(
            stamp,
            skytrack_msgs::frames::FIELD_FRAME,
            &r.name,
            &field_from_robot,
        ));
    }
    for tag in &scene.tags {
        transforms.push(transform_stamped(
            stamp,
            skytrack_msgs::frames::FIELD_FRAME,
            &scene.tag_frame(tag.id),
            &tag.field_from_tag.at(t),
        ));
    }
    for b in &scene.balls {
        let centre = Isometry3::from_parts(
            b.field_from_ball.at(t).translation,
            nalgebra::UnitQuaternion::identity(),
        );
        transforms.push(transform_stamped(
            stamp,
            skytrack_msgs::frames::FIELD_FRAME,
            &format!("ball_{}", b.number),
            &centre,
        ));
    }
    TFMessage { transforms }
}

/// The config that processes every camera of a multi-camera scene in one run (a `cameras:` list,
/// each entry named as the scene names the camera), written next to the per-camera ones.
pub const MULTI_CAMERA_CONFIG: &str = "config_cameras.yaml";

/// The config skytrack needs for each camera of the scene (`config.yaml` for the first), and for a
/// scene with several cameras [`MULTI_CAMERA_CONFIG`] listing them all, so it replays as is.
fn write_configs(scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>, SynthError> {
    let camera_config = |cam: &SceneCamera| CameraConfig {
        image_topic: cam.image_topic.clone(),
        info_topic: cam.info_topic.clone(),
        frame_id: cam.frame_id.clone(),
        pose_in_field: PoseConfig::from_isometry(&cam.field_from_camera),
        calibration_file: None,
        undistort: UndistortConfig::default(),
    };
    let config = |camera: CameraConfig, cameras: Vec<NamedCameraConfig>| Config {
        field: FieldConfig {
            length: scene.field.length,
            width: scene.field.width,
        },
        camera,
        tags: TagsConfig {
            family: scene.family,
            size: scene.default_tag_size,
            ids: scene.tags.iter().map(|t| t.id).collect(),
            ..TagsConfig::default()
        },
        robots: scene
            .robots
            .iter()
            .map(|r| {
                RobotConfig::single(
                    &r.name,
                    r.tag_id,
                    (r.tag_size != scene.default_tag_size).then_some(r.tag_size),
                    Some(PoseConfig::from_isometry(&r.tag_from_robot)),
                )
            })
            .collect(),
        balls: BallsConfig {
            radius: scene.ball_radius,
            ..Default::default()
        },
        cameras,
        pipeline: Default::default(),
        fusion: Default::default(),
    };
    let mut files = Vec::new();
    for (i, cam) in scene.cameras.iter().enumerate() {
        let name = if i == 0 {
            "config.yaml".to_string()
        } else {
            format!("config_{}.yaml", cam.name)
        };
        let config = config(camera_config(cam), Vec::new());
        files.push((name, format!("camera '{}'", cam.name), config));
    }
    if let [first, _, ..] = scene.cameras.as_slice() {
        let cameras = scene
            .cameras
            .iter()
            .map(|cam| NamedCameraConfig {
                name: cam.name.clone(),
                camera: camera_config(cam),
            })
            .collect();
        let config = config(camera_config(first), cameras);
        let names: Vec<&str> = scene.cameras.iter().map(|c| c.name.as_str()).collect();
        files.push((
            MULTI_CAMERA_CONFIG.to_string(),
            format!("cameras {}", names.join(", ")),
            config,
        ));
    }
    let mut paths = Vec::new();
    for (name, what, config) in files {
        let path = dir.join(name);
        let text = format!(
            "# skytrack config for the synthetic scene '{}', {what} (written by skytrack synth)\n{}",
            scene.name,
            config.to_yaml()
        );
        std::fs::write(&path, text).map_err(|source| SynthError::Io {
            path: path.clone(),
            source,
        })?;
        paths.push(path);
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_two_camera_scene_gets_a_cameras_config_that_loads_with_both_cameras() {
        let scene = build_scene("fullfield", 1, Some(1)).expect("fullfield");
        let dir = tempfile::tempdir().expect("tempdir");
        let paths = write_configs(&scene, dir.path()).expect("configs");
        let names: Vec<String> = paths
            .iter()
            .map(|p| {
                p.file_name()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        assert_eq!(
            names,
            [
                "config.yaml",
                "config_ceiling_camera_right.yaml",
                MULTI_CAMERA_CONFIG
            ]
        );
        let load = |name: &str| Config::load(&dir.path().join(name)).expect(name);
        let (left, right, both) = (
            load("config.yaml"),
            load("config_ceiling_camera_right.yaml"),
            load(MULTI_CAMERA_CONFIG),
        );
        let list = both.camera_list();
        assert_eq!(list.len(), 2);
        assert_eq!(list[0].name, "ceiling_camera_left");
        assert_eq!(list[1].name, "ceiling_camera_right");
        assert_eq!(*list[0].config, left.camera);
        assert_eq!(*list[1].config, right.camera);
        // Everything but the cameras is what the per-camera configs say.
        assert_eq!(
            Config {
                cameras: Vec::new(),
                ..both.clone()
            },
            left
        );
    }

    #[test]
    fn a_one_camera_scene_gets_only_config_yaml() {
        let scene = build_scene("thesis", 1, Some(1)).expect("thesis");
        let dir = tempfile::tempdir().expect("tempdir");
        let paths = write_configs(&scene, dir.path()).expect("configs");
        assert_eq!(paths, [dir.path().join("config.yaml")]);
        let config = Config::load(&paths[0]).expect("config.yaml loads");
        assert!(config.cameras.is_empty());
    }
}
