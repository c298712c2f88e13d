//! The live node: DDS in, [`FrameProcessor`] in the middle, DDS out.
//!
//! Two threads. The ingest thread waits on the DDS readers (mio), puts each image into a
//! one-slot [`Mailbox`] (a waiting frame is replaced by a newer one and counted as dropped) and
//! forwards every CameraInfo through a channel, since calibrations are small and each image
//! needs the one with its own stamp. The processing loop pairs an image with the CameraInfo of
//! the same stamp (waiting a little for it, since the two topics race), runs the pipeline and
//! publishes.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::{Context, Node, NodeName, NodeOptions, Publisher, QosProfile, Subscription};
use skytrack_config::Config;
use skytrack_ingest::{FrameImage, FrameSource, Next, Pace, Pacer};
use skytrack_msgs::RosMessage;
use skytrack_msgs::apriltag_msgs::AprilTagDetectionArray;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::diagnostic_msgs::DiagnosticArray;
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use skytrack_msgs::tf2_msgs::TFMessage;
use skytrack_pipeline::{FrameInput, FrameProcessor, Skipped};
use tracing::{debug, error, info, warn};

use crate::diagnostics::{IngestCounters, Totals, report};
use crate::env::DdsEnv;
use crate::mailbox::Mailbox;
use crate::qos::{self, InputQos, QosWatch};
use crate::{
    BALLS_TOPIC, DETECTIONS_TOPIC, DIAGNOSTICS_TOPIC, RosError, TF_STATIC_TOPIC, TF_TOPIC,
    message_type_name, topic_name,
};

/// How the node is set up; the topics themselves come from the [`Config`].
#[derive(Debug, Clone)]
pub struct LiveOptions {
    pub node_name: String,
    pub input_qos: InputQos,
    /// How long an image waits for the CameraInfo of its stamp before the newest one is used.
    pub info_wait: Duration,
    pub diagnostics_period: Duration,
    /// How long a local source waits before its first frame, so that subscribers discover the
    /// node's writers first (DDS delivers volatile samples only to readers already matched).
    pub start_delay: Duration,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self {
            node_name: "skytrack".into(),
            input_qos: InputQos::default(),
            info_wait: Duration::from_millis(100),
            diagnostics_period: Duration::from_secs(1),
            start_delay: Duration::ZERO,
        }
    }
}

/// Where the node's images come from.
pub enum LiveInput {
    /// The config's image and camera_info topics on DDS.
    Dds,
    /// A local source (image files, a V4L2 camera, a bag); recordings are replayed at `pace`.
    /// With [`Pace::AsFastAsPossible`] no frame is dropped: the source waits for the
    /// processing, as replay does. The node stops when the source ends.
    Local {
        source: Box<dyn FrameSource>,
        pace: Pace,
    },
}

