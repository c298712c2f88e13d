//! Ball scoring: skytrack's `/balls` (the truth, BallArray in `field`) against a robot's ball
//! estimates (BallArray or PointStamped, in any frame its bag's TF tree, plus `--fixed-tf`,
//! resolves to `field`).
//!
//! - Time: each estimate message is paired with the truth message nearest in stamp, kept when
//!   within `t_max_diff` (no interpolation: balls carry no identity to interpolate along).
//!   Estimate messages without one are counted `uncovered`, not scored.
//! - Space: all on the ground plane, z is not used (a robot's ball z is often 0 or the radius,
//!   skytrack's the centre's height). Estimate and truth balls of a pair are matched one to one,
//!   greedily by ascending x/y distance, within `gate_m`; with balls further apart than the gate
//!   (the usual case) this is the optimal matching.
//! - Counts: a matched estimate ball is a true positive (its x/y distance to the truth ball is
//!   its position error), an unmatched one a false report, an unmatched truth ball a miss (the
//!   robot published at that stamp and did not report it). Precision `tp / (tp + false)`,
//!   recall `tp / (tp + misses)`. A truth ball the robot could not have seen (behind it, out of
//!   its range) is a miss too: the distance bins tell those apart.
//! - Distance bins: by the x/y distance from the robot to the truth ball (true positives,
//!   misses) or to the reported ball (false reports). The robot's position is `field ->
//!   robot_frame` in the truth bag's TF tree when `robot_frame` is given (skytrack's
//!   `robot_3`); without it, the origin of the estimate message's own frame resolved to `field`
//!   when that frame moves against `field` (its chain holds a dynamic transform: a robot-fixed
//!   frame such as `base_footprint`); otherwise (balls in `field` or `map`) there is no binning.
//!   Balls without a robot position are counted `unbinned`.
//! - PointStamped: one ball per message; messages of one stamp and frame are one report.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Point3, Vector2, Vector3};
use serde::Serialize;
use skytrack_bag::BagReader;
use skytrack_msgs::RosMessage;
use skytrack_msgs::geometry_stamped::PointStamped;
use skytrack_msgs::soccer_vision_3d_msgs::BallArray;
use tracing::warn;

use crate::error::CompareError;
use crate::source::{Source, TF_TOPIC};
use crate::stats::Stats;
use crate::tf_tree::{FixedTf, TfTree};

/// How balls are paired and binned.
#[derive(Debug, Clone, PartialEq)]
pub struct BallOptions {
    /// Largest x/y distance (m) of an estimate ball from the truth ball it is matched to.
    pub gate_m: f64,
    /// Largest stamp difference (s) between an estimate message and its truth message.
    pub t_max_diff: f64,
    /// Upper edges of the distance bins (m), ascending; a last bin holds everything beyond.
    pub bins: Vec<f64>,
    /// The robot's frame in the truth bag's TF tree (`field -> robot_frame`), for the bins.
    pub robot_frame: Option<String>,
    /// The frame balls are scored in.
    pub field_frame: String,
    /// Added to the estimate's stamps to put them on the truth's clock (`--t-offset`; e.g. the
    /// offset the pose comparison found for the same robot). The estimate's own TF is still
    /// looked up at its own stamps.
    pub t_offset: f64,
}

impl Default for BallOptions {
    fn default() -> Self {
        Self {
            gate_m: 0.5,
            t_max_diff: 0.05,
            bins: vec![1.0, 2.0, 3.0, 4.5],
            robot_frame: None,
            field_frame: skytrack_msgs::frames::FIELD_FRAME.to_owned(),
            t_offset: 0.0,
        }
    }
}

impl BallOptions {
    /// Refuses a gate or tolerance that is not a positive (non-negative) number, and bins that
    /// are not positive and ascending.
    pub fn validate(&self) -> Result<(), CompareError> {
        if !(self.gate_m.is_finite() && self.gate_m > 0.0) {
            return Err(CompareError::Invalid(format!(
                "--ball-gate {}: must be a positive number of metres",
                self.gate_m
            )));
        }
        if !(self.t_max_diff.is_finite() && self.t_max_diff >= 0.0) {
            return Err(CompareError::Invalid(format!(
                "--ball-t-max-diff {}: must be a non-negative number of seconds",
                self.t_max_diff
            )));
        }
        if !self.t_offset.is_finite() {
            return Err(CompareError::Invalid(format!(
                "--t-offset {}: must be a number of seconds",
                self.t_offset
            )));
        }
        let ok = self.bins.iter().all(|b| b.is_finite() && *b > 0.0)
            && self.bins.windows(2).all(|w| w[0] < w[1]);
        if !ok {
            return Err(CompareError::Invalid(format!(
                "--ball-bins {:?}: must be positive and ascending, e.g. 1,2,3,4.5",
                self.bins
            )));
        }
        Ok(())
    }
}

/// One message's balls as read: its stamp and the ball centres in its frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BallMessage {
    /// Header stamp (s).
    pub stamp: f64,
    /// Header frame.
    pub frame_id: String,
    /// Ball centres in `frame_id` (m).
    pub balls: Vec<Vector3<f64>>,
}

/// One message's balls in the field frame, with the robot's position then when known.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldBalls {
    /// Header stamp (s).
    pub stamp: f64,
    /// Ball centres in `field` (m).
    pub balls: Vec<Vector3<f64>>,
    /// The robot in `field` (m), for the distance bins.
    pub robot: Option<Vector3<f64>>,
}

