//! Where trajectories come from: a TUM file, a pose topic of a rosbag2 bag, or a frame pair
//! resolved through a bag's /tf and /tf_static.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use skytrack_bag::{BagReader, RawMessage};
use skytrack_msgs::RosMessage;
use skytrack_msgs::geometry_msgs::{Pose, PoseWithCovarianceStamped, TransformStamped};
use skytrack_msgs::geometry_stamped::{PointStamped, PoseStamped};
use skytrack_msgs::nav_msgs::Odometry;
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;
use tracing::warn;

use crate::associate::interpolate_at;
use crate::error::CompareError;
use crate::trajectory::{Trajectory, pose_from_parts};
use crate::tum::read_tum;

/// The dynamic TF topic.
pub use skytrack_msgs::frames::topics::TF as TF_TOPIC;
/// The static transform topic chains are resolved through (the contract's name).
pub use skytrack_msgs::frames::topics::TF_STATIC as TF_STATIC_TOPIC;

/// A second dynamic transform on a chain is interpolated at the first one's stamps, but never
/// across a gap longer than this (a frame that stopped being published is not held).
pub const TF_MAX_GAP_S: f64 = 1.0;

/// A parsed `--truth`/`--estimate` argument.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// `t x y z qx qy qz qw` lines.
    Tum(PathBuf),
    /// `BAG:TOPIC`: a PoseStamped, PoseWithCovarianceStamped, Odometry, TransformStamped or
    /// PointStamped topic.
    Topic {
        /// The bag (an `.mcap` file or a rosbag2 folder).
        bag: PathBuf,
        /// The pose topic.
        topic: String,
    },
    /// `BAG:/tf:PARENT.CHILD`: `parent_from_child` through /tf and /tf_static. Another
    /// TFMessage topic may stand for /tf (`BAG:/ground_truth/tf:field.robot_1`, the synthetic
    /// truth); /tf_static is always read beside it.
    Tf {
        /// The bag (an `.mcap` file or a rosbag2 folder).
        bag: PathBuf,
        /// The TFMessage topic standing for /tf.
        topic: String,
        /// Frame the poses are expressed in.
        parent: String,
        /// Frame whose poses are read; may hold `:` (`tag36h11:7`).
        child: String,
    },
}

impl Source {
    /// Parses SRC. A bag path may itself hold `:`, so the split is the first `:` whose left part
    /// exists on disk; an existing file that is not a `.mcap` is a TUM file.
    pub fn parse(text: &str) -> Result<Self, CompareError> {
        let whole = Path::new(text);
        if whole.is_file() && whole.extension().is_none_or(|e| e != "mcap") {
            return Ok(Self::Tum(whole.to_path_buf()));
        }
        for (i, _) in text.match_indices(':') {
            let (bag, rest) = (&text[..i], &text[i + 1..]);
            if bag.is_empty() || !Path::new(bag).exists() {
                continue;
            }
            let bag = PathBuf::from(bag);
            // Topic names cannot hold ':', frame names can (`tag36h11:7`).
            if let Some((topic, pair)) = rest.split_once(':') {
                let Some((parent, child)) = pair.split_once('.') else {
                    return Err(CompareError::Invalid(format!(
                        "source {text:?}: expected BAG:/tf:PARENT.CHILD, e.g. out.mcap:/tf:field.robot_1"
                    )));
                };
                if parent.is_empty() || child.is_empty() {
                    return Err(CompareError::Invalid(format!(
                        "source {text:?}: empty frame name in PARENT.CHILD"
                    )));
                }
                return Ok(Self::Tf {
                    bag,
                    topic: topic.to_owned(),
                    parent: parent.to_owned(),
                    child: child.to_owned(),
                });
            }
            if rest.is_empty() {
                return Err(CompareError::Invalid(format!(
                    "source {text:?}: no topic after the bag"
                )));
            }
            return Ok(Self::Topic {
                bag,
                topic: rest.to_owned(),
            });
        }
        Err(CompareError::BadSource(text.to_owned()))
    }

