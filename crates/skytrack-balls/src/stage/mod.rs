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
//!
//! One frame ([`BallStage::process`]) in the order of its steps, one private module each:
//! - `schedule.rs`: start a whole-frame pass on the `worker.rs` thread when one is due, and take
//!   the one due now;
//! - `proposals.rs`: follow that pass's new balls through the kept frames to the current one;
//! - `crops.rs`: full-resolution crops around tracks, proposals and lost balls (`lost.rs`);
//! - `placing.rs`: score gate, flat-disc check (`flat.rs`), placement, size check, outline
//!   refinement;
//! - the [`crate::tracker`] update, then the lost balls and kept frames;
//! - `report.rs`: the reports, a still ball at its track's mean.

mod config;
mod crops;
mod flat;
mod lost;
mod placing;
mod proposals;
mod report;
mod schedule;
mod worker;

use std::collections::VecDeque;
use std::time::Instant;

use nalgebra::{Isometry3, Point2, Point3, Vector3};
use skytrack_camera::CameraModel;
use skytrack_image::Image8;

pub use config::{BallStageConfig, FullFrameTiming, default_model_path};
pub use report::{BallReport, StageTimings, to_tf_message, to_transforms};

use crate::BallError;
use crate::detector::{BallDetector, nms};
use crate::placement::silhouette_box;
use crate::tracker::Tracker;
use lost::LostBall;
use proposals::KeptFrame;
use worker::FullFrameWorker;

/// The ball stage of one camera: detector, whole-frame worker thread and tracker. Feed it
/// every frame in order ([`BallStage::process`]).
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
    /// Loads the model twice (the caller's session and the worker's) and starts the worker;
    /// images must then be `camera`'s size, the camera posed by `field_from_camera`.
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
            config.full_frame_decode_options(),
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

    /// Timings of the last [`BallStage::process`] call.
    pub fn timings(&self) -> StageTimings {
        self.timings
    }

    /// The ball tracks after the last processed frame.
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// The settings the stage was started with.
    pub fn config(&self) -> &BallStageConfig {
        &self.config
    }

    fn project_field(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        let c = self.field_from_camera.inverse() * Point3::from(*p);
        self.camera.project(&c.coords)
    }

    /// Processes one BGR image taken at `stamp_ns`.
    pub fn process(&mut self, image: &Image8, stamp_ns: u64) -> Result<Vec<BallReport>, BallError> {
        let start = Instant::now();
        self.check_input(image)?;
        let frame = self.frame;
        self.frame += 1;
        let mut timings = StageTimings::default();
        self.tracker.predict(stamp_ns);
        // Crop centres: predicted tracks, then whole-frame proposals not already covered. Both
        // are evidence of a ball there, so a box near one is kept from the lower threshold.
        let mut centres = self.track_centres();
        self.run_full_frame_schedule(frame, image, &mut centres, &mut timings)?;
        let t = Instant::now();
        let searched = self.searched_centres(frame, &centres);
        let options = self.config.crop_decode_options();
        let (detections, crops) = self.search_crops(image, &searched, &options)?;
        timings.crops = crops;
        let detections = nms(detections, 0.3, self.config.max_balls * 2);
        timings.crop_ms = t.elapsed().as_secs_f64() * 1e3;
        let placed = self.place_detections(image, detections, &centres);
        let numbers = self.tracker.update(
            stamp_ns,
            &placing::measurements(&placed),
            self.config.max_balls,
        );
        self.remember_dropped(frame);
        self.keep_frame(frame, image, &placed);
        let reports = self.reports(placed, numbers);
        timings.total_ms = start.elapsed().as_secs_f64() * 1e3;
        self.timings = timings;
        Ok(reports)
    }

    /// A BGR image of the camera model's size.
    fn check_input(&self, image: &Image8) -> Result<(), BallError> {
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
        Ok(())
    }

    /// Where the tracks (predicted to this frame) put their balls in the image.
    fn track_centres(&self) -> Vec<Point2<f64>> {
        let r = self.config.radius;
        self.tracker
            .tracks()
            .iter()
            .filter_map(|t| self.project_field(&Vector3::new(t.state[0], t.state[1], r)))
            .collect()
    }

    /// Expected box of a ball at a field position (for tools and tests).
    pub fn expected_box(&self, position_in_field: &Vector3<f64>) -> Option<[f64; 4]> {
        let c = self.field_from_camera.inverse() * Point3::from(*position_in_field);
        silhouette_box(&self.camera, &c.coords, self.config.radius)
    }
}
