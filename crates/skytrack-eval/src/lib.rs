//! Scores pose estimates against synthetic ground truth.
//!
//! Input is one bag (our `skytrack replay` output, or any MCAP/rosbag2 with a `/tf`-like
//! TFMessage topic) that also holds `/ground_truth/tf` and `/ground_truth/visibility` as
//! `skytrack synth` writes them. The same code scores our pipeline and the Python reference
//! (`tests/python/eval_reference.py`), so the two are compared on equal terms.
//!
//! Definitions (all per object class: robots, free tags, balls):
//! - An estimate and a ground-truth pose are paired by (stamp, child frame) for robots and tags.
//!   Balls are paired per stamp by nearest distance, because the contract's `ball_<n>` is a track
//!   number, not the ground truth's ball number.
//! - A ground-truth object is *visible* at a stamp when its best camera's `visible_fraction`
//!   (share of its surface inside the image and not occluded) is at least
//!   [`EvalOptions::tag_min_visible_fraction`] (0.99: the whole tag, robots included) or
//!   [`EvalOptions::ball_min_visible_fraction`] (0.5) for balls. Without a visibility topic every
//!   ground-truth object counts as visible. Recall = visible objects with a true report / visible
//!   objects.
//! - A *false report* is an estimate with no ground-truth object of that name at that stamp, one
//!   farther than [`EvalOptions::max_match_distance_m`] (0.3 m) from it, or a second estimate of
//!   the same (stamp, name).
//! - Errors are over every true report (visible or not): 3D and 2D (field x, y) position error in
//!   mm, orientation error in degrees as the angle of R_est^T R_gt; a *flip* is an orientation
//!   error above [`EvalOptions::flip_deg`] (10 degrees). p95 is the nearest-rank percentile.
//!
//! For a real field, without ground truth in the bag, [`positions`] scores estimates against
//! hand-measured positions (`skytrack eval --truth POSITIONS.yaml --estimate OUT.mcap`).

#![warn(missing_docs)]

/// [`EvalError`], what reading a bag for scoring fails on.
pub mod error;
pub mod positions;
pub mod positions_report;
pub mod report;

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use skytrack_bag::{BagError, BagReader, RawMessage};
use skytrack_msgs::diagnostic_msgs::DiagnosticArray;
use skytrack_msgs::geometry_msgs::TransformStamped;
use skytrack_msgs::tf2_msgs::TFMessage;
use tracing::warn;

pub use error::EvalError;
pub use positions::{PositionsEvaluation, TruthError, TruthPositions, evaluate_positions_files};
pub use positions_report::write_positions_report;

/// Parent frame of every scored transform (contract).
pub use skytrack_msgs::frames::FIELD_FRAME;
pub use skytrack_msgs::frames::topics::{
    GROUND_TRUTH_TF as GROUND_TRUTH_TOPIC, GROUND_TRUTH_VISIBILITY as VISIBILITY_TOPIC,
};

/// What an object is, decided from its frame name as the contract names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectClass {
    /// Any frame that is neither a ball nor a free tag: the configured robot name.
    Robot,
    /// A tag no robot wears, named as apriltag_ros does (`tag36h11:7`).
    FreeTag,
    /// A ball track, `ball_<n>`; scored by position only.
    Ball,
}

impl ObjectClass {
    /// `ball_<n>` is a ball, `tag<digits>h<digits>:<id>` a free tag, anything else a robot.
    pub fn of(name: &str) -> Self {
        if name
            .strip_prefix("ball_")
            .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
        {
            return Self::Ball;
        }
        if is_tag_frame(name) {
            return Self::FreeTag;
        }
        Self::Robot
    }

    /// Plural name for report tables: "robots", "free tags", "balls".
    pub fn label(self) -> &'static str {
        match self {
            Self::Robot => "robots",
            Self::FreeTag => "free tags",
            Self::Ball => "balls",
        }
    }

    /// Balls are points: they carry no orientation to score.
    pub fn has_orientation(self) -> bool {
        self != Self::Ball
    }
}

