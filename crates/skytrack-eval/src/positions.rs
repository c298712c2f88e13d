//! Scores estimates against hand-measured positions, as the thesis validated its system: an
//! object stood still at measured places, each for a time window, and the detections in each
//! window are averaged.
//!
//! The truth file (`POSITIONS.yaml`) is a list of entries, or a mapping with `times:` and
//! `positions:` (that list):
//!
//! ```yaml
//! times: relative          # optional: absolute (default, header stamp seconds) or relative
//! positions:               #   (seconds after the bag's first message, its `bag info` Start)
//!   - {object: robot_1, position: [1.20, -0.50], yaw_deg: 90, from: 12.0, to: 15.0}
//!   - {object: "tag36h11:7", position: [0.0, 0.0, 0.6], from: 20.0, to: 22.5}
//! ```
//!
//! - `object`: a child frame of the estimate topic (`/tf`), resolved to `field` through the
//!   transforms of the same stamp and `/tf_static`;
//! - `position`: `[x, y]` or `[x, y, z]` in metres in `field` (3D errors need z);
//! - `yaw_deg` (optional): heading of the object's x axis in the field's x-y plane, degrees;
//! - `from`, `to`: the window, both ends included, `from <= to`.
//!
//! Per entry ([`PositionScore`]): the detections (stamps in the window), their mean position,
//! the 2D/3D error of that mean, the mean of the per-detection errors, the spread of the
//! detections about their mean and the wrapped error of their circular mean yaw. Entries
//! without detections are reported as missing, not as errors. Entries are numbered from 1 in
//! reports and errors.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt::Write;
use std::path::Path;

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};
use serde_yaml::Value;
use skytrack_bag::BagReader;
use skytrack_msgs::tf2_msgs::TFMessage;

use crate::{EvalError, FIELD_FRAME, decode_err, stamped_pose};

/// The static transform topic chains are resolved through (the contract's name).
pub use skytrack_msgs::frames::topics::TF_STATIC as TF_STATIC_TOPIC;

/// Longest frame chain followed from an object up to `field` (a guard against cycles).
const MAX_CHAIN: usize = 32;

/// What is wrong with a truth file; each names the file, and entry errors the entry (from 1)
/// and, where one is at fault, the key.
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    /// The file cannot be read.
    #[error("cannot read truth file {path}: {source}")]
    Read {
        /// The file as given.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is no YAML, or its top level is neither a list nor a `times`/`positions` map.
    #[error("truth file {path}: {message}")]
    Format {
        /// The file as given.
        path: String,
        /// What the parser or the layout check says.
        message: String,
    },
    /// One entry is wrong: an unknown or missing key, a value of the wrong type or range.
    #[error("truth file {path}: entry {index}{}: {message}", key.as_ref().map(|k| format!(", key `{k}`")).unwrap_or_default())]
    Entry {
        /// The file as given.
        path: String,
        /// The entry's number, counted from 1.
        index: usize,
        /// The key at fault, when the message does not name it already.
        key: Option<String>,
        /// What is wrong.
        message: String,
    },
}

/// How `from` and `to` are to be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeBase {
    /// Header stamp seconds since the epoch, as in the bag's messages.
    #[default]
    Absolute,
    /// Seconds after the bag's first message (its log time, `skytrack bag info`'s Start).
    Relative,
}

/// One measured position: where `object` stood from `from` to `to`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TruthPosition {
    /// Child frame of the estimate topic, e.g. `robot_1` or `tag36h11:7`.
    pub object: String,
    /// Measured x, y in `field` (m).
    pub xy: [f64; 2],
    /// Measured z (m), when the file gave one.
    pub z: Option<f64>,
    /// Measured heading (degrees), when the file gave one.
    pub yaw_deg: Option<f64>,
    /// Window start, seconds as written (see [`TimeBase`]).
    pub from: f64,
    /// Window end, seconds as written, at least `from`.
    pub to: f64,
}

/// A parsed truth file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TruthPositions {
    /// How the windows' seconds are to be read.
    pub times: TimeBase,
    /// The entries in file order (entry 1 first).
    pub positions: Vec<TruthPosition>,
}

/// The top level when it is a mapping.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileMap {
    #[serde(default)]
    times: TimeBase,
    positions: Value,
}

