//! The image stages as nodes: undistort, tags, balls. Each runs the stage crate's own code on
//! the newest paired image and publishes what the composed run passes on internally.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use ros2_client::Publisher;
use ros2_client::dds::rustdds::mio1::{Events, Poll};
use skytrack_balls::{BallStage, FullFrameTiming};
use skytrack_camera::CameraModel;
use skytrack_config::{CameraConfig, Config, UndistortModeConfig};
use skytrack_image::Target;
use skytrack_msgs::apriltag_msgs::AprilTagDetectionArray;
use skytrack_msgs::sensor_msgs::{CameraInfo, Image};
use skytrack_msgs::skytrack_msgs::{BallObservations, TagObservations};
use skytrack_msgs::std_msgs::Header;
use skytrack_pipeline::{BackgroundTiming, chain::TagWorker};
use skytrack_ros::diagnostics::Totals;
use skytrack_ros::live::advertise;
use skytrack_ros::{DETECTIONS_TOPIC, DdsEnv, qos};
use skytrack_undistort::{UndistortMode, Undistorter};
use tracing::{error, info, warn};

use crate::input::{ImageInput, Ready, calibration};
use crate::ros_node::{Diagnostics, RosNode, Throttle, more_note, send, wait};
use crate::{CameraTopics, NodeOptions, NodeSummary, NodesError, convert};

/// The camera of `config` called `name`, with its topics. A single-camera config (`camera:`)
/// takes any name (it names the camera's topics; default: its image topic's namespace); a
/// `cameras:` list names its cameras, and `name` picks one (needed when there are several).
pub(crate) fn select_camera(
    config: &Config,
    name: Option<&str>,
) -> Result<(CameraConfig, CameraTopics), NodesError> {
    if config.cameras.is_empty() {
        let topics = CameraTopics::new(&config.camera, name)?;
        return Ok((config.camera.clone(), topics));
    }
    let list = config.camera_list();
    let available = || list.iter().map(|c| c.name).collect::<Vec<_>>().join(", ");
    let chosen = match name {
        Some(n) => list
            .iter()
            .find(|c| c.name == n)
            .ok_or_else(|| NodesError::UnknownCamera {
                name: n.into(),
                available: available(),
            })?,
        None if list.len() == 1 => &list[0],
        None => {
            return Err(NodesError::CameraRequired {
                available: available(),
            });
        }
    };
    let topics = CameraTopics::new(chosen.config, Some(chosen.name))?;
    Ok((chosen.config.clone(), topics))
}

/// Every camera of `config` with its topics (fusion).
pub(crate) fn all_cameras(
    config: &Config,
) -> Result<Vec<(CameraConfig, CameraTopics)>, NodesError> {
    if config.cameras.is_empty() {
        return Ok(vec![select_camera(config, None)?]);
    }
    config
        .camera_list()
        .iter()
        .map(|c| Ok((c.config.clone(), CameraTopics::new(c.config, Some(c.name))?)))
        .collect()
}

/// Why a frame produced nothing; the node goes on.
type Outcome = Result<Result<(), String>, NodesError>;

/// Where an image stage reads: an image topic (and its `/compressed` twin, for raw camera
/// images), the CameraInfo topic, and a fixed calibration that replaces CameraInfo when given.
struct ImageSource<'a> {
    image: &'a str,
    compressed: Option<&'a str>,
    info: &'a str,
    calibration: Option<CameraModel>,
}

impl<'a> ImageSource<'a> {
    /// The camera's own images, calibrated by its `calibration_file` or its CameraInfo.
    fn raw(cam: &CameraConfig, topics: &'a CameraTopics) -> Result<Self, NodesError> {
        Ok(Self {
            image: &topics.image,
            compressed: Some(&topics.compressed),
            info: &topics.info,
            calibration: calibration(cam)?,
        })
    }

