//! `skytrack node fusion`: every camera's observations, joined by stamp, out as `/tf`,
//! `/tf_static`, `/balls` and `/diagnostics`.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::{Publisher, Subscription};
use skytrack_config::Config;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use skytrack_msgs::skytrack_msgs::{BallObservations, TagObservations};
use skytrack_msgs::soccer_vision_3d_msgs::BallArray;
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;
use skytrack_ros::live::{advertise, subscribe};
use skytrack_ros::{BALLS_TOPIC, DIAGNOSTICS_TOPIC, DdsEnv, TF_STATIC_TOPIC, TF_TOPIC, qos};
use tracing::{info, warn};

use crate::convert::{ball_array, tf_from_observations};
use crate::runtime::{RosNode, Throttle, drain, exact, more_note, send, wait, wall_time};
use crate::stages::{observations_profile, select_camera};
use crate::{CameraTopics, NodeOptions, NodeSummary, NodesError};

struct CameraInput {
    topics: CameraTopics,
    frame_id: String,
    field_from_camera: nalgebra::Isometry3<f64>,
    tags: Subscription<TagObservations>,
    balls: Option<Subscription<BallObservations>>,
}

/// One stamp's observations, one slot per camera.
struct Moment {
    tags: Vec<Option<TagObservations>>,
    balls: Vec<Option<BallObservations>>,
    first_seen: Instant,
}

impl Moment {
    fn new(cameras: usize) -> Self {
        Self {
            tags: vec![None; cameras],
            balls: vec![None; cameras],
            first_seen: Instant::now(),
        }
    }
}

/// Joins observations by exact stamp: a stamp is complete when every camera's tags (and balls,
/// where that camera runs a balls node) are in.
pub(crate) struct Joiner {
    expect_balls: Vec<bool>,
    moments: BTreeMap<Time, Moment>,
    /// Newest stamp already published: anything not newer is late and dropped.
    published: Option<Time>,
}

/// A stamp ready to publish, with which inputs it lacks.
pub(crate) struct Joined {
    pub stamp: Time,
    pub moment_tags: Vec<Option<TagObservations>>,
    pub moment_balls: Vec<Option<BallObservations>>,
    pub missing: Vec<String>,
}

/// Stamps are joined exactly; more than this many waiting stamps means an input is gone.
const MAX_MOMENTS: usize = 256;

impl Joiner {
    pub fn new(expect_balls: Vec<bool>) -> Self {
        Self {
            expect_balls,
            moments: BTreeMap::new(),
            published: None,
        }
    }

    fn slot(&mut self, stamp: Time) -> Option<&mut Moment> {
        if self.published.is_some_and(|p| stamp <= p) {
            return None;
        }
        let n = self.expect_balls.len();
        Some(self.moments.entry(stamp).or_insert_with(|| Moment::new(n)))
    }

    /// `false` when the stamp was already published (the observation came too late).
    pub fn put_tags(&mut self, camera: usize, m: TagObservations) -> bool {
        match self.slot(m.header.stamp) {
            Some(moment) => {
                moment.tags[camera] = Some(m);
                true
            }
            None => false,
        }
    }

    pub fn put_balls(&mut self, camera: usize, m: BallObservations) -> bool {
        match self.slot(m.header.stamp) {
            Some(moment) => {
                moment.balls[camera] = Some(m);
                true
            }
            None => false,
        }
    }

    fn complete(&self, m: &Moment) -> bool {
        m.tags.iter().all(Option::is_some)
            && m.balls
                .iter()
                .zip(&self.expect_balls)
                .all(|(b, want)| b.is_some() || !want)
    }

