//! The stage's settings: what the config's `balls:` section and the runner choose, with the
//! defaults the benchmarks were measured with, and the decode settings derived from them.

use std::path::PathBuf;

use crate::detector::DecodeOptions;
use crate::tracker::TrackerOptions;

/// Everything the ball stage is run with; [`BallStageConfig::new`] gives the measured defaults.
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
    /// A box is a new ball from this detector score on (0..1); default 0.35.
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
    /// Rim-to-centre brightness ratio above which a low-contrast box counts as flat (see
    /// `flat_max_contrast`).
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
    /// The ball tracker's gate, misses and smoothing.
    pub tracker: TrackerOptions,
    /// Frames a dropped track's last place is still searched by a full-resolution crop (a ball
    /// hidden under a robot for more than `tracker.max_missed` frames is then found again the
    /// frame it re-emerges, not at the next whole-frame pass, up to interval + lag frames
    /// later). Nothing is reported from the memory itself; a box found there must reach
    /// `score_threshold` like any new ball. 0 turns it off.
    pub lost_search_frames: u32,
}

impl BallStageConfig {
    /// The defaults the benchmarks were measured with, for balls of `radius` m found by `model`
    /// (whole frame every 8 frames at half size, used 8 frames later; 128 px crops).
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

    pub(super) fn interval(&self) -> u64 {
        self.full_frame_interval.max(1) as u64
    }

    pub(super) fn lag(&self) -> u64 {
        (self.full_frame_lag as u64).min(self.interval())
    }

    /// Frames kept for following proposals: the lag with a fixed lag; with
    /// [`FullFrameTiming::WhenReady`] those since the pass in flight started, at most one
    /// interval, so a live run holds no more frames than a replay (a pass later than that is
    /// followed from the oldest kept frame).
    pub(super) fn max_kept(&self) -> usize {
        match self.full_frame_timing {
            FullFrameTiming::FixedLag => self.lag() as usize,
            FullFrameTiming::WhenReady => self.interval() as usize,
        }
    }

    /// Decoding for the caller's crops: down to the tracked-ball threshold.
    pub(super) fn crop_decode_options(&self) -> DecodeOptions {
        DecodeOptions {
            score_threshold: self.score_threshold.min(self.track_score_threshold),
            ..self.full_frame_decode_options()
        }
    }

    /// Decoding for the whole-frame pass: proposals, confirmed at full resolution below the full
    /// threshold.
    pub(super) fn full_frame_decode_options(&self) -> DecodeOptions {
        DecodeOptions {
            score_threshold: self.score_threshold.min(self.proposal_score_threshold),
            nms_iou: 0.3,
            max_detections: self.max_balls * 2,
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