    /// The undistort node's output; its model comes with it.
    fn rectified(topics: &'a CameraTopics) -> Self {
        Self {
            image: &topics.image_rect,
            compressed: None,
            info: &topics.info_rect,
            calibration: None,
        }
    }
}

/// What every image stage node is made of: the ROS node, its paired-image input and its
/// `/diagnostics`. The stage adds its publishers on `node` and then [`ImageNode::run`]s.
struct ImageNode {
    node: RosNode,
    input: ImageInput,
    diagnostics: Diagnostics,
}

impl ImageNode {
    fn new(
        env: &DdsEnv,
        options: &NodeOptions,
        topics: &CameraTopics,
        stage: &str,
        source: ImageSource,
    ) -> Result<Self, NodesError> {
        let mut node = RosNode::new(env, &node_name(options, topics, stage))?;
        let input = ImageInput::new(
            &mut node,
            source.image,
            source.compressed,
            source.info,
            &options.input_qos.profile(),
            source.calibration,
            options.info_wait,
        )?;
        let diagnostics = Diagnostics::new(&mut node, source.image, options.diagnostics_period)?;
        Ok(Self {
            node,
            input,
            diagnostics,
        })
    }

    /// Polls the input, hands each ready image to `process`, publishes diagnostics, until `stop`.
    fn run(
        self,
        outputs: &[&str],
        stop: &AtomicBool,
        mut process: impl FnMut(Ready) -> Outcome,
    ) -> Result<NodeSummary, NodesError> {
        let Self {
            node,
            mut input,
            mut diagnostics,
        } = self;
        let mut poll = Poll::new().map_err(NodesError::Poll)?;
        input.register(poll.registry(), 0)?;
        let mut events = Events::with_capacity(8);
        let mut totals = Totals::default();
        let (mut skip_log, mut fail_log) = (Throttle::default(), Throttle::default());
        let mut matched = vec![false; outputs.len()];
        while !stop.load(Ordering::Relaxed) {
            wait(&mut poll, &mut events)?;
            // Said once per output, so scripts and tests know the next stage hears this one.
            for (topic, done) in outputs.iter().zip(matched.iter_mut()) {
                let n = if *done {
                    0
                } else {
                    node.node.subscription_count(topic)
                };
                if n > 0 {
                    *done = true;
                    info!("{topic}: matched {n} subscriber(s)");
                }
            }
            input.take();
            if let Some(ready) = input.ready() {
                let (topic, stamp) = (ready.topic.clone(), ready.frame.stamp());
                let t0 = Instant::now();
                let outcome = process(ready);
                let dt = t0.elapsed();
                totals.processing += dt;
                totals.processing_max = totals.processing_max.max(dt);
                match outcome {
                    Ok(Ok(())) => totals.processed += 1,
                    Ok(Err(reason)) => {
                        totals.skipped += 1;
                        if let Some(more) = skip_log.ready() {
                            warn!(
                                "skipped the image on {topic} at {} s: {reason}{}",
                                stamp,
                                more_note(more)
                            );
                        }
                    }
                    Err(e) => {
                        totals.failed += 1;
                        if let Some(more) = fail_log.ready() {
                            error!(
                                "processing the image on {topic} at {} s failed: {e}{}",
                                stamp,
                                more_note(more)
                            );
                        }
                    }
                }
            }
            let now = merge(&totals, &input.totals);
            diagnostics.tick(&now);
        }
        Ok(diagnostics.summary(&merge(&totals, &input.totals)))
    }
}

/// The processing counters with the input's.
fn merge(work: &Totals, input: &Totals) -> Totals {
    Totals {
        images: input.images,
        camera_infos: input.camera_infos,
        bad_samples: input.bad_samples,
        dropped: input.dropped,
        unpaired: input.unpaired,
        skipped: work.skipped + input.skipped,
        ..*work
    }
}