    /// The oldest stamp if it is complete or waited longer than `wait` (or too many wait).
    pub fn next(&mut self, wait: Duration, names: &[CameraTopics]) -> Option<Joined> {
        let (stamp, moment) = self.moments.first_key_value()?;
        let ready = self.complete(moment)
            || moment.first_seen.elapsed() >= wait
            || self.moments.len() > MAX_MOMENTS;
        if !ready {
            return None;
        }
        let stamp = *stamp;
        let moment = self.moments.remove(&stamp)?;
        let mut missing = Vec::new();
        for (i, t) in names.iter().enumerate() {
            if moment.tags[i].is_none() {
                missing.push(t.tag_observations.clone());
            }
            if self.expect_balls[i] && moment.balls[i].is_none() {
                missing.push(t.ball_observations.clone());
            }
        }
        self.published = Some(stamp);
        Some(Joined {
            stamp,
            moment_tags: moment.tags,
            moment_balls: moment.balls,
            missing,
        })
    }

    pub fn waiting(&self) -> usize {
        self.moments.len()
    }
}

/// `/tf` and `/balls` for one joined stamp: each camera's, as the composed run publishes them.
pub(crate) fn outputs(j: &Joined) -> (TFMessage, BallArray) {
    let mut tf = TFMessage::default();
    let mut balls = ball_array(None, j.stamp);
    for (t, b) in j.moment_tags.iter().zip(&j.moment_balls) {
        tf.transforms
            .extend(tf_from_observations(t.as_ref(), b.as_ref(), j.stamp).transforms);
        balls.balls.extend(ball_array(b.as_ref(), j.stamp).balls);
    }
    (tf, balls)
}

