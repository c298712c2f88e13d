//! `skytrack replay` on the [`Runtime`] with the `Block` entry: every image of the bag, in
//! log-time order, through every camera's chain and fusion, into an output MCAP with `/tf`,
//! `/tf_static`, `/detections` and `/balls`, plus the input's ground truth and any kept topics, so
//! an evaluation needs one file.
//!
//! The output is byte-identical for the same input: the stages and fusion are deterministic, and
//! the one thing written from two threads, kept input messages beside the outputs, is ordered by
//! marks: the reader sends each kept message and, before each image, a mark of that image down
//! one channel; the sink, before writing an output, writes the kept messages that came before the
//! mark of the output's (last) image, so their place in the file follows the input, not timing.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use skytrack_bag::{
    BagReader, BagWriter, MessageIter, Payload, RawMessage, TopicInfo, WriterOptions,
};
use skytrack_config::{CameraRef, Config};
use skytrack_msgs::RosMessage;
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use tracing::warn;

use crate::runtime::{ImageMessage, Runtime, RuntimeOptions, Sink, SinkEvent};
use crate::sink::FanOut;
use crate::{EntryPolicy, PipelineError};

pub use skytrack_msgs::frames::topics::{
    BALLS as BALLS_TOPIC, DETECTIONS as DETECTIONS_TOPIC, TF as TF_TOPIC,
    TF_STATIC as TF_STATIC_TOPIC,
};
use skytrack_msgs::frames::topics::{GROUND_TRUTH_TF, GROUND_TRUTH_VISIBILITY};
/// Outputs between two chunk flushes of the output bag.
const FLUSH_EVERY: u64 = 32;
/// Input topics that are always carried into the output when present.
const ALWAYS_KEPT: &[&str] = &[GROUND_TRUTH_TF, GROUND_TRUTH_VISIBILITY];

/// What [`replay`] reads and writes.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The input bag: a rosbag2 directory or a `.mcap` file.
    pub input: PathBuf,
    /// The output: a `.mcap` file, or else a rosbag2 directory that must not exist yet.
    pub output: PathBuf,
    /// Further input topics to copy into the output unchanged.
    pub keep: Vec<String>,
}

/// How far a replay is, handed to its progress callback after each input message.
#[derive(Debug, Clone, Copy)]
pub struct ReplayProgress {
    /// Images written, skipped or unreadable so far.
    pub frames_done: u64,
    /// Images in the input on every camera's raw and compressed topics.
    pub frames_total: u64,
}

/// What a finished replay did, for the summary `skytrack replay` prints.
#[derive(Debug, Clone, Default)]
pub struct ReplaySummary {
    /// Images processed (of all cameras).
    pub frames: u64,
    /// Images that produced nothing: unusable (no calibration, wrong size, undecodable) or
    /// unreadable from the bag.
    pub skipped: u64,
    /// Images dropped at an entry (0 unless the entry policy drops, which replay's does not).
    pub dropped: u64,
    /// Wall time of the whole replay, start-up included, s.
    pub seconds: f64,
    /// Tag observations of every image, robots' tags included.
    pub tag_reports: u64,
    /// Fused robot poses written, summed over the moments.
    pub robot_reports: u64,
    /// Fused balls written, summed over the moments.
    pub ball_reports: u64,
    /// Input messages copied into the output (ground truth and `--keep` topics).
    pub kept_messages: u64,
    /// Robot names and tag frames seen at least once.
    pub tracked: Vec<String>,
    /// The runtime's statistics at the end (per-stage latency, queue use).
    pub stats: crate::StatsSnapshot,
    /// Wall time from the first output to the last: the steady state, without the start-up
    /// (model loading, the first frame's whole-frame searches) that dominates a short bag.
    pub steady_seconds: f64,
    /// Outputs (fused moments) written.
    pub outputs: u64,
}

impl ReplaySummary {
    /// Images per second over the whole replay (0 when no time passed).
    pub fn rate(&self) -> f64 {
        if self.seconds > 0.0 {
            self.frames as f64 / self.seconds
        } else {
            0.0
        }
    }

