//! The live node: DDS (or a local source) in, the threaded [`Runtime`] in the middle, DDS out.
//!
//! An ingest thread waits on every camera's DDS readers (mio) and hands images and CameraInfo
//! to the runtime, camera by camera. It also pairs them: the two topics race, so an image whose
//! CameraInfo (same stamp) has not come yet waits up to `info_wait` in a small per-camera
//! `Pairer` before it enters the runtime behind its calibration; the runtime's decode stage
//! then applies the calibration of the image's stamp (a changed one from its stamp on). The
//! runtime's entry drops the oldest waiting image, never the newest (`DropOldest`, a shallow
//! queue so latency stays low); its fusion thread publishes `/tf`, `/detections` and `/balls`
//! through the sink. The calling thread publishes `/diagnostics` once a second: the node's
//! counters merged with the runtime's per-stage statistics.

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::{Node, NodeName, NodeOptions, Publisher, QosProfile, Subscription};
use skytrack_config::Config;
use skytrack_ingest::{FrameSource, Next, Pace, Pacer};
use skytrack_msgs::RosMessage;
use skytrack_msgs::apriltag_msgs::AprilTagDetectionArray;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::diagnostic_msgs::DiagnosticArray;
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use skytrack_msgs::soccer_vision_3d_msgs::BallArray;
use skytrack_msgs::tf2_msgs::TFMessage;
use skytrack_pipeline::{
    CalibrationPairing, EntryPolicy, FanOut, ImageMessage, Pairing, PipelineError, Runtime,
    RuntimeOptions, Sink, SinkEvent, StatsSnapshot,
};
use tracing::{debug, info, warn};

use crate::diagnostics::{IngestCounters, Totals, report};
use crate::env::DdsEnv;
use crate::qos::{self, InputQos, QosWatch};
use crate::{
    BALLS_TOPIC, DETECTIONS_TOPIC, DIAGNOSTICS_TOPIC, RosError, TF_STATIC_TOPIC, TF_TOPIC,
    message_type_name, topic_name,
};
use skytrack_pipeline::throttle::{Throttle, more_note};

/// How the node is set up; the topics themselves come from the [`Config`].
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// ROS node name (in namespace `/`); also names the `/diagnostics` status.
    pub node_name: String,
    /// QoS of the image and CameraInfo readers (DDS input only).
    pub input_qos: InputQos,
    /// How long an image waits for the CameraInfo of its stamp before the newest one is used.
    pub info_wait: Duration,
    /// Interval between `/diagnostics` messages (and the period their rates are over).
    pub diagnostics_period: Duration,
    /// How long a local source waits before its first frame, so that subscribers discover the
    /// node's writers first (DDS delivers volatile samples only to readers already matched).
    pub start_delay: Duration,
    /// Depth of the runtime's queues (entry included): small, since every waiting frame adds a
    /// frame time of latency; the entry drops the oldest beyond it.
    pub queue_depth: usize,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self {
            node_name: "skytrack".into(),
            input_qos: InputQos::default(),
            info_wait: Duration::from_millis(100),
            diagnostics_period: Duration::from_secs(1),
            start_delay: Duration::ZERO,
            queue_depth: 2,
        }
    }
}

/// Where the node's images come from.
pub enum LiveInput {
    /// The config's image and camera_info topics on DDS (every camera of `cameras:`).
    Dds,
    /// A local source (image files, a V4L2 camera, a bag); recordings are replayed at `pace`.
    /// With [`Pace::AsFastAsPossible`] no frame is dropped: the source waits for the
    /// processing, as replay does. The node stops when the source ends.
    Local {
        /// Its frames go to the camera whose image or compressed topic is the frame's topic,
        /// else to the first camera.
        source: Box<dyn FrameSource>,
        /// How recorded timelines are replayed; a live source's frames come unpaced either way.
        pace: Pace,
    },
}