/// Counts, rates and position error over a set of pairs (all of them, or one distance bin).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BallScores {
    /// Estimate balls matched to a truth ball within the gate.
    pub true_positives: usize,
    /// Estimate balls with no truth ball within the gate.
    pub false_reports: usize,
    /// Truth balls of a paired message that no estimate ball matched.
    pub misses: usize,
    /// `true_positives + misses`.
    pub truth_balls: usize,
    /// `true_positives + false_reports`.
    pub estimate_balls: usize,
    /// `tp / (tp + false_reports)`; null without an estimate ball.
    pub precision: Option<f64>,
    /// `tp / (tp + misses)`; null without a truth ball.
    pub recall: Option<f64>,
    /// x/y position error of the true positives (m); null without one.
    pub error: Option<Stats>,
}

impl BallScores {
    fn of(tp_errors: &[f64], false_reports: usize, misses: usize) -> Self {
        let tp = tp_errors.len();
        let ratio = |n: usize, d: usize| (d > 0).then(|| n as f64 / d as f64);
        Self {
            true_positives: tp,
            false_reports,
            misses,
            truth_balls: tp + misses,
            estimate_balls: tp + false_reports,
            precision: ratio(tp, tp + false_reports),
            recall: ratio(tp, tp + misses),
            error: Stats::of(tp_errors),
        }
    }
}

/// One distance bin: `[from_m, to_m)` from the robot (`to_m` null: no upper edge).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BallBin {
    /// Lower edge (m).
    pub from_m: f64,
    /// Upper edge (m); null for the last bin.
    pub to_m: Option<f64>,
    /// The bin's counts and error.
    #[serde(flatten)]
    pub scores: BallScores,
}

impl BallBin {
    /// `0-1`, `4.5-`: for tables.
    pub fn label(&self) -> String {
        match self.to_m {
            Some(to) => format!("{}-{} m", self.from_m, to),
            None => format!(">{} m", self.from_m),
        }
    }
}

/// One matched pair, for plots and exports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BallMatch {
    /// Estimate stamp (s).
    pub stamp: f64,
    /// Truth ball x, y in `field` (m).
    pub truth: [f64; 2],
    /// Estimate ball x, y in `field` (m).
    pub estimate: [f64; 2],
    /// x/y distance between them (m).
    pub error: f64,
    /// x/y distance from the robot to the truth ball (m), when the robot's position is known.
    pub robot_distance: Option<f64>,
}

/// The result of one ball comparison: `--json`'s object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BallReport {
    /// Name of the truth source.
    pub truth: String,
    /// Name of the estimate source.
    pub estimate: String,
    /// The matching gate (m).
    pub gate_m: f64,
    /// The stamp tolerance (s).
    pub t_max_diff_s: f64,
    /// Added to the estimate's stamps (s).
    pub t_offset_s: f64,
    /// Where the robot's position for the bins came from; null: no binning.
    pub robot_position: Option<String>,
    /// Estimate messages read.
    pub messages: usize,
    /// Estimate messages paired with a truth message.
    pub covered: usize,
    /// Estimate messages with no truth message within `t_max_diff_s`.
    pub uncovered: usize,
    /// Estimate messages whose frame TF could not give at their stamp (a gap), not scored.
    pub no_tf: usize,
    /// `covered / messages`.
    pub coverage: f64,
    /// Over every paired message.
    pub balls: BallScores,
    /// By distance from the robot (empty without a robot position).
    pub bins: Vec<BallBin>,
    /// Balls (of any kind) counted without a robot position at their stamp.
    pub unbinned: usize,
    /// Every true positive (not in the JSON).
    #[serde(skip)]
    pub matches: Vec<BallMatch>,
    /// Each false report's x, y in `field` (m), for plots (not in the JSON).
    #[serde(skip)]
    pub false_xy: Vec<[f64; 2]>,
    /// Each missed truth ball's x, y in `field` (m), for plots (not in the JSON).
    #[serde(skip)]
    pub missed_xy: Vec<[f64; 2]>,
}

/// Whether the truth argument names a BallArray topic (then `skytrack compare` scores balls).
/// Any other source, or a topic the bag lacks, is not (the pose path reports those).
pub fn is_ball_truth(truth: &Source) -> Result<bool, CompareError> {
    let Source::Topic { bag, topic } = truth else {
        return Ok(false);
    };
    let reader = open(bag)?;
    Ok(reader
        .topics()
        .iter()
        .any(|t| t.name == *topic && t.type_name == BallArray::TYPE_NAME))
}

fn bag_err(path: &Path) -> impl Fn(skytrack_bag::BagError) -> CompareError + '_ {
    move |source| CompareError::Bag {
        path: path.to_path_buf(),
        source: Box::new(source),
    }
}

fn open(path: &Path) -> Result<BagReader, CompareError> {
    BagReader::open(path).map_err(bag_err(path))
}