    /// Moments per second after the first output (`None` with fewer than two outputs).
    pub fn steady_rate(&self) -> Option<f64> {
        (self.outputs >= 2 && self.steady_seconds > 0.0)
            .then(|| (self.outputs - 1) as f64 / self.steady_seconds)
    }
}

/// What the reader hands the writer, in input order.
enum Kept {
    Message {
        topic: String,
        type_name: String,
        schema: String,
        log_time: u64,
        publish_time: u64,
        data: Payload,
    },
    /// The image with this tag (index) comes here in the input.
    Mark { tag: u64, log_time: u64 },
}

struct ReplaySink {
    writer: BagWriter,
    out_path: String,
    kept: Receiver<Kept>,
    /// Marks read but not yet used, by image tag: log time.
    marks: BTreeMap<u64, u64>,
    last_log_time: u64,
    tf_static: skytrack_msgs::tf2_msgs::TFMessage,
    wrote_static: bool,
    outputs: u64,
    done: Arc<AtomicU64>,
    summary: ReplaySummary,
    last_skip_reason: String,
    first_output: Option<Instant>,
    /// Further sinks (a view, a socket), handed every event before the bag gets it.
    extra: FanOut,
}

impl ReplaySink {
    fn out_err(&self) -> impl Fn(skytrack_bag::BagError) -> PipelineError + '_ {
        |source| PipelineError::Output {
            path: self.out_path.clone(),
            source,
        }
    }

    /// Writes kept messages up to the mark of `tag` (all of them for `None`); its log time.
    fn drain_to(&mut self, tag: Option<u64>) -> Result<u64, PipelineError> {
        if let Some(t) = tag
            && let Some(&log_time) = self.marks.get(&t)
        {
            self.marks = self.marks.split_off(&(t + 1));
            self.last_log_time = log_time;
            return Ok(log_time);
        }
        while let Ok(item) = self.kept.recv() {
            match item {
                Kept::Mark { tag: t, log_time } => {
                    if Some(t) == tag {
                        self.marks = self.marks.split_off(&(t + 1));
                        self.last_log_time = log_time;
                        return Ok(log_time);
                    }
                    self.marks.insert(t, log_time);
                }
                Kept::Message {
                    topic,
                    type_name,
                    schema,
                    log_time,
                    publish_time,
                    data,
                } => {
                    self.writer
                        .write_raw_with_times(
                            &topic,
                            &type_name,
                            &schema,
                            log_time,
                            publish_time,
                            &data,
                        )
                        .map_err(self.out_err())?;
                    self.summary.kept_messages += 1;
                }
            }
        }
        Ok(self.last_log_time)
    }

    /// After the last output: the kept messages after the last image, then the file's end.
    fn finish(mut self) -> Result<(ReplaySummary, String), PipelineError> {
        self.drain_to(None)?;
        let out_path = self.out_path.clone();
        self.writer
            .finish()
            .map_err(|source| PipelineError::Output {
                path: out_path,
                source,
            })?;
        Ok((self.summary, self.last_skip_reason))
    }
}