fn is_tag_frame(name: &str) -> bool {
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let Some(rest) = name.strip_prefix("tag") else {
        return false;
    };
    let Some((family, id)) = rest.split_once(':') else {
        return false;
    };
    let Some((bits, distance)) = family.split_once('h') else {
        return false;
    };
    digits(bits) && digits(distance) && digits(id)
}

/// One pose of one object at one stamp, in the field frame.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedPose {
    /// Header stamp of the transform (ns).
    pub stamp_ns: u64,
    /// Child frame id: robot name, free-tag frame or `ball_<n>`.
    pub name: String,
    /// Maps object-frame points into the field frame (m).
    pub field_from_object: Isometry3<f64>,
}

/// How much of an object one camera saw at one stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct Visibility {
    /// Header stamp of the DiagnosticArray (ns), the same as the frame's ground truth.
    pub stamp_ns: u64,
    /// The object's frame name (the DiagnosticStatus name), as in the ground truth.
    pub name: String,
    /// Share of the object this camera saw unoccluded (visible over would-be-visible pixels),
    /// in [0, 1].
    pub fraction: f64,
}

/// What to score and the thresholds of the definitions in the crate doc; the defaults are
/// those the definitions name.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalOptions {
    /// TFMessage topic holding the estimates.
    pub estimate_topic: String,
    /// Robots and tags need this share of their tag visible to count as visible.
    pub tag_min_visible_fraction: f64,
    /// Balls need this share of themselves visible to count as visible.
    pub ball_min_visible_fraction: f64,
    /// An estimate farther than this (m) from its ground truth is a false report.
    pub max_match_distance_m: f64,
    /// Orientation errors above this are flips (the wrong one of the two planar solutions).
    pub flip_deg: f64,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            estimate_topic: "/tf".into(),
            tag_min_visible_fraction: 0.99,
            ball_min_visible_fraction: 0.5,
            max_match_distance_m: 0.3,
            flip_deg: 10.0,
        }
    }
}

/// What [`read_bag`] found: estimates, ground truth, visibility (None when the bag has none).
#[derive(Debug, Clone, Default)]
pub struct Inputs {
    /// Valid `field`-relative transforms of the estimate topic, in bag order.
    pub estimates: Vec<StampedPose>,
    /// Valid `field`-relative transforms of the ground-truth topic, in bag order.
    pub truth: Vec<StampedPose>,
    /// One entry per (stamp, object, camera); None when the bag has no visibility topic.
    pub visibility: Option<Vec<Visibility>>,
    /// Estimates skipped because their parent frame is not `field` or the transform is not
    /// finite (or has a zero quaternion).
    pub foreign_parent: u64,
}

/// Reads estimates, ground truth and visibility from one bag.
pub fn read_bag(path: &Path, options: &EvalOptions) -> Result<Inputs, EvalError> {
    let p = path.display().to_string();
    let reader = BagReader::open(path).map_err(|source| EvalError::Open {
        path: p.clone(),
        source: Box::new(source),
    })?;
    let with_visibility = check_topics(&reader, &p, &options.estimate_topic)?;
    let wanted = [
        options.estimate_topic.as_str(),
        GROUND_TRUTH_TOPIC,
        VISIBILITY_TOPIC,
    ];
    let messages = reader
        .messages(Some(&wanted))
        .map_err(|source| EvalError::Read {
            path: p.clone(),
            source: Box::new(source),
        })?;
    let mut inputs = Inputs {
        visibility: with_visibility.then(Vec::new),
        ..Inputs::default()
    };
    for m in messages {
        let m = m.map_err(|source| EvalError::Read {
            path: p.clone(),
            source: Box::new(source),
        })?;
        if m.topic == VISIBILITY_TOPIC {
            read_visibility(&m, &p, &mut inputs.visibility)?;
            continue;
        }
        read_transforms(&m, &p, &options.estimate_topic, &mut inputs)?;
    }
    if inputs.foreign_parent > 0 {
        warn!(
            "{p}: {} estimates on {} are not relative to `{FIELD_FRAME}` or are invalid; not scored",
            inputs.foreign_parent, options.estimate_topic
        );
    }
    Ok(inputs)
}