/// Reads a BallArray or PointStamped topic, sorted by stamp; balls with a non-finite
/// coordinate are skipped with a warning. `name` names the source in errors.
pub fn read_balls(path: &Path, topic: &str, name: &str) -> Result<Vec<BallMessage>, CompareError> {
    let reader = open(path)?;
    let topics = reader.topics();
    let Some(info) = topics.iter().find(|t| t.name == topic) else {
        return Err(CompareError::MissingTopic {
            path: path.to_path_buf(),
            topic: topic.to_owned(),
            topics: topics
                .iter()
                .map(|t| format!("{} [{}]", t.name, t.type_name))
                .collect::<Vec<_>>()
                .join(", "),
        });
    };
    let is_array = info.type_name == BallArray::TYPE_NAME;
    if !is_array && info.type_name != PointStamped::TYPE_NAME {
        return Err(CompareError::WrongBallType {
            path: path.to_path_buf(),
            topic: topic.to_owned(),
            type_name: info.type_name.clone(),
        });
    }
    let finite = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
    let mut skipped = 0usize;
    let mut out = Vec::new();
    // PointStamped: one ball a message, grouped by (stamp, frame) into one report.
    let mut points: BTreeMap<(u64, String), Vec<Vector3<f64>>> = BTreeMap::new();
    for m in reader.messages(Some(&[topic])).map_err(bag_err(path))? {
        let m = m.map_err(bag_err(path))?;
        if is_array {
            let v: BallArray = m.decode().map_err(bag_err(path))?;
            let all = v.balls.len();
            let balls: Vec<Vector3<f64>> = v
                .balls
                .iter()
                .map(|b| Vector3::new(b.center.x, b.center.y, b.center.z))
                .filter(finite)
                .collect();
            skipped += all - balls.len();
            out.push(BallMessage {
                stamp: v.header.stamp.as_secs_f64(),
                frame_id: v.header.frame_id,
                balls,
            });
        } else {
            let v: PointStamped = m.decode().map_err(bag_err(path))?;
            let p = Vector3::new(v.point.x, v.point.y, v.point.z);
            let group = points
                .entry((v.header.stamp.as_nanos(), v.header.frame_id))
                .or_default();
            if finite(&p) {
                group.push(p);
            } else {
                skipped += 1;
            }
        }
    }
    out.extend(
        points
            .into_iter()
            .map(|((ns, frame_id), balls)| BallMessage {
                stamp: skytrack_msgs::builtin_interfaces::Time::from_nanos(ns).as_secs_f64(),
                frame_id,
                balls,
            }),
    );
    if skipped > 0 {
        warn!(
            source = name,
            skipped, "balls with a non-finite coordinate skipped"
        );
    }
    if out.is_empty() {
        return Err(CompareError::NoBalls {
            source_name: name.to_owned(),
        });
    }
    out.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
    Ok(out)
}

/// Where the robot's position comes from.
enum Robot<'a> {
    /// `field -> frame` in the truth's tree.
    Truth(crate::tf_tree::TfChain<'a>),
    /// The estimate frame's origin, when that frame moves against `field`.
    EstimateFrame,
    None,
}

/// The messages put in `field` through `tree` (read only when a frame needs it), with the robot
/// position `robot` gives; the second value counts messages TF could not give at their stamp.
/// `t_offset` moves the stamps onto the truth's clock: `tree` is read at a message's own
/// stamp, the truth's robot position and the output at the moved one.
fn to_field(
    messages: &[BallMessage],
    tree: &TfTree,
    field: &str,
    robot: &Robot<'_>,
    t_offset: f64,
) -> Result<(Vec<FieldBalls>, usize), CompareError> {
    let mut chains = HashMap::new();
    let mut out = Vec::with_capacity(messages.len());
    let mut no_tf = 0usize;
    for m in messages {
        if !chains.contains_key(m.frame_id.as_str()) {
            chains.insert(m.frame_id.as_str(), tree.chain(field, &m.frame_id)?);
        }
        let chain = &chains[m.frame_id.as_str()];
        let Some(field_from_frame) = chain.at(m.stamp) else {
            no_tf += 1;
            continue;
        };
        let robot = match robot {
            Robot::Truth(c) => c.at(m.stamp + t_offset).map(|p| p.translation.vector),
            Robot::EstimateFrame if !chain.is_static() => Some(field_from_frame.translation.vector),
            _ => None,
        };
        out.push(FieldBalls {
            stamp: m.stamp + t_offset,
            balls: m
                .balls
                .iter()
                .map(|b| (field_from_frame * Point3::from(*b)).coords)
                .collect(),
            robot,
        });
    }
    Ok((out, no_tf))
}

/// A bag's tree for the frames `messages` name besides `field` (and `robot_frame`): the TF
/// topic and /tf_static when present, with the fixed transforms; empty when nothing is needed.
fn tree_for(
    bag: &Path,
    name: &str,
    messages: &[BallMessage],
    field: &str,
    robot_frame: Option<&str>,
    fixed: &[FixedTf],
) -> Result<TfTree, CompareError> {
    let needed = robot_frame.is_some() || messages.iter().any(|m| m.frame_id != field);
    let mut tree = if needed {
        TfTree::read_if_present(bag, TF_TOPIC)?
    } else {
        TfTree::new(name)
    };
    tree.name = name.to_owned();
    FixedTf::add_all(fixed, &mut tree)?;
    Ok(tree)
}

fn topic_of<'a>(src: &'a Source, name: &str) -> Result<(&'a Path, &'a str), CompareError> {
    match src {
        Source::Topic { bag, topic } => Ok((bag, topic)),
        _ => Err(CompareError::Invalid(format!(
            "{name}: ball scoring needs BAG:TOPIC, a BallArray or PointStamped topic (e.g. robot.mcap:/robot_3/balls)"
        ))),
    }
}

