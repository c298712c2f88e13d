//! The threaded runtime: per camera a decode thread (decode, calibration pairing, undistort), a
//! tag thread and a ball thread working on the same `Arc`'d frame, and one fusion thread that
//! joins the results by camera and stamp and hands them to a [`Sink`].
//!
//! ```text
//!  push_image ─▶ [entry queue] ─▶ decode+undistort ─┬─[chan]─▶ tags  ─┐
//!  (policy)        per camera       per camera      └─[chan]─▶ balls ─┴─[chan]─▶ fusion ─▶ Sink
//! ```
//!
//! Every queue is bounded (`pipeline.queue_depth`), so memory is bounded whatever the input
//! does. Only the entry may drop frames, and only with [`EntryPolicy::DropOldest`]; inner queues
//! always wait, so the stages of one camera see the same frames. A stage that fails or panics
//! ends the run: the entries close (pushes return an error), the other threads run out of input
//! or output and end, and [`Runtime::finish`] returns the error naming the stage.
//!
//! With [`EntryPolicy::Block`] the output depends only on the input: every stage is
//! deterministic for a given frame sequence (tracking mode included, see
//! `skytrack_tags::tracker`), fusion waits for every camera, and the sink gets the moments in
//! stamp order.
//!
//! ```no_run
//! use skytrack_pipeline::{EntryPolicy, ImageMessage, Runtime, RuntimeOptions, SinkEvent};
//! # fn demo(config: &skytrack_config::Config, image: skytrack_msgs::sensor_msgs::Image,
//! #         info: skytrack_msgs::sensor_msgs::CameraInfo) -> Result<(), skytrack_pipeline::PipelineError> {
//! let sink = |event: SinkEvent| {
//!     if let SinkEvent::Output(out) = event {
//!         println!("{} transforms at {:?}", out.tf.transforms.len(), out.state.stamp);
//!     }
//!     Ok(())
//! };
//! let runtime = Runtime::start(config, RuntimeOptions::new(EntryPolicy::DropOldest), sink)?;
//! let camera = runtime.camera_for_topic("/camera/image_raw").unwrap_or(0);
//! runtime.push_camera_info(camera, info)?;
//! runtime.push_image(camera, ImageMessage::Raw(image), 0)?; // never waits with DropOldest
//! let diagnostics = runtime.stats().to_diagnostics(Default::default(), "skytrack");
//! # let _ = diagnostics;
//! let (_sink, stats) = runtime.finish()?;
//! println!("dropped {}", stats.drops());
//! # Ok(()) }
//! ```

use std::collections::VecDeque;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nalgebra::Isometry3;
use skytrack_balls::BallReport;
use skytrack_config::{CameraRef, Config};
use skytrack_fusion::{FieldState, Fusion};
use skytrack_msgs::apriltag_msgs::AprilTagDetectionArray;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::CameraInfo;
use skytrack_msgs::soccer_vision_3d_msgs::BallArray;
use skytrack_msgs::tf2_msgs::TFMessage;
use skytrack_tags::TagFrame;
use tracing::warn;

use crate::PipelineError;
use crate::chain::{BackgroundTiming, BallWorker, CameraChain, Prepared, TagWorker};
use crate::processor::Skipped;
use crate::queue::{EntryPolicy, EntryQueue};
use crate::stats::{StageStats, StatsSnapshot};

/// How a runtime is run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RuntimeOptions {
    /// What a push does when the camera's entry queue is full: wait (`Block`, replay) or drop
    /// the oldest waiting image (`DropOldest`, live).
    pub policy: EntryPolicy,
    /// Overrides `pipeline.queue_depth`.
    pub queue_depth: Option<usize>,
}

impl RuntimeOptions {
    /// `policy` with the config's `pipeline.queue_depth`.
    pub fn new(policy: EntryPolicy) -> Self {
        Self {
            policy,
            queue_depth: None,
        }
    }
}

pub use skytrack_image::ImageMessage;