/// `skytrack node fusion`: `configs` holds one config per camera (as `skytrack synth` writes
/// them for multi-camera scenes).
pub fn run_fusion(
    configs: &[Config],
    env: &DdsEnv,
    options: &NodeOptions,
    stop: &AtomicBool,
) -> Result<NodeSummary, NodesError> {
    if configs.is_empty() {
        return Err(NodesError::NoConfig);
    }
    let name = options
        .node_name
        .clone()
        .unwrap_or_else(|| "skytrack_fusion".into());
    let mut node = RosNode::new(env, &name)?;
    let mut cameras: Vec<CameraInput> = Vec::new();
    for config in configs {
        let (cam, topics) = select_camera(config, None)?;
        if let Some(other) = cameras
            .iter()
            .find(|c| c.topics.tag_observations == topics.tag_observations)
        {
            return Err(NodesError::DuplicateCamera {
                first: other.topics.camera.clone(),
                second: topics.camera.clone(),
                topic: topics.tag_observations,
            });
        }
        let profile = observations_profile();
        let tags =
            subscribe::<TagObservations>(&mut node.node, &topics.tag_observations, &profile)?;
        let balls = if config.balls.enabled {
            Some(subscribe::<BallObservations>(
                &mut node.node,
                &topics.ball_observations,
                &profile,
            )?)
        } else {
            None
        };
        cameras.push(CameraInput {
            frame_id: cam.frame_id.clone(),
            field_from_camera: cam.pose_in_field.isometry(),
            topics,
            tags,
            balls,
        });
    }
    let tf_w: Publisher<TFMessage> = advertise(&mut node.node, TF_TOPIC, &qos::tf_profile())?;
    let tf_static_w: Publisher<TFMessage> =
        advertise(&mut node.node, TF_STATIC_TOPIC, &qos::tf_static_profile())?;
    let balls_w: Publisher<BallArray> =
        advertise(&mut node.node, BALLS_TOPIC, &qos::default_profile())?;
    let diag_w: Publisher<DiagnosticArray> =
        advertise(&mut node.node, DIAGNOSTICS_TOPIC, &qos::default_profile())?;
    let inputs: Vec<String> = cameras
        .iter()
        .flat_map(|c| {
            std::iter::once(c.topics.tag_observations.clone())
                .chain(c.balls.as_ref().map(|_| c.topics.ball_observations.clone()))
        })
        .collect();
    info!(
        "node /{name}: {} -> {TF_TOPIC}, {TF_STATIC_TOPIC}, {BALLS_TOPIC}, {DIAGNOSTICS_TOPIC}",
        inputs.join(", ")
    );

    let mut log = Throttle::default();
    // One message with every camera, since /tf_static keeps only the last one per writer.
    let now = wall_time();
    let statics = TFMessage {
        transforms: cameras
            .iter()
            .map(|c| {
                skytrack_tags::ros::transform_stamped(
                    now,
                    "field",
                    &c.frame_id,
                    &c.field_from_camera,
                )
            })
            .collect(),
    };
    send(&tf_static_w, TF_STATIC_TOPIC, statics, &mut log);

    let mut poll = Poll::new().map_err(NodesError::Poll)?;
    for (i, c) in cameras.iter_mut().enumerate() {
        poll.registry()
            .register(&mut c.tags, Token(2 * i), Interest::READABLE)
            .map_err(NodesError::Poll)?;
        if let Some(b) = &mut c.balls {
            poll.registry()
                .register(b, Token(2 * i + 1), Interest::READABLE)
                .map_err(NodesError::Poll)?;
        }
    }
    let mut events = Events::with_capacity(16);
    let topics: Vec<CameraTopics> = cameras.iter().map(|c| c.topics.clone()).collect();
    let mut joiner = Joiner::new(cameras.iter().map(|c| c.balls.is_some()).collect());
    let mut s = NodeSummary::default();
    let (mut bad, mut bad_log, mut late_log, mut missing_log) = (
        0u64,
        Throttle::default(),
        Throttle::default(),
        Throttle::default(),
    );
    let mut late = 0u64;
    let started = Instant::now();
    let mut last_report = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        wait(&mut poll, &mut events)?;
        for (i, c) in cameras.iter().enumerate() {
            for m in drain(&c.tags, &c.topics.tag_observations, &mut bad, &mut bad_log) {
                s.received += 1;
                let stamp = m.header.stamp;
                if !joiner.put_tags(i, m) {
                    late += 1;
                    if let Some(more) = late_log.ready() {
                        warn!(
                            "{} at {} s came after that stamp was published; dropped{}",
                            c.topics.tag_observations,
                            exact(stamp),
                            more_note(more)
                        );
                    }
                }
            }
            if let Some(b) = &c.balls {
                for m in drain(b, &c.topics.ball_observations, &mut bad, &mut bad_log) {
                    s.received += 1;
                    let stamp = m.header.stamp;
                    if !joiner.put_balls(i, m) {
                        late += 1;
                        if let Some(more) = late_log.ready() {
                            warn!(
                                "{} at {} s came after that stamp was published; dropped{}",
                                c.topics.ball_observations,
                                exact(stamp),
                                more_note(more)
                            );
                        }
                    }
                }
            }
        }
        while let Some(joined) = joiner.next(options.join_wait, &topics) {
            if !joined.missing.is_empty() {
                s.dropped += 1;
                if let Some(more) = missing_log.ready() {
                    warn!(
                        "stamp {} s published without {} (not received within {} ms){}",
                        exact(joined.stamp),
                        joined.missing.join(", "),
                        options.join_wait.as_millis(),
                        more_note(more)
                    );
                }
            }
            let (tf, balls) = outputs(&joined);
            send(&tf_w, TF_TOPIC, tf, &mut log);
            send(&balls_w, BALLS_TOPIC, balls, &mut log);
            s.processed += 1;
        }
        if last_report.elapsed() >= options.diagnostics_period {
            let status = fusion_status(&name, &inputs, &s, late, bad, joiner.waiting());
            send(&diag_w, DIAGNOSTICS_TOPIC, status, &mut log);
            last_report = Instant::now();
        }
    }
    s.failed = bad;
    s.skipped = late;
    s.seconds = started.elapsed().as_secs_f64();
    Ok(s)
}

