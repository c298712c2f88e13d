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

use crate::convert::camera_observations;
use crate::ros_node::{RosNode, Throttle, drain, more_note, send, wait};
use crate::stages::{all_cameras, observations_profile};
use crate::{CameraTopics, NodeOptions, NodeSummary, NodesError};
use skytrack_fusion::CameraObservations;

struct CameraInput {
    topics: CameraTopics,
    frame_id: String,
    field_from_camera: nalgebra::Isometry3<f64>,
    tags: Subscription<TagObservations>,
    balls: Option<Subscription<BallObservations>>,
}

/// One stamp of one camera: its tag and ball observations as they arrive.
struct Slot {
    tags: Option<TagObservations>,
    balls: Option<BallObservations>,
    first_seen: Instant,
}

/// Pairs one camera's tag and ball observations by exact stamp (each detector node publishes
/// one message per image). A stamp goes out when both are in, or without the missing one when
/// that input has already sent a newer stamp (it skipped this image), or when it is
/// `join_wait` late; an input that has sent nothing yet (a detector still loading its model)
/// is waited for up to `startup_wait` instead (`NodeOptions::startup_wait`).
pub(crate) struct Pairer {
    expect_balls: bool,
    startup_wait: Duration,
    slots: BTreeMap<Time, Slot>,
    newest_tags: Option<Time>,
    newest_balls: Option<Time>,
    /// An input given up on once at startup is waited for like a live one from then on, so a
    /// detector that never sends (failing on every frame) costs one startup wait, not one each.
    tags_given_up: bool,
    balls_given_up: bool,
    /// Newest stamp already given out: anything not newer is late.
    published: Option<Time>,
}

/// One camera's observations of one stamp, with the inputs that did not come.
pub(crate) struct Paired {
    pub stamp: Time,
    pub tags: Option<TagObservations>,
    pub balls: Option<BallObservations>,
    pub missing_tags: bool,
    pub missing_balls: bool,
}

/// More waiting stamps than this means an input is gone: the oldest goes out without it.
const MAX_SLOTS: usize = 256;

impl Pairer {
    pub fn new(expect_balls: bool, startup_wait: Duration) -> Self {
        Self {
            expect_balls,
            startup_wait,
            slots: BTreeMap::new(),
            newest_tags: None,
            newest_balls: None,
            tags_given_up: false,
            balls_given_up: false,
            published: None,
        }
    }

    fn slot(&mut self, stamp: Time) -> Option<&mut Slot> {
        if self.published.is_some_and(|p| stamp <= p) {
            return None;
        }
        Some(self.slots.entry(stamp).or_insert_with(|| Slot {
            tags: None,
            balls: None,
            first_seen: Instant::now(),
        }))
    }

    /// `false` when the stamp was already given out (the observation came too late).
    pub fn put_tags(&mut self, m: TagObservations) -> bool {
        let stamp = m.header.stamp;
        self.newest_tags = self.newest_tags.max(Some(stamp));
        match self.slot(stamp) {
            Some(slot) => {
                slot.tags = Some(m);
                true
            }
            None => false,
        }
    }

    pub fn put_balls(&mut self, m: BallObservations) -> bool {
        let stamp = m.header.stamp;
        self.newest_balls = self.newest_balls.max(Some(stamp));
        match self.slot(stamp) {
            Some(slot) => {
                slot.balls = Some(m);
                true
            }
            None => false,
        }
    }

    /// Whether a stamp may go out without the input whose newest stamp is `newest`.
    fn give_up(
        &self,
        stamp: Time,
        newest: Option<Time>,
        given_up: bool,
        waited: Duration,
        wait: Duration,
    ) -> bool {
        match newest {
            None if !given_up => waited >= self.startup_wait,
            None => waited >= wait,
            Some(n) => n > stamp || waited >= wait,
        }
    }

