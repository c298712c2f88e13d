//! The ball stage: whole-frame search at a low rate (shrunk) on a worker thread, tracked crops at
//! full resolution every frame on the caller's thread, placement on the field, size check,
//! tracking.
//!
//! The whole-frame pass is slow (about 10 frame periods at 36 frames/s on one core), so it runs on
//! a worker thread that owns its own ONNX Runtime session. It is started at frame k and its
//! proposals are used at frame k + lag, a fixed number of frames later; the caller blocks there if
//! it is not done yet. So the output depends only on the input frames, never on the machine's
//! load: replay is deterministic. Proposals are `lag` frames old when they arrive, so a new ball
//! is first followed through the frames kept since then (full-resolution crops, a few ms each)
//! to where it is now.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Instant;

use nalgebra::{Isometry3, Matrix2, Matrix3, Point2, Point3, Vector2, Vector3};
use skytrack_camera::CameraModel;
use skytrack_image::Image8;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::geometry_msgs::{
    Quaternion, Transform, TransformStamped, Vector3 as RosVector3,
};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;

use crate::BallError;
use crate::detector::{BallDetector, DecodeOptions, Detection, Region, nms};
use crate::placement::{place_ball, silhouette_box};
use crate::refine::refine_centre;
use crate::tracker::{Measurement, Tracker, TrackerOptions};

#[derive(Debug, Clone, PartialEq)]
pub struct BallStageConfig {
    /// Ball radius, m (the contract's `balls.radius`).
    pub radius: f64,
    /// ONNX model; its contract is the `.json` next to it.
    pub model: PathBuf,
    /// Whole-frame search every this many frames (1 = every frame).
    pub full_frame_interval: u32,
    /// Frames from the start of a whole-frame pass (on the worker thread) to the frame that uses
    /// its proposals; 0 runs it inline. Capped at `full_frame_interval` (one pass in flight).
    /// The first frame always waits for its own pass.
    pub full_frame_lag: u32,
    /// The whole frame is shrunk by this integer factor for the search.
    pub full_frame_shrink: u32,
    /// When a whole-frame pass's proposals are used: a fixed `full_frame_lag` (replay) or as
    /// soon as the pass is done (live).
    pub full_frame_timing: FullFrameTiming,
    /// Side of the full-resolution crops searched around tracked and proposed balls, px.
    pub crop_size: u32,
    pub score_threshold: f32,
    /// A box within one ball diameter of where a track predicts its ball, or of a whole-frame
    /// proposal, is kept from this lower score (hysteresis: a blurred or partly hidden ball
    /// already tracked stays tracked; a proposal already passed `score_threshold` once).
    pub track_score_threshold: f32,
    /// Whole-frame boxes from this score on are proposals. The shrunk pass sees a ball at a
    /// fraction of its pixels and scores a plain one near `score_threshold` at times, so one
    /// below that threshold only earns a full-resolution crop, where it must reach
    /// `score_threshold` like any new ball (the hysteresis above is not granted to it).
    pub proposal_score_threshold: f32,
    /// Flat-disc check: a box whose inner brightness varies less than this (standard deviation
    /// over mean) and whose rim is no darker than `flat_min_rim_ratio` of its centre is a flat
    /// disc or sticker, not a ball (a lit sphere darkens toward its rim and a patterned ball
    /// varies). 0 turns the check off.
    pub flat_max_contrast: f64,
    pub flat_min_rim_ratio: f64,
    /// Move each box centre to the centre of the ball's outline where the outline is clean
    /// (see [`crate::refine`]).
    pub refine_centre: bool,
    /// At most this many balls are reported (the most confident).
    pub max_balls: usize,
    /// Boxes whose size differs from a ball's expected projected size at that place by more
    /// than this factor are rejected (flat discs, robots' feet seen at the wrong scale).
    pub size_tolerance: f64,
    /// ONNX Runtime threads of each session (the caller's and the worker's).
    pub threads: usize,
    pub tracker: TrackerOptions,
    /// Frames a dropped track's last place is still searched by a full-resolution crop (a ball
    /// hidden under a robot for more than `tracker.max_missed` frames is then found again the
    /// frame it re-emerges, not at the next whole-frame pass, up to interval + lag frames
    /// later). Nothing is reported from the memory itself; a box found there must reach
    /// `score_threshold` like any new ball. 0 turns it off.
    pub lost_search_frames: u32,
}