/// Reads both ball topics, puts them in `field` (each through its own bag's TF tree plus
/// `fixed`) and scores the estimate: what `skytrack compare` does for a BallArray truth.
pub fn compare_balls(
    truth: &Source,
    truth_name: &str,
    estimate: &Source,
    estimate_name: &str,
    fixed: &[FixedTf],
    options: &BallOptions,
) -> Result<BallReport, CompareError> {
    options.validate()?;
    let field = options.field_frame.as_str();
    let (tbag, ttopic) = topic_of(truth, truth_name)?;
    let (ebag, etopic) = topic_of(estimate, estimate_name)?;
    let truth_msgs = read_balls(tbag, ttopic, truth_name)?;
    let est_msgs = read_balls(ebag, etopic, estimate_name)?;

    let robot_frame = options.robot_frame.as_deref();
    let truth_tree = tree_for(tbag, truth_name, &truth_msgs, field, robot_frame, fixed)?;
    let est_tree = tree_for(ebag, estimate_name, &est_msgs, field, None, fixed)?;
    let (robot, robot_position) = match robot_frame {
        Some(f) => (
            Robot::Truth(truth_tree.chain(field, f)?),
            Some(format!("{field} -> {f} from the TF of {}", tbag.display())),
        ),
        None => {
            // the estimate's frames that move against field are robot-fixed
            let moving: Vec<&str> = {
                let mut v: Vec<&str> = est_msgs.iter().map(|m| m.frame_id.as_str()).collect();
                v.sort_unstable();
                v.dedup();
                v.into_iter()
                    .filter(|f| {
                        est_tree
                            .chain(field, f)
                            .is_ok_and(|c| !c.is_identity() && !c.is_static())
                    })
                    .collect()
            };
            if moving.is_empty() {
                (Robot::None, None)
            } else {
                (
                    Robot::EstimateFrame,
                    Some(format!(
                        "origin of {} from the TF of {}",
                        moving.join(", "),
                        ebag.display()
                    )),
                )
            }
        }
    };
    let (truth_field, _) = to_field(&truth_msgs, &truth_tree, field, &Robot::None, 0.0)?;
    let (est_field, no_tf) = to_field(&est_msgs, &est_tree, field, &robot, options.t_offset)?;
    let mut report = score_balls(&truth_field, &est_field, options);
    report.truth = truth_name.to_owned();
    report.estimate = estimate_name.to_owned();
    report.robot_position = robot_position;
    report.messages = est_msgs.len();
    report.no_tf = no_tf;
    report.coverage = report.covered as f64 / est_msgs.len() as f64;
    if report.covered == 0 {
        let span = |s: &mut dyn Iterator<Item = f64>| {
            let v: Vec<f64> = s.collect();
            (
                v.first().copied().unwrap_or(f64::NAN),
                v.last().copied().unwrap_or(f64::NAN),
            )
        };
        let (truth_start, truth_end) = span(&mut truth_field.iter().map(|m| m.stamp));
        let (estimate_start, estimate_end) = span(&mut est_msgs.iter().map(|m| m.stamp));
        return Err(CompareError::NoBallOverlap {
            truth: truth_name.to_owned(),
            estimate: estimate_name.to_owned(),
            truth_start,
            truth_end,
            estimate_start,
            estimate_end,
            t_max_diff: options.t_max_diff,
        });
    }
    Ok(report)
}

/// Which kind of ball an outcome is.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Tp(f64),
    False,
    Miss,
}

/// Scores `estimate` against `truth` (both in `field`, sorted by stamp). Names, `messages`
/// and `coverage` are the caller's to fill in ([`compare_balls`] does).
pub fn score_balls(
    truth: &[FieldBalls],
    estimate: &[FieldBalls],
    options: &BallOptions,
) -> BallReport {
    let mut outcomes: Vec<(Kind, Option<f64>)> = Vec::new();
    let mut matches = Vec::new();
    let (mut false_xy, mut missed_xy) = (Vec::new(), Vec::new());
    let (mut covered, mut uncovered) = (0usize, 0usize);
    let xy = |v: &Vector3<f64>| Vector2::new(v.x, v.y);
    for e in estimate {
        let Some(t) = nearest(truth, e.stamp, options.t_max_diff) else {
            uncovered += 1;
            continue;
        };
        covered += 1;
        let dist_to_robot = |b: &Vector3<f64>| e.robot.map(|r| (xy(b) - xy(&r)).norm());
        let pairs = greedy_match(&e.balls, &t.balls, options.gate_m);
        let mut truth_used = vec![false; t.balls.len()];
        let mut est_used = vec![false; e.balls.len()];
        for &(i, j, d) in &pairs {
            est_used[i] = true;
            truth_used[j] = true;
            let rd = dist_to_robot(&t.balls[j]);
            outcomes.push((Kind::Tp(d), rd));
            matches.push(BallMatch {
                stamp: e.stamp,
                truth: [t.balls[j].x, t.balls[j].y],
                estimate: [e.balls[i].x, e.balls[i].y],
                error: d,
                robot_distance: rd,
            });
        }
        for (i, b) in e.balls.iter().enumerate() {
            if !est_used[i] {
                outcomes.push((Kind::False, dist_to_robot(b)));
                false_xy.push([b.x, b.y]);
            }
        }
        for (j, b) in t.balls.iter().enumerate() {
            if !truth_used[j] {
                outcomes.push((Kind::Miss, dist_to_robot(b)));
                missed_xy.push([b.x, b.y]);
            }
        }
    }
    let scores = |f: &dyn Fn(Option<f64>) -> bool| {
        let sel = outcomes.iter().filter(|(_, d)| f(*d));
        let (mut errs, mut fr, mut mi) = (Vec::new(), 0, 0);
        for (k, _) in sel {
            match k {
                Kind::Tp(d) => errs.push(*d),
                Kind::False => fr += 1,
                Kind::Miss => mi += 1,
            }
        }
        BallScores::of(&errs, fr, mi)
    };
    let any_robot = outcomes.iter().any(|(_, d)| d.is_some());
    let mut bins = Vec::new();
    if any_robot {
        let mut from = 0.0;
        for to in options.bins.iter().copied().map(Some).chain([None]) {
            let s = scores(&|d| d.is_some_and(|d| d >= from && to.is_none_or(|to| d < to)));
            bins.push(BallBin {
                from_m: from,
                to_m: to,
                scores: s,
            });
            from = to.unwrap_or(from);
        }
    }
    BallReport {
        truth: String::new(),
        estimate: String::new(),
        gate_m: options.gate_m,
        t_max_diff_s: options.t_max_diff,
        t_offset_s: options.t_offset,
        robot_position: None,
        messages: estimate.len(),
        covered,
        uncovered,
        no_tf: 0,
        coverage: if estimate.is_empty() {
            0.0
        } else {
            covered as f64 / estimate.len() as f64
        },
        balls: scores(&|_| true),
        bins,
        unbinned: outcomes.iter().filter(|(_, d)| d.is_none()).count(),
        matches,
        false_xy,
        missed_xy,
    }
}