/// One entry's keys; values are converted one by one so that an error names its key.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EntryKeys {
    object: Value,
    position: Value,
    #[serde(default)]
    yaw_deg: Option<Value>,
    from: Value,
    to: Value,
}

impl TruthPositions {
    /// Reads and checks a truth file.
    pub fn load(path: &Path) -> Result<Self, TruthError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| TruthError::Read {
            path: p.clone(),
            source,
        })?;
        Self::parse(&text, &p)
    }

    /// Checks the text of a truth file; `path` only names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, TruthError> {
        let format = |message: String| TruthError::Format {
            path: path.to_owned(),
            message,
        };
        let doc: Value = serde_yaml::from_str(text).map_err(|e| format(e.to_string()))?;
        let (times, list) = match doc {
            Value::Sequence(_) => (TimeBase::Absolute, doc),
            Value::Mapping(_) => {
                let map: FileMap =
                    serde_yaml::from_value(doc).map_err(|e| format(e.to_string()))?;
                (map.times, map.positions)
            }
            _ => {
                return Err(format(
                    "expected a list of positions, or a mapping with `positions:` (and `times:`)"
                        .into(),
                ));
            }
        };
        let Value::Sequence(entries) = list else {
            return Err(format("`positions` is not a list".into()));
        };
        if entries.is_empty() {
            return Err(format("no positions".into()));
        }
        let positions = entries
            .into_iter()
            .enumerate()
            .map(|(i, v)| entry(v, path, i + 1))
            .collect::<Result<_, _>>()?;
        Ok(Self { times, positions })
    }
}

fn entry(v: Value, path: &str, index: usize) -> Result<TruthPosition, TruthError> {
    let err = |key: Option<&str>, message: String| TruthError::Entry {
        path: path.to_owned(),
        index,
        key: key.map(str::to_owned),
        message,
    };
    if !v.is_mapping() {
        return Err(err(
            None,
            "expected a mapping {object, position, yaw_deg, from, to}".into(),
        ));
    }
    let keys: EntryKeys = serde_yaml::from_value(v).map_err(|e| err(None, e.to_string()))?;
    fn get<T: serde::de::DeserializeOwned>(v: Value) -> Result<T, String> {
        serde_yaml::from_value(v).map_err(|e| e.to_string())
    }
    let finite = |key: &str, x: f64| {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(err(Some(key), format!("{x} is not a finite number")))
        }
    };
    let object: String = get(keys.object).map_err(|m| err(Some("object"), m))?;
    if object.trim().is_empty() {
        return Err(err(Some("object"), "empty frame name".into()));
    }
    let position: Vec<f64> = get(keys.position).map_err(|m| err(Some("position"), m))?;
    if !(position.len() == 2 || position.len() == 3) {
        return Err(err(
            Some("position"),
            format!(
                "expected [x, y] or [x, y, z], got {} numbers",
                position.len()
            ),
        ));
    }
    for &x in &position {
        finite("position", x)?;
    }
    let yaw_deg = match keys.yaw_deg {
        None | Some(Value::Null) => None,
        Some(v) => Some(finite(
            "yaw_deg",
            get(v).map_err(|m| err(Some("yaw_deg"), m))?,
        )?),
    };
    let from = finite("from", get(keys.from).map_err(|m| err(Some("from"), m))?)?;
    let to = finite("to", get(keys.to).map_err(|m| err(Some("to"), m))?)?;
    if from > to {
        return Err(err(
            Some("to"),
            format!("window ends ({to}) before it starts ({from})"),
        ));
    }
    Ok(TruthPosition {
        object: object.trim().trim_start_matches('/').to_owned(),
        xy: [position[0], position[1]],
        z: position.get(2).copied(),
        yaw_deg,
        from,
        to,
    })
}

/// One object's pose resolved to `field` at one stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Header stamp of the transform(s) it was resolved from (ns).
    pub stamp_ns: u64,
    /// Maps object points into `field` (m).
    pub field_from_object: Isometry3<f64>,
}

/// What [`read_estimates`] found for the objects asked for.
#[derive(Debug, Clone, Default)]
pub struct Estimates {
    /// The topic the estimates were read from.
    pub topic: String,
    /// Log time of the bag's first message (ns): the zero of [`TimeBase::Relative`].
    pub bag_start_ns: u64,
    /// Per object asked for, every stamp at which it resolves to `field`, in stamp order.
    pub detections: BTreeMap<String, Vec<Detection>>,
}