impl Sink for ReplaySink {
    fn handle(&mut self, event: SinkEvent) -> Result<(), PipelineError> {
        if !self.extra.is_empty() {
            self.extra.handle(event.clone())?;
        }
        let out = match event {
            SinkEvent::Skipped(s) => {
                warn!(
                    "skipping image on {} at stamp {:.9}: {}",
                    s.topic,
                    s.stamp.as_secs_f64(),
                    s.reason
                );
                self.summary.skipped += 1;
                self.last_skip_reason = s.reason;
                self.done.fetch_add(1, Ordering::Relaxed);
                return Ok(());
            }
            SinkEvent::Output(out) => out,
        };
        let now = Instant::now();
        let first = *self.first_output.get_or_insert(now);
        self.summary.steady_seconds = (now - first).as_secs_f64();
        self.summary.outputs += 1;
        let tag = out.cameras.iter().map(|c| c.tag).max();
        let log_time = self.drain_to(tag)?;
        if !self.wrote_static {
            let mut tf_static = std::mem::take(&mut self.tf_static);
            for t in &mut tf_static.transforms {
                t.header.stamp = out.state.stamp;
            }
            self.writer
                .write(TF_STATIC_TOPIC, log_time, &tf_static)
                .map_err(self.out_err())?;
            self.wrote_static = true;
        }
        for t in &out.tf.transforms {
            if !self.summary.tracked.contains(&t.child_frame_id) {
                self.summary.tracked.push(t.child_frame_id.clone());
            }
        }
        let s = &mut self.summary;
        s.robot_reports += out.state.robots.len() as u64;
        s.tag_reports += out
            .cameras
            .iter()
            .map(|c| c.tags.observations.len() as u64)
            .sum::<u64>();
        s.ball_reports += out.state.balls.len() as u64;
        s.frames += out.cameras.len() as u64;
        self.writer
            .write(TF_TOPIC, log_time, &out.tf)
            .map_err(self.out_err())?;
        for c in &out.cameras {
            self.writer
                .write(DETECTIONS_TOPIC, log_time, &c.detections)
                .map_err(self.out_err())?;
        }
        self.writer
            .write(BALLS_TOPIC, log_time, &out.ball_array)
            .map_err(self.out_err())?;
        self.outputs += 1;
        if self.outputs.is_multiple_of(FLUSH_EVERY) {
            self.writer.flush().map_err(self.out_err())?;
        }
        self.done
            .fetch_add(out.cameras.len() as u64, Ordering::Relaxed);
        Ok(())
    }
}

/// Processes every image of the input in log-time order and writes the outputs.
pub fn replay(
    config: &Config,
    options: &ReplayOptions,
    progress: impl FnMut(ReplayProgress),
) -> Result<ReplaySummary, PipelineError> {
    replay_with_sinks(config, options, progress, FanOut::new())
}

/// [`replay`], with every output also handed to `extra` (on the fusion thread, before the bag
/// writer: wrap a slow consumer in [`crate::NonBlocking`]). An error of `extra` ends the replay.
pub fn replay_with_sinks(
    config: &Config,
    options: &ReplayOptions,
    mut progress: impl FnMut(ReplayProgress),
    extra: FanOut,
) -> Result<ReplaySummary, PipelineError> {
    let in_path = options.input.display().to_string();
    let out_path = options.output.display().to_string();
    let input = BagReader::open(&options.input).map_err(|source| PipelineError::Input {
        path: in_path.clone(),
        source,
    })?;
    let topics = input.topics();
    let cameras = config.camera_list();
    let frames_total = count_frames(&in_path, &topics, &cameras)?;
    let kept = kept_topics(&topics, &options.keep);
    let routes = routes_of(&cameras);
    let mut wanted: Vec<&str> = routes.iter().map(|r| r.0.as_str()).collect();
    wanted.extend(kept.iter().map(String::as_str));
    wanted.retain(|w| topics.iter().any(|t| t.name == *w));

    let (sink, kept_tx, done) = create_sink(config, options, out_path, extra)?;
    let start = Instant::now();
    let runtime = Runtime::start(config, RuntimeOptions::new(EntryPolicy::Block), sink)?;
    let messages = input
        .messages(Some(&wanted))
        .map_err(|source| PipelineError::Input {
            path: in_path.clone(),
            source,
        })?;
    let feed = Feed {
        runtime: &runtime,
        input: &input,
        routes: &routes,
        kept: kept_tx,
        tag: 0,
        unreadable: 0,
        last_unreadable: String::new(),
    };
    let (pushed, unreadable, last_unreadable) = feed.run(messages, &in_path, |frames_done| {
        progress(ReplayProgress {
            frames_done: done.load(Ordering::Relaxed) + frames_done,
            frames_total,
        })
    });
    let (sink, stats) = runtime.finish()?;
    pushed?;
    let (mut summary, last_skip_reason) = sink.finish()?;
    summary.skipped += unreadable;
    summary.seconds = start.elapsed().as_secs_f64();
    summary.dropped = stats.drops();
    summary.stats = stats;
    summary.tracked.sort();
    progress(ReplayProgress {
        frames_done: summary.frames + summary.skipped,
        frames_total,
    });
    if summary.frames == 0 {
        return Err(PipelineError::NothingProcessed {
            path: in_path,
            skipped: summary.skipped,
            reason: if last_skip_reason.is_empty() {
                last_unreadable
            } else {
                last_skip_reason
            },
        });
    }
    Ok(summary)
}