/// One camera of the runtime, in the order of the config's camera list.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSpec {
    /// The camera's name in the config; its stages are `<name>/decode`, `<name>/tags`, ...
    pub name: String,
    /// The raw image topic; `<image_topic>/compressed` is the camera's too.
    pub image_topic: String,
    /// The CameraInfo topic.
    pub info_topic: String,
    /// The camera's optical frame, a child of `field` on `/tf_static`.
    pub frame_id: String,
    /// Maps camera-frame points into `field` (metres): the config's `pose_in_field`.
    pub field_from_camera: Isometry3<f64>,
}

/// What one camera's stages made of one image.
#[derive(Debug, Clone)]
pub struct CameraResult {
    /// Index into [`Runtime::cameras`].
    pub camera: usize,
    /// The image's stamp.
    pub stamp: Time,
    /// The caller's tag of the image (see [`Runtime::push_image`]).
    pub tag: u64,
    /// The tag stage's output, poses in the camera frame.
    pub tags: TagFrame,
    /// The ball stage's reports, numbered by this camera's own tracks.
    pub balls: Vec<BallReport>,
    /// `/detections` of this camera (frame: the camera's optical frame).
    pub detections: AprilTagDetectionArray,
}

/// One published moment.
#[derive(Debug, Clone)]
pub struct RuntimeOutput {
    /// Fusion's state of the moment, of which `tf` and `ball_array` are the messages.
    pub state: FieldState,
    /// `/tf` of the moment.
    pub tf: TFMessage,
    /// `/balls` of the moment.
    pub ball_array: BallArray,
    /// The images that went into it, by camera.
    pub cameras: Vec<CameraResult>,
    /// From the earliest of those images entering the runtime to now.
    pub latency: Duration,
}

/// An image that produced nothing (undecodable, no calibration yet, wrong size).
#[derive(Debug, Clone, PartialEq)]
pub struct SkippedFrame {
    /// Index into [`Runtime::cameras`].
    pub camera: usize,
    /// The topic the image came on (raw or compressed).
    pub topic: String,
    /// The image's stamp.
    pub stamp: Time,
    /// The caller's tag of the image (see [`Runtime::push_image`]).
    pub tag: u64,
    /// Why it produced nothing, for the log.
    pub reason: String,
}

/// What the runtime hands its [`Sink`], on the fusion thread in stamp order.
#[derive(Debug, Clone)]
pub enum SinkEvent {
    /// A fused moment with its ROS messages.
    Output(Box<RuntimeOutput>),
    /// An image that produced nothing; no moment waits for it.
    Skipped(SkippedFrame),
}

pub use crate::sink::Sink;

enum Entry {
    Info(Box<CameraInfo>),
    Image {
        msg: ImageMessage,
        tag: u64,
        entered: Instant,
    },
}

struct FrameJob {
    frame: Prepared,
    tag: u64,
    entered: Instant,
}

/// What the decode thread hands the tag thread: a frame, or the news that an image produced
/// none (kept in order with the frames, so fusion learns of it in order too).
enum TagJob {
    Frame(Arc<FrameJob>),
    Skip(SkippedFrame),
}

enum ToFusion {
    Tags {
        camera: usize,
        job: Arc<FrameJob>,
        tags: TagFrame,
    },
    Balls {
        camera: usize,
        balls: Vec<BallReport>,
    },
    Skipped(SkippedFrame),
    /// The camera's tag or ball thread has seen its last frame.
    Done {
        camera: usize,
    },
}

/// The first failure, and the entries to close when it happens.
struct Shared {
    failure: Mutex<Option<PipelineError>>,
    entries: Vec<Arc<EntryQueue<Entry>>>,
}

impl Shared {
    fn fail(&self, e: PipelineError) {
        if let Ok(mut f) = self.failure.lock()
            && f.is_none()
        {
            *f = Some(e);
        }
        for q in &self.entries {
            q.abort();
        }
    }

    fn reason(&self) -> String {
        match self.failure.lock() {
            Ok(f) => f
                .as_ref()
                .map_or_else(|| "the runtime has stopped".into(), |e| e.to_string()),
            Err(_) => "the runtime has stopped".into(),
        }
    }
}

/// Reads the runtime's statistics from any thread (for a diagnostics publisher).
#[derive(Clone)]
pub struct StatsReader {
    stages: Vec<StageStats>,
    entries: Vec<(usize, Arc<EntryQueue<Entry>>)>,
    started: Instant,
}