type Edge = (String, Isometry3<f64>);

fn frame(id: &str) -> &str {
    id.trim_start_matches('/')
}

/// Reads `objects`' poses relative to `field` from the estimate topic of a bag. At each stamp
/// an object is followed up its parents, through that stamp's transforms first and then the
/// latest `/tf_static` transform of a frame, until `field`; a chain of static transforms
/// alone is no detection.
pub fn read_estimates(
    path: &Path,
    estimate_topic: &str,
    objects: &[&str],
) -> Result<Estimates, EvalError> {
    let p = path.display().to_string();
    let reader = BagReader::open(path).map_err(|source| EvalError::Open {
        path: p.clone(),
        source: Box::new(source),
    })?;
    let topics = reader.topics();
    if !topics.iter().any(|t| t.name == estimate_topic) {
        return Err(EvalError::MissingTopic {
            path: p,
            topic: estimate_topic.to_owned(),
            topics: topics
                .iter()
                .map(|t| t.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let bag_start_ns = reader
        .info()
        .map_err(|source| EvalError::Read {
            path: p.clone(),
            source: Box::new(source),
        })?
        .start;
    let mut wanted = vec![estimate_topic];
    if estimate_topic != TF_STATIC_TOPIC && topics.iter().any(|t| t.name == TF_STATIC_TOPIC) {
        wanted.push(TF_STATIC_TOPIC);
    }
    let messages = reader
        .messages(Some(&wanted))
        .map_err(|source| EvalError::Read {
            path: p.clone(),
            source: Box::new(source),
        })?;
    let mut statics: HashMap<String, Edge> = HashMap::new();
    let mut dynamic: BTreeMap<u64, HashMap<String, Edge>> = BTreeMap::new();
    for m in messages {
        let m = m.map_err(|source| EvalError::Read {
            path: p.clone(),
            source: Box::new(source),
        })?;
        let tf: TFMessage = m.decode().map_err(decode_err(&p, &m))?;
        for t in &tf.transforms {
            let Some(pose) = stamped_pose(t) else {
                continue;
            };
            let edge = (frame(&t.header.frame_id).to_owned(), pose.field_from_object);
            let child = frame(&t.child_frame_id).to_owned();
            if m.topic == estimate_topic {
                dynamic
                    .entry(pose.stamp_ns)
                    .or_default()
                    .entry(child)
                    .or_insert(edge);
            } else {
                statics.insert(child, edge);
            }
        }
    }
    let mut detections: BTreeMap<String, Vec<Detection>> = objects
        .iter()
        .map(|o| ((*o).to_owned(), Vec::new()))
        .collect();
    for (&stamp_ns, edges) in &dynamic {
        for (object, found) in detections.iter_mut() {
            if let Some(field_from_object) = resolve(object, edges, &statics) {
                found.push(Detection {
                    stamp_ns,
                    field_from_object,
                });
            }
        }
    }
    Ok(Estimates {
        topic: estimate_topic.to_owned(),
        bag_start_ns,
        detections,
    })
}

/// `field_from_object` through one stamp's transforms and the static ones; None when the chain
/// does not reach `field` or uses no transform of this stamp.
fn resolve(
    object: &str,
    edges: &HashMap<String, Edge>,
    statics: &HashMap<String, Edge>,
) -> Option<Isometry3<f64>> {
    let mut pose = Isometry3::identity();
    let mut current = object;
    let mut dynamic = false;
    let mut visited: HashSet<&str> = HashSet::new();
    for _ in 0..MAX_CHAIN {
        if current == FIELD_FRAME {
            return dynamic.then_some(pose);
        }
        if !visited.insert(current) {
            return None;
        }
        let (parent, parent_from_child) = match edges.get(current) {
            Some(e) => {
                dynamic = true;
                e
            }
            None => statics.get(current)?,
        };
        pose = parent_from_child * pose;
        current = parent;
    }
    None
}

/// Heading of the object's x axis in the field's x-y plane (radians).
fn yaw(p: &Isometry3<f64>) -> f64 {
    let x = p.rotation * Vector3::x();
    x.y.atan2(x.x)
}

/// `deg` wrapped into (-180, 180].
fn wrap_deg(deg: f64) -> f64 {
    let w = deg.rem_euclid(360.0);
    if w > 180.0 { w - 360.0 } else { w }
}

/// Why an entry has no detection.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Missing {
    /// The object resolves to `field` at some stamps, none of them in the window.
    NoDetectionInWindow {
        /// Its detections elsewhere in the bag.
        detections_elsewhere: usize,
    },
    /// The object never resolves to `field` on the estimate topic.
    NeverOnTopic,
}

/// The numbers of one truth entry.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PositionScore {
    /// Entry number in the truth file, from 1.
    pub index: usize,
    /// The entry's object.
    pub object: String,
    /// Measured position (m); z is None when the file gave only x, y.
    pub truth: [Option<f64>; 3],
    /// Measured heading (degrees), if given.
    pub truth_yaw_deg: Option<f64>,
    /// The window in header stamp seconds (relative times already shifted), both included.
    pub window_s: [f64; 2],
    /// Detections in the window.
    pub detections: usize,
    /// Set when `detections` is 0: why.
    pub missing: Option<Missing>,
    /// Mean of the detections' positions (m).
    pub mean_position: Option<[f64; 3]>,
    /// Field x-y distance from the mean position to the measured one (mm).
    pub error_2d_mm: Option<f64>,
    /// 3D distance from the mean position to the measured one (mm); needs a measured z.
    pub error_3d_mm: Option<f64>,
    /// Mean of the detections' own 2D errors (mm): at least `error_2d_mm`.
    pub mean_detection_error_2d_mm: Option<f64>,
    /// Mean of the detections' own 3D errors (mm); needs a measured z.
    pub mean_detection_error_3d_mm: Option<f64>,
    /// Spread of the detections in x-y: root mean square distance from their mean (mm).
    pub std_2d_mm: Option<f64>,
    /// Spread in 3D: root mean square distance from their mean (mm).
    pub std_3d_mm: Option<f64>,
    /// Circular mean of the detections' headings (degrees, in (-180, 180]).
    pub mean_yaw_deg: Option<f64>,
    /// Circular mean heading minus the measured one, wrapped into (-180, 180] (degrees).
    pub yaw_error_deg: Option<f64>,
}

/// Over all entries, as the thesis' tables summarise.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PositionsOverall {
    /// Truth entries.
    pub positions: usize,
    /// Entries with at least one detection.
    pub detected: usize,
    /// Entries without (see [`PositionScore::missing`]).
    pub missing: usize,
    /// Detections over all windows.
    pub detections: usize,
    /// Mean over detected entries of the 2D error of the mean position (mm).
    pub mean_error_2d_mm: Option<f64>,
    /// Largest of those (mm).
    pub max_error_2d_mm: Option<f64>,
    /// Entry number of the largest.
    pub max_error_2d_index: Option<usize>,
    /// Mean over detected entries with a measured z of the 3D error of the mean (mm).
    pub mean_error_3d_mm: Option<f64>,
    /// Mean over detected entries of the mean per-detection 2D error (mm).
    pub mean_detection_error_2d_mm: Option<f64>,
    /// Mean over detected entries with a measured yaw of |yaw error| (degrees).
    pub mean_abs_yaw_error_deg: Option<f64>,
    /// Largest |yaw error| (degrees).
    pub max_abs_yaw_error_deg: Option<f64>,
}

/// Everything [`evaluate_positions`] measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PositionsEvaluation {
    /// The topic the estimates were read from.
    pub estimate_topic: String,
    /// How the file's windows were read.
    pub times: TimeBase,
    /// Log time of the bag's first message (ns), the zero of relative times.
    pub bag_start_ns: u64,
    /// One per truth entry, in file order.
    pub positions: Vec<PositionScore>,
    /// The summary over them.
    pub overall: PositionsOverall,
}