impl LiveInput {
    fn describe(&self, cameras: &[CameraTopics]) -> String {
        match self {
            LiveInput::Dds => cameras
                .iter()
                .map(|c| format!("{} or {} with {}", c.image, c.compressed, c.info))
                .collect::<Vec<_>>()
                .join("; "),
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

/// What a run of the node did, for the caller's final report.
#[derive(Debug, Clone)]
pub struct LiveSummary {
    /// The counters at the end, as in the last `/diagnostics`.
    pub totals: Totals,
    /// Wall time from the start of ingest to the return, s (with the linger of about 1 s after
    /// a local source ended).
    pub seconds: f64,
    /// The runtime's per-stage statistics at the end (where the time went).
    pub stats: StatsSnapshot,
}

/// The input topics of one camera.
#[derive(Debug, Clone)]
struct CameraTopics {
    /// The runtime's decode stage of this camera, for its statistics.
    decode_stage: String,
    image: String,
    compressed: String,
    info: String,
    /// A calibration file makes CameraInfo unnecessary: images never wait.
    fixed_calibration: bool,
}

fn camera_topics(config: &Config) -> Vec<CameraTopics> {
    config
        .camera_list()
        .iter()
        .map(|c| CameraTopics {
            decode_stage: format!("{}/decode", c.name),
            image: c.config.image_topic.clone(),
            compressed: c.config.compressed_topic(),
            info: c.config.info_topic.clone(),
            fixed_calibration: c.config.calibration_file.is_some(),
        })
        .collect()
}

struct Readers {
    camera: usize,
    image: Subscription<Image>,
    compressed: Subscription<CompressedImage>,
    info: Subscription<CameraInfo>,
}

/// The writers the sink publishes with, on the runtime's fusion thread.
struct Outputs {
    tf: Publisher<TFMessage>,
    detections: Publisher<AprilTagDetectionArray>,
    balls: Publisher<BallArray>,
}

/// What the sink did, read by the diagnostics loop.
#[derive(Debug, Default)]
struct SinkCounters {
    /// Camera frames that reached `/tf` (a moment of several cameras counts each).
    processed: AtomicU64,
    skipped: AtomicU64,
    /// Entry-to-publication latency of the processed frames, summed and at most, in ns.
    latency_ns: AtomicU64,
    latency_max_ns: AtomicU64,
}

/// Counters of the pairing step, per camera where the runtime's figures are per camera.
#[derive(Debug)]
struct PairCounters {
    /// Images handed to the runtime.
    pushed: Vec<AtomicU64>,
    /// Images dropped while waiting for their CameraInfo (a newer image came behind them).
    dropped_waiting: AtomicU64,
    /// Images without a CameraInfo of the same stamp.
    unpaired: AtomicU64,
    /// When each camera last handed the runtime an image, in ns since `base` (0: never).
    last_push_ns: Vec<AtomicU64>,
    base: Instant,
}

/// How long after a camera's last image one may still be in its decode stage.
const DECODE_QUIET: Duration = Duration::from_secs(5);

impl PairCounters {
    fn new(cameras: usize) -> Self {
        Self {
            pushed: (0..cameras).map(|_| AtomicU64::new(0)).collect(),
            dropped_waiting: AtomicU64::new(0),
            unpaired: AtomicU64::new(0),
            last_push_ns: (0..cameras).map(|_| AtomicU64::new(0)).collect(),
            base: Instant::now(),
        }
    }

    fn pushed_one(&self, camera: usize) {
        if let Some(n) = self.pushed.get(camera) {
            n.fetch_add(1, Ordering::Relaxed);
        }
        if let Some(t) = self.last_push_ns.get(camera) {
            let ns = u64::try_from(self.base.elapsed().as_nanos()).unwrap_or(u64::MAX);
            t.store(ns.max(1), Ordering::Relaxed);
        }
    }

    /// Whether `camera` handed in an image so recently that it may still be in decoding.
    fn may_be_decoding(&self, camera: usize) -> bool {
        self.last_push_ns
            .get(camera)
            .map(|t| t.load(Ordering::Relaxed))
            .is_some_and(|t| {
                t > 0 && self.base.elapsed().saturating_sub(Duration::from_nanos(t)) < DECODE_QUIET
            })
    }
}

/// Where a paired image or a CameraInfo goes: the runtime (a trait so the pairing is testable
/// without one).
trait Intake {
    fn info(&self, camera: usize, info: CameraInfo) -> Result<(), PipelineError>;
    fn image(&self, camera: usize, image: ImageMessage) -> Result<(), PipelineError>;
}

impl<S: Sink + 'static> Intake for Runtime<S> {
    fn info(&self, camera: usize, info: CameraInfo) -> Result<(), PipelineError> {
        self.push_camera_info(camera, info)
    }
    fn image(&self, camera: usize, image: ImageMessage) -> Result<(), PipelineError> {
        self.push_image(camera, image, 0)
    }
}

/// Images of one camera waiting for their CameraInfo at most; the oldest is dropped beyond.
const MAX_WAITING: usize = 4;

struct Waiting {
    image: ImageMessage,
    topic: String,
    until: Instant,
}

/// Holds an image until the CameraInfo of its stamp has gone into the runtime before it, or
/// until `wait` is over (then it goes with a warning and the newest calibration). Images leave
/// in arrival order.
struct Pairer {
    camera: usize,
    pairing: CalibrationPairing,
    waiting: VecDeque<Waiting>,
}

impl Pairer {
    fn new(camera: usize, topics: &CameraTopics, wait: Duration) -> Self {
        Self {
            camera,
            pairing: CalibrationPairing::new(&topics.info, topics.fixed_calibration, wait),
            waiting: VecDeque::new(),
        }
    }

    fn info(
        &mut self,
        info: CameraInfo,
        intake: &dyn Intake,
        counters: &PairCounters,
    ) -> Result<(), PipelineError> {
        self.pairing.info_arrived(info.header.stamp);
        intake.info(self.camera, info)?;
        self.release(intake, counters, Instant::now())
    }

    fn image(
        &mut self,
        image: ImageMessage,
        topic: &str,
        intake: &dyn Intake,
        counters: &PairCounters,
    ) -> Result<(), PipelineError> {
        let now = Instant::now();
        if self.waiting.len() >= MAX_WAITING
            && let Some(old) = self.waiting.pop_front()
        {
            counters.dropped_waiting.fetch_add(1, Ordering::Relaxed);
            debug!(
                "dropped the image on {} at {} s waiting for its CameraInfo, for a newer one",
                old.topic,
                old.image.stamp()
            );
        }
        self.waiting.push_back(Waiting {
            image,
            topic: topic.to_string(),
            until: now + self.pairing.wait(),
        });
        self.release(intake, counters, now)
    }

    /// Hands on the waiting images, in order, whose CameraInfo has come or whose wait is over.
    fn release(
        &mut self,
        intake: &dyn Intake,
        counters: &PairCounters,
        now: Instant,
    ) -> Result<(), PipelineError> {
        while let Some(front) = self.waiting.front() {
            let stamp = front.image.stamp();
            let pairing = self.pairing.decide(stamp, front.until, now);
            if pairing == Pairing::Wait {
                break;
            }
            let Some(w) = self.waiting.pop_front() else {
                break;
            };
            if pairing == Pairing::Unpaired {
                counters.unpaired.fetch_add(1, Ordering::Relaxed);
                self.pairing.warn_unpaired(&w.topic, stamp);
            }
            intake.image(self.camera, w.image)?;
            counters.pushed_one(self.camera);
        }
        Ok(())
    }

    fn next_deadline(&self) -> Option<Instant> {
        self.waiting.front().map(|w| w.until)
    }

    /// Hands on everything still waiting (the input ended).
    fn flush(&mut self, intake: &dyn Intake, counters: &PairCounters) -> Result<(), PipelineError> {
        let far = Instant::now() + self.pairing.wait() + Duration::from_secs(1);
        self.release(intake, counters, far)
    }
}

/// The sink of the runtime: publishes each moment with its image stamp.
fn output_sink(outputs: Outputs, counters: Arc<SinkCounters>) -> impl Sink + 'static {
    let mut skip_log = Throttle::default();
    let mut publish_log = Throttle::default();
    move |event: SinkEvent| -> Result<(), PipelineError> {
        match event {
            SinkEvent::Output(out) => {
                let frames = out.cameras.len().max(1) as u64;
                counters.processed.fetch_add(frames, Ordering::Relaxed);
                let ns = u64::try_from(out.latency.as_nanos()).unwrap_or(u64::MAX);
                counters
                    .latency_ns
                    .fetch_add(ns.saturating_mul(frames), Ordering::Relaxed);
                counters.latency_max_ns.fetch_max(ns, Ordering::Relaxed);
                let out = *out;
                let mut sent = publish(&outputs.tf, TF_TOPIC, out.tf);
                for camera in out.cameras {
                    sent = sent.and_then(|()| {
                        publish(&outputs.detections, DETECTIONS_TOPIC, camera.detections)
                    });
                }
                sent = sent.and_then(|()| publish(&outputs.balls, BALLS_TOPIC, out.ball_array));
                if let Err(e) = sent
                    && let Some(more) = publish_log.ready()
                {
                    warn!("{e}{}", more_note(more));
                }
            }
            SinkEvent::Skipped(s) => {
                counters.skipped.fetch_add(1, Ordering::Relaxed);
                if let Some(more) = skip_log.ready() {
                    warn!(
                        "skipped the image on {} at {} s: {}{}",
                        s.topic,
                        s.stamp,
                        s.reason,
                        more_note(more)
                    );
                }
            }
        }
        Ok(())
    }
}

/// Every counter of the node, read by the diagnostics loop and for the summary.
struct Tally<'a> {
    cameras: &'a [CameraTopics],
    ingest: &'a IngestCounters,
    pair: &'a PairCounters,
    sink: &'a SinkCounters,
}