/// The frame decoded to `target`; an undecodable image, or one whose size is not its
/// calibration's, is a reason to skip the frame.
fn decode_checked(
    ready: &Ready,
    target: Target,
    info_topic: &str,
) -> Result<skytrack_image::Image8, String> {
    let image = ready
        .frame
        .decode(&ready.topic, target)
        .map_err(|e| e.to_string())?;
    let model = &ready.model;
    if (image.width(), image.height()) == (model.width(), model.height()) {
        Ok(image)
    } else {
        Err(format!(
            "image is {}x{} but its CameraInfo on {info_topic} says {}x{}",
            image.width(),
            image.height(),
            model.width(),
            model.height()
        ))
    }
}

fn node_name(options: &NodeOptions, topics: &CameraTopics, stage: &str) -> String {
    options
        .node_name
        .clone()
        .unwrap_or_else(|| topics.node_name(stage))
}

/// `skytrack node undistort`: the rectified mono8 image and its CameraInfo (remap mode). In
/// points mode there is nothing to do: it says so and returns at once.
pub fn run_undistort(
    config: &Config,
    camera: Option<&str>,
    env: &DdsEnv,
    options: &NodeOptions,
    stop: &AtomicBool,
) -> Result<NodeSummary, NodesError> {
    let (cam, topics) = select_camera(config, camera)?;
    let alpha = match cam.undistort.mode {
        UndistortModeConfig::Points => {
            info!(
                "camera {}: undistort mode is points, so no undistort node is needed (the tags node reads {} and corrects corner points); exiting",
                topics.camera, topics.image
            );
            return Ok(NodeSummary::default());
        }
        UndistortModeConfig::Remap => cam.undistort.alpha,
    };
    let source = ImageSource::raw(&cam, &topics)?;
    let mut image_node = ImageNode::new(env, options, &topics, "undistort", source)?;
    // Same QoS as a camera driver: sensor data out, so a slow tags node never stalls this one.
    let out_qos = options.input_qos.profile();
    let node = &mut image_node.node.node;
    let image_w: Publisher<Image> = advertise(node, &topics.image_rect, &out_qos)?;
    let info_w: Publisher<CameraInfo> = advertise(node, &topics.info_rect, &out_qos)?;
    info!(
        "node /{}: {} or {} with {} -> {} and {} (remap, alpha {alpha})",
        image_node.node.name,
        topics.image,
        topics.compressed,
        topics.info,
        topics.image_rect,
        topics.info_rect
    );
    let mut undistorter: Option<Undistorter> = None;
    let mut log = Throttle::default();
    let outputs = [topics.image_rect.as_str()];
    image_node.run(&outputs, stop, |ready| {
        let gray = match decode_checked(&ready, Target::Gray, &topics.info) {
            Ok(image) => image,
            Err(reason) => return Ok(Err(reason)),
        };
        if undistorter
            .as_ref()
            .is_none_or(|u| u.raw_camera() != &ready.model)
        {
            undistorter = Some(Undistorter::new(
                UndistortMode::Remap { alpha },
                &ready.model,
            )?);
        }
        let Some(u) = undistorter.as_ref() else {
            return Ok(Err("no undistort stage".into()));
        };
        let (rect, rect_model) = u.process(&gray)?;
        let header = Header {
            stamp: ready.frame.stamp(),
            frame_id: ready.frame.frame_id().to_owned(),
        };
        let mut image = skytrack_image::encode_image(&rect, "mono8")?;
        image.header = header.clone();
        // CameraInfo first: the tags node pairs the image with it by stamp.
        send(
            &info_w,
            &topics.info_rect,
            rect_model.to_camera_info(header),
            &mut log,
        );
        send(&image_w, &topics.image_rect, image, &mut log);
        Ok(Ok(()))
    })
}

