//! Tracking mode with the whole-frame scan on a second thread.
//!
//! A whole-frame detection of a 2048x1536 frame costs 100 ms (decimate 2) to 400 ms (decimate 1)
//! of CPU, far beyond a 25 ms frame budget. [`TagTracker`] therefore detects every frame only in
//! small full-resolution windows around each tag's predicted position (the stage's `Windows`
//! search), and hands a frame now and then to a scanner thread that owns its own C detector and
//! scans the whole frame at the configured decimation. The scanner only proposes tracks: when its
//! result (for an older frame) comes back, new ids are seeded with windows grown by how far a tag
//! may have moved since, and are measured in the current frame at full resolution like all
//! others. So every reported corner comes from a decimate-1 window of the frame it is stamped
//! with, and the per-frame latency never includes a whole-frame scan (except the very first frame,
//! which waits for one). A lost track asks for a scan at once.

use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nalgebra::Isometry3;
use skytrack_image::Image8;
use tracing::{debug, warn};

use crate::stage::Search;
use crate::{
    Detection, GrayView, RobotConfig, TagCamera, TagDetector, TagError, TagFrame, TagStage,
    TagsConfig,
};

/// One processed frame of the tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerFrame {
    pub tags: TagFrame,
    /// Ids whose tracks a scan result started before this frame's windows were searched.
    pub seeded: Vec<u32>,
    /// The frame (counting from 0 since start or reset) the seeding scan looked at.
    pub seeded_from_frame: Option<u64>,
    /// Whether this frame was handed to the scanner.
    pub scan_requested: bool,
}

/// Counters over the tracker's life, for diagnostics and benchmarks.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackerStats {
    pub frames: u64,
    pub scans_requested: u64,
    pub scans_done: u64,
    pub seeded: u64,
    /// Wall time of the finished scans on the scanner thread.
    pub scan_time: Duration,
    /// Frames between a scan's request and its use, summed over the finished scans.
    pub scan_latency_frames: u64,
}

struct ScanRequest {
    generation: u64,
    frame: u64,
    image: Image8,
}

struct ScanResult {
    generation: u64,
    frame: u64,
    detections: Result<Vec<Detection>, TagError>,
    elapsed: Duration,
}

/// The tag stage in tracking mode with a background whole-frame scanner (see the module docs).
pub struct TagTracker {
    stage: TagStage,
    requests: Option<SyncSender<ScanRequest>>,
    results: Receiver<ScanResult>,
    worker: Option<JoinHandle<()>>,
    /// Frame index of the scan in flight.
    in_flight: Option<u64>,
    last_request: Option<u64>,
    frame: u64,
    /// Bumped by [`TagTracker::reset`] so results of scans from before are dropped.
    generation: u64,
    bootstrapped: bool,
    stats: TrackerStats,
}

impl TagTracker {
    /// `config.tracking.full_scan_interval` is the scan period in frames (a lost track asks for
    /// one sooner), `config.quad_decimate` and `config.nthreads` apply to the scanner; windows
    /// are searched at decimate 1 on the caller's thread with one C thread.
    pub fn new(
        config: TagsConfig,
        robots: &[RobotConfig],
        field_from_camera: Isometry3<f64>,
    ) -> Result<Self, TagError> {
        let scanner = TagDetector::new(config.detector_config())?;
        let mut window_config = config;
        window_config.nthreads = 1;
        window_config.tracking.enabled = true;
        let stage = TagStage::new(window_config, robots, field_from_camera)?;
        let (requests, request_rx) = std::sync::mpsc::sync_channel::<ScanRequest>(1);
        let (result_tx, results) = std::sync::mpsc::sync_channel::<ScanResult>(1);
        let worker = std::thread::Builder::new()
            .name("skytrack-tag-scan".into())
            .spawn(move || scan_loop(scanner, &request_rx, &result_tx))
            .map_err(|e| TagError::Scanner {
                reason: format!("cannot start the scanner thread: {e}"),
            })?;
        Ok(Self {
            stage,
            requests: Some(requests),
            results,
            worker: Some(worker),
            in_flight: None,
            last_request: None,
            frame: 0,
            generation: 0,
            bootstrapped: false,
            stats: TrackerStats::default(),
        })
    }

    pub fn stage(&self) -> &TagStage {
        &self.stage
    }

    pub fn stats(&self) -> &TrackerStats {
        &self.stats
    }

    /// Forgets all tracks and any scan in flight; the next frame waits for a fresh scan.
    pub fn reset(&mut self) {
        self.stage.reset();
        self.generation += 1;
        self.in_flight = None;
        self.last_request = None;
        self.bootstrapped = false;
    }