fn mean(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += v;
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

fn seconds_to_ns(s: f64) -> i128 {
    (s * 1e9).round() as i128
}

/// Scores each truth entry against the detections of its object in its window.
pub fn evaluate_positions(truth: &TruthPositions, estimates: &Estimates) -> PositionsEvaluation {
    let offset_ns: i128 = match truth.times {
        TimeBase::Absolute => 0,
        TimeBase::Relative => i128::from(estimates.bag_start_ns),
    };
    let positions: Vec<PositionScore> = truth
        .positions
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let from = offset_ns + seconds_to_ns(t.from);
            let to = offset_ns + seconds_to_ns(t.to);
            let all = estimates
                .detections
                .get(&t.object)
                .map(Vec::as_slice)
                .unwrap_or_default();
            let inside: Vec<&Detection> = all
                .iter()
                .filter(|d| (from..=to).contains(&i128::from(d.stamp_ns)))
                .collect();
            score(i + 1, t, [from, to], all.len(), &inside)
        })
        .collect();
    let detected: Vec<&PositionScore> = positions.iter().filter(|p| p.detections > 0).collect();
    let max_2d = detected
        .iter()
        .filter_map(|p| p.error_2d_mm.map(|e| (e, p.index)))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let yaw_abs: Vec<f64> = detected
        .iter()
        .filter_map(|p| p.yaw_error_deg.map(f64::abs))
        .collect();
    let overall = PositionsOverall {
        positions: positions.len(),
        detected: detected.len(),
        missing: positions.len() - detected.len(),
        detections: positions.iter().map(|p| p.detections).sum(),
        mean_error_2d_mm: mean(detected.iter().filter_map(|p| p.error_2d_mm)),
        max_error_2d_mm: max_2d.map(|m| m.0),
        max_error_2d_index: max_2d.map(|m| m.1),
        mean_error_3d_mm: mean(detected.iter().filter_map(|p| p.error_3d_mm)),
        mean_detection_error_2d_mm: mean(
            detected.iter().filter_map(|p| p.mean_detection_error_2d_mm),
        ),
        mean_abs_yaw_error_deg: mean(yaw_abs.iter().copied()),
        max_abs_yaw_error_deg: yaw_abs.iter().copied().reduce(f64::max),
    };
    PositionsEvaluation {
        estimate_topic: estimates.topic.clone(),
        times: truth.times,
        bag_start_ns: estimates.bag_start_ns,
        positions,
        overall,
    }
}