/// `skytrack node tags`: `/detections` and the camera's tag observations.
pub fn run_tags(
    config: &Config,
    camera: Option<&str>,
    env: &DdsEnv,
    options: &NodeOptions,
    stop: &AtomicBool,
) -> Result<NodeSummary, NodesError> {
    let (cam, topics) = select_camera(config, camera)?;
    let field_from_camera = cam.pose_in_field.isometry();
    // A node is live, like `skytrack run`: scans are used when done, never waited for after
    // the first frame.
    let mut engine =
        TagWorker::with_timing(config, field_from_camera, BackgroundTiming::WhenReady)?;
    // Remap mode: the undistort node's rectified image, whose model comes with it; points
    // mode: the raw image (the stage corrects corner points through the raw model).
    let source = match cam.undistort.mode {
        UndistortModeConfig::Remap => ImageSource::rectified(&topics),
        UndistortModeConfig::Points => ImageSource::raw(&cam, &topics)?,
    };
    let (image_topic, info_topic) = (source.image, source.info);
    let mut image_node = ImageNode::new(env, options, &topics, "tags", source)?;
    let node = &mut image_node.node.node;
    let detections_w: Publisher<AprilTagDetectionArray> =
        advertise(node, DETECTIONS_TOPIC, &qos::default_profile())?;
    let obs_w: Publisher<TagObservations> =
        advertise(node, &topics.tag_observations, &observations_profile())?;
    let tracking = &config.tags.tracking;
    info!(
        "node /{}: {image_topic} with {info_topic} -> {DETECTIONS_TOPIC}, {} ({})",
        image_node.node.name,
        topics.tag_observations,
        if tracking.enabled {
            format!(
                "tag tracking: windows every frame, a whole-frame scan every {} frames",
                tracking.full_frame_interval
            )
        } else {
            "whole-frame detection".to_owned()
        }
    );
    let mut model: Option<CameraModel> = None;
    let mut log = Throttle::default();
    let outputs = [topics.tag_observations.as_str()];
    image_node.run(&outputs, stop, |ready| {
        let gray = match decode_checked(&ready, Target::Gray, info_topic) {
            Ok(image) => image,
            Err(reason) => return Ok(Err(reason)),
        };
        if model.as_ref().is_some_and(|m| m != &ready.model) {
            info!(
                "camera calibration changed at {} s; resetting the tag stage",
                ready.frame.stamp()
            );
            engine.reset();
        }
        let tags = engine.process_gray(&gray, &ready.model)?;
        model = Some(ready.model);
        let stamp = ready.frame.stamp();
        send(
            &detections_w,
            DETECTIONS_TOPIC,
            skytrack_tags::ros::to_detection_array(&tags, stamp, &cam.frame_id),
            &mut log,
        );
        send(
            &obs_w,
            &topics.tag_observations,
            convert::tag_observations(
                &tags,
                stamp,
                &topics.camera,
                &cam.frame_id,
                &field_from_camera,
            ),
            &mut log,
        );
        Ok(Ok(()))
    })
}

/// `skytrack node balls`: the camera's ball observations, from the raw colour image.
pub fn run_balls(
    config: &Config,
    camera: Option<&str>,
    env: &DdsEnv,
    options: &NodeOptions,
    stop: &AtomicBool,
) -> Result<NodeSummary, NodesError> {
    let (cam, topics) = select_camera(config, camera)?;
    let field_from_camera = cam.pose_in_field.isometry();
    let mut stage_config = skytrack_pipeline::ball_stage_config(config);
    // Live, like `skytrack run`: the whole-frame pass is used when done.
    stage_config.full_frame_timing = FullFrameTiming::WhenReady;
    if !config.balls.enabled {
        warn!(
            "camera {}: balls.enabled is false in the config; the balls node runs anyway, since it was started",
            topics.camera
        );
    }
    let source = ImageSource::raw(&cam, &topics)?;
    let mut image_node = ImageNode::new(env, options, &topics, "balls", source)?;
    let obs_w: Publisher<BallObservations> = advertise(
        &mut image_node.node.node,
        &topics.ball_observations,
        &observations_profile(),
    )?;
    info!(
        "node /{}: {} or {} with {} -> {}",
        image_node.node.name,
        topics.image,
        topics.compressed,
        topics.info,
        topics.ball_observations
    );
    // Built once a calibration is known, and again when it changes.
    let mut stage: Option<(CameraModel, BallStage)> = None;
    let mut log = Throttle::default();
    let outputs = [topics.ball_observations.as_str()];
    image_node.run(&outputs, stop, |ready| {
        let bgr = match decode_checked(&ready, Target::Bgr, &topics.info) {
            Ok(image) => image,
            Err(reason) => return Ok(Err(reason)),
        };
        if stage.as_ref().is_none_or(|(m, _)| m != &ready.model) {
            let s = BallStage::new(stage_config.clone(), &ready.model, field_from_camera)?;
            stage = Some((ready.model.clone(), s));
        }
        let Some((_, s)) = stage.as_mut() else {
            return Ok(Err("no ball stage".into()));
        };
        let stamp = ready.frame.stamp();
        let reports = s.process(&bgr, stamp.as_nanos())?;
        send(
            &obs_w,
            &topics.ball_observations,
            convert::ball_observations(&reports, stamp, &topics.camera),
            &mut log,
        );
        Ok(Ok(()))
    })
}