/// Without truth or estimates there is nothing to score, so their absence is an error naming
/// the topics there are; visibility is optional (every object then counts as visible).
fn check_topics(reader: &BagReader, p: &str, estimate_topic: &str) -> Result<bool, EvalError> {
    let topics = reader.topics();
    let has = |t: &str| topics.iter().any(|x| x.name == t);
    let missing = |topic: &str| EvalError::MissingTopic {
        path: p.to_owned(),
        topic: topic.to_owned(),
        topics: topics
            .iter()
            .map(|t| t.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
    };
    if !has(GROUND_TRUTH_TOPIC) {
        return Err(missing(GROUND_TRUTH_TOPIC));
    }
    if !has(estimate_topic) {
        return Err(missing(estimate_topic));
    }
    Ok(has(VISIBILITY_TOPIC))
}

fn decode_err<'a>(p: &'a str, m: &'a RawMessage) -> impl FnOnce(BagError) -> EvalError + 'a {
    move |source| EvalError::Decode {
        path: p.to_owned(),
        topic: m.topic.clone(),
        source: Box::new(source),
    }
}

/// One DiagnosticArray of per-camera visible fractions; a value outside [0, 1] is an error,
/// not clamped, since it means the writer and this reader disagree on the format.
fn read_visibility(
    m: &RawMessage,
    p: &str,
    visibility: &mut Option<Vec<Visibility>>,
) -> Result<(), EvalError> {
    let array: DiagnosticArray = m.decode().map_err(decode_err(p, m))?;
    let stamp_ns = array.header.stamp.as_nanos();
    for s in array.status {
        let Some(kv) = s.values.iter().find(|kv| kv.key == "visible_fraction") else {
            continue;
        };
        let fraction = kv
            .value
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|f| (0.0..=1.0).contains(f))
            .ok_or_else(|| EvalError::BadVisibility {
                path: p.to_owned(),
                what: format!(
                    "{} at stamp {stamp_ns} ns, object {}: {} = {:?}",
                    m.topic, s.name, kv.key, kv.value
                ),
            })?;
        if let Some(v) = visibility.as_mut() {
            v.push(Visibility {
                stamp_ns,
                name: s.name,
                fraction,
            });
        }
    }
    Ok(())
}

/// One TFMessage of truth or estimates (or both: the estimate topic may be the ground truth
/// topic itself, a self-check). Only `field_from_object` is scored; estimates in another frame
/// or invalid are counted so the caller can say how many were left out.
fn read_transforms(
    m: &RawMessage,
    p: &str,
    estimate_topic: &str,
    inputs: &mut Inputs,
) -> Result<(), EvalError> {
    let is_truth = m.topic == GROUND_TRUTH_TOPIC;
    let is_estimate = m.topic == estimate_topic;
    let tf: TFMessage = m.decode().map_err(decode_err(p, m))?;
    for t in &tf.transforms {
        let Some(pose) = stamped_pose(t) else {
            warn!(
                topic = %m.topic, child = %t.child_frame_id,
                "transform with a non-finite or zero rotation skipped"
            );
            if is_estimate {
                inputs.foreign_parent += 1;
            }
            continue;
        };
        if t.header.frame_id != FIELD_FRAME {
            if is_estimate {
                inputs.foreign_parent += 1;
            }
            continue;
        }
        if is_truth {
            inputs.truth.push(pose.clone());
        }
        if is_estimate {
            inputs.estimates.push(pose);
        }
    }
    Ok(())
}