impl Tally<'_> {
    /// The totals so far. Drops: images dropped while waiting for their CameraInfo plus those
    /// the runtime's entry dropped (handed in, never decoded, no longer queued). The entry's own
    /// drop counter misses an image dropped for a CameraInfo pushed behind it, so the count is
    /// derived. While images arrive one per camera may be in the decode stage, neither queued
    /// nor decoded, so the count is then a lower bound (at most one per camera short); it is
    /// exact once a camera has been quiet for [`DECODE_QUIET`] and when the runtime has finished.
    fn totals(&self, stats: &StatsSnapshot, finished: bool) -> Totals {
        let load = |a: &AtomicU64| a.load(Ordering::Relaxed);
        let mut dropped = load(&self.pair.dropped_waiting);
        for (c, topics) in self.cameras.iter().enumerate() {
            let in_flight = u64::from(!finished && self.pair.may_be_decoding(c));
            let pushed = self.pair.pushed.get(c).map_or(0, load);
            let (decoded, queued, counted) = stats
                .stage(&topics.decode_stage)
                .map_or((0, 0, 0), |s| (s.frames, s.queue_depth as u64, s.drops));
            dropped += pushed
                .saturating_sub(decoded + queued + in_flight)
                .max(counted);
        }
        let processed = load(&self.sink.processed);
        Totals {
            processed,
            skipped: load(&self.sink.skipped),
            failed: 0,
            dropped,
            unpaired: load(&self.pair.unpaired),
            processing: Duration::from_nanos(load(&self.sink.latency_ns)),
            processing_max: Duration::from_nanos(load(&self.sink.latency_max_ns)),
            ..Totals::default()
        }
        .with_ingest(self.ingest)
    }

    /// The node's status followed by the runtime's per-stage statuses.
    fn diagnostics(
        &self,
        node: &str,
        stats: &StatsSnapshot,
        now: &Totals,
        before: &Totals,
        period: Duration,
    ) -> DiagnosticArray {
        let stamp = Time::now();
        let topics = self
            .cameras
            .iter()
            .map(|c| c.image.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        let mut array = report(stamp, node, &topics, now, before, period);
        array
            .status
            .extend(stats.to_diagnostics(stamp, node).status);
        array
    }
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
    run_live_with_sinks(config, env, options, input, stop, FanOut::new())
}