impl BallStageConfig {
    pub fn new(radius: f64, model: PathBuf) -> Self {
        Self {
            radius,
            model,
            full_frame_interval: 8,
            full_frame_lag: 8,
            full_frame_shrink: 2,
            full_frame_timing: FullFrameTiming::FixedLag,
            crop_size: 128,
            score_threshold: 0.35,
            track_score_threshold: 0.2,
            proposal_score_threshold: 0.2,
            flat_max_contrast: 0.1,
            flat_min_rim_ratio: 0.9,
            refine_centre: true,
            max_balls: 8,
            size_tolerance: 1.35,
            threads: 1,
            tracker: TrackerOptions::default(),
            lost_search_frames: 72,
        }
    }

    fn interval(&self) -> u64 {
        self.full_frame_interval.max(1) as u64
    }

    fn lag(&self) -> u64 {
        (self.full_frame_lag as u64).min(self.interval())
    }

    /// Frames kept for following proposals: the lag with a fixed lag; with
    /// [`FullFrameTiming::WhenReady`] those since the pass in flight started, at most one
    /// interval, so a live run holds no more frames than a replay (a pass later than that is
    /// followed from the oldest kept frame).
    fn max_kept(&self) -> usize {
        match self.full_frame_timing {
            FullFrameTiming::FixedLag => self.lag() as usize,
            FullFrameTiming::WhenReady => self.interval() as usize,
        }
    }
}

/// When the whole-frame pass's proposals are used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FullFrameTiming {
    /// Exactly `full_frame_lag` frames after the pass's frame, waiting for it if needed (the
    /// first frame waits for its own pass): the output depends only on the frames (replay).
    #[default]
    FixedLag,
    /// In the first frame after the pass is done, never waiting after the first frame (which has
    /// nothing else to go on, so a live run starts exactly like a replay); the worker thread runs
    /// at a lower OS priority (nice +10) after that first pass, so on a busy machine the per-frame
    /// crops of this and every other stage come first and the passes fill the idle time; a new
    /// pass starts when the last one is used and `full_frame_interval` frames have passed (live).
    WhenReady,
}

/// The bundled model: `models/ball.onnx` found next to the executable or above it, or in the
/// source tree this crate was built from.
pub fn default_model_path() -> PathBuf {
    let rel = std::path::Path::new("models").join("ball.onnx");
    let starts = std::env::current_exe()
        .ok()
        .into_iter()
        .chain(std::env::current_dir().ok());
    for start in starts {
        for dir in start.ancestors() {
            let p = dir.join(&rel);
            if p.is_file() {
                return p;
            }
        }
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

/// One ball measured in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct BallReport {
    /// The `n` of `ball_<n>`.
    pub number: u32,
    pub position_in_field: Vector3<f64>,
    pub covariance: Matrix3<f64>,
    pub confidence: f32,
    pub detection: Detection,
}

impl BallReport {
    pub fn frame_name(&self) -> String {
        format!("ball_{}", self.number)
    }
}

/// Timings of the last `process` call.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimings {
    /// The worker's time for the whole-frame pass whose proposals this frame used.
    pub full_frame_ms: Option<f64>,
    /// Time this frame's caller waited for that pass (0 when it was done in time).
    pub full_frame_wait_ms: f64,
    pub crop_ms: f64,
    /// Crops run on this frame (tracked, proposed, and second crops for cut boxes).
    pub crops: usize,
    /// Crops run on kept earlier frames to follow newly proposed balls to this frame.
    pub catch_up_crops: usize,
    /// The caller's time in `process`.
    pub total_ms: f64,
}

struct FullFrameJob {
    frame: u64,
    image: Image8,
}

struct FullFrameResult {
    frame: u64,
    detections: Result<Vec<Detection>, BallError>,
    ms: f64,
}

/// The whole-frame pass's thread with its own ONNX Runtime session.
struct FullFrameWorker {
    jobs: Option<mpsc::Sender<FullFrameJob>>,
    results: mpsc::Receiver<FullFrameResult>,
    handle: Option<JoinHandle<()>>,
}