fn score(
    index: usize,
    t: &TruthPosition,
    window_ns: [i128; 2],
    in_bag: usize,
    inside: &[&Detection],
) -> PositionScore {
    let mut s = PositionScore {
        index,
        object: t.object.clone(),
        truth: [Some(t.xy[0]), Some(t.xy[1]), t.z],
        truth_yaw_deg: t.yaw_deg,
        window_s: window_ns.map(|ns| ns as f64 / 1e9),
        detections: inside.len(),
        missing: None,
        mean_position: None,
        error_2d_mm: None,
        error_3d_mm: None,
        mean_detection_error_2d_mm: None,
        mean_detection_error_3d_mm: None,
        std_2d_mm: None,
        std_3d_mm: None,
        mean_yaw_deg: None,
        yaw_error_deg: None,
    };
    if inside.is_empty() {
        s.missing = Some(if in_bag == 0 {
            Missing::NeverOnTopic
        } else {
            Missing::NoDetectionInWindow {
                detections_elsewhere: in_bag,
            }
        });
        return s;
    }
    let points: Vec<Vector3<f64>> = inside
        .iter()
        .map(|d| d.field_from_object.translation.vector)
        .collect();
    let n = points.len() as f64;
    let m = points.iter().sum::<Vector3<f64>>() / n;
    let truth = Vector3::new(t.xy[0], t.xy[1], t.z.unwrap_or(0.0));
    s.mean_position = Some([m.x, m.y, m.z]);
    s.error_2d_mm = Some((m - truth).xy().norm() * 1e3);
    s.mean_detection_error_2d_mm = mean(points.iter().map(|p| (p - truth).xy().norm() * 1e3));
    s.std_2d_mm = Some(
        (points
            .iter()
            .map(|p| (p - m).xy().norm_squared())
            .sum::<f64>()
            / n)
            .sqrt()
            * 1e3,
    );
    s.std_3d_mm =
        Some((points.iter().map(|p| (p - m).norm_squared()).sum::<f64>() / n).sqrt() * 1e3);
    if t.z.is_some() {
        s.error_3d_mm = Some((m - truth).norm() * 1e3);
        s.mean_detection_error_3d_mm = mean(points.iter().map(|p| (p - truth).norm() * 1e3));
    }
    let (sin, cos) = inside.iter().fold((0.0, 0.0), |(s, c), d| {
        let y = yaw(&d.field_from_object);
        (s + y.sin(), c + y.cos())
    });
    let mean_yaw = wrap_deg(sin.atan2(cos).to_degrees());
    s.mean_yaw_deg = Some(mean_yaw);
    s.yaw_error_deg = t.yaw_deg.map(|y| wrap_deg(mean_yaw - y));
    s
}