fn fusion_status(
    node: &str,
    inputs: &[String],
    s: &NodeSummary,
    late: u64,
    bad: u64,
    waiting: usize,
) -> DiagnosticArray {
    let kv = |key: &str, value: String| KeyValue {
        key: key.into(),
        value,
    };
    let (level, message) = if s.received == 0 {
        (DiagnosticStatus::LEVEL_WARN, "no observations yet".into())
    } else if s.dropped > 0 || late > 0 {
        (
            DiagnosticStatus::LEVEL_WARN,
            "some stamps published without every camera's observations".to_string(),
        )
    } else {
        (DiagnosticStatus::LEVEL_OK, "ok".to_string())
    };
    DiagnosticArray {
        header: Header {
            stamp: wall_time(),
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level,
            name: format!("skytrack: {node}"),
            message,
            hardware_id: inputs.join(","),
            values: vec![
                kv("observations received", s.received.to_string()),
                kv("stamps published", s.processed.to_string()),
                kv("stamps published incomplete", s.dropped.to_string()),
                kv("observations too late", late.to_string()),
                kv("undecodable samples", bad.to_string()),
                kv("stamps waiting", waiting.to_string()),
            ],
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn topics(n: usize) -> Vec<CameraTopics> {
        (0..n)
            .map(|i| {
                let yaml = format!(
                    "field: {{length: 9.0, width: 6.0}}\ncamera:\n  image_topic: /cam{i}/image_raw\n  info_topic: /cam{i}/camera_info\n  pose_in_field: {{translation: [0, 0, 3], rotation: [1, 0, 0, 0]}}\ntags: {{family: tag36h11, size: 0.1}}\n"
                );
                let c = Config::from_yaml(&yaml, "t").expect("config");
                CameraTopics::new(&c.camera, None).expect("topics")
            })
            .collect()
    }

    fn tags(sec: i32) -> TagObservations {
        let mut m = TagObservations::default();
        m.header.stamp = Time { sec, nanosec: 0 };
        m
    }

    fn balls(sec: i32) -> BallObservations {
        let mut m = BallObservations::default();
        m.header.stamp = Time { sec, nanosec: 0 };
        m
    }

    #[test]
    fn joins_by_stamp_and_waits_for_every_input() {
        let names = topics(2);
        let mut j = Joiner::new(vec![true, false]);
        let long = Duration::from_secs(60);
        assert!(j.put_tags(0, tags(1)));
        assert!(j.next(long, &names).is_none(), "camera 1 and balls missing");
        assert!(j.put_tags(1, tags(1)));
        assert!(j.next(long, &names).is_none(), "camera 0's balls missing");
        assert!(j.put_balls(0, balls(1)));
        let out = j.next(long, &names).expect("complete");
        assert_eq!(out.stamp.sec, 1);
        assert!(out.missing.is_empty());
        // Late for a published stamp.
        assert!(!j.put_tags(0, tags(1)));
        assert_eq!(j.waiting(), 0);
    }

    #[test]
    fn an_incomplete_stamp_goes_out_after_the_wait_naming_what_is_missing() {
        let names = topics(2);
        let mut j = Joiner::new(vec![true, true]);
        assert!(j.put_tags(0, tags(2)));
        assert!(j.put_balls(0, balls(2)));
        let out = j.next(Duration::ZERO, &names).expect("expired");
        assert_eq!(
            out.missing,
            vec![
                "/skytrack/cam1/tag_observations".to_string(),
                "/skytrack/cam1/ball_observations".to_string()
            ]
        );
        assert!(j.next(Duration::ZERO, &names).is_none());
    }

    #[test]
    fn stamps_go_out_in_order() {
        let names = topics(1);
        let mut j = Joiner::new(vec![false]);
        assert!(j.put_tags(0, tags(3)));
        assert!(j.put_tags(0, tags(2)));
        let long = Duration::from_secs(60);
        assert_eq!(j.next(long, &names).map(|o| o.stamp.sec), Some(2));
        assert_eq!(j.next(long, &names).map(|o| o.stamp.sec), Some(3));
    }
}