impl StatsReader {
    /// Every stage's statistics now, with the entry queues' current depths.
    pub fn snapshot(&self) -> StatsSnapshot {
        let mut stages: Vec<_> = self.stages.iter().map(StageStats::snapshot).collect();
        for (stage, q) in &self.entries {
            stages[*stage].queue_depth = q.len();
        }
        StatsSnapshot {
            stages,
            elapsed_s: self.started.elapsed().as_secs_f64(),
        }
    }
}

/// The running pipeline (see the module docs).
pub struct Runtime<S: Sink + 'static> {
    cameras: Vec<CameraSpec>,
    shared: Arc<Shared>,
    decode_stats: Vec<StageStats>,
    stats: StatsReader,
    threads: Vec<(String, JoinHandle<()>)>,
    fusion: Option<JoinHandle<Option<S>>>,
}

impl<S: Sink + 'static> Runtime<S> {
    /// Builds every stage (errors in the config, model or calibration file show here) and
    /// starts the threads.
    pub fn start(config: &Config, options: RuntimeOptions, sink: S) -> Result<Self, PipelineError> {
        let depth = options
            .queue_depth
            .unwrap_or(config.pipeline.queue_depth)
            .max(1);
        let list = config.camera_list();
        let cameras = camera_specs(&list);
        // Build everything before starting a thread, so a bad config fails cleanly.
        let built = build_stages(config, options.policy, &list, &cameras)?;
        let entries: Vec<Arc<EntryQueue<Entry>>> = cameras
            .iter()
            .map(|_| Arc::new(EntryQueue::new(depth, options.policy)))
            .collect();
        let shared = Arc::new(Shared {
            failure: Mutex::new(None),
            entries: entries.clone(),
        });
        let (fusion_tx, fusion_rx) = sync_channel::<ToFusion>(depth * 2 * cameras.len());
        let mut wiring = Wiring {
            depth,
            shared: shared.clone(),
            fusion_tx,
            fusion_depth: Arc::new(AtomicUsize::new(0)),
            threads: Vec::new(),
            all_stats: Vec::new(),
            entry_stats: Vec::new(),
            decode_stats: Vec::new(),
            fusion_inputs: Vec::new(),
        };
        for (i, (stages, spec)) in built.into_iter().zip(&cameras).enumerate() {
            wiring.start_camera(i, spec, stages, &entries[i])?;
        }
        let Wiring {
            fusion_tx,
            fusion_depth,
            threads,
            mut all_stats,
            entry_stats,
            decode_stats,
            fusion_inputs,
            ..
        } = wiring;
        drop(fusion_tx);
        let fusion_stats = StageStats::new("fusion".into(), depth * 2 * cameras.len());
        let e2e = StageStats::new("end_to_end".into(), 0);
        all_stats.push(fusion_stats.clone());
        all_stats.push(e2e.clone());
        let mut fusion = Fusion::new(&config.fusion, cameras.len());
        if options.policy == EntryPolicy::Block {
            fusion.set_camera_timeout(None);
        }
        let fusion_loop = FusionLoop {
            fusion,
            specs: cameras.clone(),
            sink,
            inputs: fusion_inputs,
            stats: fusion_stats,
            e2e,
            depth: fusion_depth,
        };
        let fusion_thread = spawn_fusion(fusion_loop, fusion_rx, &shared)?;
        Ok(Self {
            cameras,
            shared,
            decode_stats,
            stats: StatsReader {
                stages: all_stats,
                entries: entry_stats,
                started: Instant::now(),
            },
            threads,
            fusion: Some(fusion_thread),
        })
    }

    /// The cameras in the config's order: camera `i` of every push and result is `cameras()[i]`.
    pub fn cameras(&self) -> &[CameraSpec] {
        &self.cameras
    }

    /// The camera whose image, compressed image or camera_info topic this is.
    pub fn camera_for_topic(&self, topic: &str) -> Option<usize> {
        self.cameras.iter().position(|c| {
            topic == c.image_topic
                || topic == c.info_topic
                || topic == skytrack_msgs::frames::topics::compressed(&c.image_topic)
        })
    }

    /// `/tf_static`: `field` -> each camera's optical frame.
    pub fn tf_static(&self, stamp: Time) -> TFMessage {
        tf_static_of(&self.cameras, stamp)
    }

    fn entry(&self, camera: usize) -> Result<&Arc<EntryQueue<Entry>>, PipelineError> {
        self.shared
            .entries
            .get(camera)
            .ok_or(PipelineError::UnknownCamera {
                camera,
                cameras: self.cameras.len(),
            })
    }

    /// Queues a calibration message; it is applied in order with the camera's images.
    pub fn push_camera_info(&self, camera: usize, info: CameraInfo) -> Result<(), PipelineError> {
        self.entry(camera)?
            .push(Entry::Info(Box::new(info)), is_image)
            .map(|_| ())
            .map_err(|_| self.stopped())
    }

    /// Queues an image of `camera`; `tag` comes back with its results (replay: the image's
    /// index, for its log time). With `Block` this waits while the camera's entry is full; with
    /// `DropOldest` it never waits and the oldest waiting image is dropped (counted).
    pub fn push_image(
        &self,
        camera: usize,
        image: ImageMessage,
        tag: u64,
    ) -> Result<(), PipelineError> {
        let entry = Entry::Image {
            msg: image,
            tag,
            entered: Instant::now(),
        };
        let dropped = self
            .entry(camera)?
            .push(entry, is_image)
            .map_err(|_| self.stopped())?;
        for _ in 0..dropped {
            self.decode_stats[camera].drop_one();
        }
        Ok(())
    }

    fn stopped(&self) -> PipelineError {
        PipelineError::Stopped {
            reason: self.shared.reason(),
        }
    }

    /// The statistics now (see [`StatsReader::snapshot`]).
    pub fn stats(&self) -> StatsSnapshot {
        self.stats.snapshot()
    }

    /// A reader of the statistics for another thread (a diagnostics publisher).
    pub fn stats_reader(&self) -> StatsReader {
        self.stats.clone()
    }

    /// Whether a stage has failed (the run is ending; [`Runtime::finish`] says why).
    pub fn failed(&self) -> bool {
        self.shared
            .failure
            .lock()
            .map(|f| f.is_some())
            .unwrap_or(true)
    }

    /// Ends the input, waits for every frame to pass, and returns the sink and the final stats;
    /// or the first stage failure.
    pub fn finish(mut self) -> Result<(S, StatsSnapshot), PipelineError> {
        for q in &self.shared.entries {
            q.close();
        }
        for (name, t) in self.threads.drain(..) {
            if t.join().is_err() {
                self.shared.fail(PipelineError::StagePanic {
                    stage: name,
                    message: "thread ended abnormally".into(),
                });
            }
        }
        let sink = self.fusion.take().and_then(|t| t.join().ok().flatten());
        if let Ok(mut f) = self.shared.failure.lock()
            && let Some(e) = f.take()
        {
            return Err(e);
        }
        let stats = self.stats.snapshot();
        sink.map(|s| (s, stats)).ok_or(PipelineError::StagePanic {
            stage: "fusion".into(),
            message: "the fusion thread ended without its sink".into(),
        })
    }
}