/// A node named `name` without rosout or parameter services (skytrack publishes its own
/// `/diagnostics`; nothing sets parameters on it).
pub fn new_node(context: &ros2_client::Context, name: &str) -> Result<Node, RosError> {
    let node_err = |e: String| RosError::Node {
        name: name.to_owned(),
        reason: e,
    };
    let node_name = NodeName::new("/", name).map_err(|e| node_err(format!("{e:?}")))?;
    context
        .new_node(
            node_name,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| node_err(format!("{e:?}")))
}

/// Each camera's image, compressed image and CameraInfo readers.
fn subscribe_cameras(
    node: &mut Node,
    cameras: &[CameraTopics],
    qos: &QosProfile,
) -> Result<Vec<Readers>, RosError> {
    let mut readers = Vec::with_capacity(cameras.len());
    for (camera, t) in cameras.iter().enumerate() {
        readers.push(Readers {
            camera,
            image: subscribe::<Image>(node, &t.image, qos)?,
            compressed: subscribe::<CompressedImage>(node, &t.compressed, qos)?,
            info: subscribe::<CameraInfo>(node, &t.info, qos)?,
        });
    }
    Ok(readers)
}

fn log_start(env: &DdsEnv, options: &LiveOptions, from: &str, is_dds: bool) {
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
}

/// The last /tf and the final /diagnostics are written; lets reliable readers repair them before
/// the writers go away (ros2-client has no acknowledgment wait).
fn linger(stop: &AtomicBool) {
    let until = Instant::now() + LINGER;
    while Instant::now() < until && !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(20));
    }
}