/// The truth message nearest `t` within `max_diff` (the earlier on a tie).
fn nearest(truth: &[FieldBalls], t: f64, max_diff: f64) -> Option<&FieldBalls> {
    let k = truth.partition_point(|m| m.stamp < t);
    let before = k.checked_sub(1).map(|i| &truth[i]);
    let after = truth.get(k);
    let best = match (before, after) {
        (Some(b), Some(a)) => {
            if t - b.stamp <= a.stamp - t {
                b
            } else {
                a
            }
        }
        (Some(b), None) => b,
        (None, Some(a)) => a,
        (None, None) => return None,
    };
    ((best.stamp - t).abs() <= max_diff + 1e-9).then_some(best)
}

/// One-to-one pairs `(estimate, truth, x/y distance)` within `gate`, nearest first.
fn greedy_match(
    est: &[Vector3<f64>],
    truth: &[Vector3<f64>],
    gate: f64,
) -> Vec<(usize, usize, f64)> {
    let mut cand = Vec::new();
    for (i, e) in est.iter().enumerate() {
        for (j, t) in truth.iter().enumerate() {
            let d = (e.xy() - t.xy()).norm();
            if d <= gate {
                cand.push((i, j, d));
            }
        }
    }
    cand.sort_by(|a, b| a.2.total_cmp(&b.2));
    let (mut ue, mut ut) = (vec![false; est.len()], vec![false; truth.len()]);
    let mut out = Vec::new();
    for (i, j, d) in cand {
        if !ue[i] && !ut[j] {
            ue[i] = true;
            ut[j] = true;
            out.push((i, j, d));
        }
    }
    out
}