    /// The oldest stamp, once it may go out (see the type's docs).
    pub fn next(&mut self, wait: Duration) -> Option<Paired> {
        let (stamp, slot) = self.slots.first_key_value()?;
        let stamp = *stamp;
        let waited = slot.first_seen.elapsed();
        let overfull = self.slots.len() > MAX_SLOTS;
        let tags_done = slot.tags.is_some()
            || overfull
            || self.give_up(stamp, self.newest_tags, self.tags_given_up, waited, wait);
        let balls_done = !self.expect_balls
            || slot.balls.is_some()
            || overfull
            || self.give_up(stamp, self.newest_balls, self.balls_given_up, waited, wait);
        if !(tags_done && balls_done) {
            return None;
        }
        let slot = self.slots.remove(&stamp)?;
        self.tags_given_up |= slot.tags.is_none();
        self.balls_given_up |= self.expect_balls && slot.balls.is_none();
        self.published = Some(stamp);
        Some(Paired {
            stamp,
            missing_tags: slot.tags.is_none(),
            missing_balls: self.expect_balls && slot.balls.is_none(),
            tags: slot.tags,
            balls: slot.balls,
        })
    }

    pub fn waiting(&self) -> usize {
        self.slots.len()
    }
}

/// Holds the first observations until every camera has sent some (or `wait` passed since the first):
/// live fusion gives up on a camera that lags in stamp time, and a camera that has sent nothing
/// yet (its detectors still starting) would otherwise miss the first moments.
pub(crate) struct Startup {
    seen: Vec<bool>,
    held: Vec<CameraObservations>,
    since: Option<Instant>,
    wait: Duration,
    open: bool,
}

impl Startup {
    pub fn new(cameras: usize, wait: Duration) -> Self {
        Self {
            seen: vec![false; cameras],
            held: Vec::new(),
            since: None,
            wait,
            open: cameras <= 1,
        }
    }

    /// What may go to fusion now, in stamp order, and whether this call ended the start.
    pub fn admit(&mut self, obs: CameraObservations) -> (Vec<CameraObservations>, bool) {
        if self.open {
            return (vec![obs], false);
        }
        if let Some(seen) = self.seen.get_mut(obs.camera) {
            *seen = true;
        }
        self.since.get_or_insert_with(Instant::now);
        self.held.push(obs);
        let waited = self.since.is_some_and(|t| t.elapsed() >= self.wait);
        if !(self.seen.iter().all(|s| *s) || waited) {
            return (Vec::new(), false);
        }
        self.open = true;
        let mut out = std::mem::take(&mut self.held);
        out.sort_by_key(|o| (o.stamp.as_nanos(), o.camera));
        (out, true)
    }

    pub fn held(&self) -> usize {
        self.held.len()
    }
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
    let cameras = subscribe_cameras(configs, &mut node)?;
    let out = Outputs::advertise(&mut node)?;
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
    send_statics(&cameras, &out.tf_static, &mut log);
    // Declared before the poll so that, as before the split, the poll is dropped before the
    // publishers and subscriptions it holds.
    let mut f = FusionNode::new(configs, options, cameras, out, log);
    let mut poll = Poll::new().map_err(NodesError::Poll)?;
    register(&poll, &mut f.cameras)?;
    let mut events = Events::with_capacity(16);
    let started = Instant::now();
    let mut last_report = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        wait(&mut poll, &mut events)?;
        f.receive();
        f.pair_and_fuse(options.join_wait);
        if last_report.elapsed() >= options.diagnostics_period {
            f.report(&name, &inputs);
            last_report = Instant::now();
        }
    }
    let mut s = f.s;
    s.failed += f.bad;
    s.skipped = f.late;
    s.seconds = started.elapsed().as_secs_f64();
    Ok(s)
}

