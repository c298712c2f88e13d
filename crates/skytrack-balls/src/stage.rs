//! The ball stage: whole-frame search at a low rate (shrunk), tracked crops at full resolution
//! every frame, placement on the field, size check, tracking.

use std::path::PathBuf;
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
use crate::tracker::{Measurement, Tracker, TrackerOptions};

#[derive(Debug, Clone, PartialEq)]
pub struct BallStageConfig {
    /// Ball radius, m (the contract's `balls.radius`).
    pub radius: f64,
    /// ONNX model; its contract is the `.json` next to it.
    pub model: PathBuf,
    /// Whole-frame search every this many frames (1 = every frame).
    pub full_frame_interval: u32,
    /// The whole frame is shrunk by this integer factor for the search.
    pub full_frame_shrink: u32,
    /// Side of the full-resolution crops searched around tracked and proposed balls, px.
    pub crop_size: u32,
    pub score_threshold: f32,
    /// At most this many balls are reported (the most confident).
    pub max_balls: usize,
    /// Boxes whose size differs from a ball's expected projected size at that place by more
    /// than this factor are rejected (flat discs, robots' feet seen at the wrong scale).
    pub size_tolerance: f64,
    pub threads: usize,
    pub tracker: TrackerOptions,
}

impl BallStageConfig {
    pub fn new(radius: f64, model: PathBuf) -> Self {
        Self {
            radius,
            model,
            full_frame_interval: 8,
            full_frame_shrink: 2,
            crop_size: 128,
            score_threshold: 0.35,
            max_balls: 8,
            size_tolerance: 1.35,
            threads: 1,
            tracker: TrackerOptions::default(),
        }
    }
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
    /// Whole-frame pass, when it ran.
    pub full_frame_ms: Option<f64>,
    pub crop_ms: f64,
    pub crops: usize,
    pub total_ms: f64,
}

pub struct BallStage {
    config: BallStageConfig,
    detector: BallDetector,
    camera: CameraModel,
    field_from_camera: Isometry3<f64>,
    tracker: Tracker,
    frames_since_full: u32,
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
        let detector = BallDetector::load(&config.model, config.threads)?;
        Ok(Self {
            tracker: Tracker::new(config.tracker.clone()),
            frames_since_full: u32::MAX,
            config,
            detector,
            camera: camera.clone(),
            field_from_camera,
            timings: StageTimings::default(),
        })
    }

    pub fn timings(&self) -> StageTimings {
        self.timings
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    fn project_field(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        let c = self.field_from_camera.inverse() * Point3::from(*p);
        self.camera.project(&c.coords)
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
        let options = DecodeOptions {
            score_threshold: self.config.score_threshold,
            nms_iou: 0.3,
            max_detections: self.config.max_balls * 2,
        };
        self.tracker.predict(stamp_ns);
        let r = self.config.radius;
        // Crop centres: predicted tracks, then whole-frame proposals not already covered.
        let mut centres: Vec<Point2<f64>> = self
            .tracker
            .tracks()
            .iter()
            .filter_map(|t| self.project_field(&Vector3::new(t.state[0], t.state[1], r)))
            .collect();
        let mut full_frame_ms = None;
        self.frames_since_full = self.frames_since_full.saturating_add(1);
        if self.frames_since_full >= self.config.full_frame_interval.max(1) {
            self.frames_since_full = 0;
            let t = Instant::now();
            let shrink = self.config.full_frame_shrink.max(1);
            let found = self
                .detector
                .detect(image, Region::whole(image, shrink), &options)?;
            let margin = self.config.crop_size as f64 / 4.0;
            for d in found {
                let p = Point2::new(d.cx, d.cy);
                if centres.iter().all(|c| (c - p).norm() > margin) {
                    centres.push(p);
                }
            }
            full_frame_ms = Some(t.elapsed().as_secs_f64() * 1e3);
        }
        let t = Instant::now();
        let mut regions: Vec<Region> = Vec::new();
        for c in &centres {
            let region = Region::around(image, c.x, c.y, self.config.crop_size);
            // A ball well inside an existing crop needs no second one.
            let inner = self.config.crop_size as f64 / 4.0;
            let covered = regions.iter().any(|q| {
                c.x >= q.x as f64 + inner
                    && c.y >= q.y as f64 + inner
                    && c.x <= (q.x + q.width) as f64 - inner
                    && c.y <= (q.y + q.height) as f64 - inner
            });
            if !covered {
                regions.push(region);
            }
        }
        let mut detections = Vec::new();
        for region in &regions {
            let found = self.detector.detect(image, *region, &options)?;
            // Boxes cut by the crop's edge (not the image's) are left to a crop that holds them.
            let edge = 2.0;
            detections.extend(found.into_iter().filter(|d| {
                let inside = |lo: u32, len: u32, c: f64, half: f64, max: u32| {
                    (lo == 0 || c - half >= lo as f64 - 0.5 + edge)
                        && (lo + len == max || c + half <= (lo + len) as f64 - 0.5 - edge)
                };
                inside(region.x, region.width, d.cx, d.width / 2.0, image.width())
                    && inside(
                        region.y,
                        region.height,
                        d.cy,
                        d.height / 2.0,
                        image.height(),
                    )
            }));
        }
        let detections = nms(detections, 0.3, self.config.max_balls * 2);
        let crop_ms = t.elapsed().as_secs_f64() * 1e3;
        let mut placed = Vec::new();
        for d in detections {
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
            placed.push((d, p));
        }
        let measurements: Vec<Measurement> = placed
            .iter()
            .map(|(d, p)| Measurement {
                position: Vector2::new(p.position_in_field.x, p.position_in_field.y),
                covariance: Matrix2::new(
                    p.covariance[(0, 0)],
                    p.covariance[(0, 1)],
                    p.covariance[(1, 0)],
                    p.covariance[(1, 1)],
                ),
                score: d.score,
            })
            .collect();
        let numbers = self
            .tracker
            .update(stamp_ns, &measurements, self.config.max_balls);
        let mut reports: Vec<BallReport> = placed
            .into_iter()
            .zip(numbers)
            .filter_map(|((d, p), n)| {
                n.map(|number| BallReport {
                    number,
                    position_in_field: p.position_in_field,
                    covariance: p.covariance,
                    confidence: d.score,
                    detection: d,
                })
            })
            .collect();
        reports.sort_by_key(|r| r.number);
        self.timings = StageTimings {
            full_frame_ms,
            crop_ms,
            crops: regions.len(),
            total_ms: start.elapsed().as_secs_f64() * 1e3,
        };
        Ok(reports)
    }

    /// Expected box of a ball at a field position (for tools and tests).
    pub fn expected_box(&self, position_in_field: &Vector3<f64>) -> Option<[f64; 4]> {
        let c = self.field_from_camera.inverse() * Point3::from(*position_in_field);
        silhouette_box(&self.camera, &c.coords, self.config.radius)
    }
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