impl FullFrameWorker {
    fn start(
        mut detector: BallDetector,
        shrink: u32,
        options: DecodeOptions,
        background: bool,
    ) -> Result<Self, BallError> {
        let (jobs, job_rx) = mpsc::channel::<FullFrameJob>();
        let (result_tx, results) = mpsc::channel();
        let handle = std::thread::Builder::new()
            .name("balls-full".into())
            .spawn(move || {
                for (k, job) in job_rx.into_iter().enumerate() {
                    // The first pass is waited for (frame 0): it runs at normal priority, or a
                    // busy machine would stall the first frame for seconds.
                    if background && k == 1 {
                        lower_this_threads_priority();
                    }
                    let t = Instant::now();
                    let region = Region::whole(&job.image, shrink);
                    let detections = detector.detect(&job.image, region, &options);
                    let result = FullFrameResult {
                        frame: job.frame,
                        detections,
                        ms: t.elapsed().as_secs_f64() * 1e3,
                    };
                    if result_tx.send(result).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| BallError::Runtime(format!("cannot start the whole-frame thread: {e}")))?;
        Ok(Self {
            jobs: Some(jobs),
            results,
            handle: Some(handle),
        })
    }

    fn submit(&self, frame: u64, image: &Image8) -> Result<(), BallError> {
        self.jobs
            .as_ref()
            .and_then(|j| {
                j.send(FullFrameJob {
                    frame,
                    image: image.clone(),
                })
                .ok()
            })
            .ok_or_else(|| BallError::Runtime("the whole-frame thread has stopped".into()))
    }

    /// The pass in flight if it is done.
    fn poll(&self) -> Result<Option<FullFrameResult>, BallError> {
        match self.results.try_recv() {
            Ok(r) => Ok(Some(r)),
            Err(mpsc::TryRecvError::Empty) => Ok(None),
            Err(mpsc::TryRecvError::Disconnected) => Err(BallError::Runtime(
                "the whole-frame thread has stopped".into(),
            )),
        }
    }

    /// Blocks until the pass started at `frame` is done.
    fn wait(&self, frame: u64) -> Result<FullFrameResult, BallError> {
        let result = self
            .results
            .recv()
            .map_err(|_| BallError::Runtime("the whole-frame thread has stopped".into()))?;
        if result.frame != frame {
            return Err(BallError::Runtime(format!(
                "whole-frame pass of frame {} arrived when frame {frame} was due",
                result.frame
            )));
        }
        Ok(result)
    }
}

/// nice +10 for the calling thread only (on Linux the nice value is per thread). Failing to lower
/// one's own priority changes only speed, so it is logged, not returned.
fn lower_this_threads_priority() {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: plain system calls on the calling thread's id, no memory is passed.
        let rc = unsafe {
            let tid = libc::gettid();
            libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, 10)
        };
        if rc != 0 {
            tracing::warn!(
                "cannot lower the whole-frame thread's priority: {}",
                std::io::Error::last_os_error()
            );
        }
    }
}

impl Drop for FullFrameWorker {
    fn drop(&mut self) {
        // Closing the job channel ends the thread's loop.
        self.jobs = None;
        if let Some(h) = self.handle.take()
            && h.join().is_err()
        {
            tracing::error!("the whole-frame thread panicked");
        }
    }
}

/// Where a dropped track's ball was last thought to be (see
/// [`BallStageConfig::lost_search_frames`]).
struct LostBall {
    position: Vector2<f64>,
    /// The first frame it is no longer searched in.
    until: u64,
}

/// A frame kept for following newly proposed balls: image, stamp and the centres of the balls
/// found in it.
struct KeptFrame {
    frame: u64,
    image: Image8,
    found: Vec<Point2<f64>>,
}

pub struct BallStage {
    config: BallStageConfig,
    detector: BallDetector,
    worker: FullFrameWorker,
    camera: CameraModel,
    field_from_camera: Isometry3<f64>,
    tracker: Tracker,
    /// Frames processed so far (the index of the next one).
    frame: u64,
    /// The whole-frame pass in flight: (started at, due at).
    pending: Option<(u64, u64)>,
    /// The frame the last whole-frame pass started at (WhenReady).
    last_submitted: Option<u64>,
    /// The last `lag` frames, oldest first.
    kept: VecDeque<KeptFrame>,
    /// Proposals below `score_threshold` followed into the current frame (see
    /// [`BallStageConfig::proposal_score_threshold`]), searched by this frame's crops.
    weak: Vec<Point2<f64>>,
    lost: Vec<LostBall>,
    timings: StageTimings,
}

