//! Tracking mode with the whole-frame scan on a second thread.
//!
//! A whole-frame detection of a 2048x1536 frame costs 100 ms (decimate 2) to 400 ms (decimate 1)
//! of CPU, far beyond a 25 ms frame budget. [`TagTracker`] therefore detects every frame only in
//! small full-resolution windows around each tag's predicted position (the stage's `Windows`
//! search), and hands a frame now and then to a scanner thread that owns its own C detector and
//! scans the whole frame at the configured decimation. The scanner only proposes tracks: its
//! result for frame k seeds new ids at frame k + `tracking.scan_lag_frames`, with windows grown by
//! how far a tag may have moved since, and they are measured in that frame at full resolution like
//! all others. So every reported corner comes from a decimate-1 window of the frame it is stamped
//! with, and the per-frame latency never includes a whole-frame scan (except the very first frame,
//! which waits for a scan of itself, and a frame whose scan is not done after the lag).
//!
//! The lag is fixed in frames, not "whenever the scan is done", so that which frame a scan seeds
//! (and so every output) depends only on the input frames: replaying a bag twice gives the same
//! bytes on an idle and on a loaded machine. Only one scan is in flight at a time. A lost track is
//! recovered at once: the next frame is scanned and waited for, as the first is (a scan in flight
//! is dropped, its tracks would be staler), so a tag that jumped out of its window or a scene that
//! cuts is missing from one frame, not from `scan_lag_frames` more; a tag that is gone costs one
//! such scan. (Live, below, a lost track only asks for a scan at once, when none is in flight.)
//!
//! A live node wants the opposite trade ([`ScanTiming::WhenReady`]): a scan's result is taken in
//! the first frame after it is done and no frame waits for one (but the first, which has nothing
//! else to go on, so a live run starts exactly like a replay of the same frames), and the
//! scanner thread runs at a lower OS priority (nice +10), so on a busy machine the per-frame work
//! of every stage comes first and scans fill the idle time (after the first scan, which the
//! first frame waits for and so runs at normal priority): how often the whole frame is scanned
//! then depends on the CPU left over, never how long a frame takes.
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nalgebra::Isometry3;
use skytrack_image::Image8;
use tracing::{debug, warn};

use crate::stage::Search;
use crate::{
    Detection, GrayView, RobotConfig, TagCamera, TagDetectorBackend, TagError, TagFrame, TagStage,
    TagsConfig, detector_backend,
};

/// When a background scan's result is used (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ScanTiming {
    /// Exactly `tracking.scan_lag_frames` after the scanned frame, waiting for it if needed:
    /// the output depends only on the frames (replay).
    #[default]
    FixedLag,
    /// In the first frame after it is done, never waiting after the first frame, with the
    /// scanner at a lower OS priority (live).
    WhenReady,
}