fn stamped_pose(t: &TransformStamped) -> Option<StampedPose> {
    let r = &t.transform.rotation;
    let q = Quaternion::new(r.w, r.x, r.y, r.z);
    let n = q.norm();
    let v = &t.transform.translation;
    if !(n.is_finite() && n > 1e-9 && v.x.is_finite() && v.y.is_finite() && v.z.is_finite()) {
        return None;
    }
    Some(StampedPose {
        stamp_ns: t.header.stamp.as_nanos(),
        name: t.child_frame_id.clone(),
        field_from_object: Isometry3::from_parts(
            Translation3::new(v.x, v.y, v.z),
            UnitQuaternion::from_quaternion(q),
        ),
    })
}

/// Mean, nearest-rank 95th percentile and maximum of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    /// Number of finite values in the sample (at least 1).
    pub n: usize,
    /// Arithmetic mean, in the sample's unit.
    pub mean: f64,
    /// Nearest-rank 95th percentile: the value at rank ceil(0.95 n).
    pub p95: f64,
    /// Largest value.
    pub max: f64,
}

impl Stats {
    /// None for an empty sample; non-finite values are ignored.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let rank = ((0.95 * n as f64).ceil() as usize).clamp(1, n);
        Some(Self {
            n,
            mean: v.iter().sum::<f64>() / n as f64,
            p95: v[rank - 1],
            max: v[n - 1],
        })
    }
}

/// One ground-truth object at one stamp and what the estimates made of it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Record {
    /// Ground-truth stamp (ns).
    pub stamp_ns: u64,
    /// Ground-truth frame name (for balls the truth's number, not the estimate's track).
    pub name: String,
    /// Robot, free tag or ball, from the form of `name` ([`ObjectClass::of`]).
    pub class: ObjectClass,
    /// Best camera's visible fraction; None when the bag has no visibility for it.
    pub visible_fraction: Option<f64>,
    /// Counts towards recall: its class threshold is met, or the bag has no visibility topic.
    pub visible: bool,
    /// Angle between the object's z axis and the field's z, degrees (0 for balls).
    pub tilt_deg: f64,
    /// Field position of the ground truth, metres.
    pub position: [f64; 3],
    /// The object's z axis (a tag's normal) in the field frame.
    pub normal: [f64; 3],
    /// The true report paired with it, if any.
    pub estimate: Option<String>,
    /// Distance from the paired estimate's position (mm); None without a true report.
    pub error_3d_mm: Option<f64>,
    /// Distance in the field's x-y plane from the paired estimate (mm).
    pub error_2d_mm: Option<f64>,
    /// Angle of R_est^T R_gt (degrees); None without a true report and for balls.
    pub orientation_error_deg: Option<f64>,
}

/// Why an estimate counts as a false report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FalseReason {
    /// No ground-truth object of that name (or no free ball) at that stamp.
    NoTruth,
    /// The paired ground truth is farther than the match distance.
    TooFar {
        /// Distance to the named ground truth, or for a ball to the nearest true ball (m).
        distance_m: f64,
    },
    /// A second estimate of the same (stamp, name).
    Duplicate,
}

/// An estimate that matched no ground-truth object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FalseReport {
    /// The estimate's stamp (ns).
    pub stamp_ns: u64,
    /// The estimate's child frame.
    pub name: String,
    /// Class decided from `name`.
    pub class: ObjectClass,
    /// The estimate's position in the field frame (m).
    pub position: [f64; 3],
    /// Which of the three false-report rules it broke.
    pub reason: FalseReason,
}

/// The numbers of one object class.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassScore {
    /// The class these numbers are of.
    pub class: ObjectClass,
    /// Ground-truth (stamp, object) pairs.
    pub truth: u64,
    /// The visible ones among `truth`: the denominator of recall.
    pub visible: u64,
    /// Visible ground-truth objects with a true report: the numerator of recall.
    pub visible_detected: u64,
    /// Scored estimates of this class (true and false).
    pub reports: u64,
    /// Estimates paired with a ground-truth object, visible or not.
    pub true_reports: u64,
    /// Estimates that are false reports (see [`FalseReason`]).
    pub false_reports: u64,
    /// True reports whose orientation error exceeds [`EvalOptions::flip_deg`]; 0 for balls.
    pub flips: u64,
    /// 3D position error of the true reports (mm); None without any.
    pub error_3d_mm: Option<Stats>,
    /// Field x-y position error of the true reports (mm).
    pub error_2d_mm: Option<Stats>,
    /// Orientation error of the true reports (degrees); None for balls.
    pub orientation_error_deg: Option<Stats>,
}