    /// Reads the trajectory, sorted by stamp, named by the argument text.
    pub fn read(&self, name: &str) -> Result<Trajectory, CompareError> {
        let mut traj = match self {
            Self::Tum(path) => read_tum(path)?,
            Self::Topic { bag, topic } => read_topic(bag, topic)?,
            Self::Tf {
                bag,
                topic,
                parent,
                child,
            } => read_tf_pair(bag, topic, parent, child, name)?,
        };
        traj.name = name.to_owned();
        if traj.is_empty() {
            return Err(CompareError::Empty {
                source_name: name.to_owned(),
            });
        }
        traj.sort();
        Ok(traj)
    }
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

fn stamp(h: &Header) -> f64 {
    h.stamp.as_secs_f64()
}

fn pose_of(p: &Pose) -> Option<Isometry3<f64>> {
    let (t, q) = (p.position, p.orientation);
    pose_from_parts([t.x, t.y, t.z], [q.x, q.y, q.z, q.w])
}

fn transform_of(t: &TransformStamped) -> Option<Isometry3<f64>> {
    let (v, q) = (t.transform.translation, t.transform.rotation);
    pose_from_parts([v.x, v.y, v.z], [q.x, q.y, q.z, q.w])
}

/// Reads every message of one pose or point topic; invalid poses are skipped with a warning.
pub fn read_topic(path: &Path, topic: &str) -> Result<Trajectory, CompareError> {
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
    let type_name = info.type_name.as_str();
    let known = [
        PoseStamped::TYPE_NAME,
        PoseWithCovarianceStamped::TYPE_NAME,
        Odometry::TYPE_NAME,
        TransformStamped::TYPE_NAME,
        PointStamped::TYPE_NAME,
    ];
    if !known.contains(&type_name) {
        if type_name == TFMessage::TYPE_NAME {
            return Err(CompareError::Invalid(format!(
                "bag {}: topic {topic} is a TFMessage: name the frame pair, e.g. {}:{topic}:field.robot_1",
                path.display(),
                path.display()
            )));
        }
        return Err(CompareError::WrongType {
            path: path.to_path_buf(),
            topic: topic.to_owned(),
            type_name: type_name.to_owned(),
        });
    }
    let mut traj = Trajectory::new(format!("{}:{topic}", path.display()));
    traj.has_orientation = type_name != PointStamped::TYPE_NAME;
    let mut skipped = 0usize;
    let mut frames: HashSet<String> = HashSet::new();
    let decode = |m: &RawMessage| -> Result<Option<(f64, Isometry3<f64>, String)>, CompareError> {
        let e = bag_err(path);
        Ok(match m.type_name.as_str() {
            t if t == PoseStamped::TYPE_NAME => {
                let v: PoseStamped = m.decode().map_err(e)?;
                pose_of(&v.pose).map(|p| (stamp(&v.header), p, v.header.frame_id))
            }
            t if t == PoseWithCovarianceStamped::TYPE_NAME => {
                let v: PoseWithCovarianceStamped = m.decode().map_err(e)?;
                pose_of(&v.pose.pose).map(|p| (stamp(&v.header), p, v.header.frame_id))
            }
            t if t == Odometry::TYPE_NAME => {
                let v: Odometry = m.decode().map_err(e)?;
                pose_of(&v.pose.pose).map(|p| (stamp(&v.header), p, v.header.frame_id))
            }
            t if t == TransformStamped::TYPE_NAME => {
                let v: TransformStamped = m.decode().map_err(e)?;
                transform_of(&v).map(|p| (stamp(&v.header), p, v.header.frame_id))
            }
            _ => {
                let v: PointStamped = m.decode().map_err(e)?;
                let p = v.point;
                pose_from_parts([p.x, p.y, p.z], [0.0, 0.0, 0.0, 1.0])
                    .map(|pose| (stamp(&v.header), pose, v.header.frame_id))
            }
        })
    };
    for m in reader.messages(Some(&[topic])).map_err(bag_err(path))? {
        let m = m.map_err(bag_err(path))?;
        match decode(&m)? {
            Some((t, pose, frame)) => {
                traj.push(t, pose);
                frames.insert(frame);
            }
            None => skipped += 1,
        }
    }
    if skipped > 0 {
        warn!(bag = %path.display(), topic, skipped, "messages with a non-finite pose or zero quaternion skipped");
    }
    if frames.len() > 1 {
        warn!(bag = %path.display(), topic, frames = ?frames, "poses in more than one frame_id; compared as they are");
    }
    Ok(traj)
}

/// One edge of the TF tree: `parent_from_child` over time (one sample when static).
#[derive(Debug, Clone)]
struct Edge {
    parent: String,
    is_static: bool,
    samples: Trajectory,
}

/// Reads /tf and /tf_static and returns `parent_from_child` at the stamps of the chain's first
/// dynamic edge (counted from the child); other dynamic edges are interpolated there.
pub fn read_tf_pair(
    path: &Path,
    tf_topic: &str,
    parent: &str,
    child: &str,
    name: &str,
) -> Result<Trajectory, CompareError> {
    let edges = read_tf_tree(path, tf_topic)?;
    let unresolved = |why: String| CompareError::Unresolved {
        source_name: name.to_owned(),
        parent: parent.to_owned(),
        child: child.to_owned(),
        why,
    };
    if let Some(why) = unknown_frame(&edges, tf_topic, [parent, child]) {
        return Err(unresolved(why));
    }
    let up_child = chain_to_root(&edges, child);
    let up_parent = chain_to_root(&edges, parent);
    let Some(common) = up_child.iter().find(|f| up_parent.contains(f)).cloned() else {
        return Err(unresolved(format!(
            "no common ancestor: {} and {}",
            up_child.join(" -> "),
            up_parent.join(" -> ")
        )));
    };
    let child_edges = edges_below(&edges, &up_child, &common);
    let parent_edges = edges_below(&edges, &up_parent, &common);
    let Some(driver) = child_edges
        .iter()
        .chain(parent_edges.iter())
        .find(|e| !e.is_static)
    else {
        if child_edges.is_empty() && parent_edges.is_empty() {
            return Err(unresolved("parent and child are the same frame".into()));
        }
        return Err(unresolved(
            "the chain holds static transforms only: no trajectory".into(),
        ));
    };
    Ok(parent_from_child_at(
        name,
        &driver.samples.stamps,
        &child_edges,
        &parent_edges,
    ))
}

/// The TF tree keyed by child frame. A missing TF topic is an error (nothing to resolve), a
/// missing /tf_static is not (many bags have none).
fn read_tf_tree(path: &Path, tf_topic: &str) -> Result<BTreeMap<String, Edge>, CompareError> {
    let reader = open(path)?;
    let topics = reader.topics();
    let present: Vec<&str> = [tf_topic, TF_STATIC_TOPIC]
        .into_iter()
        .filter(|t| topics.iter().any(|x| x.name == *t))
        .collect();
    if !present.contains(&tf_topic) {
        return Err(CompareError::MissingTopic {
            path: path.to_path_buf(),
            topic: tf_topic.into(),
            topics: topics
                .iter()
                .map(|t| t.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let mut edges: BTreeMap<String, Edge> = BTreeMap::new();
    for m in reader.messages(Some(&present)).map_err(bag_err(path))? {
        let m = m.map_err(bag_err(path))?;
        let is_static = m.topic == TF_STATIC_TOPIC;
        let tf: TFMessage = m.decode().map_err(bag_err(path))?;
        for t in &tf.transforms {
            add_transform(&mut edges, t, is_static);
        }
    }
    for e in edges.values_mut() {
        e.samples.sort();
    }
    Ok(edges)
}

/// A tree keeps one parent per frame, so a transform naming another parent is dropped (with a
/// warning) rather than silently rewiring the chain.
fn add_transform(edges: &mut BTreeMap<String, Edge>, t: &TransformStamped, is_static: bool) {
    let Some(pose) = transform_of(t) else {
        warn!(child = %t.child_frame_id, "transform with a non-finite value or zero rotation skipped");
        return;
    };
    let edge = edges
        .entry(t.child_frame_id.clone())
        .or_insert_with(|| Edge {
            parent: t.header.frame_id.clone(),
            is_static,
            samples: Trajectory::new(t.child_frame_id.clone()),
        });
    if edge.parent != t.header.frame_id {
        warn!(child = %t.child_frame_id, first = %edge.parent, other = %t.header.frame_id, "frame with two parents; the first is kept");
        return;
    }
    if is_static {
        // A re-published static transform replaces the old one, as tf2 does.
        edge.samples = Trajectory::new(t.child_frame_id.clone());
        edge.is_static = true;
    }
    edge.samples.push(stamp(&t.header), pose);
}

/// A typo in a frame name should say so, with the frames there are, instead of failing later
/// as "no common ancestor".
fn unknown_frame(
    edges: &BTreeMap<String, Edge>,
    tf_topic: &str,
    wanted: [&str; 2],
) -> Option<String> {
    let known = |f: &str| edges.contains_key(f) || edges.values().any(|e| e.parent == f);
    let f = wanted.into_iter().find(|f| !known(f))?;
    let mut frames: Vec<&str> = edges.keys().map(String::as_str).collect();
    frames.extend(edges.values().map(|e| e.parent.as_str()));
    frames.sort_unstable();
    frames.dedup();
    Some(format!(
        "frame {f:?} is in neither {tf_topic} nor {TF_STATIC_TOPIC} (frames: {})",
        frames.join(", ")
    ))
}

/// The frames from `from` up to the root, `from` first; both ends of the pair walk up until
/// their chains meet.
fn chain_to_root(edges: &BTreeMap<String, Edge>, from: &str) -> Vec<String> {
    let mut out = vec![from.to_owned()];
    while let Some(e) = edges.get(out[out.len() - 1].as_str()) {
        if out.contains(&e.parent) {
            break; // a loop in a broken tree: stop rather than spin
        }
        out.push(e.parent.clone());
    }
    out
}

/// The edges of a chain below the common ancestor: what composes into `common_from_frame`.
fn edges_below(edges: &BTreeMap<String, Edge>, chain: &[String], common: &str) -> Vec<Edge> {
    chain
        .iter()
        .take_while(|f| **f != common)
        .filter_map(|f| edges.get(f.as_str()).cloned())
        .collect()
}

/// `common_from_frame` at `t`: the product of `parent_from_child` up the chain, or `None` when
/// a dynamic edge has no sample near enough to interpolate.
fn common_from_frame(edges: &[Edge], t: f64) -> Option<Isometry3<f64>> {
    let mut common_from_frame = Isometry3::identity();
    for e in edges.iter().rev() {
        let p = if e.is_static {
            *e.samples.frame_from_body.last()?
        } else {
            interpolate_at(&e.samples, t, TF_MAX_GAP_S)?
        };
        common_from_frame *= p;
    }
    Some(common_from_frame)
}

/// `parent_from_child = common_from_parent⁻¹ · common_from_child` at each driver stamp; stamps
/// where a side is unavailable are dropped and counted, not filled.
fn parent_from_child_at(
    name: &str,
    stamps: &[f64],
    child_edges: &[Edge],
    parent_edges: &[Edge],
) -> Trajectory {
    let mut traj = Trajectory::new(name);
    let mut dropped = 0usize;
    for &t in stamps {
        match (
            common_from_frame(child_edges, t),
            common_from_frame(parent_edges, t),
        ) {
            (Some(common_from_child), Some(common_from_parent)) => {
                traj.push(t, common_from_parent.inverse() * common_from_child)
            }
            _ => dropped += 1,
        }
    }
    if dropped > 0 {
        warn!(
            source = name,
            dropped, "stamps where another transform of the chain was not available"
        );
    }
    traj
}

/// `parent_from_child` as a TransformStamped (for tests and tools that write bags).
pub fn transform_stamped(
    stamp_s: f64,
    parent: &str,
    child: &str,
    parent_from_child: &Isometry3<f64>,
) -> TransformStamped {
    let t: &Translation3<f64> = &parent_from_child.translation;
    let q: &UnitQuaternion<f64> = &parent_from_child.rotation;
    let ns = (stamp_s * 1e9).round().max(0.0) as u64;
    TransformStamped {
        header: Header {
            stamp: skytrack_msgs::builtin_interfaces::Time::from_nanos(ns),
            frame_id: parent.to_owned(),
        },
        child_frame_id: child.to_owned(),
        transform: skytrack_msgs::geometry_msgs::Transform {
            translation: skytrack_msgs::geometry_msgs::Vector3 {
                x: t.x,
                y: t.y,
                z: t.z,
            },
            rotation: skytrack_msgs::geometry_msgs::Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        },
    }
}