    /// Processes one gray frame; `camera` is the model of these pixels.
    pub fn process(
        &mut self,
        image: &Image8,
        camera: &dyn TagCamera,
    ) -> Result<TrackerFrame, TagError> {
        let view = GrayView::from_image8(image)?;
        let mut out = TrackerFrame {
            tags: TagFrame::default(),
            seeded: Vec::new(),
            seeded_from_frame: None,
            scan_requested: false,
        };
        let first = !self.bootstrapped;
        if first {
            // Nothing to predict from yet: this frame waits for a whole-frame scan of itself.
            if self.in_flight.is_none() {
                self.request(image)?;
                out.scan_requested = true;
            }
            self.harvest(true, &mut out)?;
            self.bootstrapped = true;
        } else {
            self.harvest(false, &mut out)?;
        }
        let interval = u64::from(self.stage.config().tracking.full_scan_interval);
        let due = self
            .last_request
            .is_none_or(|f| self.frame.saturating_sub(f) >= interval);
        if !first
            && self.in_flight.is_none()
            && (due || self.stage.lost_track() || self.stage.tracked_ids().next().is_none())
        {
            out.scan_requested = self.request(image)?;
        }
        out.tags = self.stage.process_search(&view, camera, Search::Windows)?;
        self.frame += 1;
        self.stats.frames += 1;
        Ok(out)
    }

    /// Hands the frame to the scanner unless it is busy; an `Image8` clone shares the pixels.
    fn request(&mut self, image: &Image8) -> Result<bool, TagError> {
        let Some(tx) = &self.requests else {
            return Err(scanner_gone());
        };
        let req = ScanRequest {
            generation: self.generation,
            frame: self.frame,
            image: image.clone(),
        };
        match tx.try_send(req) {
            Ok(()) => {
                self.in_flight = Some(self.frame);
                self.last_request = Some(self.frame);
                self.stats.scans_requested += 1;
                Ok(true)
            }
            Err(TrySendError::Full(_)) => Ok(false),
            Err(TrySendError::Disconnected(_)) => Err(scanner_gone()),
        }
    }

    /// Takes a finished scan (waiting for it if `wait`) and seeds its new tags.
    fn harvest(&mut self, wait: bool, out: &mut TrackerFrame) -> Result<(), TagError> {
        loop {
            let result = if wait && self.in_flight.is_some() {
                self.results.recv().map_err(|_| scanner_gone())?
            } else {
                match self.results.try_recv() {
                    Ok(r) => r,
                    Err(TryRecvError::Empty) => return Ok(()),
                    Err(TryRecvError::Disconnected) => return Err(scanner_gone()),
                }
            };
            if result.generation != self.generation {
                // From before a reset: its frame index means nothing now.
                continue;
            }
            self.in_flight = None;
            let detections = result.detections?;
            let age = u32::try_from(self.frame - result.frame.min(self.frame)).unwrap_or(u32::MAX);
            let before: Vec<u32> = self.stage.tracked_ids().collect();
            self.stage.seed_tracks(&detections, age);
            out.seeded = self
                .stage
                .tracked_ids()
                .filter(|id| !before.contains(id))
                .collect();
            out.seeded.sort_unstable();
            out.seeded_from_frame = Some(result.frame);
            self.stats.scans_done += 1;
            self.stats.seeded += out.seeded.len() as u64;
            self.stats.scan_time += result.elapsed;
            self.stats.scan_latency_frames += u64::from(age);
            debug!(
                scan_frame = result.frame,
                frame = self.frame,
                found = detections.len(),
                seeded = ?out.seeded,
                "whole-frame scan result"
            );
            return Ok(());
        }
    }
}

impl Drop for TagTracker {
    fn drop(&mut self) {
        // Closing the request channel ends the scanner's loop after its current scan.
        self.requests = None;
        if let Some(worker) = self.worker.take()
            && worker.join().is_err()
        {
            warn!("the tag scanner thread panicked");
        }
    }
}

fn scanner_gone() -> TagError {
    TagError::Scanner {
        reason: "the scanner thread has stopped".into(),
    }
}

fn scan_loop(
    mut detector: TagDetector,
    requests: &Receiver<ScanRequest>,
    results: &SyncSender<ScanResult>,
) {
    while let Ok(req) = requests.recv() {
        let t0 = Instant::now();
        let detections = GrayView::from_image8(&req.image).and_then(|view| detector.detect(&view));
        let result = ScanResult {
            generation: req.generation,
            frame: req.frame,
            detections,
            elapsed: t0.elapsed(),
        };
        if results.send(result).is_err() {
            return;
        }
    }
}