impl<S: Sink + 'static> Drop for Runtime<S> {
    fn drop(&mut self) {
        // Dropped without finish (an error in the caller): stop quickly, forget queued frames.
        for q in &self.shared.entries {
            q.abort();
        }
        for (_, t) in self.threads.drain(..) {
            let _ = t.join();
        }
        if let Some(t) = self.fusion.take() {
            let _ = t.join();
        }
    }
}

/// `/tf_static` of a config: `field` -> each camera's optical frame.
pub fn tf_static(config: &Config, stamp: Time) -> TFMessage {
    let specs: Vec<CameraSpec> = config
        .camera_list()
        .iter()
        .map(|c| CameraSpec {
            name: c.name.to_string(),
            image_topic: c.config.image_topic.clone(),
            info_topic: c.config.info_topic.clone(),
            frame_id: c.config.frame_id.clone(),
            field_from_camera: c.config.pose_in_field.isometry(),
        })
        .collect();
    tf_static_of(&specs, stamp)
}

fn tf_static_of(cameras: &[CameraSpec], stamp: Time) -> TFMessage {
    TFMessage {
        transforms: cameras
            .iter()
            .map(|c| {
                skytrack_msgs::tf::transform_stamped(
                    stamp,
                    skytrack_msgs::frames::FIELD_FRAME,
                    &c.frame_id,
                    &c.field_from_camera,
                )
            })
            .collect(),
    }
}