impl LiveInput {
    fn describe(&self, image_topic: &str, compressed_topic: &str, info_topic: &str) -> String {
        match self {
            LiveInput::Dds => format!("{image_topic} or {compressed_topic} with {info_topic}"),
            LiveInput::Local { source, pace } => format!(
                "{} ({})",
                source.describe(),
                match pace {
                    Pace::Recorded { speed } => format!("at {speed}x recorded speed"),
                    Pace::AsFastAsPossible => "as fast as possible, no drops".into(),
                }
            ),
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub struct LiveSummary {
    pub totals: Totals,
    pub seconds: f64,
}

/// An image as it came off DDS.
enum Frame {
    Raw(Image),
    Compressed(CompressedImage),
}

impl From<FrameImage> for Frame {
    fn from(image: FrameImage) -> Self {
        match image {
            FrameImage::Raw(m) => Frame::Raw(m),
            FrameImage::Compressed(m) => Frame::Compressed(m),
        }
    }
}

impl Frame {
    fn stamp(&self) -> Time {
        match self {
            Frame::Raw(m) => m.header.stamp,
            Frame::Compressed(m) => m.header.stamp,
        }
    }
    fn input(&self) -> FrameInput<'_> {
        match self {
            Frame::Raw(m) => FrameInput::Raw(m),
            Frame::Compressed(m) => FrameInput::Compressed(m),
        }
    }
}

struct Readers {
    image_topic: String,
    compressed_topic: String,
    info_topic: String,
    image: Subscription<Image>,
    compressed: Subscription<CompressedImage>,
    info: Subscription<CameraInfo>,
}

struct Writers {
    tf: Publisher<TFMessage>,
    tf_static: Publisher<TFMessage>,
    detections: Publisher<AprilTagDetectionArray>,
    balls: Publisher<skytrack_msgs::soccer_vision_3d_msgs::BallArray>,
    diagnostics: Publisher<DiagnosticArray>,
}

/// Runs on the config's DDS topics until `stop` is set; returns what it did.
pub fn run_live(
    config: &Config,
    env: &DdsEnv,
    options: &LiveOptions,
    stop: &AtomicBool,
) -> Result<LiveSummary, RosError> {
    run_live_from(config, env, options, LiveInput::Dds, stop)
}

/// Runs on `input` until `stop` is set or a local source ends; outputs always go onto DDS.
pub fn run_live_from(
    config: &Config,
    env: &DdsEnv,
    options: &LiveOptions,
    input: LiveInput,
    stop: &AtomicBool,
) -> Result<LiveSummary, RosError> {
    let mut processor = FrameProcessor::new(config)?;
    let context = env.context()?;
    let node_name = NodeName::new("/", &options.node_name).map_err(|e| RosError::Node {
        name: options.node_name.clone(),
        reason: format!("{e:?}"),
    })?;
    let mut node = context
        .new_node(
            node_name,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| RosError::Node {
            name: options.node_name.clone(),
            reason: format!("{e:?}"),
        })?;

    let image_topic = config.camera.image_topic.clone();
    let compressed_topic = format!("{}/compressed", image_topic.trim_end_matches('/'));
    let info_topic = config.camera.info_topic.clone();
    let input_qos = options.input_qos.profile();
    let from = input.describe(&image_topic, &compressed_topic, &info_topic);
    let is_dds = matches!(input, LiveInput::Dds);
    let ingest_side = match input {
        LiveInput::Dds => Ingest::Dds(Box::new(Readers {
            image: subscribe::<Image>(&mut node, &image_topic, &input_qos)?,
            compressed: subscribe::<CompressedImage>(&mut node, &compressed_topic, &input_qos)?,
            info: subscribe::<CameraInfo>(&mut node, &info_topic, &input_qos)?,
            image_topic: image_topic.clone(),
            compressed_topic: compressed_topic.clone(),
            info_topic: info_topic.clone(),
        })),
        LiveInput::Local { source, pace } => Ingest::Local { source, pace },
    };
    let writers = Writers {
        tf: advertise(&mut node, TF_TOPIC, &qos::tf_profile())?,
        tf_static: advertise(&mut node, TF_STATIC_TOPIC, &qos::tf_static_profile())?,
        detections: advertise(&mut node, DETECTIONS_TOPIC, &qos::default_profile())?,
        balls: advertise(&mut node, BALLS_TOPIC, &qos::default_profile())?,
        diagnostics: advertise(&mut node, DIAGNOSTICS_TOPIC, &qos::default_profile())?,
    };
    let mut watch = QosWatch::default();
    if is_dds {
        for t in [&image_topic, &compressed_topic, &info_topic] {
            watch.watch(t, &input_qos);
        }
    }
    info!(
        "node /{} on domain {}{}: {from}{} -> {TF_TOPIC}, {TF_STATIC_TOPIC}, {DETECTIONS_TOPIC}, {BALLS_TOPIC}, {DIAGNOSTICS_TOPIC}",
        options.node_name,
        env.domain_id,
        if env.localhost_only {
            " (localhost only)"
        } else {
            ""
        },
        if is_dds {
            format!(" ({} QoS)", options.input_qos)
        } else {
            String::new()
        },
    );

    publish(
        &writers.tf_static,
        TF_STATIC_TOPIC,
        processor.tf_static(wall_time()),
    )?;

    let mailbox = Mailbox::new();
    let counters = IngestCounters::default();
    let (info_tx, info_rx) = mpsc::channel();
    let started = Instant::now();
    let totals = std::thread::scope(|scope| -> Result<Totals, RosError> {
        let ingest = std::thread::Builder::new()
            .name("skytrack-ingest".into())
            .spawn_scoped(scope, || match ingest_side {
                Ingest::Dds(readers) => ingest(*readers, &mailbox, info_tx, &counters, stop),
                Ingest::Local { source, pace } => ingest_local(
                    source,
                    pace,
                    options.start_delay,
                    &mailbox,
                    info_tx,
                    &counters,
                    stop,
                ),
            })
            .map_err(|source| RosError::Thread {
                what: "ingest",
                source,
            })?;
        let mut work = Work {
            processor: &mut processor,
            has_calibration_file: config.camera.calibration_file.is_some(),
            image_topic: &image_topic,
            info_topic: &info_topic,
            info_rx,
            info_stamps: VecDeque::new(),
            info_wait: options.info_wait,
            totals: Totals::default(),
            skip_log: Throttle::default(),
            unpaired_log: Throttle::default(),
            fail_log: Throttle::default(),
            publish_log: Throttle::default(),
        };
        let result = processing_loop(
            &mut work, &writers, &mailbox, &counters, &node, &context, &mut watch, options, is_dds,
            stop,
        );
        mailbox.close();
        let ingest_result = ingest
            .join()
            .map_err(|_| RosError::ThreadPanicked { what: "ingest" })?;
        result?;
        ingest_result?;
        Ok(work.totals.with_ingest(&counters))
    })?;
    let totals = Totals {
        dropped: mailbox.dropped(),
        ..totals
    };
    Ok(LiveSummary {
        totals,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The error for a subscription or publisher of `M` on `topic` that could not be made.
fn endpoint_error<M: RosMessage>(what: &'static str, topic: &str, reason: String) -> RosError {
    RosError::Endpoint {
        what,
        topic: topic.to_string(),
        type_name: M::TYPE_NAME.to_string(),
        reason,
    }
}

/// The DDS topic behind a subscription or publisher of `M`.
fn endpoint_topic<M: RosMessage>(
    node: &Node,
    what: &'static str,
    topic: &str,
    profile: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, RosError> {
    node.create_topic(
        &topic_name(topic)?,
        message_type_name(topic, M::TYPE_NAME)?,
        profile,
    )
    .map_err(|e| endpoint_error::<M>(what, topic, format!("{e:?}")))
}

pub fn subscribe<M: RosMessage + 'static>(
    node: &mut Node,
    topic: &str,
    profile: &QosProfile,
) -> Result<Subscription<M>, RosError> {
    let t = endpoint_topic::<M>(node, "subscription", topic, profile)?;
    node.create_subscription::<M>(&t, Some(profile.clone()))
        .map_err(|e| endpoint_error::<M>("subscription", topic, format!("{e:?}")))
}

pub fn advertise<M: RosMessage>(
    node: &mut Node,
    topic: &str,
    profile: &QosProfile,
) -> Result<Publisher<M>, RosError> {
    let t = endpoint_topic::<M>(node, "publisher", topic, profile)?;
    node.create_publisher::<M>(&t, Some(profile.clone()))
        .map_err(|e| endpoint_error::<M>("publisher", topic, format!("{e:?}")))
}

pub fn publish<M: RosMessage>(w: &Publisher<M>, topic: &str, m: M) -> Result<(), RosError> {
    // The error carries the message back; only its reason is worth reporting.
    w.publish(m).map_err(|e| RosError::Publish {
        topic: topic.to_string(),
        reason: e.to_string(),
    })
}

fn wall_time() -> Time {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    Time::from_nanos(u64::try_from(nanos).unwrap_or(u64::MAX))
}

/// A stamp as `sec.nanosec`, exactly: an f64 of seconds since 1970 cannot hold nanoseconds, and
/// stamps that differ by less than a microsecond must still read differently in a warning.
fn exact(t: Time) -> String {
    format!("{}.{:09}", t.sec, t.nanosec)
}

const POLL_TIMEOUT: Duration = Duration::from_millis(100);

/// How long the node stays up after a local source ended.
const LINGER: Duration = Duration::from_secs(1);

enum Ingest {
    Dds(Box<Readers>),
    Local {
        source: Box<dyn FrameSource>,
        pace: Pace,
    },
}

/// The ingest thread on a local source. It closes the mailbox when the source ends, so that
/// processing finishes the frame in it and the node stops.
fn ingest_local(
    mut source: Box<dyn FrameSource>,
    pace: Pace,
    start_delay: Duration,
    mailbox: &Mailbox<Frame>,
    infos: Sender<CameraInfo>,
    counters: &IngestCounters,
    stop: &AtomicBool,
) -> Result<(), RosError> {
    let until = Instant::now() + start_delay;
    while Instant::now() < until && !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut pacer = Pacer::new(pace);
    let lossless = pace == Pace::AsFastAsPossible;
    let result = loop {
        if stop.load(Ordering::Relaxed) || mailbox.is_closed() {
            break Ok(());
        }
        let frame = match source.next_frame() {
            Ok(Next::Frame(frame)) => frame,
            Ok(Next::Waiting) => continue,
            Ok(Next::End) => {
                info!("{} ended", source.describe());
                break Ok(());
            }
            Err(e) => {
                break Err(RosError::Ingest {
                    source_name: source.describe(),
                    reason: e.to_string(),
                });
            }
        };
        if !pacer.wait(frame.timeline, stop) {
            break Ok(());
        }
        if lossless && !mailbox.wait_empty(stop) {
            break Ok(());
        }
        let frame = *frame;
        if let Some(info) = frame.camera_info {
            counters.camera_infos.fetch_add(1, Ordering::Relaxed);
            // The receiver only goes away when processing has ended.
            let _ = infos.send(info);
        }
        counters.images.fetch_add(1, Ordering::Relaxed);
        put_frame(mailbox, Frame::from(frame.image), &frame.topic);
    };
    mailbox.close();
    result
}

/// The ingest thread: takes everything the readers have whenever one of them wakes up.
fn ingest(
    mut r: Readers,
    mailbox: &Mailbox<Frame>,
    infos: Sender<CameraInfo>,
    counters: &IngestCounters,
    stop: &AtomicBool,
) -> Result<(), RosError> {
    let mut poll = Poll::new().map_err(RosError::Poll)?;
    let registry = poll.registry();
    registry
        .register(&mut r.image, Token(0), Interest::READABLE)
        .map_err(RosError::Poll)?;
    registry
        .register(&mut r.compressed, Token(1), Interest::READABLE)
        .map_err(RosError::Poll)?;
    registry
        .register(&mut r.info, Token(2), Interest::READABLE)
        .map_err(RosError::Poll)?;
    let mut events = Events::with_capacity(8);
    let mut bad_log = Throttle::default();
    while !stop.load(Ordering::Relaxed) && !mailbox.is_closed() {
        if let Err(e) = poll.poll(&mut events, Some(POLL_TIMEOUT)) {
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return Err(RosError::Poll(e));
        }
        // Edge-triggered: drain every reader, whichever woke us.
        drain(&r.info, &r.info_topic, counters, &mut bad_log, |m| {
            counters.camera_infos.fetch_add(1, Ordering::Relaxed);
            // The receiver only goes away when processing has ended.
            let _ = infos.send(m);
        });
        drain(&r.image, &r.image_topic, counters, &mut bad_log, |m| {
            counters.images.fetch_add(1, Ordering::Relaxed);
            put_frame(mailbox, Frame::Raw(m), &r.image_topic);
        });
        drain(
            &r.compressed,
            &r.compressed_topic,
            counters,
            &mut bad_log,
            |m| {
                counters.images.fetch_add(1, Ordering::Relaxed);
                put_frame(mailbox, Frame::Compressed(m), &r.compressed_topic);
            },
        );
    }
    Ok(())
}

fn put_frame(mailbox: &Mailbox<Frame>, frame: Frame, topic: &str) {
    if let Some(old) = mailbox.put(frame) {
        debug!(
            "dropped the waiting image on {topic} at {} for a newer one",
            exact(old.stamp())
        );
    }
}

fn drain<M>(
    sub: &Subscription<M>,
    topic: &str,
    counters: &IngestCounters,
    bad_log: &mut Throttle,
    mut on_message: impl FnMut(M),
) where
    M: 'static + serde::de::DeserializeOwned,
{
    loop {
        match sub.take() {
            Ok(Some((m, _info))) => on_message(m),
            Ok(None) => break,
            Err(e) => {
                counters.bad_samples.fetch_add(1, Ordering::Relaxed);
                if let Some(more) = bad_log.ready() {
                    warn!("cannot read a sample on {topic}: {e:?}{}", more_note(more));
                }
                break;
            }
        }
    }
}

/// Logs a recurring problem at most every few seconds, with how many were not logged.
#[derive(Default)]
struct Throttle {
    last: Option<Instant>,
    suppressed: u64,
}

const THROTTLE: Duration = Duration::from_secs(5);

impl Throttle {
    fn ready(&mut self) -> Option<u64> {
        if self.last.is_some_and(|t| t.elapsed() < THROTTLE) {
            self.suppressed += 1;
            return None;
        }
        self.last = Some(Instant::now());
        Some(std::mem::take(&mut self.suppressed))
    }
}

fn more_note(n: u64) -> String {
    if n == 0 {
        String::new()
    } else {
        format!(" ({n} more like it since the last report)")
    }
}

struct Work<'a> {
    processor: &'a mut FrameProcessor,
    has_calibration_file: bool,
    image_topic: &'a str,
    info_topic: &'a str,
    info_rx: Receiver<CameraInfo>,
    /// Stamps of the recent CameraInfo, newest last (as many as the processor keeps).
    info_stamps: VecDeque<Time>,
    info_wait: Duration,
    totals: Totals,
    skip_log: Throttle,
    unpaired_log: Throttle,
    fail_log: Throttle,
    publish_log: Throttle,
}

const RECENT_INFOS: usize = 64;

impl Work<'_> {
    fn push_info(&mut self, info: CameraInfo) {
        if self.info_stamps.len() == RECENT_INFOS {
            self.info_stamps.pop_front();
        }
        self.info_stamps.push_back(info.header.stamp);
        self.processor.push_camera_info(&info);
    }

    fn drain_infos(&mut self) {
        while let Ok(info) = self.info_rx.try_recv() {
            self.push_info(info);
        }
    }

    /// Waits up to `info_wait` for the CameraInfo of `stamp`; warns when it does not come.
    fn pair(&mut self, topic: &str, stamp: Time) {
        self.drain_infos();
        if self.has_calibration_file || self.info_stamps.contains(&stamp) {
            return;
        }
        let deadline = Instant::now() + self.info_wait;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.info_rx.recv_timeout(left) {
                Ok(info) => {
                    let matched = info.header.stamp == stamp;
                    self.push_info(info);
                    if matched {
                        return;
                    }
                }
                Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => break,
            }
        }
        self.totals.unpaired += 1;
        if let Some(more) = self.unpaired_log.ready() {
            match self.info_stamps.back() {
                Some(newest) => warn!(
                    "image on {topic} at {} s has no CameraInfo on {} with the same stamp within {} ms; using the newest CameraInfo ({} s){}",
                    exact(stamp),
                    self.info_topic,
                    self.info_wait.as_millis(),
                    exact(*newest),
                    more_note(more)
                ),
                None => warn!(
                    "image on {topic} at {} s: no CameraInfo received on {} yet, so it cannot be processed{}",
                    exact(stamp),
                    self.info_topic,
                    more_note(more)
                ),
            }
        }
    }

    fn process(&mut self, frame: &Frame, writers: &Writers) {
        let topic = match frame {
            Frame::Raw(_) => self.image_topic.to_string(),
            Frame::Compressed(_) => format!("{}/compressed", self.image_topic),
        };
        let stamp = frame.stamp();
        self.pair(&topic, stamp);
        let t0 = Instant::now();
        let result = self.processor.process(&topic, frame.input());
        let dt = t0.elapsed();
        self.totals.processing += dt;
        self.totals.processing_max = self.totals.processing_max.max(dt);
        match result {
            Ok(Ok(out)) => {
                self.totals.processed += 1;
                let sent = publish(&writers.tf, TF_TOPIC, out.tf)
                    .and_then(|()| publish(&writers.detections, DETECTIONS_TOPIC, out.detections))
                    .and_then(|()| publish(&writers.balls, BALLS_TOPIC, out.ball_array));
                if let Err(e) = sent
                    && let Some(more) = self.publish_log.ready()
                {
                    warn!("{e}{}", more_note(more));
                }
            }
            Ok(Err(Skipped(reason))) => {
                self.totals.skipped += 1;
                if let Some(more) = self.skip_log.ready() {
                    warn!(
                        "skipped the image on {topic} at {} s: {reason}{}",
                        exact(stamp),
                        more_note(more)
                    );
                }
            }
            Err(e) => {
                self.totals.failed += 1;
                if let Some(more) = self.fail_log.ready() {
                    error!(
                        "processing the image on {topic} at {} s failed: {e}{}",
                        exact(stamp),
                        more_note(more)
                    );
                }
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn processing_loop(
    work: &mut Work<'_>,
    writers: &Writers,
    mailbox: &Mailbox<Frame>,
    counters: &IngestCounters,
    node: &Node,
    context: &Context,
    watch: &mut QosWatch,
    options: &LiveOptions,
    is_dds: bool,
    stop: &AtomicBool,
) -> Result<(), RosError> {
    let started = Instant::now();
    let mut last_report = Instant::now();
    let mut reported = Totals::default();
    let mut silence_log = Throttle::default();
    let participant = context.domain_participant();
    let mut ended = false;
    while !stop.load(Ordering::Relaxed) {
        let since = last_report.elapsed();
        if since >= options.diagnostics_period || ended {
            let now = Totals {
                dropped: mailbox.dropped(),
                ..work.totals
            }
            .with_ingest(counters);
            let array = report(
                wall_time(),
                &options.node_name,
                work.image_topic,
                &now,
                &reported,
                since,
            );
            if let Err(e) = publish(&writers.diagnostics, DIAGNOSTICS_TOPIC, array)
                && let Some(more) = work.publish_log.ready()
            {
                warn!("{e}{}", more_note(more));
            }
            watch.check(&participant);
            if is_dds
                && now.images == 0
                && started.elapsed() > Duration::from_secs(5)
                && let Some(_) = silence_log.ready()
            {
                let compressed = format!("{}/compressed", work.image_topic);
                warn!(
                    "no image received yet; publishers seen: {} on {}, {} on {}, {} on {}",
                    node.publisher_count(work.image_topic),
                    work.image_topic,
                    node.publisher_count(&compressed),
                    compressed,
                    node.publisher_count(work.info_topic),
                    work.info_topic
                );
            }
            reported = now;
            last_report = Instant::now();
        }
        if ended {
            // The last /tf and the final /diagnostics are written; let reliable readers
            // repair them before the writers go away (ros2-client has no acknowledgment wait).
            let until = Instant::now() + LINGER;
            while Instant::now() < until && !stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(20));
            }
            break;
        }
        let wait = options
            .diagnostics_period
            .saturating_sub(last_report.elapsed())
            .min(POLL_TIMEOUT);
        work.drain_infos();
        match mailbox.take_timeout(wait) {
            Some(frame) => work.process(&frame, writers),
            // A local source ended and its last frame is done.
            None if mailbox.is_closed() => ended = true,
            None => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_print_exactly() {
        let t = Time {
            sec: 1_700_000_000,
            nanosec: 1_000,
        };
        assert_eq!(exact(t), "1700000000.000001000");
        assert_eq!(exact(Time::default()), "0.000000000");
    }
}