/// The images of every camera in the input (the progress total); none at all is an error that
/// names what the input does have, since that is usually a topic name mismatch.
fn count_frames(
    in_path: &str,
    topics: &[TopicInfo],
    cameras: &[CameraRef<'_>],
) -> Result<u64, PipelineError> {
    let count = |name: &str| -> u64 {
        topics
            .iter()
            .filter(|t| t.name == name)
            .map(|t| t.message_count)
            .sum()
    };
    let mut frames_total = 0;
    for c in cameras {
        let n = count(&c.config.image_topic) + count(&c.config.compressed_topic());
        if n == 0 && cameras.len() > 1 {
            warn!(
                "input {in_path} has no images of camera {} on {}",
                c.name, c.config.image_topic
            );
        }
        frames_total += n;
    }
    if frames_total == 0 {
        return Err(PipelineError::NoImages {
            path: in_path.to_string(),
            image_topic: cameras
                .iter()
                .map(|c| c.config.image_topic.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            compressed_topic: cameras
                .iter()
                .map(|c| c.config.compressed_topic())
                .collect::<Vec<_>>()
                .join(", "),
            topics: topics
                .iter()
                .map(|t| format!("{} ({})", t.name, t.type_name))
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    Ok(frames_total)
}

/// The input topics copied into the output: the ground truth when present, then `--keep`'s in
/// its order (a `--keep` topic the input lacks is warned about, not an error).
fn kept_topics(topics: &[TopicInfo], keep: &[String]) -> Vec<String> {
    let mut kept: Vec<String> = ALWAYS_KEPT
        .iter()
        .filter(|k| topics.iter().any(|t| t.name == **k))
        .map(|k| k.to_string())
        .collect();
    for k in keep {
        if !topics.iter().any(|t| &t.name == k) {
            warn!("--keep {k}: the input has no such topic");
        } else if !kept.contains(k) {
            kept.push(k.clone());
        }
    }
    kept
}

/// (topic, camera, what): 0 image, 1 compressed, 2 camera_info.
type Route = (String, usize, u8);

fn routes_of(cameras: &[CameraRef<'_>]) -> Vec<Route> {
    let mut routes: Vec<Route> = Vec::new();
    for (i, c) in cameras.iter().enumerate() {
        routes.push((c.config.image_topic.clone(), i, 0));
        routes.push((c.config.compressed_topic(), i, 1));
        routes.push((c.config.info_topic.clone(), i, 2));
    }
    routes
}

/// The output bag's sink, with the reader's end of its kept-message channel and the count of
/// images it has written (for progress).
fn create_sink(
    config: &Config,
    options: &ReplayOptions,
    out_path: String,
    extra: FanOut,
) -> Result<(ReplaySink, Sender<Kept>, Arc<AtomicU64>), PipelineError> {
    // Chunks are closed every FLUSH_EVERY outputs, never by wall time, so the file's bytes do
    // not depend on how fast the machine is (a killed replay still keeps all but the last few).
    let writer_options = WriterOptions {
        flush_interval: Duration::from_secs(24 * 3600),
        ..WriterOptions::default()
    };
    let writer = BagWriter::create(&options.output, writer_options).map_err(|source| {
        PipelineError::Output {
            path: out_path.clone(),
            source,
        }
    })?;
    let (kept_tx, kept_rx) = channel::<Kept>();
    let done = Arc::new(AtomicU64::new(0));
    let sink = ReplaySink {
        writer,
        out_path,
        kept: kept_rx,
        marks: BTreeMap::new(),
        last_log_time: 0,
        tf_static: crate::runtime::tf_static(config, Default::default()),
        wrote_static: false,
        outputs: 0,
        done: done.clone(),
        summary: ReplaySummary::default(),
        last_skip_reason: String::new(),
        first_output: None,
        extra,
    };
    Ok((sink, kept_tx, done))
}

/// The reading side of a replay: hands each input message to the runtime (images, calibration)
/// or down the kept channel (everything else), on the caller's thread.
struct Feed<'a> {
    runtime: &'a Runtime<ReplaySink>,
    input: &'a BagReader,
    routes: &'a [Route],
    /// Dropped when the input ends, so the sink learns there are no more kept messages.
    kept: Sender<Kept>,
    /// The next image's index.
    tag: u64,
    unreadable: u64,
    last_unreadable: String,
}

impl Feed<'_> {
    /// Reads to the end of the input or the first push the runtime refuses; `progress` gets the
    /// unreadable images so far after each message. Returns that refusal (if any), the
    /// unreadable images and the last one's reason.
    fn run(
        mut self,
        messages: MessageIter,
        in_path: &str,
        mut progress: impl FnMut(u64),
    ) -> (Result<(), PipelineError>, u64, String) {
        let mut pushed = Ok(());
        for message in messages {
            let message = match message {
                Ok(m) => m,
                Err(e) => {
                    // A damaged tail: what was read and written so far stays valid.
                    warn!("input {in_path}: {e}; stopping here, output keeps everything before");
                    break;
                }
            };
            if let Err(e) = self.push(message) {
                pushed = Err(e);
                break;
            }
            progress(self.unreadable);
        }
        (pushed, self.unreadable, self.last_unreadable)
    }

    fn push(&mut self, message: RawMessage) -> Result<(), PipelineError> {
        let route = self.routes.iter().find(|r| r.0 == message.topic);
        match route {
            Some(&(_, camera, 2)) => match message.decode::<CameraInfo>() {
                Ok(info) => self.runtime.push_camera_info(camera, info),
                Err(e) => {
                    warn!("skipping CameraInfo on {}: {e}", message.topic);
                    Ok(())
                }
            },
            Some(&(_, camera, kind)) => self.push_image(camera, kind, message),
            None => {
                self.keep(message);
                Ok(())
            }
        }
    }

    /// An undecodable image is counted and skipped (it has no stamp to report it under).
    fn push_image(
        &mut self,
        camera: usize,
        kind: u8,
        message: RawMessage,
    ) -> Result<(), PipelineError> {
        let decoded =
            if kind == 1 || message.type_name == <CompressedImage as RosMessage>::TYPE_NAME {
                message
                    .decode::<CompressedImage>()
                    .map(ImageMessage::Compressed)
            } else {
                message.decode::<Image>().map(ImageMessage::Raw)
            };
        match decoded {
            Ok(image) => {
                let _ = self.kept.send(Kept::Mark {
                    tag: self.tag,
                    log_time: message.log_time,
                });
                let r = self.runtime.push_image(camera, image, self.tag);
                self.tag += 1;
                r
            }
            Err(e) => {
                warn!(
                    "skipping image on {} at log time {}: {e}",
                    message.topic, message.log_time
                );
                self.unreadable += 1;
                self.last_unreadable = e.to_string();
                Ok(())
            }
        }
    }

    /// The input's own schema text when it has one, so the copy reads like the original.
    fn keep(&self, message: RawMessage) {
        let schema = match self.input.schema_text(&message.type_name) {
            Some(text) if !text.is_empty() => text.to_string(),
            _ => skytrack_msgs::known_schema(&message.type_name).unwrap_or_default(),
        };
        let _ = self.kept.send(Kept::Message {
            topic: message.topic.clone(),
            type_name: message.type_name.clone(),
            schema,
            log_time: message.log_time,
            publish_time: message.publish_time,
            data: message.data,
        });
    }
}
