//! Where trajectories come from: a TUM file, a pose topic of a rosbag2 bag, or a frame pair
//! resolved through a bag's /tf and /tf_static.

use std::collections::HashSet;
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

use crate::error::CompareError;
use crate::tf_tree::{FixedTf, TfChain, TfTree};
use crate::trajectory::{Trajectory, pose_from_parts};
use crate::tum::read_tum;

pub use crate::tf_tree::{TF_MAX_GAP_S, TF_STATIC_TOPIC, TF_TOPIC};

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

    /// Reads the trajectory, sorted by stamp, named by the argument text (no fixed transform:
    /// [`Self::read_with`] with none).
    pub fn read(&self, name: &str) -> Result<Trajectory, CompareError> {
        self.read_with(name, &[])
    }

    /// Reads the trajectory with `fixed` transforms (`--fixed-tf`) known besides the bag's:
    ///
    /// - `BAG:/tf:PARENT.CHILD`: every fixed transform is added to the bag's TF tree before the
    ///   pair is resolved (`--fixed-tf field.map=...` makes `field.base_footprint` resolve in a
    ///   robot bag holding `map -> odom -> base_footprint` only).
    /// - `BAG:TOPIC`: a pose whose header.frame_id is the CHILD of a fixed transform is moved
    ///   into its PARENT (`PARENT_from_CHILD · pose`), one step, decided per message by its
    ///   frame_id alone; the topic's bag /tf is not consulted (name the frame pair with
    ///   `BAG:/tf:...` for that). So `--fixed-tf field.map=...` puts a `map` PoseStamped topic
    ///   into `field`, the truth's frame; a pose in any other frame stays as read.
    /// - A TUM file has no frame: fixed transforms do not apply to it.
    pub fn read_with(&self, name: &str, fixed: &[FixedTf]) -> Result<Trajectory, CompareError> {
        let mut traj = match self {
            Self::Tum(path) => read_tum(path)?,
            Self::Topic { bag, topic } => {
                let (mut traj, frames) = read_topic_frames(bag, topic)?;
                move_into_fixed_parents(&mut traj, &frames, fixed);
                traj
            }
            Self::Tf {
                bag,
                topic,
                parent,
                child,
            } => read_tf_pair_with(bag, topic, parent, child, name, fixed)?,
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

/// Each pose whose frame is a fixed transform's CHILD becomes `PARENT_from_CHILD · pose`, its
/// covariance rotated with it.
fn move_into_fixed_parents(traj: &mut Trajectory, frames: &[String], fixed: &[FixedTf]) {
    if fixed.is_empty() {
        return;
    }
    for (i, frame) in frames.iter().enumerate().take(traj.len()) {
        if let Some(f) = fixed.iter().find(|f| f.child == *frame) {
            traj.frame_from_body[i] = f.parent_from_child * traj.frame_from_body[i];
            if let Some(c) = traj.covariance.get_mut(i).and_then(Option::as_mut) {
                *c = crate::nees::rotate_covariance(
                    c,
                    f.parent_from_child.rotation.to_rotation_matrix().matrix(),
                    1.0,
                );
            }
        }
    }
}

/// A covariance as the message states it, or None for the all-zero one ROS uses for "not
/// given" (and for a non-finite one).
fn stated_covariance(c: &[f64; 36]) -> Option<[f64; 36]> {
    (c.iter().all(|v| v.is_finite()) && c.iter().any(|v| *v != 0.0)).then_some(*c)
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
    read_topic_frames(path, topic).map(|(traj, _)| traj)
}

/// [`read_topic`] and the header.frame_id of each pose read.
fn read_topic_frames(path: &Path, topic: &str) -> Result<(Trajectory, Vec<String>), CompareError> {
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
    let mut pose_frames: Vec<String> = Vec::new();
    type Decoded = (f64, Isometry3<f64>, String, Option<[f64; 36]>);
    let decode = |m: &RawMessage| -> Result<Option<Decoded>, CompareError> {
        let e = bag_err(path);
        Ok(match m.type_name.as_str() {
            t if t == PoseStamped::TYPE_NAME => {
                let v: PoseStamped = m.decode().map_err(e)?;
                pose_of(&v.pose).map(|p| (stamp(&v.header), p, v.header.frame_id, None))
            }
            t if t == PoseWithCovarianceStamped::TYPE_NAME => {
                let v: PoseWithCovarianceStamped = m.decode().map_err(e)?;
                let cov = stated_covariance(&v.pose.covariance);
                pose_of(&v.pose.pose).map(|p| (stamp(&v.header), p, v.header.frame_id, cov))
            }
            t if t == Odometry::TYPE_NAME => {
                let v: Odometry = m.decode().map_err(e)?;
                let cov = stated_covariance(&v.pose.covariance);
                pose_of(&v.pose.pose).map(|p| (stamp(&v.header), p, v.header.frame_id, cov))
            }
            t if t == TransformStamped::TYPE_NAME => {
                let v: TransformStamped = m.decode().map_err(e)?;
                transform_of(&v).map(|p| (stamp(&v.header), p, v.header.frame_id, None))
            }
            _ => {
                let v: PointStamped = m.decode().map_err(e)?;
                let p = v.point;
                pose_from_parts([p.x, p.y, p.z], [0.0, 0.0, 0.0, 1.0])
                    .map(|pose| (stamp(&v.header), pose, v.header.frame_id, None))
            }
        })
    };
    for m in reader.messages(Some(&[topic])).map_err(bag_err(path))? {
        let m = m.map_err(bag_err(path))?;
        match decode(&m)? {
            Some((t, pose, frame, cov)) => {
                traj.push_with_covariance(t, pose, cov);
                if !frames.contains(&frame) {
                    frames.insert(frame.clone());
                }
                pose_frames.push(frame);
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
    Ok((traj, pose_frames))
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
    read_tf_pair_with(path, tf_topic, parent, child, name, &[])
}

/// [`read_tf_pair`] with `fixed` transforms added to the bag's tree first (`--fixed-tf`), so a
/// robot bag's `map -> odom -> base_footprint` resolves as `field -> base_footprint` given
/// `field -> map`.
pub fn read_tf_pair_with(
    path: &Path,
    tf_topic: &str,
    parent: &str,
    child: &str,
    name: &str,
    fixed: &[FixedTf],
) -> Result<Trajectory, CompareError> {
    let mut tree = TfTree::read(path, tf_topic)?;
    FixedTf::add_all(fixed, &mut tree)?;
    let unresolved = |why: String| CompareError::Unresolved {
        source_name: name.to_owned(),
        parent: parent.to_owned(),
        child: child.to_owned(),
        why,
    };
    let chain = tree.resolve(parent, child).map_err(unresolved)?;
    let Some(stamps) = chain.driver_stamps() else {
        if chain.is_identity() {
            return Err(unresolved("parent and child are the same frame".into()));
        }
        return Err(unresolved(
            "the chain holds static transforms only: no trajectory".into(),
        ));
    };
    Ok(parent_from_child_at(name, stamps, &chain))
}

/// `parent_from_child` at each driver stamp; stamps where a side is unavailable are dropped and
/// counted, not filled.
fn parent_from_child_at(name: &str, stamps: &[f64], chain: &TfChain<'_>) -> Trajectory {
    let mut traj = Trajectory::new(name);
    let mut dropped = 0usize;
    for &t in stamps {
        match chain.at(t) {
            Some(p) => traj.push(t, p),
            None => dropped += 1,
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