impl BallStage {
    pub fn new(
        config: BallStageConfig,
        camera: &CameraModel,
        field_from_camera: Isometry3<f64>,
    ) -> Result<Self, BallError> {
        if !config.radius.is_finite() || config.radius <= 0.0 {
            return Err(BallError::Config(format!(
                "balls.radius {} must be positive",
                config.radius
            )));
        }
        if config.crop_size < 16 {
            return Err(BallError::Config(format!(
                "ball crop size {} px is below 16",
                config.crop_size
            )));
        }
        let detector = BallDetector::load(&config.model, config.threads)?;
        let worker = FullFrameWorker::start(
            BallDetector::load(&config.model, config.threads)?,
            config.full_frame_shrink.max(1),
            Self::full_frame_options(&config),
            config.full_frame_timing == FullFrameTiming::WhenReady,
        )?;
        Ok(Self {
            tracker: Tracker::new(config.tracker.clone()),
            config,
            detector,
            worker,
            camera: camera.clone(),
            field_from_camera,
            frame: 0,
            pending: None,
            last_submitted: None,
            kept: VecDeque::new(),
            weak: Vec::new(),
            lost: Vec::new(),
            timings: StageTimings::default(),
        })
    }

    /// Decoding for the caller's crops: down to the tracked-ball threshold.
    fn decode_options(config: &BallStageConfig) -> DecodeOptions {
        DecodeOptions {
            score_threshold: config.score_threshold.min(config.track_score_threshold),
            ..Self::full_frame_options(config)
        }
    }

    /// Decoding for the whole-frame pass: proposals, confirmed at full resolution below the full
    /// threshold.
    fn full_frame_options(config: &BallStageConfig) -> DecodeOptions {
        DecodeOptions {
            score_threshold: config.score_threshold.min(config.proposal_score_threshold),
            nms_iou: 0.3,
            max_detections: config.max_balls * 2,
        }
    }