/// Every camera of every config, each with its observation subscriptions; two cameras on one
/// tag topic would mix their observations, so that is refused.
fn subscribe_cameras(
    configs: &[Config],
    node: &mut RosNode,
) -> Result<Vec<CameraInput>, NodesError> {
    let mut cameras: Vec<CameraInput> = Vec::new();
    for (config, (cam, topics)) in configs
        .iter()
        .map(|c| all_cameras(c).map(|list| list.into_iter().map(move |x| (c, x))))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .flatten()
    {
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
    Ok(cameras)
}

/// The node's publishers. Fields drop in declaration order: this one is the reverse of the
/// order they are advertised in, as the locals they replace dropped.
struct Outputs {
    diag: Publisher<DiagnosticArray>,
    balls: Publisher<BallArray>,
    tf_static: Publisher<TFMessage>,
    tf: Publisher<TFMessage>,
}

impl Outputs {
    fn advertise(node: &mut RosNode) -> Result<Self, NodesError> {
        let tf = advertise(&mut node.node, TF_TOPIC, &qos::tf_profile())?;
        let tf_static = advertise(&mut node.node, TF_STATIC_TOPIC, &qos::tf_static_profile())?;
        let balls = advertise(&mut node.node, BALLS_TOPIC, &qos::default_profile())?;
        let diag = advertise(&mut node.node, DIAGNOSTICS_TOPIC, &qos::default_profile())?;
        Ok(Self {
            diag,
            balls,
            tf_static,
            tf,
        })
    }
}

/// One message with every camera, since /tf_static keeps only the last one per writer.
fn send_statics(cameras: &[CameraInput], w: &Publisher<TFMessage>, log: &mut Throttle) {
    let now = Time::now();
    let statics = TFMessage {
        transforms: cameras
            .iter()
            .map(|c| {
                skytrack_msgs::tf::transform_stamped(
                    now,
                    skytrack_msgs::frames::FIELD_FRAME,
                    &c.frame_id,
                    &c.field_from_camera,
                )
            })
            .collect(),
    };
    send(w, TF_STATIC_TOPIC, statics, log);
}

/// Camera `i`'s tag reader is token `2i`, its ball reader `2i + 1`.
fn register(poll: &Poll, cameras: &mut [CameraInput]) -> Result<(), NodesError> {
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
    Ok(())
}

/// What the fusion node keeps between polls. Fields drop in declaration order, which keeps the
/// order the locals they replace dropped in: the state, then the publishers, then the
/// subscriptions.
struct FusionNode {
    pairers: Vec<Pairer>,
    /// Joins the cameras by stamp and merges them; with one camera its output is the camera's.
    fusion: skytrack_fusion::Fusion,
    fusion_log: Throttle,
    startup: Startup,
    camera_timeout: Duration,
    s: NodeSummary,
    /// Undecodable samples.
    bad: u64,
    bad_log: Throttle,
    late_log: Throttle,
    missing_log: Throttle,
    /// Observations of a stamp already published.
    late: u64,
    /// Shared by every publisher's send failures.
    log: Throttle,
    out: Outputs,
    cameras: Vec<CameraInput>,
}

impl FusionNode {
    fn new(
        configs: &[Config],
        options: &NodeOptions,
        cameras: Vec<CameraInput>,
        out: Outputs,
        log: Throttle,
    ) -> Self {
        let pairers: Vec<Pairer> = cameras
            .iter()
            .map(|c| Pairer::new(c.balls.is_some(), options.startup_wait))
            .collect();
        let fusion = skytrack_fusion::Fusion::new(&configs[0].fusion, cameras.len());
        let startup = Startup::new(cameras.len(), options.startup_wait);
        let camera_timeout = Duration::try_from_secs_f64(configs[0].fusion.camera_timeout_s)
            .unwrap_or(Duration::from_millis(500));
        Self {
            pairers,
            fusion,
            fusion_log: Throttle::default(),
            startup,
            camera_timeout,
            s: NodeSummary::default(),
            bad: 0,
            bad_log: Throttle::default(),
            late_log: Throttle::default(),
            missing_log: Throttle::default(),
            late: 0,
            log,
            out,
            cameras,
        }
    }

    /// Everything the readers hold, into each camera's pairer.
    fn receive(&mut self) {
        for (i, c) in self.cameras.iter().enumerate() {
            for m in drain(
                &c.tags,
                &c.topics.tag_observations,
                &mut self.bad,
                &mut self.bad_log,
            ) {
                self.s.received += 1;
                let stamp = m.header.stamp;
                if !self.pairers[i].put_tags(m) {
                    note_late(
                        &mut self.late,
                        &mut self.late_log,
                        &c.topics.tag_observations,
                        stamp,
                    );
                }
            }
            if let Some(b) = &c.balls {
                for m in drain(
                    b,
                    &c.topics.ball_observations,
                    &mut self.bad,
                    &mut self.bad_log,
                ) {
                    self.s.received += 1;
                    let stamp = m.header.stamp;
                    if !self.pairers[i].put_balls(m) {
                        note_late(
                            &mut self.late,
                            &mut self.late_log,
                            &c.topics.ball_observations,
                            stamp,
                        );
                    }
                }
            }
        }
    }

    /// Every camera's stamps that may go out now, in camera order, into fusion.
    fn pair_and_fuse(&mut self, join_wait: Duration) {
        for i in 0..self.cameras.len() {
            while let Some(paired) = self.pairers[i].next(join_wait) {
                self.note_missing(i, &paired);
                let obs = camera_observations(
                    i,
                    paired.stamp,
                    paired.tags.as_ref(),
                    paired.balls.as_ref(),
                );
                self.fuse(obs);
            }
        }
    }

    /// A stamp that goes out without one of its inputs counts as dropped.
    fn note_missing(&mut self, i: usize, paired: &Paired) {
        let c = &self.cameras[i];
        let mut missing = Vec::new();
        if paired.missing_tags {
            missing.push(c.topics.tag_observations.as_str());
        }
        if paired.missing_balls {
            missing.push(c.topics.ball_observations.as_str());
        }
        if !missing.is_empty() {
            self.s.dropped += 1;
            if let Some(more) = self.missing_log.ready() {
                warn!(
                    "stamp {} s published without {} (not received in time){}",
                    paired.stamp,
                    missing.join(", "),
                    more_note(more)
                );
            }
        }
    }

    /// Through the startup hold into fusion; every moment fusion completes goes out on /tf and
    /// /balls. A fusion error drops that observation, not the node.
    fn fuse(&mut self, obs: CameraObservations) {
        let (batch, opened) = self.startup.admit(obs);
        // Live fusion treats a camera it has never heard from as lagging without end;
        // the held first observations of every camera go in as one joined start.
        if opened {
            self.fusion.set_camera_timeout(None);
        }
        for obs in batch {
            match self.fusion.push(obs) {
                Ok(states) => {
                    for state in states {
                        send(&self.out.tf, TF_TOPIC, state.to_tf_message(), &mut self.log);
                        send(
                            &self.out.balls,
                            BALLS_TOPIC,
                            state.ball_array(),
                            &mut self.log,
                        );
                        self.s.processed += 1;
                    }
                }
                Err(e) => {
                    self.s.failed += 1;
                    if let Some(more) = self.fusion_log.ready() {
                        warn!("{e}{}", more_note(more));
                    }
                }
            }
        }
        if opened {
            self.fusion.set_camera_timeout(Some(self.camera_timeout));
        }
    }

    fn report(&mut self, name: &str, inputs: &[String]) {
        let status = fusion_status(
            name,
            inputs,
            &self.s,
            self.late,
            self.bad,
            self.pairers.iter().map(Pairer::waiting).sum::<usize>()
                + self.fusion.pending()
                + self.startup.held(),
        );
        send(&self.out.diag, DIAGNOSTICS_TOPIC, status, &mut self.log);
    }
}

/// An observation of a stamp already published is counted and dropped: fusion has moved on.
fn note_late(late: &mut u64, log: &mut Throttle, topic: &str, stamp: Time) {
    *late += 1;
    if let Some(more) = log.ready() {
        warn!(
            "{} at {} s came after that stamp was published; dropped{}",
            topic,
            stamp,
            more_note(more)
        );
    }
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
            stamp: Time::now(),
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

    const LONG: Duration = Duration::from_secs(600);
    const STARTUP_WAIT: Duration = Duration::from_secs(60);

    #[test]
    fn pairs_tags_and_balls_of_one_stamp() {
        let mut p = Pairer::new(true, STARTUP_WAIT);
        assert!(p.put_tags(tags(1)));
        assert!(p.next(LONG).is_none(), "balls missing");
        assert!(p.put_balls(balls(1)));
        let out = p.next(LONG).expect("complete");
        assert_eq!(out.stamp.sec, 1);
        assert!(!out.missing_tags && !out.missing_balls);
        assert!(out.tags.is_some() && out.balls.is_some());
        assert!(!p.put_tags(tags(1)), "late for a published stamp");
        assert_eq!(p.waiting(), 0);
    }

    #[test]
    fn tags_alone_when_no_balls_node_runs() {
        let mut p = Pairer::new(false, STARTUP_WAIT);
        assert!(p.put_tags(tags(1)));
        let out = p.next(LONG).expect("tags alone are complete");
        assert!(!out.missing_balls);
    }

    #[test]
    fn an_input_that_moved_past_a_stamp_is_not_waited_for() {
        let mut p = Pairer::new(true, STARTUP_WAIT);
        assert!(p.put_balls(balls(1)));
        assert!(p.put_tags(tags(2)));
        assert!(p.put_balls(balls(2)));
        // Stamp 1 lacks tags, but the tags node already sent 2: it skipped image 1.
        let out = p.next(LONG).expect("stamp 1");
        assert_eq!(out.stamp.sec, 1);
        assert!(out.missing_tags && !out.missing_balls);
        assert_eq!(p.next(LONG).map(|o| o.stamp.sec), Some(2));
    }

    #[test]
    fn a_late_input_is_given_up_after_the_wait_but_a_starting_one_is_not() {
        let mut p = Pairer::new(true, STARTUP_WAIT);
        assert!(p.put_tags(tags(1)));
        assert!(
            p.next(Duration::ZERO).is_none(),
            "the balls node has sent nothing yet: it may still be loading its model"
        );
        assert!(p.put_balls(balls(1)));
        assert!(p.next(Duration::ZERO).is_some());
        assert!(p.put_tags(tags(2)));
        let out = p
            .next(Duration::ZERO)
            .expect("balls known alive, so not waited for");
        assert!(out.missing_balls);
    }

    #[test]
    fn a_detector_that_never_sends_costs_one_startup_wait() {
        let mut p = Pairer::new(true, STARTUP_WAIT);
        assert!(p.put_tags(tags(1)));
        assert!(p.next(Duration::ZERO).is_none(), "startup wait");
        // Pretend the startup wait passed for stamp 1.
        if let Some(slot) = p.slots.get_mut(&Time { sec: 1, nanosec: 0 }) {
            slot.first_seen -= STARTUP_WAIT;
        }
        assert!(p.next(Duration::ZERO).expect("given up").missing_balls);
        assert!(p.put_tags(tags(2)));
        assert!(
            p.next(Duration::ZERO)
                .expect("no second startup wait")
                .missing_balls,
        );
    }

    #[test]
    fn stamps_go_out_in_order() {
        let mut p = Pairer::new(false, STARTUP_WAIT);
        assert!(p.put_tags(tags(3)));
        assert!(p.put_tags(tags(2)));
        assert_eq!(p.next(LONG).map(|o| o.stamp.sec), Some(2));
        assert_eq!(p.next(LONG).map(|o| o.stamp.sec), Some(3));
        assert!(p.next(LONG).is_none());
    }

    #[test]
    fn startup_holds_until_every_camera_has_spoken() {
        let obs = |camera, sec| CameraObservations::empty(camera, Time { sec, nanosec: 0 });
        let mut st = Startup::new(2, STARTUP_WAIT);
        assert!(st.admit(obs(0, 2)).0.is_empty());
        assert!(st.admit(obs(0, 1)).0.is_empty());
        assert_eq!(st.held(), 2);
        let (out, opened) = st.admit(obs(1, 1));
        assert!(opened);
        let order: Vec<(i32, usize)> = out.iter().map(|o| (o.stamp.sec, o.camera)).collect();
        assert_eq!(order, [(1, 0), (1, 1), (2, 0)]);
        assert_eq!(
            st.admit(obs(1, 2)),
            (vec![obs(1, 2)], false),
            "open from then on"
        );
        assert_eq!(Startup::new(1, STARTUP_WAIT).admit(obs(0, 1)).0.len(), 1);
    }

    #[test]
    fn the_startup_wait_is_the_configured_one() {
        // No wait: a detector that has sent nothing is not waited for at all.
        let mut p = Pairer::new(true, Duration::ZERO);
        assert!(p.put_tags(tags(1)));
        assert!(p.next(LONG).expect("not waited for").missing_balls);
        let obs = |camera, sec| CameraObservations::empty(camera, Time { sec, nanosec: 0 });
        let (out, opened) = Startup::new(2, Duration::ZERO).admit(obs(0, 1));
        assert!(
            opened && out.len() == 1,
            "a silent camera is not waited for"
        );
        // A long wait holds the stamp even when the join wait has long passed.
        let mut p = Pairer::new(true, LONG);
        assert!(p.put_tags(tags(1)));
        if let Some(slot) = p.slots.get_mut(&Time { sec: 1, nanosec: 0 }) {
            slot.first_seen -= STARTUP_WAIT;
        }
        assert!(p.next(Duration::ZERO).is_none(), "within the startup wait");
    }
}