fn is_image(e: &Entry) -> bool {
    matches!(e, Entry::Image { .. })
}

fn panic_message(panic: &Box<dyn std::any::Any + Send>) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic".into())
}

/// `camera/decode` -> `decode-camera`; `fusion` stays.
fn thread_name(stage: &str) -> String {
    match stage.rsplit_once('/') {
        Some((camera, step)) => format!("{step}-{camera}"),
        None => stage.to_owned(),
    }
}

fn spawn(
    stage: String,
    shared: &Arc<Shared>,
    body: impl FnOnce() -> Result<(), PipelineError> + Send + 'static,
) -> Result<(String, JoinHandle<()>), PipelineError> {
    let shared = shared.clone();
    let name = stage.clone();
    let handle = std::thread::Builder::new()
        // The stage first ("tags-camera"): Linux keeps only 15 bytes of a thread's name, and
        // per-thread CPU (top -H, /proc/PID/task) should tell the stages apart.
        .name(thread_name(&stage))
        .spawn(move || match catch_unwind(AssertUnwindSafe(body)) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => shared.fail(PipelineError::Stage {
                stage,
                source: Box::new(e),
            }),
            Err(panic) => shared.fail(PipelineError::StagePanic {
                stage,
                message: panic_message(&panic),
            }),
        })
        .map_err(|e| PipelineError::Thread {
            stage: name.clone(),
            reason: e.to_string(),
        })?;
    Ok((name, handle))
}

type Counted<T> = (SyncSender<T>, Arc<AtomicUsize>);