    pub fn timings(&self) -> StageTimings {
        self.timings
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    pub fn config(&self) -> &BallStageConfig {
        &self.config
    }

    fn project_field(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        let c = self.field_from_camera.inverse() * Point3::from(*p);
        self.camera.project(&c.coords)
    }

    /// Waits for the pass started at `started` and turns its detections into crop centres for
    /// the current frame: balls already found in that frame are left to their tracks, new ones
    /// are followed through the kept frames since then.
    fn consume_full_frame(
        &mut self,
        started: u64,
        centres: &mut Vec<Point2<f64>>,
        timings: &mut StageTimings,
    ) -> Result<(), BallError> {
        let t = Instant::now();
        let result = self.worker.wait(started)?;
        timings.full_frame_wait_ms += t.elapsed().as_secs_f64() * 1e3;
        self.use_full_frame(result, centres, timings)
    }

    /// Follows the new balls a finished whole-frame pass proposes into the current frame.
    fn use_full_frame(
        &mut self,
        result: FullFrameResult,
        centres: &mut Vec<Point2<f64>>,
        timings: &mut StageTimings,
    ) -> Result<(), BallError> {
        let started = result.frame;
        timings.full_frame_ms = Some(result.ms);
        let detections = result.detections?;
        let margin = self.config.crop_size as f64 / 4.0;
        let then = self.kept.iter().find(|k| k.frame == started);
        let known: Vec<Point2<f64>> = then.map(|k| k.found.clone()).unwrap_or_default();
        // A proposal that looks flat in its own frame is a disc: not worth following.
        let flat: Vec<bool> = detections
            .iter()
            .map(|d| then.is_some_and(|k| self.looks_flat(&k.image, d)))
            .collect();
        for (d, flat) in detections.into_iter().zip(flat) {
            let p = Point2::new(d.cx, d.cy);
            if flat || known.iter().any(|c| (c - p).norm() <= margin) {
                continue;
            }
            let Some(now) = self.follow(started, p, timings)? else {
                continue;
            };
            if centres
                .iter()
                .chain(&self.weak)
                .all(|c| (c - now).norm() > margin)
            {
                if d.score < self.config.score_threshold {
                    self.weak.push(now);
                } else {
                    centres.push(now);
                }
            }
        }
        Ok(())
    }

    /// Follows a ball seen at `p` in frame `from` through the kept frames after it (crops around
    /// the position predicted from the last two finds) and predicts it into the current frame;
    /// `None` when it is lost on the way.
    fn follow(
        &mut self,
        from: u64,
        p: Point2<f64>,
        timings: &mut StageTimings,
    ) -> Result<Option<Point2<f64>>, BallError> {
        let options = Self::decode_options(&self.config);
        let side = self.config.crop_size;
        let (mut pos, mut vel) = (p, Vector2::zeros());
        let mut missed = 0u32;
        for k in self.kept.iter().filter(|k| k.frame > from) {
            let predicted = pos + vel;
            let region = Region::around(&k.image, predicted.x, predicted.y, side);
            timings.catch_up_crops += 1;
            let found = self.detector.detect(&k.image, region, &options)?;
            let nearest = found
                .iter()
                .map(|d| Point2::new(d.cx, d.cy))
                .min_by(|a, b| (a - predicted).norm().total_cmp(&(b - predicted).norm()));
            match nearest {
                Some(q) if (q - predicted).norm() <= side as f64 / 2.0 => {
                    vel = (q - pos) / (missed + 1) as f64;
                    pos = q;
                    missed = 0;
                }
                _ => {
                    missed += 1;
                    if missed > 2 {
                        return Ok(None);
                    }
                    pos = predicted;
                }
            }
        }
        Ok(Some(pos + vel))
    }

    /// The flat-disc check (see [`BallStageConfig::flat_max_contrast`]).
    fn looks_flat(&self, image: &Image8, d: &Detection) -> bool {
        self.config.flat_max_contrast > 0.0
            && shading(image, d).is_some_and(|(contrast, rim_ratio)| {
                contrast < self.config.flat_max_contrast
                    && rim_ratio > self.config.flat_min_rim_ratio
            })
    }

    /// Processes one BGR image taken at `stamp_ns`.
    pub fn process(&mut self, image: &Image8, stamp_ns: u64) -> Result<Vec<BallReport>, BallError> {
        let start = Instant::now();
        if image.width() != self.camera.width() || image.height() != self.camera.height() {
            return Err(BallError::Input(format!(
                "image {}x{} does not match the camera model's {}x{}",
                image.width(),
                image.height(),
                self.camera.width(),
                self.camera.height()
            )));
        }
        if image.channels() != 3 {
            return Err(BallError::Input(format!(
                "ball stage needs a 3-channel BGR image, got {} channels",
                image.channels()
            )));
        }
        let frame = self.frame;
        self.frame += 1;
        let mut timings = StageTimings::default();
        let options = Self::decode_options(&self.config);
        self.tracker.predict(stamp_ns);
        let r = self.config.radius;
        // Crop centres: predicted tracks, then whole-frame proposals not already covered. Both
        // are evidence of a ball there, so a box near one is kept from the lower threshold.
        let mut centres: Vec<Point2<f64>> = self
            .tracker
            .tracks()
            .iter()
            .filter_map(|t| self.project_field(&Vector3::new(t.state[0], t.state[1], r)))
            .collect();
        if self.config.full_frame_timing == FullFrameTiming::WhenReady {
            if self.pending.is_some()
                && let Some(result) = self.worker.poll()?
            {
                self.pending = None;
                self.use_full_frame(result, &mut centres, &mut timings)?;
            }
            let due = self
                .last_submitted
                .is_none_or(|f| frame - f >= self.config.interval());
            if due && self.pending.is_none() {
                self.worker.submit(frame, image)?;
                self.last_submitted = Some(frame);
                if frame == 0 {
                    self.consume_full_frame(frame, &mut centres, &mut timings)?;
                } else {
                    self.pending = Some((frame, frame));
                }
            }
        } else if let Some((started, due)) = self.pending
            && due == frame
        {
            self.pending = None;
            self.consume_full_frame(started, &mut centres, &mut timings)?;
        }
        if self.config.full_frame_timing == FullFrameTiming::FixedLag
            && frame.is_multiple_of(self.config.interval())
            && self.pending.is_none()
        {
            self.worker.submit(frame, image)?;
            // The first frame has nothing else to go on.
            let lag = if frame == 0 { 0 } else { self.config.lag() };
            if lag == 0 {
                self.consume_full_frame(frame, &mut centres, &mut timings)?;
            } else {
                self.pending = Some((frame, frame + lag));
            }
        }
        let t = Instant::now();
        // Weak proposals get crops, not the tracks' lower threshold.
        let weak = std::mem::take(&mut self.weak);
        // Lost balls get crops too, on the same terms as weak proposals.
        self.lost.retain(|l| frame < l.until);
        let lost: Vec<Point2<f64>> = self
            .lost
            .iter()
            .filter_map(|l| self.project_field(&Vector3::new(l.position.x, l.position.y, r)))
            .collect();
        let searched: Vec<Point2<f64>> =
            centres.iter().chain(&weak).chain(&lost).copied().collect();
        let (detections, crops) = self.search_crops(image, &searched, &options)?;
        timings.crops = crops;
        let detections = nms(detections, 0.3, self.config.max_balls * 2);
        timings.crop_ms = t.elapsed().as_secs_f64() * 1e3;
        let mut placed = Vec::new();
        for d in detections {
            let near_track = || {
                let gate = d.width.max(d.height);
                centres
                    .iter()
                    .any(|c| (c - Point2::new(d.cx, d.cy)).norm() <= gate)
            };
            if d.score < self.config.score_threshold && !near_track() {
                continue;
            }
            if self.looks_flat(image, &d) {
                tracing::debug!(
                    x = d.cx,
                    y = d.cy,
                    "ball box rejected: evenly lit like a flat disc"
                );
                continue;
            }
            let size = (d.width + d.height) / 2.0;
            let sigma = 0.25 + 0.02 * size;
            let Some(p) = place_ball(
                &self.camera,
                &self.field_from_camera,
                &Point2::new(d.cx, d.cy),
                r,
                sigma,
            ) else {
                continue;
            };
            // A ball cut by the image edge has a smaller box; judge it on its longer side.
            let seen = d.width.max(d.height);
            let ratio = seen / p.expected_size_px;
            let tol = self.config.size_tolerance;
            if ratio.is_nan() || ratio > tol || ratio < 1.0 / tol {
                tracing::debug!(
                    x = d.cx,
                    y = d.cy,
                    size = seen,
                    expected = p.expected_size_px,
                    "ball box rejected: size disagrees with a ball at that place"
                );
                continue;
            }
            // The outline's centre, where it is clean, beats the head's box centre.
            let refined = self
                .config
                .refine_centre
                .then(|| refine_centre(image, Point2::new(d.cx, d.cy), &p.silhouette_shape))
                .flatten()
                .and_then(|c| {
                    let q = place_ball(&self.camera, &self.field_from_camera, &c, r, 0.15)?;
                    Some((c, q))
                });
            match refined {
                Some((c, q)) => placed.push((
                    Detection {
                        cx: c.x,
                        cy: c.y,
                        ..d
                    },
                    q,
                    true,
                )),
                None => placed.push((d, p, false)),
            }
        }
        let measurements: Vec<Measurement> = placed
            .iter()
            .map(|(d, p, refined)| Measurement {
                position: Vector2::new(p.position_in_field.x, p.position_in_field.y),
                covariance: Matrix2::new(
                    p.covariance[(0, 0)],
                    p.covariance[(0, 1)],
                    p.covariance[(1, 0)],
                    p.covariance[(1, 1)],
                ),
                score: d.score,
                outline: *refined,
            })
            .collect();
        let numbers = self
            .tracker
            .update(stamp_ns, &measurements, self.config.max_balls);
        self.remember_dropped(frame);
        // Kept for following balls a later whole-frame pass proposes (all placed boxes, tracked
        // or not: a proposal near one of them is a ball the crops already see).
        let max_kept = self.config.max_kept();
        if max_kept > 0 {
            self.kept.push_back(KeptFrame {
                frame,
                image: image.clone(),
                found: placed
                    .iter()
                    .map(|(d, _, _)| Point2::new(d.cx, d.cy))
                    .collect(),
            });
            // With WhenReady, frames from before the pass in flight are never followed again.
            let before_pass = |k: &KeptFrame, pending: Option<(u64, u64)>| match pending {
                Some((started, _)) => k.frame < started,
                None => true,
            };
            let live = self.config.full_frame_timing == FullFrameTiming::WhenReady;
            while self.kept.len() > max_kept
                || (live
                    && self
                        .kept
                        .front()
                        .is_some_and(|k| before_pass(k, self.pending)))
            {
                self.kept.pop_front();
            }
        }
        let mut reports: Vec<BallReport> = placed
            .into_iter()
            .zip(numbers)
            .filter_map(|((d, p, _), n)| {
                let number = n?;
                // The track's smoothed place: a ball at rest is the mean of its recent frames.
                let (mut position_in_field, mut covariance) = (p.position_in_field, p.covariance);
                if let Some((xy, xy_cov)) = self.tracker.track(number).and_then(|t| t.smoothed()) {
                    position_in_field.x = xy.x;
                    position_in_field.y = xy.y;
                    covariance.fixed_view_mut::<2, 2>(0, 0).copy_from(&xy_cov);
                }
                Some(BallReport {
                    number,
                    position_in_field,
                    covariance,
                    confidence: d.score,
                    detection: d,
                })
            })
            .collect();
        reports.sort_by_key(|r| r.number);
        timings.total_ms = start.elapsed().as_secs_f64() * 1e3;
        self.timings = timings;
        Ok(reports)
    }

    /// Remembers the tracks the tracker's last update dropped, and forgets the lost balls a
    /// track is near again (found, or never lost).
    fn remember_dropped(&mut self, frame: u64) {
        if self.config.lost_search_frames == 0 {
            self.lost.clear();
            return;
        }
        let until = frame + 1 + u64::from(self.config.lost_search_frames);
        self.lost
            .extend(self.tracker.dropped().iter().map(|t| LostBall {
                position: t.position(),
                until,
            }));
        let tracks = self.tracker.tracks();
        // Within a ball's travel of two frames at 4 m/s or a few radii: the same ball.
        let same = (6.0 * self.config.radius).max(0.25);
        self.lost.retain(|l| {
            !tracks
                .iter()
                .any(|t| (t.position() - l.position).norm() <= same)
        });
        // The newest ones, at most as many as balls are reported.
        let excess = self.lost.len().saturating_sub(self.config.max_balls);
        self.lost.drain(..excess);
    }

    /// Full-resolution crops around `centres`. A box cut by its crop's edge (not the image's) is
    /// left to a crop that holds it whole; when no crop does (a fast ball far from where its
    /// track predicted it), a second crop is centred on it.
    fn search_crops(
        &mut self,
        image: &Image8,
        centres: &[Point2<f64>],
        options: &DecodeOptions,
    ) -> Result<(Vec<Detection>, usize), BallError> {
        let side = self.config.crop_size;
        let inner = side as f64 / 4.0;
        let mut regions: Vec<Region> = Vec::new();
        let add = |regions: &mut Vec<Region>, c: &Point2<f64>| -> bool {
            // A ball well inside an existing crop needs no second one.
            let covered = regions.iter().any(|q| {
                c.x >= q.x as f64 + inner
                    && c.y >= q.y as f64 + inner
                    && c.x <= (q.x + q.width) as f64 - inner
                    && c.y <= (q.y + q.height) as f64 - inner
            });
            if !covered {
                regions.push(Region::around(image, c.x, c.y, side));
            }
            !covered
        };
        for c in centres {
            add(&mut regions, c);
        }
        let (w, h) = (image.width(), image.height());
        let edge = 2.0;
        let holds = |region: &Region, d: &Detection| {
            let inside = |lo: u32, len: u32, c: f64, half: f64, max: u32| {
                (lo == 0 || c - half >= lo as f64 - 0.5 + edge)
                    && (lo + len == max || c + half <= (lo + len) as f64 - 0.5 - edge)
            };
            inside(region.x, region.width, d.cx, d.width / 2.0, w)
                && inside(region.y, region.height, d.cy, d.height / 2.0, h)
        };
        let mut detections = Vec::new();
        let mut cut = Vec::new();
        let first = regions.len();
        for region in &regions {
            for d in self.detector.detect(image, *region, options)? {
                if holds(region, &d) {
                    detections.push(d);
                } else {
                    cut.push(d);
                }
            }
        }
        let mut extra = Vec::new();
        for d in cut.iter().take(self.config.max_balls) {
            let whole = regions.iter().chain(&extra).any(|q| {
                let half = (d.width.max(d.height) / 2.0).max(1.0);
                let q: &Region = q;
                d.cx - half >= q.x as f64 + edge
                    && d.cy - half >= q.y as f64 + edge
                    && d.cx + half <= (q.x + q.width) as f64 - 1.0 - edge
                    && d.cy + half <= (q.y + q.height) as f64 - 1.0 - edge
            });
            if !whole {
                let mut one = Vec::new();
                add(&mut one, &Point2::new(d.cx, d.cy));
                extra.extend(one);
            }
        }
        for region in &extra {
            for d in self.detector.detect(image, *region, options)? {
                if holds(region, &d) {
                    detections.push(d);
                }
            }
        }
        Ok((detections, first + extra.len()))
    }

    /// Expected box of a ball at a field position (for tools and tests).
    pub fn expected_box(&self, position_in_field: &Vector3<f64>) -> Option<[f64; 4]> {
        let c = self.field_from_camera.inverse() * Point3::from(*position_in_field);
        silhouette_box(&self.camera, &c.coords, self.config.radius)
    }
}

/// Brightness inside a box: (standard deviation over mean within 0.85 of its radius, mean of the
/// ring 0.6-0.85 over mean within 0.4). `None` for a box too small to judge or not wholly inside
/// the image (a ball cut by the edge is left to the other checks).
fn shading(image: &Image8, d: &Detection) -> Option<(f64, f64)> {
    let radius = d.width.min(d.height) / 2.0;
    if radius < 5.0 || !radius.is_finite() {
        return None;
    }
    let (x0, y0) = ((d.cx - radius).floor(), (d.cy - radius).floor());
    let (x1, y1) = ((d.cx + radius).ceil(), (d.cy + radius).ceil());
    if x0 < 0.0 || y0 < 0.0 || x1 >= image.width() as f64 || y1 >= image.height() as f64 {
        return None;
    }
    let (mut n, mut sum, mut sum2) = (0.0, 0.0, 0.0);
    let (mut centre, mut nc, mut ring, mut nr) = (0.0, 0.0, 0.0, 0.0);
    for y in y0 as u32..=y1 as u32 {
        let row = image.row(y);
        for x in x0 as u32..=x1 as u32 {
            let rr = (x as f64 - d.cx).hypot(y as f64 - d.cy) / radius;
            if rr >= 0.85 {
                continue;
            }
            let px = &row[3 * x as usize..3 * x as usize + 3];
            let v = (px[0] as f64 + px[1] as f64 + px[2] as f64) / 3.0;
            n += 1.0;
            sum += v;
            sum2 += v * v;
            if rr < 0.4 {
                centre += v;
                nc += 1.0;
            } else if rr >= 0.6 {
                ring += v;
                nr += 1.0;
            }
        }
    }
    if nc < 4.0 || nr < 4.0 || sum <= 0.0 {
        return None;
    }
    let mean = sum / n;
    let sd = (sum2 / n - mean * mean).max(0.0).sqrt();
    let centre = centre / nc;
    let ratio = if centre > 0.0 {
        ring / nr / centre
    } else {
        1.0
    };
    Some((sd / mean, ratio))
}

/// The contract's `/tf` entries for ball reports: parent `field`, child `ball_<n>`, identity
/// rotation, stamp of the image.
pub fn to_transforms(
    reports: &[BallReport],
    stamp_ns: u64,
    field_frame: &str,
) -> Vec<TransformStamped> {
    reports
        .iter()
        .map(|r| TransformStamped {
            header: Header {
                stamp: Time::from_nanos(stamp_ns),
                frame_id: field_frame.to_string(),
            },
            child_frame_id: r.frame_name(),
            transform: Transform {
                translation: RosVector3 {
                    x: r.position_in_field.x,
                    y: r.position_in_field.y,
                    z: r.position_in_field.z,
                },
                rotation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                },
            },
        })
        .collect()
}