/// The table printed on stdout: one block per estimate, overall and per distance bin.
pub fn format_ball_table(reports: &[BallReport]) -> String {
    let mut out = String::new();
    let pct = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{:.1}%", 100.0 * v));
    let m = |s: &Option<Stats>, f: fn(&Stats) -> f64| {
        s.as_ref().map_or("-".into(), |s| format!("{:.4}", f(s)))
    };
    for r in reports {
        let _ = writeln!(out, "balls {}  (truth {})", r.estimate, r.truth);
        let _ = writeln!(
            out,
            "  messages {}  covered {}  uncovered {}  no tf {}  coverage {:.1}%  gate {} m  t-max-diff {} s",
            r.messages,
            r.covered,
            r.uncovered,
            r.no_tf,
            100.0 * r.coverage,
            r.gate_m,
            r.t_max_diff_s
        );
        match &r.robot_position {
            Some(p) => {
                let _ = writeln!(out, "  robot position: {p}  (unbinned {})", r.unbinned);
            }
            None => {
                let _ = writeln!(
                    out,
                    "  robot position: unknown (no distance bins; --robot-frame FRAME gives them)"
                );
            }
        }
        let _ = writeln!(
            out,
            "  {:<10} {:>6} {:>6} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
            "distance",
            "tp",
            "false",
            "miss",
            "precision",
            "recall",
            "rmse",
            "mean",
            "median",
            "max"
        );
        let row = |out: &mut String, label: &str, s: &BallScores| {
            let _ = writeln!(
                out,
                "  {label:<10} {:>6} {:>6} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
                s.true_positives,
                s.false_reports,
                s.misses,
                pct(s.precision),
                pct(s.recall),
                m(&s.error, |s| s.rmse),
                m(&s.error, |s| s.mean),
                m(&s.error, |s| s.median),
                m(&s.error, |s| s.max),
            );
        };
        row(&mut out, "all", &r.balls);
        for b in &r.bins {
            row(&mut out, &b.label(), &b.scores);
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)] // a failing test stops with its message
mod tests {
    use super::*;
    use nalgebra::{Isometry3, UnitQuaternion};
    use skytrack_bag::{BagWriter, WriterOptions};
    use skytrack_msgs::builtin_interfaces::Time;
    use skytrack_msgs::geometry_msgs::Point;
    use skytrack_msgs::geometry_stamped::PoseStamped;
    use skytrack_msgs::soccer_vision_3d_msgs::Ball;
    use skytrack_msgs::std_msgs::Header;
    use skytrack_msgs::tf2_msgs::TFMessage;

    use crate::source::transform_stamped;

    /// Two balls rolling slowly (0.2 and 0.3 m/s), sampled at 20 Hz for 1 s from 10 s, in `field`.
    fn truth_balls(t: f64) -> Vec<Vector3<f64>> {
        vec![
            Vector3::new(1.0 + 0.2 * (t - 10.0), 0.5, 0.05),
            Vector3::new(-2.0, -1.0 + 0.3 * (t - 10.0), 0.05),
        ]
    }

    fn stamps() -> Vec<f64> {
        (0..20).map(|i| 10.0 + i as f64 * 0.05).collect()
    }

    fn field_balls(
        f: impl Fn(f64) -> Vec<Vector3<f64>>,
        robot: Option<Vector3<f64>>,
    ) -> Vec<FieldBalls> {
        stamps()
            .into_iter()
            .map(|t| FieldBalls {
                stamp: t,
                balls: f(t),
                robot,
            })
            .collect()
    }

    #[test]
    fn every_ball_off_by_a_tenth_in_x_scores_an_error_of_a_tenth() {
        let truth = field_balls(truth_balls, None);
        let est = field_balls(
            |t| {
                truth_balls(t)
                    .into_iter()
                    .map(|b| b + Vector3::new(0.1, 0.0, 0.3))
                    .collect()
            },
            None,
        );
        let r = score_balls(&truth, &est, &BallOptions::default());
        let s = &r.balls;
        assert_eq!((s.true_positives, s.false_reports, s.misses), (40, 0, 0));
        assert_eq!((s.precision, s.recall), (Some(1.0), Some(1.0)));
        let e = s.error.unwrap();
        assert!(
            (e.rmse - 0.1).abs() < 1e-9 && (e.max - 0.1).abs() < 1e-9,
            "{e:?}"
        );
        assert!((e.min - 0.1).abs() < 1e-9, "z is not used: {e:?}");
        assert!(r.bins.is_empty(), "no robot position, no bins");
        assert_eq!((r.covered, r.uncovered, r.unbinned), (20, 0, 40));
    }

    /// A robot stamping its balls 50 ms late (the ball of time t stamped t + 0.05) on rolling
    /// balls: scored as stamped, every ball is off by its travel in 50 ms; with `t_offset`
    /// -0.05 the stamps return to the truth's clock and the error vanishes.
    #[test]
    fn t_offset_puts_a_late_robot_back_on_the_truths_clock() {
        let truth = field_balls(truth_balls, None);
        let late: Vec<BallMessage> = stamps()
            .into_iter()
            .map(|t| BallMessage {
                stamp: t + 0.05,
                frame_id: "field".into(),
                balls: truth_balls(t),
            })
            .collect();
        let tree = TfTree::new("none");
        let score = |t_offset: f64| {
            let (est, no_tf) = to_field(&late, &tree, "field", &Robot::None, t_offset).unwrap();
            assert_eq!(no_tf, 0);
            let options = BallOptions {
                t_offset,
                ..BallOptions::default()
            };
            options.validate().unwrap();
            score_balls(&truth, &est, &options)
        };
        let as_stamped = score(0.0);
        let e = as_stamped.balls.error.unwrap();
        // 0.2 and 0.3 m/s for 50 ms: 10 and 15 mm (the last message pairs with the truth's last
        // one, 50 ms before it, which happens to be its own time: 0 there)
        assert!(
            (e.max - 0.015).abs() < 1e-9 && (e.median - 0.010).abs() < 1e-9 && e.mean > 0.011,
            "{e:?}"
        );
        assert_eq!(as_stamped.uncovered, 0);
        let shifted = score(-0.05);
        let e = shifted.balls.error.unwrap();
        assert!(e.max < 1e-9, "{e:?}");
        assert_eq!((shifted.covered, shifted.balls.true_positives), (20, 40));
        let bad = BallOptions {
            t_offset: f64::NAN,
            ..BallOptions::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("--t-offset")
        );
    }

    #[test]
    fn one_false_report_and_one_miss_give_exact_precision_and_recall() {
        let truth = field_balls(truth_balls, None);
        let mut est = field_balls(truth_balls, None);
        est[3].balls.pop(); // a miss
        est[7].balls.push(Vector3::new(3.0, 3.0, 0.0)); // a false report
        est[9].balls[0].x += 0.6; // beyond the gate: a false report and a miss
        // a message 0.2 s after the truth's end: uncovered
        est.push(FieldBalls {
            stamp: 11.15,
            balls: vec![Vector3::zeros()],
            robot: None,
        });
        let r = score_balls(&truth, &est, &BallOptions::default());
        let s = &r.balls;
        assert_eq!((s.true_positives, s.false_reports, s.misses), (38, 2, 2));
        assert_eq!(s.precision, Some(38.0 / 40.0));
        assert_eq!(s.recall, Some(38.0 / 40.0));
        assert_eq!((r.covered, r.uncovered), (20, 1));
        assert_eq!(s.error.unwrap().max, 0.0);
    }

    #[test]
    fn balls_are_binned_by_distance_from_the_robot() {
        // robot at the origin; truth balls at 0.5, 1.5 and 5 m; the estimate reports the first
        // two exactly, misses the third and reports a false one at 2.5 m
        let truth = field_balls(
            |_| {
                vec![
                    Vector3::new(0.5, 0.0, 0.0),
                    Vector3::new(0.0, -1.5, 0.0),
                    Vector3::new(-3.0, 4.0, 0.0),
                ]
            },
            None,
        );
        let est = field_balls(
            |_| {
                vec![
                    Vector3::new(0.5, 0.02, 0.0),
                    Vector3::new(0.0, -1.5, 0.0),
                    Vector3::new(2.5, 0.0, 0.0),
                ]
            },
            Some(Vector3::zeros()),
        );
        let r = score_balls(&truth, &est, &BallOptions::default());
        let counts: Vec<(usize, usize, usize)> = r
            .bins
            .iter()
            .map(|b| {
                let s = &b.scores;
                (s.true_positives, s.false_reports, s.misses)
            })
            .collect();
        assert_eq!(
            counts,
            [(20, 0, 0), (20, 0, 0), (0, 20, 0), (0, 0, 0), (0, 0, 20)]
        );
        let labels: Vec<String> = r.bins.iter().map(BallBin::label).collect();
        assert_eq!(labels, ["0-1 m", "1-2 m", "2-3 m", "3-4.5 m", ">4.5 m"]);
        assert!((r.bins[0].scores.error.unwrap().rmse - 0.02).abs() < 1e-12);
        assert_eq!(r.bins[4].scores.recall, Some(0.0));
        assert_eq!(r.bins[3].scores.recall, None);
        assert_eq!(r.unbinned, 0);
        // the JSON: bins as a list, precision null where undefined
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["bins"][3]["precision"], serde_json::Value::Null);
        assert_eq!(json["bins"][4]["to_m"], serde_json::Value::Null);
        assert_eq!(json["balls"]["true_positives"], 40);
        let fail = crate::compare::FailIf::parse("bins.4.recall < 0.5").unwrap();
        assert!(fail.check_value(&r, "est").unwrap());
        let fail = crate::compare::FailIf::parse("balls.recall < 0.5").unwrap();
        assert!(!fail.check_value(&r, "est").unwrap());
    }

    fn header(t: f64, frame: &str) -> Header {
        Header {
            stamp: Time::from_nanos((t * 1e9).round() as u64),
            frame_id: frame.into(),
        }
    }

    fn ball_array(t: f64, frame: &str, balls: &[Vector3<f64>]) -> BallArray {
        BallArray {
            header: header(t, frame),
            balls: balls
                .iter()
                .map(|b| Ball::at([b.x, b.y, b.z], 0.9))
                .collect(),
        }
    }

    fn ns(t: f64) -> u64 {
        (t * 1e9).round() as u64
    }

    /// The robot drives along x at 0.5 m/s, turned 90°, from (-1, 0) in `field`.
    fn field_from_robot(t: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            nalgebra::Translation3::new(-1.0 + 0.5 * (t - 10.0), 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        )
    }

    /// skytrack's output: /balls in field at 20 Hz, /tf field -> robot_3.
    fn write_truth(path: &Path) {
        let mut w = BagWriter::create(path, WriterOptions::default()).unwrap();
        for t in stamps() {
            w.write("/balls", ns(t), &ball_array(t, "field", &truth_balls(t)))
                .unwrap();
            let tf = transform_stamped(t, "field", "robot_3", &field_from_robot(t));
            w.write(
                "/tf",
                ns(t),
                &TFMessage {
                    transforms: vec![tf],
                },
            )
            .unwrap();
        }
        w.finish().unwrap();
    }

    /// The robot's bag: map -> base_footprint on /tf at 50 Hz (map is field moved by
    /// `field_from_map`), its balls in base_footprint as BallArray and as PointStamped, at the
    /// truth's stamps plus 10 ms, and a pose topic (a wrong type for balls).
    fn write_robot(path: &Path, field_from_map: &Isometry3<f64>) {
        let mut w = BagWriter::create(path, WriterOptions::default()).unwrap();
        let map_from_base = |t: f64| field_from_map.inverse() * field_from_robot(t);
        for i in 0..60 {
            let t = 9.9 + i as f64 * 0.02;
            let tf = transform_stamped(t, "map", "base_footprint", &map_from_base(t));
            w.write(
                "/tf",
                ns(t),
                &TFMessage {
                    transforms: vec![tf],
                },
            )
            .unwrap();
        }
        for t0 in stamps() {
            let t = t0 + 0.01;
            let in_base: Vec<Vector3<f64>> = truth_balls(t)
                .iter()
                .map(|b| (field_from_robot(t).inverse() * Point3::from(*b)).coords)
                .collect();
            w.write(
                "/robot_3/balls",
                ns(t),
                &ball_array(t, "base_footprint", &in_base),
            )
            .unwrap();
            for b in &in_base {
                let p = PointStamped {
                    header: header(t, "base_footprint"),
                    point: Point {
                        x: b.x,
                        y: b.y,
                        z: b.z,
                    },
                };
                w.write("/robot_3/ball_point", ns(t), &p).unwrap();
            }
            w.write(
                "/robot_3/pose",
                ns(t),
                &PoseStamped {
                    header: header(t, "map"),
                    pose: skytrack_msgs::tf::pose(&map_from_base(t)),
                },
            )
            .unwrap();
        }
        // balls in a frame TF does not know
        w.write(
            "/robot_3/lost_balls",
            ns(10.0),
            &ball_array(10.0, "camera", &[Vector3::zeros()]),
        )
        .unwrap();
        w.finish().unwrap();
    }

    #[test]
    fn balls_in_base_footprint_resolve_through_tf_and_a_fixed_field_to_map() {
        let dir = tempfile::tempdir().unwrap();
        let (truth, robot) = (dir.path().join("out.mcap"), dir.path().join("robot.mcap"));
        write_truth(&truth);
        let fixed = FixedTf::parse("field.map=0.4,-0.3,8").unwrap();
        write_robot(&robot, &fixed.parent_from_child);
        let t = format!("{}:/balls", truth.display());
        let truth_src = Source::parse(&t).unwrap();
        assert!(is_ball_truth(&truth_src).unwrap());
        let score = |topic: &str, fixed: &[FixedTf], robot_frame: Option<&str>| {
            let e = format!("{}:{topic}", robot.display());
            let options = BallOptions {
                robot_frame: robot_frame.map(str::to_owned),
                ..BallOptions::default()
            };
            compare_balls(
                &truth_src,
                &t,
                &Source::parse(&e).unwrap(),
                &e,
                fixed,
                &options,
            )
        };
        let fixed = [fixed];
        for topic in ["/robot_3/balls", "/robot_3/ball_point"] {
            for robot_frame in [None, Some("robot_3")] {
                let r = score(topic, &fixed, robot_frame).unwrap();
                let s = &r.balls;
                assert_eq!(
                    (s.true_positives, s.false_reports, s.misses),
                    (40, 0, 0),
                    "{topic}"
                );
                // 10 ms late against balls rolling at 0.2 and 0.3 m/s: 2 and 3 mm
                let e = s.error.unwrap();
                assert!(
                    (e.max - 0.003).abs() < 1e-6 && (e.min - 0.002).abs() < 1e-6,
                    "{e:?}"
                );
                assert_eq!(r.covered, 20);
                assert!(r.robot_position.is_some());
                // ball 1 starts 2.06 m from the robot, ends 1.6 m; ball 2 about 1.4-1.6 m
                // with robot_3 from the truth's TF, the last message (10.96 s) is past its
                // last transform (10.95 s): its two balls are unbinned
                let n: usize = r.bins.iter().map(|b| b.scores.true_positives).sum();
                let unbinned = if robot_frame.is_some() { 2 } else { 0 };
                assert_eq!((n, r.unbinned), (40 - unbinned, unbinned), "{topic}");
                assert!(r.bins[1].scores.true_positives > 0 && r.bins[2].scores.true_positives > 0);
            }
        }
        // without the fixed transform, base_footprint does not reach field
        let e = score("/robot_3/balls", &[], None).unwrap_err().to_string();
        assert!(
            e.contains("robot.mcap:/robot_3/balls")
                && e.contains("field -> base_footprint")
                && e.contains("frame \"field\" is in neither /tf nor /tf_static"),
            "{e}"
        );
        let e = score("/robot_3/lost_balls", &fixed, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"camera\"") && e.contains("lost_balls"), "{e}");
        let e = score("/robot_3/pose", &fixed, None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/robot_3/pose")
                && e.contains("geometry_msgs/msg/PoseStamped")
                && e.contains("not a ball type"),
            "{e}"
        );
        let e = score("/robot_3/nothing", &fixed, None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no topic /robot_3/nothing") && e.contains("robot.mcap"),
            "{e}"
        );
        let e = score("/robot_3/balls", &fixed, Some("robot_9"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("field -> robot_9") && e.contains("out.mcap"),
            "{e}"
        );
        // the truth against itself shifted out of time: no overlap, both spans named
        let late = dir.path().join("late.mcap");
        let mut w = BagWriter::create(&late, WriterOptions::default()).unwrap();
        w.write(
            "/balls",
            ns(50.0),
            &ball_array(50.0, "field", &[Vector3::zeros()]),
        )
        .unwrap();
        w.finish().unwrap();
        let l = format!("{}:/balls", late.display());
        let e = compare_balls(
            &truth_src,
            &t,
            &Source::parse(&l).unwrap(),
            &l,
            &[],
            &BallOptions::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("no overlapping time") && e.contains("late.mcap") && e.contains("50.000"),
            "{e}"
        );
    }

    #[test]
    fn an_empty_ball_topic_is_named() {
        // skytrack-bag's writer and rosbags write no MCAP channel for a topic without a message;
        // the `mcap` package (the independent peer) declares one, as a recorder that saw the
        // topic but no message does
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("empty.mcap");
        let code = "import sys\nfrom mcap.writer import Writer\nwith open(sys.argv[1], 'wb') as f:\n    w = Writer(f)\n    w.start(profile='ros2', library='test')\n    s = w.register_schema(name='geometry_msgs/msg/PointStamped', encoding='ros2msg', data=b'std_msgs/Header header\\ngeometry_msgs/Point point\\n')\n    w.register_channel(topic='/robot_3/ball', message_encoding='cdr', schema_id=s)\n    w.finish()\n";
        let o = std::process::Command::new(skytrack_pypeer::python())
            .args(["-c", code])
            .arg(&bag)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let e = read_balls(&bag, "/robot_3/ball", "empty.mcap:/robot_3/ball")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("empty.mcap:/robot_3/ball") && e.contains("no ball messages"),
            "{e}"
        );
    }

    #[test]
    fn bad_options_are_refused() {
        for o in [
            BallOptions {
                gate_m: 0.0,
                ..BallOptions::default()
            },
            BallOptions {
                t_max_diff: f64::NAN,
                ..BallOptions::default()
            },
            BallOptions {
                bins: vec![2.0, 1.0],
                ..BallOptions::default()
            },
        ] {
            assert!(o.validate().is_err(), "{o:?}");
        }
    }
}