impl ClassScore {
    /// Share of visible objects with a true report; None when nothing was visible.
    pub fn recall(&self) -> Option<f64> {
        (self.visible > 0).then(|| self.visible_detected as f64 / self.visible as f64)
    }
}

/// Everything [`evaluate`] measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// One entry per class present in the ground truth or the estimates, in class order.
    pub scores: Vec<ClassScore>,
    /// One per ground-truth (stamp, object), ordered by stamp then name.
    pub records: Vec<Record>,
    /// Robots' and tags' false reports first, then balls' stamp by stamp.
    pub false_reports: Vec<FalseReport>,
    /// The bag had a visibility topic; without one every ground-truth object counted as visible.
    pub visibility_known: bool,
    /// Distinct ground-truth stamps.
    pub stamps: usize,
    /// Estimates left out as not `field`-relative or invalid ([`Inputs::foreign_parent`]).
    pub foreign_parent: u64,
}

impl Evaluation {
    /// The numbers of `class`; None when neither truth nor estimates had that class.
    pub fn score(&self, class: ObjectClass) -> Option<&ClassScore> {
        self.scores.iter().find(|s| s.class == class)
    }

    /// Flips over all classes.
    pub fn flips(&self) -> u64 {
        self.scores.iter().map(|s| s.flips).sum()
    }
}

/// Reads and scores one bag.
pub fn evaluate_bag(path: &Path, options: &EvalOptions) -> Result<Evaluation, EvalError> {
    Ok(evaluate(&read_bag(path, options)?, options))
}

fn position(p: &Isometry3<f64>) -> [f64; 3] {
    let t = p.translation.vector;
    [t.x, t.y, t.z]
}

/// Scores the estimates against the ground truth (see the crate doc for the definitions).
pub fn evaluate(inputs: &Inputs, options: &EvalOptions) -> Evaluation {
    let visibility = best_visibility(inputs);
    let truth = first_truth(inputs);
    let mut stamps: Vec<u64> = truth.keys().map(|k| k.0).collect();
    stamps.dedup();

    let max_d = options.max_match_distance_m;
    let mut pairing = Pairing::default();
    let balls = pairing.pair_by_name(&inputs.estimates, &truth, max_d);
    for (stamp, estimates) in &balls {
        pairing.pair_balls(*stamp, estimates, &truth, max_d);
    }
    let Pairing {
        paired,
        false_reports,
    } = pairing;

    let mut records = Vec::new();
    for (&(stamp_ns, name), t) in &truth {
        let class = ObjectClass::of(name);
        let fraction = visibility.get(&(stamp_ns, name)).copied();
        let threshold = if class == ObjectClass::Ball {
            options.ball_min_visible_fraction
        } else {
            options.tag_min_visible_fraction
        };
        let visible = match (&inputs.visibility, fraction) {
            (None, _) => true,
            (Some(_), Some(f)) => f >= threshold,
            (Some(_), None) => false,
        };
        let estimate = paired.get(&(stamp_ns, name)).copied();
        records.push(record_of(t, class, fraction, visible, estimate));
    }

    let mut classes: Vec<ObjectClass> = records
        .iter()
        .map(|r| r.class)
        .chain(inputs.estimates.iter().map(|e| ObjectClass::of(&e.name)))
        .collect();
    classes.sort();
    classes.dedup();
    let scores = classes
        .into_iter()
        .map(|class| class_score(class, &records, inputs, &false_reports, options.flip_deg))
        .collect();
    Evaluation {
        scores,
        records,
        false_reports,
        visibility_known: inputs.visibility.is_some(),
        stamps: stamps.len(),
        foreign_parent: inputs.foreign_parent,
    }
}