pub fn to_tf_message(reports: &[BallReport], stamp_ns: u64) -> TFMessage {
    TFMessage {
        transforms: to_transforms(reports, stamp_ns, "field"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(cx: f64, cy: f64, side: f64) -> Detection {
        Detection {
            score: 0.9,
            cx,
            cy,
            width: side,
            height: side,
        }
    }

    /// A 60x60 green image with a 30 px orange disc drawn by `shade(rr)` (rr: radius fraction).
    fn image(shade: impl Fn(f64) -> f64) -> Image8 {
        let mut data = Vec::new();
        for y in 0..60 {
            for x in 0..60 {
                let rr = ((x as f64 - 30.0).hypot(y as f64 - 30.0)) / 15.0;
                if rr < 1.0 {
                    let s = shade(rr);
                    data.extend_from_slice(&[
                        (20.0 * s) as u8,
                        (90.0 * s) as u8,
                        (240.0 * s) as u8,
                    ]);
                } else {
                    data.extend_from_slice(&[30, 107, 26]);
                }
            }
        }
        Image8::from_vec(60, 60, 3, data).unwrap()
    }

    #[test]
    fn shading_tells_a_lit_sphere_from_a_flat_disc() {
        let flat = image(|_| 1.0);
        let (contrast, rim) = shading(&flat, &det(30.0, 30.0, 30.0)).unwrap();
        assert!(contrast < 0.02 && rim > 0.98, "{contrast} {rim}");
        // Lambertian sphere lit from above: brightness = cos of the normal's tilt.
        let sphere = image(|rr| (1.0 - rr * rr).sqrt());
        let (contrast, rim) = shading(&sphere, &det(30.0, 30.0, 30.0)).unwrap();
        assert!(contrast > 0.15 && rim < 0.8, "{contrast} {rim}");
        // Too small, or cut by the image edge: no verdict.
        assert!(shading(&flat, &det(30.0, 30.0, 8.0)).is_none());
        assert!(shading(&flat, &det(2.0, 30.0, 30.0)).is_none());
    }
}