/// One processed frame of the tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerFrame {
    /// What the stage found in this frame's windows; observations sorted by id, windows sorted.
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
    /// Frames processed.
    pub frames: u64,
    /// Frames handed to the scanner thread.
    pub scans_requested: u64,
    /// Scan results used (those from before a reset, or dropped for a recovery scan, are not).
    pub scans_done: u64,
    /// Tracks started from scan results (ids not already tracked).
    pub seeded: u64,
    /// Wall time of the finished scans on the scanner thread.
    pub scan_time: Duration,
    /// Frames between a scan's request and its use, summed over the finished scans.
    pub scan_latency_frames: u64,
    /// Harvests that had to wait for the scanner (it was not done after the lag).
    pub scan_waits: u64,
    /// Time the caller spent waiting for the scanner, bootstrap included.
    pub scan_wait_time: Duration,
    /// Frames scanned and waited for because the frame before lost a track (fixed lag only).
    pub recovery_scans: u64,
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
    timing: ScanTiming,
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
    /// `config.tracking.full_frame_interval` is the scan period in frames (a lost track asks for
    /// one sooner), `config.quad_decimate` and `config.nthreads` apply to the scanner; windows
    /// are searched at decimate 1 on the caller's thread with one C thread.
    pub fn new(
        config: TagsConfig,
        robots: &[RobotConfig],
        field_from_camera: Isometry3<f64>,
    ) -> Result<Self, TagError> {
        Self::with_timing(config, robots, field_from_camera, ScanTiming::FixedLag)
    }

    /// [`TagTracker::new`] with the given [`ScanTiming`].
    pub fn with_timing(
        config: TagsConfig,
        robots: &[RobotConfig],
        field_from_camera: Isometry3<f64>,
        timing: ScanTiming,
    ) -> Result<Self, TagError> {
        let background = timing == ScanTiming::WhenReady;
        let scanner = detector_backend(&config)?;
        let mut window_config = config;
        window_config.nthreads = 1;
        window_config.tracking.enabled = true;
        let stage = TagStage::new(window_config, robots, field_from_camera)?;
        let (requests, request_rx) = std::sync::mpsc::sync_channel::<ScanRequest>(1);
        let (result_tx, results) = std::sync::mpsc::sync_channel::<ScanResult>(1);
        let worker = std::thread::Builder::new()
            .name("tag-scan".into())
            .spawn(move || scan_loop(scanner, &request_rx, &result_tx, background))
            .map_err(|e| TagError::Scanner {
                reason: format!("cannot start the scanner thread: {e}"),
            })?;
        Ok(Self {
            stage,
            requests: Some(requests),
            results,
            worker: Some(worker),
            timing,
            in_flight: None,
            last_request: None,
            frame: 0,
            generation: 0,
            bootstrapped: false,
            stats: TrackerStats::default(),
        })
    }

    /// The window stage the tracker runs (tracking on, one C thread).
    pub fn stage(&self) -> &TagStage {
        &self.stage
    }

    /// Counters since the tracker was created (a reset does not clear them).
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
        let fixed = self.timing == ScanTiming::FixedLag;
        // Replay only: waiting costs time, never output, and the lost tag is back a frame later.
        let recover = !first && fixed && self.stage.lost_track();
        if recover && self.in_flight.is_some() {
            // Its tracks would be older than this frame's own scan and take precedence
            // (`seed_tracks` keeps a track it has): drop its result.
            self.generation += 1;
            self.in_flight = None;
        }
        if first || recover {
            // Nothing to predict from yet (or a prediction failed): this frame waits for a
            // whole-frame scan of itself.
            if self.in_flight.is_none() {
                self.request(image)?;
                out.scan_requested = true;
            }
            self.harvest(&mut out, true)?;
            self.bootstrapped = true;
            if recover {
                self.stats.recovery_scans += 1;
            }
        } else if !fixed {
            self.harvest(&mut out, false)?;
        } else if self
            .in_flight
            .is_some_and(|k| self.frame >= k + u64::from(self.lag()))
        {
            self.harvest(&mut out, true)?;
        }
        let interval = u64::from(self.stage.config().tracking.full_frame_interval);
        let due = self
            .last_request
            .is_none_or(|f| self.frame.saturating_sub(f) >= interval);
        if !first
            && !recover
            && self.in_flight.is_none()
            && (due || self.stage.lost_track() || self.stage.tracked_ids().next().is_none())
        {
            out.scan_requested = self.request(image)?;
            if fixed && self.lag() == 0 {
                self.harvest(&mut out, true)?;
            }
        }
        out.tags = self.stage.process_search(&view, camera, Search::Windows)?;
        // The stage's windows come from a hash map, so their order (and the order tags are
        // found in) changes from run to run; sorted, the frame is the same on every run.
        out.tags.observations.sort_by_key(|o| o.id);
        out.tags.windows.sort_unstable();
        self.frame += 1;
        self.stats.frames += 1;
        Ok(out)
    }

    fn lag(&self) -> u32 {
        self.stage.config().tracking.scan_lag_frames
    }

    /// Hands the frame to the scanner; an `Image8` clone shares the pixels. Only one scan of this
    /// generation is ever in flight, so this waits at most for a scan from before a reset.
    fn request(&mut self, image: &Image8) -> Result<bool, TagError> {
        let Some(tx) = &self.requests else {
            return Err(scanner_gone());
        };
        let req = ScanRequest {
            generation: self.generation,
            frame: self.frame,
            image: image.clone(),
        };
        tx.send(req).map_err(|_| scanner_gone())?;
        self.in_flight = Some(self.frame);
        self.last_request = Some(self.frame);
        self.stats.scans_requested += 1;
        Ok(true)
    }

    /// Takes the scan in flight (waiting for it when `wait`, else only if it is done) and seeds
    /// its new tags.
    fn harvest(&mut self, out: &mut TrackerFrame, wait: bool) -> Result<(), TagError> {
        if self.in_flight.is_none() {
            return Ok(());
        }
        loop {
            let result = match self.results.try_recv() {
                Ok(r) => r,
                Err(TryRecvError::Empty) if !wait => return Ok(()),
                Err(TryRecvError::Empty) => {
                    let t0 = Instant::now();
                    let r = self.results.recv().map_err(|_| scanner_gone())?;
                    self.stats.scan_waits += 1;
                    self.stats.scan_wait_time += t0.elapsed();
                    r
                }
                Err(TryRecvError::Disconnected) => return Err(scanner_gone()),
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

/// `background`: after the first scan (which the first frame waits for, so it runs at normal
/// priority) the thread lowers its priority.
fn scan_loop(
    mut detector: Box<dyn TagDetectorBackend>,
    requests: &Receiver<ScanRequest>,
    results: &SyncSender<ScanResult>,
    background: bool,
) {
    let mut scans = 0u64;
    while let Ok(req) = requests.recv() {
        if background && scans == 1 {
            skytrack_priority::lower_this_threads_priority("tag scanner");
        }
        scans += 1;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FamilyBitmap;
    use crate::render::{PlacedTag, render};
    use crate::{Pinhole, TagFamily};
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    const W: usize = 640;
    const H: usize = 480;

    fn camera() -> Pinhole {
        Pinhole {
            fx: 600.0,
            fy: 600.0,
            cx: 319.5,
            cy: 239.5,
        }
    }

    /// Tag 3 always, tag 4 from frame 2 on: the scan that finds 4 decides when it is seeded.
    fn image(k: u64) -> Image8 {
        image_with_jump(k, None)
    }

    /// [`image`], but from frame `jump` on tag 3 is 0.6 m (180 px) away from where it was
    /// heading: far outside its window.
    fn image_with_jump(k: u64, jump: Option<u64>) -> Image8 {
        let family = TagFamily::Tag36h11;
        let (a, b) = (family.bitmap(3).unwrap(), family.bitmap(4).unwrap());
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let at = |x: f64, y: f64| Isometry3::from_parts(Translation3::new(x, y, 2.0), down);
        let jumped = jump.is_some_and(|j| k >= j);
        let y = if jumped { -0.5 } else { 0.1 };
        let mut tags = vec![PlacedTag {
            bitmap: &a,
            size: 0.2,
            camera_from_tag: at(-0.5 + 0.01 * k as f64, y),
        }];
        if k >= 2 {
            tags.push(PlacedTag {
                bitmap: &b,
                size: 0.2,
                camera_from_tag: at(0.5, -0.2),
            });
        }
        Image8::from_vec(
            W as u32,
            H as u32,
            1,
            render(&camera(), W, H, 150, 3, &tags),
        )
        .unwrap()
    }

    /// Tracking with a scan every 4 frames, used `lag` frames later.
    fn tracking_config(lag: u32) -> TagsConfig {
        let mut config = TagsConfig {
            family: TagFamily::Tag36h11,
            size: 0.2,
            ..Default::default()
        };
        config.tracking.enabled = true;
        config.tracking.full_frame_interval = 4;
        config.tracking.scan_lag_frames = lag;
        config
    }

    fn run(lag: u32, slow_scanner: bool) -> Vec<TrackerFrame> {
        let mut tracker =
            TagTracker::new(tracking_config(lag), &[], Isometry3::identity()).unwrap();
        let cam = camera();
        (0..10)
            .map(|k| {
                if !slow_scanner {
                    // An idle machine: every scan is long done before its harvest.
                    std::thread::sleep(Duration::from_millis(30));
                }
                tracker.process(&image(k), &cam).unwrap()
            })
            .collect()
    }

    #[test]
    fn scans_are_harvested_exactly_lag_frames_later_whatever_the_timing() {
        let fast = run(2, false);
        let busy = run(2, true);
        assert_eq!(fast, busy, "output must not depend on scanner timing");
        // Bootstrap scan of frame 0 used at once; then scans at 4 and 8 (interval 4, no loss),
        // each used 2 frames later.
        let requested: Vec<usize> = (0..10).filter(|&k| fast[k].scan_requested).collect();
        assert_eq!(requested, vec![0, 4, 8]);
        let harvested: Vec<(usize, Option<u64>)> = (0..10)
            .filter(|&k| fast[k].seeded_from_frame.is_some())
            .map(|k| (k, fast[k].seeded_from_frame))
            .collect();
        assert_eq!(harvested, vec![(0, Some(0)), (6, Some(4))]);
        // Tag 4 appears at frame 2, is found by the scan of frame 4 and seeded at frame 6.
        assert_eq!(fast[6].seeded, vec![4]);
        for (k, f) in fast.iter().enumerate() {
            let ids: Vec<u32> = f.tags.observations.iter().map(|o| o.id).collect();
            let want = if k >= 6 { vec![3, 4] } else { vec![3] };
            assert_eq!(ids, want, "frame {k}");
        }
    }

    /// The nice values of this process's threads named `name` (tests run in parallel, so
    /// there may be several).
    fn thread_nices(name: &str) -> Vec<i64> {
        let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
            return Vec::new();
        };
        tasks
            .flatten()
            .filter(|t| {
                std::fs::read_to_string(t.path().join("comm")).is_ok_and(|c| c.trim() == name)
            })
            .filter_map(|t| std::fs::read_to_string(t.path().join("stat")).ok())
            .filter_map(|stat| {
                // Field 19 (nice) is the 17th after the ")" that closes the name.
                let rest = stat.rsplit_once(')')?.1.to_owned();
                rest.split_whitespace().nth(16)?.parse().ok()
            })
            .collect()
    }

    #[test]
    fn when_ready_never_waits_and_runs_the_scanner_at_lower_priority() {
        let mut tracker = TagTracker::with_timing(
            tracking_config(2),
            &[],
            Isometry3::identity(),
            ScanTiming::WhenReady,
        )
        .unwrap();
        let cam = camera();
        let mut frames = vec![tracker.process(&image(0), &cam).unwrap()];
        // The first frame waits for its own scan, as with a fixed lag.
        assert_eq!(frames[0].seeded, vec![3]);
        assert_eq!(frames[0].seeded_from_frame, Some(0));
        let waits = (tracker.stats().scan_waits, tracker.stats().scan_wait_time);
        for k in 1..12 {
            // Frames 30 ms apart: scans finish between frames, and are taken when done.
            frames.push(tracker.process(&image(k), &cam).unwrap());
            std::thread::sleep(Duration::from_millis(30));
        }
        assert_eq!(
            (tracker.stats().scan_waits, tracker.stats().scan_wait_time),
            waits,
            "no frame after the first waits"
        );
        // Tag 4 (from frame 2 on) is found by a later scan and tracked by the end.
        let ids: Vec<u32> = frames[11].tags.observations.iter().map(|o| o.id).collect();
        assert_eq!(ids, vec![3, 4]);
        // Only a WhenReady tracker lowers its scanner's priority, and this one is alive.
        #[cfg(target_os = "linux")]
        assert!(thread_nices("tag-scan").contains(&10));
    }

    #[test]
    fn a_lost_track_is_recovered_by_a_scan_of_the_next_frame_in_replay() {
        let run_jump = |slow_scanner: bool| -> (Vec<TrackerFrame>, TrackerStats) {
            let mut tracker =
                TagTracker::new(tracking_config(2), &[], Isometry3::identity()).unwrap();
            let cam = camera();
            let frames = (0..10)
                .map(|k| {
                    if !slow_scanner {
                        std::thread::sleep(Duration::from_millis(30));
                    }
                    tracker.process(&image_with_jump(k, Some(5)), &cam).unwrap()
                })
                .collect();
            (frames, tracker.stats().clone())
        };
        let (fast, stats) = run_jump(false);
        let (busy, _) = run_jump(true);
        assert_eq!(fast, busy, "output must not depend on scanner timing");
        let ids =
            |k: usize| -> Vec<u32> { fast[k].tags.observations.iter().map(|o| o.id).collect() };
        // Frame 5 searches tag 3's window where it was heading and misses it.
        assert_eq!(ids(5), vec![], "frame 5");
        // Frame 6 scans itself and waits: tag 3 is back at once, and tag 4 (from frame 2, not
        // yet seeded by the scan of frame 4, which was in flight and is dropped) comes with it.
        assert!(fast[6].scan_requested);
        assert_eq!(fast[6].seeded_from_frame, Some(6));
        assert_eq!(fast[6].seeded, vec![3, 4]);
        for k in 6..10 {
            assert_eq!(ids(k), vec![3, 4], "frame {k}");
        }
        assert_eq!(stats.recovery_scans, 1);
        // Before the jump, as without it.
        let plain = run(2, true);
        assert_eq!(fast[..5], plain[..5]);
    }

    #[test]
    fn lag_zero_waits_in_the_same_frame() {
        let out = run(0, true);
        assert_eq!(out[4].seeded_from_frame, Some(4));
        assert_eq!(out[4].seeded, vec![4]);
    }
}