// Over 100 lines: set-up, the scoped ingest thread and the diagnostics loop share a dozen borrows
// of one stack frame (counters, pairers, the runtime); split apart they would become a struct of
// references that reads no better.
/// [`run_live_from`], with every output also handed to `extra` after the DDS publishers (on the
/// fusion thread: wrap a slow consumer such as a web view in [`skytrack_pipeline::NonBlocking`]).
pub fn run_live_with_sinks(
    config: &Config,
    env: &DdsEnv,
    options: &LiveOptions,
    input: LiveInput,
    stop: &AtomicBool,
    extra: FanOut,
) -> Result<LiveSummary, RosError> {
    let context = env.context()?;
    let mut node = new_node(&context, &options.node_name)?;

    let cameras = camera_topics(config);
    let input_qos = options.input_qos.profile();
    let from = input.describe(&cameras);
    let is_dds = matches!(input, LiveInput::Dds);
    let lossless = matches!(
        input,
        LiveInput::Local {
            pace: Pace::AsFastAsPossible,
            ..
        }
    );
    let ingest_side = match input {
        LiveInput::Dds => Ingest::Dds(subscribe_cameras(&mut node, &cameras, &input_qos)?),
        LiveInput::Local { source, pace } => Ingest::Local { source, pace },
    };
    let outputs = Outputs {
        tf: advertise(&mut node, TF_TOPIC, &qos::tf_profile())?,
        detections: advertise(&mut node, DETECTIONS_TOPIC, &qos::default_profile())?,
        balls: advertise(&mut node, BALLS_TOPIC, &qos::default_profile())?,
    };
    let tf_static: Publisher<TFMessage> =
        advertise(&mut node, TF_STATIC_TOPIC, &qos::tf_static_profile())?;
    let diagnostics: Publisher<DiagnosticArray> =
        advertise(&mut node, DIAGNOSTICS_TOPIC, &qos::default_profile())?;
    let mut watch = QosWatch::default();
    if is_dds {
        for t in &cameras {
            for topic in [&t.image, &t.compressed, &t.info] {
                watch.watch(topic, &input_qos);
            }
        }
    }
    log_start(env, options, &from, is_dds);

    let sink_counters = Arc::new(SinkCounters::default());
    let policy = if lossless {
        EntryPolicy::Block
    } else {
        EntryPolicy::DropOldest
    };
    let runtime = Runtime::start(
        config,
        RuntimeOptions {
            policy,
            queue_depth: Some(options.queue_depth.max(1)),
        },
        FanOut::new()
            .with(output_sink(outputs, Arc::clone(&sink_counters)))
            .with(extra),
    )?;
    publish(&tf_static, TF_STATIC_TOPIC, runtime.tf_static(Time::now()))?;

    let ingest_counters = IngestCounters::default();
    let pair_counters = PairCounters::new(cameras.len());
    let tally = Tally {
        cameras: &cameras,
        ingest: &ingest_counters,
        pair: &pair_counters,
        sink: &sink_counters,
    };
    // A local source waits for nothing: its CameraInfo comes with the image or not at all.
    let wait = if is_dds {
        options.info_wait
    } else {
        Duration::ZERO
    };
    let mut pairers: Vec<Pairer> = cameras
        .iter()
        .enumerate()
        .map(|(c, t)| Pairer::new(c, t, wait))
        .collect();
    let stats = runtime.stats_reader();
    let ingest_done = AtomicBool::new(false);
    let started = Instant::now();
    let mut reported = Totals::default();
    let mut last_report = Instant::now();
    let (loop_result, ended) = std::thread::scope(|scope| {
        let ingest = std::thread::Builder::new()
            .name("skytrack-ingest".into())
            .spawn_scoped(scope, || {
                let halt = Halt {
                    stop,
                    done: &ingest_done,
                };
                let input = Input {
                    cameras: &cameras,
                    intake: &runtime,
                    pairers: &mut pairers,
                    ingest: &ingest_counters,
                    pair: &pair_counters,
                };
                match ingest_side {
                    Ingest::Dds(readers) => ingest_dds(readers, input, &halt),
                    Ingest::Local { source, pace } => {
                        ingest_local(source, pace, options.start_delay, input, &halt)
                    }
                }
            });
        let ingest = match ingest {
            Ok(h) => h,
            Err(source) => {
                return (
                    Err(RosError::Thread {
                        what: "ingest",
                        source,
                    }),
                    false,
                );
            }
        };
        let mut silence_log = Throttle::default();
        let participant = context.domain_participant();
        let mut ended = false;
        while !stop.load(Ordering::Relaxed) && !runtime.failed() {
            if ingest.is_finished() {
                ended = true;
                break;
            }
            let since = last_report.elapsed();
            if since >= options.diagnostics_period {
                let snapshot = stats.snapshot();
                let now = tally.totals(&snapshot, false);
                let array =
                    tally.diagnostics(&options.node_name, &snapshot, &now, &reported, since);
                publish_diagnostics(&diagnostics, array);
                log_period(&snapshot, &now, &reported, since);
                watch.check(&participant);
                let silent = is_dds && now.images == 0 && started.elapsed() > SILENCE_AFTER;
                if silent && silence_log.ready().is_some() {
                    warn_silence(&node, &cameras);
                }
                reported = now;
                last_report = Instant::now();
            }
            let wait = options
                .diagnostics_period
                .saturating_sub(last_report.elapsed())
                .min(Duration::from_millis(20));
            std::thread::sleep(wait);
        }
        ingest_done.store(true, Ordering::Relaxed);
        let result = match ingest.join() {
            Ok(r) => r,
            Err(_) => Err(RosError::ThreadPanicked { what: "ingest" }),
        };
        (result, ended)
    });
    // The runtime's own failure says more than the ingest's "runtime stopped".
    let (sink, final_stats) = match (runtime.finish(), loop_result) {
        (Err(e), _) => return Err(RosError::Pipeline(e)),
        (Ok(_), Err(e)) => return Err(e),
        (Ok(done), Ok(())) => done,
    };
    let totals = tally.totals(&final_stats, true);
    let array = tally.diagnostics(
        &options.node_name,
        &final_stats,
        &totals,
        &reported,
        last_report.elapsed(),
    );
    publish_diagnostics(&diagnostics, array);
    if ended {
        linger(stop);
    }
    drop(sink);
    Ok(LiveSummary {
        totals,
        seconds: started.elapsed().as_secs_f64(),
        stats: final_stats,
    })
}

fn publish_diagnostics(w: &Publisher<DiagnosticArray>, array: DiagnosticArray) {
    if let Err(e) = publish(w, DIAGNOSTICS_TOPIC, array) {
        warn!("{e}");
    }
}

/// The figures of the period in one log line (what `/diagnostics` says, for a terminal).
fn log_period(stats: &StatsSnapshot, now: &Totals, before: &Totals, period: Duration) {
    let secs = period.as_secs_f64().max(1e-9);
    let d = |a: u64, b: u64| a.saturating_sub(b);
    let e2e = stats
        .stage("end_to_end")
        .map(|s| s.latency_last_second)
        .unwrap_or_default();
    info!(
        "last {secs:.1} s: {:.1} images/s in, {:.1} frames/s out, {} dropped, {} skipped; entry to /tf p50 {:.1} ms, p99 {:.1} ms",
        d(now.images, before.images) as f64 / secs,
        d(now.processed, before.processed) as f64 / secs,
        d(now.dropped, before.dropped),
        d(now.skipped, before.skipped),
        e2e.p50_ms,
        e2e.p99_ms
    );
}

fn warn_silence(node: &Node, cameras: &[CameraTopics]) {
    let seen = cameras
        .iter()
        .flat_map(|c| [&c.image, &c.compressed, &c.info])
        .map(|t| format!("{} on {t}", node.publisher_count(t)))
        .collect::<Vec<_>>()
        .join(", ");
    warn!("no image received yet; publishers seen: {seen}");
}