/// The config's cameras, in its order: camera indices everywhere are positions in this list.
fn camera_specs(list: &[CameraRef<'_>]) -> Vec<CameraSpec> {
    list.iter()
        .map(|c| CameraSpec {
            name: c.name.to_string(),
            image_topic: c.config.image_topic.clone(),
            info_topic: c.config.info_topic.clone(),
            frame_id: c.config.frame_id.clone(),
            field_from_camera: c.config.pose_in_field.isometry(),
        })
        .collect()
}

/// One camera's stages: decode chain, tag worker, ball worker (none when balls are off).
type CameraStages = (CameraChain, TagWorker, Option<BallWorker>);

/// Every camera's stages, built before any thread starts so that a bad config, model or
/// calibration fails without a half-started runtime to unwind.
fn build_stages(
    config: &Config,
    policy: EntryPolicy,
    list: &[CameraRef<'_>],
    cameras: &[CameraSpec],
) -> Result<Vec<CameraStages>, PipelineError> {
    let balls_enabled = config.balls.enabled;
    // Live (frames may be dropped anyway): background scans use the idle CPU and never hold
    // a frame up; replay: at fixed lags, so its output depends on the input alone.
    let timing = match policy {
        EntryPolicy::DropOldest => BackgroundTiming::WhenReady,
        EntryPolicy::Block => BackgroundTiming::FixedLag,
    };
    let mut built = Vec::new();
    for (c, spec) in list.iter().zip(cameras) {
        built.push((
            CameraChain::new(c.config, balls_enabled)?,
            TagWorker::with_timing(config, spec.field_from_camera, timing)?,
            BallWorker::with_timing(config, spec.field_from_camera, timing),
        ));
    }
    Ok(built)
}

/// What [`Runtime::start`] gathers while it starts the cameras' threads one camera after
/// another; `all_stats` keeps the order the threads are started in, which is the order of the
/// stages in the stats snapshot and `/diagnostics`.
struct Wiring {
    depth: usize,
    shared: Arc<Shared>,
    fusion_tx: SyncSender<ToFusion>,
    fusion_depth: Arc<AtomicUsize>,
    threads: Vec<(String, JoinHandle<()>)>,
    all_stats: Vec<StageStats>,
    entry_stats: Vec<(usize, Arc<EntryQueue<Entry>>)>,
    decode_stats: Vec<StageStats>,
    fusion_inputs: Vec<usize>,
}

impl Wiring {
    /// Starts camera `i`'s ball (when enabled), tag and decode threads, in that order: the
    /// decode thread takes the senders of the other two's queues, so it comes last.
    fn start_camera(
        &mut self,
        i: usize,
        spec: &CameraSpec,
        (chain, tags, balls): CameraStages,
        entry: &Arc<EntryQueue<Entry>>,
    ) -> Result<(), PipelineError> {
        let depth = self.depth;
        let name = &spec.name;
        let decode = StageStats::new(format!("{name}/decode"), depth);
        self.entry_stats.push((self.all_stats.len(), entry.clone()));
        self.all_stats.push(decode.clone());
        self.decode_stats.push(decode.clone());
        let tag_stats = StageStats::new(format!("{name}/tags"), depth);
        self.all_stats.push(tag_stats.clone());
        let (tag_tx, tag_rx) = sync_channel::<TagJob>(depth);
        let ball_tx = match balls {
            Some(worker) => Some(self.start_balls(i, name, worker)?),
            None => None,
        };
        self.fusion_inputs
            .push(if ball_tx.is_some() { 2 } else { 1 });
        {
            let out = self.fusion_tx.clone();
            let fdepth = self.fusion_depth.clone();
            let stats = tag_stats.clone();
            self.threads
                .push(spawn(format!("{name}/tags"), &self.shared, move || {
                    tag_loop(i, tags, tag_rx, stats, out, fdepth)
                })?);
        }
        let entry = entry.clone();
        let tag_q = tag_stats.queue().clone();
        let image_topic = spec.image_topic.clone();
        self.threads
            .push(spawn(format!("{name}/decode"), &self.shared, move || {
                decode_loop(
                    i,
                    &image_topic,
                    chain,
                    &entry,
                    decode,
                    (tag_tx, tag_q),
                    ball_tx,
                )
            })?);
        Ok(())
    }

    /// Starts camera `i`'s ball thread; returns the decode thread's end of its queue.
    fn start_balls(
        &mut self,
        i: usize,
        name: &str,
        worker: BallWorker,
    ) -> Result<Counted<Arc<FrameJob>>, PipelineError> {
        let stats = StageStats::new(format!("{name}/balls"), self.depth);
        self.all_stats.push(stats.clone());
        let (tx, rx) = sync_channel::<Arc<FrameJob>>(self.depth);
        let ball_tx = (tx, stats.queue().clone());
        let out = self.fusion_tx.clone();
        let fdepth = self.fusion_depth.clone();
        self.threads
            .push(spawn(format!("{name}/balls"), &self.shared, move || {
                ball_loop(i, worker, rx, stats, out, fdepth)
            })?);
        Ok(ball_tx)
    }
}

/// Not a [`spawn`]ed stage because the fusion thread hands the sink back through its handle
/// ([`Runtime::finish`] returns it); a failure or panic still ends the run as any stage's does.
fn spawn_fusion<S: Sink + 'static>(
    l: FusionLoop<S>,
    input: Receiver<ToFusion>,
    shared: &Arc<Shared>,
) -> Result<JoinHandle<Option<S>>, PipelineError> {
    let fusion_shared = shared.clone();
    std::thread::Builder::new()
        .name("fusion".into())
        .spawn(move || {
            let result = catch_unwind(AssertUnwindSafe(|| fusion_loop(l, input)));
            match result {
                Ok(Ok(sink)) => Some(sink),
                Ok(Err(e)) => {
                    fusion_shared.fail(PipelineError::Stage {
                        stage: "fusion".into(),
                        source: Box::new(e),
                    });
                    None
                }
                Err(panic) => {
                    fusion_shared.fail(PipelineError::StagePanic {
                        stage: "fusion".into(),
                        message: panic_message(&panic),
                    });
                    None
                }
            }
        })
        .map_err(|e| PipelineError::Thread {
            stage: "fusion".into(),
            reason: e.to_string(),
        })
}

fn send<T>(chan: &Counted<T>, item: T) -> bool {
    chan.1.fetch_add(1, Ordering::Relaxed);
    if chan.0.send(item).is_err() {
        chan.1.fetch_sub(1, Ordering::Relaxed);
        return false;
    }
    true
}

fn received(depth: &AtomicUsize) {
    // Saturating: a racing reader may see a momentary extra, never an underflow.
    let _ = depth.fetch_update(Ordering::Relaxed, Ordering::Relaxed, |d| d.checked_sub(1));
}

#[allow(clippy::too_many_arguments)]
fn decode_loop(
    camera: usize,
    image_topic: &str,
    mut chain: CameraChain,
    entry: &EntryQueue<Entry>,
    stats: StageStats,
    tags: Counted<TagJob>,
    balls: Option<Counted<Arc<FrameJob>>>,
) -> Result<(), PipelineError> {
    let compressed = skytrack_msgs::frames::topics::compressed(image_topic);
    while let Some(item) = entry.pop() {
        let (msg, tag, entered) = match item {
            Entry::Info(info) => {
                chain.push_camera_info(&info);
                continue;
            }
            Entry::Image { msg, tag, entered } => (msg, tag, entered),
        };
        let topic = match msg {
            ImageMessage::Raw(_) => image_topic,
            ImageMessage::Compressed(_) => compressed.as_str(),
        };
        let t0 = Instant::now();
        let prepared = chain.prepare(topic, &msg)?;
        stats.record(t0.elapsed());
        match prepared {
            Err(Skipped(reason)) => {
                let skipped = SkippedFrame {
                    camera,
                    topic: topic.to_string(),
                    stamp: msg.stamp(),
                    tag,
                    reason,
                };
                if !send(&tags, TagJob::Skip(skipped)) {
                    return Ok(());
                }
            }
            Ok(frame) => {
                let job = Arc::new(FrameJob {
                    frame,
                    tag,
                    entered,
                });
                if let Some(b) = &balls
                    && !send(b, job.clone())
                {
                    return Ok(());
                }
                if !send(&tags, TagJob::Frame(job)) {
                    return Ok(());
                }
            }
        }
    }
    Ok(())
}

fn tag_loop(
    camera: usize,
    mut worker: TagWorker,
    input: Receiver<TagJob>,
    stats: StageStats,
    out: SyncSender<ToFusion>,
    depth: Arc<AtomicUsize>,
) -> Result<(), PipelineError> {
    let out = (out, depth);
    while let Ok(job) = input.recv() {
        received(stats.queue());
        let job = match job {
            TagJob::Frame(job) => job,
            TagJob::Skip(s) => {
                if !send(&out, ToFusion::Skipped(s)) {
                    return Ok(());
                }
                continue;
            }
        };
        let t0 = Instant::now();
        let tags = worker.process(&job.frame)?;
        stats.record(t0.elapsed());
        if !send(&out, ToFusion::Tags { camera, job, tags }) {
            return Ok(());
        }
    }
    send(&out, ToFusion::Done { camera });
    Ok(())
}

fn ball_loop(
    camera: usize,
    mut worker: BallWorker,
    input: Receiver<Arc<FrameJob>>,
    stats: StageStats,
    out: SyncSender<ToFusion>,
    depth: Arc<AtomicUsize>,
) -> Result<(), PipelineError> {
    let out = (out, depth);
    while let Ok(job) = input.recv() {
        received(stats.queue());
        let t0 = Instant::now();
        let balls = worker.process(&job.frame)?;
        stats.record(t0.elapsed());
        if !send(&out, ToFusion::Balls { camera, balls }) {
            return Ok(());
        }
    }
    send(&out, ToFusion::Done { camera });
    Ok(())
}

struct FusionLoop<S> {
    fusion: Fusion,
    specs: Vec<CameraSpec>,
    sink: S,
    /// Threads per camera that report to fusion (tags, and balls when enabled).
    inputs: Vec<usize>,
    stats: StageStats,
    e2e: StageStats,
    depth: Arc<AtomicUsize>,
}

/// Per camera: tag results waiting for their balls and vice versa, and finished frames waiting
/// for their moment.
/// A tag result, or an image that produced nothing, in the camera's order.
enum TagItem {
    Frame(Arc<FrameJob>, TagFrame),
    Skip(SkippedFrame),
}

#[derive(Default)]
struct CameraQueues {
    tags: VecDeque<TagItem>,
    balls: VecDeque<Vec<BallReport>>,
    results: VecDeque<(CameraResult, Instant)>,
    done: usize,
}

fn fusion_loop<S: Sink>(
    mut l: FusionLoop<S>,
    input: Receiver<ToFusion>,
) -> Result<S, PipelineError> {
    let mut queues: Vec<CameraQueues> = l.specs.iter().map(|_| CameraQueues::default()).collect();
    while let Ok(msg) = input.recv() {
        received(&l.depth);
        let t0 = Instant::now();
        let camera = match msg {
            ToFusion::Skipped(s) => {
                let camera = s.camera;
                queues[camera].tags.push_back(TagItem::Skip(s));
                camera
            }
            ToFusion::Tags { camera, job, tags } => {
                queues[camera].tags.push_back(TagItem::Frame(job, tags));
                camera
            }
            ToFusion::Balls { camera, balls } => {
                queues[camera].balls.push_back(balls);
                camera
            }
            ToFusion::Done { camera } => {
                queues[camera].done += 1;
                if queues[camera].done == l.inputs[camera] {
                    let states = l.fusion.finish_camera(camera);
                    publish(&mut l, &mut queues, states)?;
                }
                continue;
            }
        };
        // Frames of this camera with both results.
        let with_balls = l.inputs[camera] == 2;
        loop {
            let q = &mut queues[camera];
            if let Some(TagItem::Skip(_)) = q.tags.front()
                && let Some(TagItem::Skip(s)) = q.tags.pop_front()
            {
                let stamp = s.stamp;
                l.sink.handle(SinkEvent::Skipped(s))?;
                let states = l.fusion.skip(camera, stamp);
                publish(&mut l, &mut queues, states)?;
                continue;
            }
            if q.tags.is_empty() || (with_balls && q.balls.is_empty()) {
                break;
            }
            let (Some(TagItem::Frame(job, tags)), balls) =
                (q.tags.pop_front(), q.balls.pop_front())
            else {
                break;
            };
            let balls = balls.unwrap_or_default();
            let spec = &l.specs[camera];
            let stamp = job.frame.stamp;
            let obs =
                crate::camera_observations(camera, stamp, &tags, &balls, &spec.field_from_camera);
            let detections = skytrack_tags::ros::to_detection_array(&tags, stamp, &spec.frame_id);
            q.results.push_back((
                CameraResult {
                    camera,
                    stamp,
                    tag: job.tag,
                    tags,
                    balls,
                    detections,
                },
                job.entered,
            ));
            let late_before = l.fusion.late_dropped();
            let states = match l.fusion.push(obs) {
                Ok(s) => s,
                Err(e) => {
                    warn!(camera = %spec.name, "fusion: {e}; frame dropped");
                    queues[camera].results.pop_back();
                    continue;
                }
            };
            if l.fusion.late_dropped() > late_before {
                queues[camera].results.pop_back();
            }
            publish(&mut l, &mut queues, states)?;
        }
        l.stats.record(t0.elapsed());
    }
    let states = l.fusion.flush();
    publish(&mut l, &mut queues, states)?;
    Ok(l.sink)
}

fn publish<S: Sink>(
    l: &mut FusionLoop<S>,
    queues: &mut [CameraQueues],
    states: Vec<FieldState>,
) -> Result<(), PipelineError> {
    for state in states {
        let mut cameras = Vec::with_capacity(state.cameras.len());
        let mut entered: Option<Instant> = None;
        for &c in &state.cameras {
            if let Some((r, t)) = queues[c].results.pop_front() {
                entered = Some(entered.map_or(t, |e| e.min(t)));
                cameras.push(r);
            }
        }
        let latency = entered.map(|e| e.elapsed()).unwrap_or_default();
        l.e2e.record(latency);
        let out = RuntimeOutput {
            tf: state.to_tf_message(),
            ball_array: state.ball_array(),
            state,
            cameras,
            latency,
        };
        l.sink.handle(SinkEvent::Output(Box::new(out)))?;
    }
    Ok(())
}