/// Reads the truth file and the bag and scores them.
pub fn evaluate_positions_files(
    truth: &Path,
    bag: &Path,
    estimate_topic: &str,
) -> Result<PositionsEvaluation, EvalError> {
    let truth = TruthPositions::load(truth)?;
    let mut objects: Vec<&str> = truth.positions.iter().map(|p| p.object.as_str()).collect();
    objects.sort_unstable();
    objects.dedup();
    let estimates = read_estimates(bag, estimate_topic, &objects)?;
    Ok(evaluate_positions(&truth, &estimates))
}

/// `x` with `digits` decimals, "-" for None; no "-0.00".
fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(
        || "-".into(),
        |x| {
            let s = format!("{x:.digits$}");
            match s.strip_prefix('-') {
                Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_owned(),
                _ => s,
            }
        },
    )
}

/// The per-entry table and the overall lines, as `skytrack eval --truth` prints them.
pub fn table(title: &str, e: &PositionsEvaluation) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "{title}");
    let header = [
        "#",
        "object",
        "truth x,y,z m",
        "n",
        "mean x,y,z m",
        "2D mm",
        "3D mm",
        "det 2D mm",
        "std 2D mm",
        "yaw err deg",
    ];
    let mut rows: Vec<Vec<String>> = vec![header.iter().map(|s| s.to_string()).collect()];
    let xyz = |p: [Option<f64>; 3]| p.iter().map(|c| opt(*c, 3)).collect::<Vec<_>>().join(",");
    for p in &e.positions {
        rows.push(vec![
            p.index.to_string(),
            p.object.clone(),
            xyz(p.truth),
            p.detections.to_string(),
            p.mean_position
                .map_or_else(|| "missing".into(), |m| xyz(m.map(Some))),
            opt(p.error_2d_mm, 2),
            opt(p.error_3d_mm, 2),
            opt(p.mean_detection_error_2d_mm, 2),
            opt(p.std_2d_mm, 2),
            opt(p.yaw_error_deg, 2),
        ]);
    }
    let widths: Vec<usize> = (0..header.len())
        .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
        .collect();
    for r in &rows {
        let line: Vec<String> = r
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(c, (cell, w))| {
                if c == 1 {
                    format!("{cell:<w$}")
                } else {
                    format!("{cell:>w$}")
                }
            })
            .collect();
        let _ = writeln!(out, "  {}", line.join("  ").trim_end());
    }
    let o = &e.overall;
    let _ = writeln!(
        out,
        "overall: {} positions, {} detected ({} detections), {} missing",
        o.positions, o.detected, o.detections, o.missing
    );
    let _ = writeln!(
        out,
        "  2D error of the mean: mean {} mm, max {} mm{}; 3D mean {} mm; per-detection 2D mean {} mm",
        opt(o.mean_error_2d_mm, 2),
        opt(o.max_error_2d_mm, 2),
        o.max_error_2d_index
            .map(|i| format!(" (entry {i})"))
            .unwrap_or_default(),
        opt(o.mean_error_3d_mm, 2),
        opt(o.mean_detection_error_2d_mm, 2),
    );
    let _ = writeln!(
        out,
        "  yaw error: mean |err| {} deg, max {} deg",
        opt(o.mean_abs_yaw_error_deg, 2),
        opt(o.max_abs_yaw_error_deg, 2)
    );
    for p in &e.positions {
        let why = match &p.missing {
            None => continue,
            Some(Missing::NeverOnTopic) => {
                format!(
                    "`{}` never on {} (no chain to `{FIELD_FRAME}`)",
                    p.object, e.estimate_topic
                )
            }
            Some(Missing::NoDetectionInWindow {
                detections_elsewhere,
            }) => format!(
                "`{}` not detected in [{:.3}, {:.3}] s ({detections_elsewhere} detections elsewhere)",
                p.object, p.window_s[0], p.window_s[1]
            ),
        };
        let _ = writeln!(out, "  missing: entry {}: {why}", p.index);
    }
    out
}