/// The observation topics: reliable, keep last 100, waiting at most 100 ms on a full reader, so
/// fusion sees every frame a detector sent without a slow fusion stalling the detector.
pub(crate) fn observations_profile() -> ros2_client::QosProfile {
    use ros2_client::qos::{Durability, History, WhenFull};
    ros2_client::QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(std::time::Duration::from_millis(100)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 100 })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO: &str = "field: {length: 9.0, width: 6.0}
cameras:
  - {name: left, image_topic: /camera_left/image_raw, info_topic: /camera_left/camera_info,
     frame_id: ceiling_camera_left, pose_in_field: {translation: [-2.25, 0.0, 4.0], rotation: [1.0, 0.0, 0.0, 0.0]}}
  - {name: right, image_topic: /camera_right/image_raw, info_topic: /camera_right/camera_info,
     frame_id: ceiling_camera_right, pose_in_field: {translation: [2.25, 0.0, 4.0], rotation: [1.0, 0.0, 0.0, 0.0]}}
tags: {family: tag36h11, size: 0.1}
";

    #[test]
    fn a_camera_list_is_picked_by_name() {
        let config = Config::from_yaml(TWO, "two.yaml").expect("config");
        let (cam, topics) = select_camera(&config, Some("right")).expect("right");
        assert_eq!(cam.frame_id, "ceiling_camera_right");
        assert_eq!(topics.tag_observations, "/skytrack/right/tag_observations");
        assert_eq!(topics.image_rect, "/camera_right/image_rect");
        let e = select_camera(&config, None).unwrap_err().to_string();
        assert!(e.contains("left, right") && e.contains("--camera"), "{e}");
        let e = select_camera(&config, Some("top")).unwrap_err().to_string();
        assert!(e.contains("\"top\"") && e.contains("left, right"), "{e}");
        let all = all_cameras(&config).expect("all");
        assert_eq!(
            all.iter()
                .map(|(_, t)| t.camera.as_str())
                .collect::<Vec<_>>(),
            ["left", "right"]
        );
    }

    #[test]
    fn a_single_camera_takes_any_name() {
        let one = "field: {length: 9.0, width: 6.0}
camera: {image_topic: /camera_left/image_raw, info_topic: /camera_left/camera_info,
         pose_in_field: {translation: [0.0, 0.0, 4.0], rotation: [1.0, 0.0, 0.0, 0.0]}}
tags: {family: tag36h11, size: 0.1}
";
        let config = Config::from_yaml(one, "one.yaml").expect("single-camera config");
        let (_, topics) = select_camera(&config, Some("top")).expect("named");
        assert_eq!(topics.tag_observations, "/skytrack/top/tag_observations");
        let (_, topics) = select_camera(&config, None).expect("default name");
        assert_eq!(topics.camera, "camera_left");
    }
}