/// Why the ingest thread stops: the user's stop, or the node ending.
struct Halt<'a> {
    stop: &'a AtomicBool,
    done: &'a AtomicBool,
}

impl Halt<'_> {
    fn now(&self) -> bool {
        self.stop.load(Ordering::Relaxed) || self.done.load(Ordering::Relaxed)
    }
}

/// What the ingest thread feeds.
struct Input<'a> {
    cameras: &'a [CameraTopics],
    intake: &'a dyn Intake,
    pairers: &'a mut [Pairer],
    ingest: &'a IngestCounters,
    pair: &'a PairCounters,
}

/// The error of a push into a runtime that has stopped (its own error comes from `finish`).
fn pushed(r: Result<(), PipelineError>) -> Result<(), RosError> {
    r.map_err(RosError::Pipeline)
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

/// A reader of `M` on the ROS topic `topic`, with `profile` for the topic and the reader.
pub fn subscribe<M: RosMessage + 'static>(
    node: &mut Node,
    topic: &str,
    profile: &QosProfile,
) -> Result<Subscription<M>, RosError> {
    let t = endpoint_topic::<M>(node, "subscription", topic, profile)?;
    node.create_subscription::<M>(&t, Some(profile.clone()))
        .map_err(|e| endpoint_error::<M>("subscription", topic, format!("{e:?}")))
}

/// A writer of `M` on the ROS topic `topic`, with `profile` for the topic and the writer.
pub fn advertise<M: RosMessage>(
    node: &mut Node,
    topic: &str,
    profile: &QosProfile,
) -> Result<Publisher<M>, RosError> {
    let t = endpoint_topic::<M>(node, "publisher", topic, profile)?;
    node.create_publisher::<M>(&t, Some(profile.clone()))
        .map_err(|e| endpoint_error::<M>("publisher", topic, format!("{e:?}")))
}

/// Writes `m`; a failure becomes [`RosError::Publish`] naming `topic`.
pub fn publish<M: RosMessage>(w: &Publisher<M>, topic: &str, m: M) -> Result<(), RosError> {
    // The error carries the message back; only its reason is worth reporting.
    w.publish(m).map_err(|e| RosError::Publish {
        topic: topic.to_string(),
        reason: e.to_string(),
    })
}

const POLL_TIMEOUT: Duration = Duration::from_millis(100);

/// How long a DDS input may be silent before the node says which topics it hears of.
const SILENCE_AFTER: Duration = Duration::from_secs(5);

/// How long the node stays up after a local source ended.
const LINGER: Duration = Duration::from_secs(1);

enum Ingest {
    Dds(Vec<Readers>),
    Local {
        source: Box<dyn FrameSource>,
        pace: Pace,
    },
}