/// Several cameras may see one object; it counts as visible when the best of them does.
fn best_visibility(inputs: &Inputs) -> HashMap<(u64, &str), f64> {
    let mut visibility: HashMap<(u64, &str), f64> = HashMap::new();
    if let Some(vs) = &inputs.visibility {
        for v in vs {
            let e = visibility
                .entry((v.stamp_ns, v.name.as_str()))
                .or_insert(0.0);
            *e = e.max(v.fraction);
        }
    }
    visibility
}

/// The ground truth keyed by (stamp, name); a repeated key keeps its first pose, so a
/// duplicate in the truth does not make one object count twice.
fn first_truth(inputs: &Inputs) -> BTreeMap<(u64, &str), &StampedPose> {
    let mut truth: BTreeMap<(u64, &str), &StampedPose> = BTreeMap::new();
    for t in &inputs.truth {
        truth.entry((t.stamp_ns, t.name.as_str())).or_insert(t);
    }
    truth
}

fn distance(a: &StampedPose, b: &StampedPose) -> f64 {
    (a.field_from_object.translation.vector - b.field_from_object.translation.vector).norm()
}

/// What pairing found: each (stamp, truth name) with its true report, and the false reports in
/// the order they were found (robots and tags first, then balls stamp by stamp).
#[derive(Default)]
struct Pairing<'a> {
    paired: HashMap<(u64, &'a str), &'a StampedPose>,
    false_reports: Vec<FalseReport>,
}

impl<'a> Pairing<'a> {
    fn push_false(&mut self, e: &StampedPose, reason: FalseReason) {
        self.false_reports.push(FalseReport {
            stamp_ns: e.stamp_ns,
            name: e.name.clone(),
            class: ObjectClass::of(&e.name),
            position: position(&e.field_from_object),
            reason,
        })
    }

    /// Robots and tags carry their identity in the frame name, so they pair by (stamp, name);
    /// balls do not (a track number), and are returned per stamp for [`Self::pair_balls`].
    fn pair_by_name(
        &mut self,
        estimates: &'a [StampedPose],
        truth: &BTreeMap<(u64, &'a str), &'a StampedPose>,
        max_d: f64,
    ) -> BTreeMap<u64, Vec<&'a StampedPose>> {
        let mut seen: HashMap<(u64, &str), ()> = HashMap::new();
        let mut balls: BTreeMap<u64, Vec<&StampedPose>> = BTreeMap::new();
        for e in estimates {
            if ObjectClass::of(&e.name) == ObjectClass::Ball {
                balls.entry(e.stamp_ns).or_default().push(e);
                continue;
            }
            let key = (e.stamp_ns, e.name.as_str());
            if seen.insert(key, ()).is_some() {
                self.push_false(e, FalseReason::Duplicate);
                continue;
            }
            match truth.get(&key) {
                None => self.push_false(e, FalseReason::NoTruth),
                Some(t) => {
                    let d = distance(e, t);
                    if d > max_d {
                        self.push_false(e, FalseReason::TooFar { distance_m: d });
                    } else {
                        self.paired.insert(key, e);
                    }
                }
            }
        }
        balls
    }