/// The ingest thread on a local source; returns when the source ends.
fn ingest_local(
    mut source: Box<dyn FrameSource>,
    pace: Pace,
    start_delay: Duration,
    input: Input<'_>,
    halt: &Halt<'_>,
) -> Result<(), RosError> {
    let until = Instant::now() + start_delay;
    while Instant::now() < until && !halt.now() {
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut pacer = Pacer::new(pace);
    loop {
        if halt.now() {
            return Ok(());
        }
        let frame = match source.next_frame() {
            Ok(Next::Frame(frame)) => frame,
            Ok(Next::Waiting) => continue,
            Ok(Next::End) => {
                info!("{} ended", source.describe());
                return Ok(());
            }
            Err(e) => {
                return Err(RosError::Ingest {
                    source_name: source.describe(),
                    reason: e.to_string(),
                });
            }
        };
        if !pacer.wait(frame.timeline, halt.stop) {
            return Ok(());
        }
        let frame = *frame;
        // A source of one camera feeds the camera of its topic, or the first.
        let camera = input
            .cameras
            .iter()
            .position(|c| frame.topic == c.image || frame.topic == c.compressed)
            .unwrap_or(0);
        let Some(pairer) = input.pairers.get_mut(camera) else {
            return Ok(());
        };
        if let Some(info) = frame.camera_info {
            input.ingest.camera_infos.fetch_add(1, Ordering::Relaxed);
            pushed(pairer.info(info, input.intake, input.pair))?;
        }
        input.ingest.images.fetch_add(1, Ordering::Relaxed);
        pushed(pairer.image(frame.image, &frame.topic, input.intake, input.pair))?;
    }
}

/// The ingest thread on DDS: takes everything the readers have whenever one of them wakes up,
/// and hands on images whose CameraInfo wait is over.
fn ingest_dds(
    mut readers: Vec<Readers>,
    input: Input<'_>,
    halt: &Halt<'_>,
) -> Result<(), RosError> {
    let mut poll = Poll::new().map_err(RosError::Poll)?;
    let registry = poll.registry();
    for r in &mut readers {
        let base = 3 * r.camera;
        registry
            .register(&mut r.image, Token(base), Interest::READABLE)
            .map_err(RosError::Poll)?;
        registry
            .register(&mut r.compressed, Token(base + 1), Interest::READABLE)
            .map_err(RosError::Poll)?;
        registry
            .register(&mut r.info, Token(base + 2), Interest::READABLE)
            .map_err(RosError::Poll)?;
    }
    let mut events = Events::with_capacity(8 * readers.len().max(1));
    let mut bad_log = Throttle::default();
    let Input {
        cameras,
        intake,
        pairers,
        ingest: counters,
        pair,
    } = input;
    while !halt.now() {
        let now = Instant::now();
        let timeout = pairers
            .iter()
            .filter_map(Pairer::next_deadline)
            .min()
            .map_or(POLL_TIMEOUT, |d| {
                d.saturating_duration_since(now).min(POLL_TIMEOUT)
            });
        if let Err(e) = poll.poll(&mut events, Some(timeout)) {
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return Err(RosError::Poll(e));
        }
        // Edge-triggered: drain every reader, whichever woke us; CameraInfo first, so an image
        // that came with its calibration finds it.
        for r in &readers {
            let (Some(topics), Some(pairer)) = (cameras.get(r.camera), pairers.get_mut(r.camera))
            else {
                continue;
            };
            let mut result = Ok(());
            drain(&r.info, &topics.info, counters, &mut bad_log, |m| {
                counters.camera_infos.fetch_add(1, Ordering::Relaxed);
                result = result.clone().and(pushed_msg(pairer.info(m, intake, pair)));
            });
            drain(&r.image, &topics.image, counters, &mut bad_log, |m| {
                counters.images.fetch_add(1, Ordering::Relaxed);
                result = result.clone().and(pushed_msg(pairer.image(
                    ImageMessage::Raw(m),
                    &topics.image,
                    intake,
                    pair,
                )));
            });
            drain(
                &r.compressed,
                &topics.compressed,
                counters,
                &mut bad_log,
                |m| {
                    counters.images.fetch_add(1, Ordering::Relaxed);
                    result = result.clone().and(pushed_msg(pairer.image(
                        ImageMessage::Compressed(m),
                        &topics.compressed,
                        intake,
                        pair,
                    )));
                },
            );
            pushed_msg(pairer.release(intake, pair, Instant::now()))
                .and(result)
                .map_err(|reason| RosError::Pipeline(PipelineError::Stopped { reason }))?;
        }
    }
    for pairer in pairers.iter_mut() {
        // The runtime may already have stopped (a failed stage); `finish` reports that.
        let _ = pairer.flush(intake, pair);
    }
    Ok(())
}

/// A push's error as text, so that results of several pushes combine.
fn pushed_msg(r: Result<(), PipelineError>) -> Result<(), String> {
    r.map_err(|e| e.to_string())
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

#[cfg(test)]
mod tests {
    use std::cell::RefCell;

    use super::*;

    #[test]
    fn stamps_print_exactly() {
        let t = Time {
            sec: 1_700_000_000,
            nanosec: 1_000,
        };
        assert_eq!(t.to_string(), "1700000000.000001000");
        assert_eq!(Time::default().to_string(), "0.000000000");
    }

    /// What reached the runtime, in order: ("info" | "image", stamp nanoseconds).
    #[derive(Default)]
    struct Recorder(RefCell<Vec<(&'static str, u64)>>);

    impl Intake for Recorder {
        fn info(&self, _camera: usize, info: CameraInfo) -> Result<(), PipelineError> {
            self.0
                .borrow_mut()
                .push(("info", info.header.stamp.as_nanos()));
            Ok(())
        }
        fn image(&self, _camera: usize, image: ImageMessage) -> Result<(), PipelineError> {
            self.0
                .borrow_mut()
                .push(("image", image.stamp().as_nanos()));
            Ok(())
        }
    }

    fn topics(fixed: bool) -> CameraTopics {
        CameraTopics {
            decode_stage: "camera/decode".into(),
            image: "/camera/image_raw".into(),
            compressed: "/camera/image_raw/compressed".into(),
            info: "/camera/camera_info".into(),
            fixed_calibration: fixed,
        }
    }

    fn image(ns: u64) -> ImageMessage {
        let mut m = Image::default();
        m.header.stamp = Time::from_nanos(ns);
        ImageMessage::Raw(m)
    }

    fn info(ns: u64) -> CameraInfo {
        let mut m = CameraInfo::default();
        m.header.stamp = Time::from_nanos(ns);
        m
    }

    #[test]
    fn an_image_waits_for_the_camera_info_of_its_stamp_and_goes_in_behind_it() {
        let rec = Recorder::default();
        let counters = PairCounters::new(1);
        let mut p = Pairer::new(0, &topics(false), Duration::from_secs(60));
        p.image(image(10), "/camera/image_raw", &rec, &counters)
            .unwrap();
        p.info(info(5), &rec, &counters).unwrap();
        assert_eq!(*rec.0.borrow(), [("info", 5)], "image 10 still waits");
        p.info(info(10), &rec, &counters).unwrap();
        // An image whose info is already in goes straight on.
        p.info(info(20), &rec, &counters).unwrap();
        p.image(image(20), "/camera/image_raw", &rec, &counters)
            .unwrap();
        assert_eq!(
            *rec.0.borrow(),
            [
                ("info", 5),
                ("info", 10),
                ("image", 10),
                ("info", 20),
                ("image", 20)
            ]
        );
        assert_eq!(counters.pushed[0].load(Ordering::Relaxed), 2);
        assert_eq!(counters.unpaired.load(Ordering::Relaxed), 0);
        assert!(p.next_deadline().is_none());
    }

    #[test]
    fn an_unpaired_image_goes_on_after_its_wait_counted_and_in_order() {
        let rec = Recorder::default();
        let counters = PairCounters::new(1);
        let mut p = Pairer::new(0, &topics(false), Duration::from_millis(30));
        p.info(info(1), &rec, &counters).unwrap();
        p.image(image(2), "/camera/image_raw", &rec, &counters)
            .unwrap();
        // Image 3's info is there, but image 2 is ahead of it and still waiting.
        p.info(info(3), &rec, &counters).unwrap();
        p.image(image(3), "/camera/image_raw", &rec, &counters)
            .unwrap();
        assert_eq!(*rec.0.borrow(), [("info", 1), ("info", 3)]);
        let deadline = p.next_deadline().expect("image 2 waits");
        p.release(&rec, &counters, deadline).unwrap();
        assert_eq!(
            *rec.0.borrow(),
            [("info", 1), ("info", 3), ("image", 2), ("image", 3)]
        );
        assert_eq!(counters.unpaired.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn waiting_images_drop_the_oldest_never_the_newest() {
        let rec = Recorder::default();
        let counters = PairCounters::new(1);
        let mut p = Pairer::new(0, &topics(false), Duration::from_secs(60));
        for ns in 1..=(MAX_WAITING as u64 + 2) {
            p.image(image(ns), "/camera/image_raw", &rec, &counters)
                .unwrap();
        }
        assert_eq!(counters.dropped_waiting.load(Ordering::Relaxed), 2);
        p.flush(&rec, &counters).unwrap();
        let stamps: Vec<u64> = rec.0.borrow().iter().map(|(_, s)| *s).collect();
        assert_eq!(stamps, (3..=(MAX_WAITING as u64 + 2)).collect::<Vec<_>>());
    }

    #[test]
    fn a_calibration_file_means_no_wait() {
        let rec = Recorder::default();
        let counters = PairCounters::new(1);
        let mut p = Pairer::new(0, &topics(true), Duration::from_secs(60));
        p.image(image(7), "/camera/image_raw", &rec, &counters)
            .unwrap();
        assert_eq!(*rec.0.borrow(), [("image", 7)]);
        assert_eq!(counters.unpaired.load(Ordering::Relaxed), 0);
    }
    fn stage(name: &str, frames: u64, queue_depth: usize) -> skytrack_pipeline::StageSnapshot {
        skytrack_pipeline::StageSnapshot {
            name: name.into(),
            frames,
            drops: 0,
            queue_depth,
            queue_capacity: 2,
            latency_last_second: Default::default(),
            latency_total: Default::default(),
            latency_max_ms: 0.0,
            rate_hz: 0.0,
        }
    }

    #[test]
    fn drops_are_what_went_in_and_was_neither_decoded_nor_queued_and_diagnostics_merge() {
        let cameras = [topics(false), {
            let mut t = topics(false);
            t.decode_stage = "right/decode".into();
            t
        }];
        let ingest = IngestCounters::default();
        ingest.images.store(14, Ordering::Relaxed);
        ingest.camera_infos.store(14, Ordering::Relaxed);
        let pair = PairCounters::new(2);
        pair.pushed[0].store(10, Ordering::Relaxed);
        pair.pushed[1].store(2, Ordering::Relaxed);
        pair.dropped_waiting.store(2, Ordering::Relaxed);
        let sink = SinkCounters::default();
        sink.processed.store(7, Ordering::Relaxed);
        let tally = Tally {
            cameras: &cameras,
            ingest: &ingest,
            pair: &pair,
            sink: &sink,
        };
        let stats = StatsSnapshot {
            stages: vec![
                stage("camera/decode", 6, 1),
                stage("camera/tags", 6, 0),
                stage("right/decode", 2, 0),
            ],
            elapsed_s: 1.0,
        };
        let t = tally.totals(&stats, true);
        // 2 dropped waiting + (10 - 6 decoded - 1 queued) + (2 - 2).
        assert_eq!(t.dropped, 5);
        // Quiet cameras: nothing can be in decoding.
        assert_eq!(tally.totals(&stats, false).dropped, 5);
        // Camera 0 just handed in an image: it may be in the decode stage.
        pair.pushed_one(0);
        assert_eq!(tally.totals(&stats, false).dropped, 5);
        assert_eq!(tally.totals(&stats, true).dropped, 6);
        assert_eq!((t.images, t.processed), (14, 7));
        let a = tally.diagnostics(
            "skytrack",
            &stats,
            &t,
            &Totals::default(),
            Duration::from_secs(1),
        );
        assert_eq!(
            a.status.len(),
            1 + stats
                .to_diagnostics(Time::default(), "skytrack")
                .status
                .len()
        );
        let node = &a.status[0];
        assert!(
            node.values
                .iter()
                .any(|kv| kv.key == "frames dropped (back-pressure)" && kv.value == "5"),
            "{node:?}"
        );
    }
}