    /// Greedy nearest pairs at one stamp, closest first: a ball estimate takes the nearest
    /// free true ball, whatever its number.
    fn pair_balls(
        &mut self,
        stamp: u64,
        estimates: &[&'a StampedPose],
        truth: &BTreeMap<(u64, &'a str), &'a StampedPose>,
        max_d: f64,
    ) {
        let gt: Vec<&StampedPose> = truth
            .range((stamp, "")..)
            .take_while(|(k, _)| k.0 == stamp)
            .filter(|(k, _)| ObjectClass::of(k.1) == ObjectClass::Ball)
            .map(|(_, t)| *t)
            .collect();
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (ei, e) in estimates.iter().enumerate() {
            for (gi, g) in gt.iter().enumerate() {
                pairs.push((distance(e, g), ei, gi));
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut e_used = vec![false; estimates.len()];
        let mut g_used = vec![false; gt.len()];
        for (d, ei, gi) in pairs {
            if d > max_d || e_used[ei] || g_used[gi] {
                continue;
            }
            e_used[ei] = true;
            g_used[gi] = true;
            self.paired
                .insert((stamp, gt[gi].name.as_str()), estimates[ei]);
        }
        for (ei, e) in estimates.iter().enumerate() {
            if !e_used[ei] {
                let nearest = gt.iter().map(|g| distance(e, g)).reduce(f64::min);
                let reason = match nearest {
                    Some(distance_m) => FalseReason::TooFar { distance_m },
                    None => FalseReason::NoTruth,
                };
                self.push_false(e, reason);
            }
        }
    }
}

/// One truth object's record: where it was, how it was tilted, and how far its true report (if
/// any) was off; orientation error is the angle of `object_from_estimate`.
fn record_of(
    t: &StampedPose,
    class: ObjectClass,
    fraction: Option<f64>,
    visible: bool,
    estimate: Option<&StampedPose>,
) -> Record {
    let gt = &t.field_from_object;
    let tilt_deg = if class.has_orientation() {
        (gt.rotation * Vector3::z())
            .angle(&Vector3::z())
            .to_degrees()
    } else {
        0.0
    };
    let mut record = Record {
        stamp_ns: t.stamp_ns,
        name: t.name.clone(),
        class,
        visible_fraction: fraction,
        visible,
        tilt_deg,
        position: position(gt),
        normal: {
            let z = gt.rotation * Vector3::z();
            [z.x, z.y, z.z]
        },
        estimate: None,
        error_3d_mm: None,
        error_2d_mm: None,
        orientation_error_deg: None,
    };
    if let Some(e) = estimate {
        let d = e.field_from_object.translation.vector - gt.translation.vector;
        record.estimate = Some(e.name.clone());
        record.error_3d_mm = Some(d.norm() * 1000.0);
        record.error_2d_mm = Some(d.xy().norm() * 1000.0);
        if class.has_orientation() {
            record.orientation_error_deg = Some(
                (e.field_from_object.rotation.inverse() * gt.rotation)
                    .angle()
                    .to_degrees(),
            );
        }
    }
    record
}

/// The counts and error statistics of one class; errors are over every true report, visible
/// or not, while recall counts only the visible.
fn class_score(
    class: ObjectClass,
    records: &[Record],
    inputs: &Inputs,
    false_reports: &[FalseReport],
    flip_deg: f64,
) -> ClassScore {
    let rs: Vec<&Record> = records.iter().filter(|r| r.class == class).collect();
    let detected: Vec<&&Record> = rs.iter().filter(|r| r.estimate.is_some()).collect();
    ClassScore {
        class,
        truth: rs.len() as u64,
        visible: rs.iter().filter(|r| r.visible).count() as u64,
        visible_detected: rs
            .iter()
            .filter(|r| r.visible && r.estimate.is_some())
            .count() as u64,
        reports: inputs
            .estimates
            .iter()
            .filter(|e| ObjectClass::of(&e.name) == class)
            .count() as u64,
        true_reports: detected.len() as u64,
        false_reports: false_reports.iter().filter(|f| f.class == class).count() as u64,
        flips: detected
            .iter()
            .filter(|r| r.orientation_error_deg.is_some_and(|o| o > flip_deg))
            .count() as u64,
        error_3d_mm: Stats::of(detected.iter().filter_map(|r| r.error_3d_mm)),
        error_2d_mm: Stats::of(detected.iter().filter_map(|r| r.error_2d_mm)),
        orientation_error_deg: Stats::of(detected.iter().filter_map(|r| r.orientation_error_deg)),
    }
}

#[cfg(test)]
mod tests;
