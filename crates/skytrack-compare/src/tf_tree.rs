//! A TF tree read from a bag's TF topic and /tf_static, with fixed transforms added by hand
//! (`--fixed-tf`), that gives `parent_from_child` for any frame pair at any stamp.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use skytrack_bag::BagReader;
use skytrack_msgs::geometry_msgs::TransformStamped;
use skytrack_msgs::tf2_msgs::TFMessage;
use tracing::warn;

use crate::associate::interpolate_at;
use crate::error::CompareError;
use crate::trajectory::{Trajectory, pose_from_parts};

/// The dynamic TF topic.
pub use skytrack_msgs::frames::topics::TF as TF_TOPIC;
/// The static transform topic chains are resolved through (the contract's name).
pub use skytrack_msgs::frames::topics::TF_STATIC as TF_STATIC_TOPIC;

/// A dynamic transform is interpolated between its samples, but never across a gap longer than
/// this (a frame that stopped being published is not held).
pub const TF_MAX_GAP_S: f64 = 1.0;

/// One edge of the TF tree: `parent_from_child` over time (one sample when static).
#[derive(Debug, Clone)]
struct Edge {
    parent: String,
    is_static: bool,
    samples: Trajectory,
}

/// The TF tree keyed by child frame: one parent per frame, as tf2 keeps it.
#[derive(Debug, Clone, Default)]
pub struct TfTree {
    /// What it was read from, e.g. `robot.mcap` (the `source_name` of its errors).
    pub name: String,
    edges: BTreeMap<String, Edge>,
    /// The TF topic read (for messages), `/tf` unless another stands for it.
    tf_topic: String,
    /// Whether [`Self::add_static`] added an edge (messages then name those too).
    added: bool,
}

fn bag_err(path: &Path) -> impl Fn(skytrack_bag::BagError) -> CompareError + '_ {
    move |source| CompareError::Bag {
        path: path.to_path_buf(),
        source: Box::new(source),
    }
}

fn transform_of(t: &TransformStamped) -> Option<Isometry3<f64>> {
    let (v, q) = (t.transform.translation, t.transform.rotation);
    pose_from_parts([v.x, v.y, v.z], [q.x, q.y, q.z, q.w])
}

impl TfTree {
    /// An empty tree named `name` (frames come from [`Self::add_static`] only).
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            tf_topic: TF_TOPIC.into(),
            ..Self::default()
        }
    }

    /// Reads `tf_topic` (a TFMessage topic standing for /tf) and /tf_static of the bag at
    /// `path`. A missing `tf_topic` is an error (nothing to resolve), a missing /tf_static is not
    /// (many bags have none).
    pub fn read(path: &Path, tf_topic: &str) -> Result<Self, CompareError> {
        Self::read_from(path, tf_topic, true)
    }

    /// As [`Self::read`], but a bag with neither topic gives an empty tree (a source whose
    /// frames may already be the wanted one, or be resolved by fixed transforms alone).
    pub fn read_if_present(path: &Path, tf_topic: &str) -> Result<Self, CompareError> {
        Self::read_from(path, tf_topic, false)
    }

    fn read_from(path: &Path, tf_topic: &str, required: bool) -> Result<Self, CompareError> {
        let reader = BagReader::open(path).map_err(bag_err(path))?;
        let topics = reader.topics();
        let present: Vec<&str> = [tf_topic, TF_STATIC_TOPIC]
            .into_iter()
            .filter(|t| topics.iter().any(|x| x.name == *t))
            .collect();
        if required && !present.contains(&tf_topic) {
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
        let mut tree = Self {
            name: path.display().to_string(),
            tf_topic: tf_topic.to_owned(),
            ..Self::default()
        };
        if present.is_empty() {
            return Ok(tree);
        }
        for m in reader.messages(Some(&present)).map_err(bag_err(path))? {
            let m = m.map_err(bag_err(path))?;
            let is_static = m.topic == TF_STATIC_TOPIC;
            let tf: TFMessage = m.decode().map_err(bag_err(path))?;
            for t in &tf.transforms {
                tree.add_transform(t, is_static);
            }
        }
        for e in tree.edges.values_mut() {
            e.samples.sort();
        }
        Ok(tree)
    }

    /// Adds one transform as a bag's TF topic (or /tf_static) holds it; samples must be sorted
    /// afterwards. A tree keeps one parent per frame, so a transform naming another parent is
    /// dropped (with a warning) rather than silently rewiring the chain.
    fn add_transform(&mut self, t: &TransformStamped, is_static: bool) {
        let Some(pose) = transform_of(t) else {
            warn!(child = %t.child_frame_id, "transform with a non-finite value or zero rotation skipped");
            return;
        };
        let edge = self
            .edges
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
        edge.samples.push(t.header.stamp.as_secs_f64(), pose);
    }

    /// Adds a static `parent -> child` valid at every stamp (what `--fixed-tf` gives). It
    /// replaces an edge `parent -> child` the bag holds (with a warning: the given one wins),
    /// and is refused when `child` already has another parent (a frame has one parent).
    pub fn add_static(
        &mut self,
        parent: &str,
        child: &str,
        parent_from_child: Isometry3<f64>,
    ) -> Result<(), CompareError> {
        if parent == child {
            return Err(CompareError::Invalid(format!(
                "fixed transform {parent} -> {child}: parent and child are the same frame"
            )));
        }
        if let Some(e) = self.edges.get(child) {
            if e.parent != parent {
                return Err(CompareError::Invalid(format!(
                    "fixed transform {parent} -> {child}: {} already gives {child} the parent {} (a frame has one parent)",
                    self.name, e.parent
                )));
            }
            warn!(tree = %self.name, parent, child, "fixed transform replaces the bag's own");
        }
        let mut samples = Trajectory::new(child);
        samples.push(0.0, parent_from_child);
        self.edges.insert(
            child.to_owned(),
            Edge {
                parent: parent.to_owned(),
                is_static: true,
                samples,
            },
        );
        self.added = true;
        Ok(())
    }

    /// Whether `frame` is in the tree (as a child or a parent).
    pub fn has_frame(&self, frame: &str) -> bool {
        self.edges.contains_key(frame) || self.edges.values().any(|e| e.parent == frame)
    }

    /// The chain from `child` up to its common ancestor with `parent` and down to `parent`,
    /// evaluated at any stamp with [`TfChain::at`]; an error names the frame or chains at fault.
    /// The same frame twice is the identity, in the tree or not.
    pub fn chain(&self, parent: &str, child: &str) -> Result<TfChain<'_>, CompareError> {
        if parent == child {
            return Ok(TfChain {
                child_edges: Vec::new(),
                parent_edges: Vec::new(),
            });
        }
        self.resolve(parent, child)
            .map_err(|why| CompareError::Unresolved {
                source_name: self.name.clone(),
                parent: parent.to_owned(),
                child: child.to_owned(),
                why,
            })
    }

    /// `parent_from_child` at `t` (s): `Ok(None)` when a dynamic edge of the chain has no
    /// samples around `t` closer than [`TF_MAX_GAP_S`] apart (never extrapolated); identity for
    /// the same frame.
    pub fn parent_from_child(
        &self,
        parent: &str,
        child: &str,
        t: f64,
    ) -> Result<Option<Isometry3<f64>>, CompareError> {
        Ok(self.chain(parent, child)?.at(t))
    }

    /// [`Self::chain`] with the reason only (the caller names the source).
    pub(crate) fn resolve(&self, parent: &str, child: &str) -> Result<TfChain<'_>, String> {
        if let Some(why) = self.unknown_frame([parent, child]) {
            return Err(why);
        }
        let up_child = self.chain_to_root(child);
        let up_parent = self.chain_to_root(parent);
        let Some(common) = up_child.iter().find(|f| up_parent.contains(f)).cloned() else {
            return Err(format!(
                "no common ancestor: {} and {}",
                up_child.join(" -> "),
                up_parent.join(" -> ")
            ));
        };
        Ok(TfChain {
            child_edges: self.edges_below(&up_child, &common),
            parent_edges: self.edges_below(&up_parent, &common),
        })
    }

    /// A typo in a frame name should say so, with the frames there are, instead of failing
    /// later as "no common ancestor".
    fn unknown_frame(&self, wanted: [&str; 2]) -> Option<String> {
        let f = wanted.into_iter().find(|f| !self.has_frame(f))?;
        let mut frames: Vec<&str> = self.edges.keys().map(String::as_str).collect();
        frames.extend(self.edges.values().map(|e| e.parent.as_str()));
        frames.sort_unstable();
        frames.dedup();
        let fixed = if self.added {
            " nor the fixed transforms (--fixed-tf)"
        } else {
            ""
        };
        Some(format!(
            "frame {f:?} is in neither {} nor {TF_STATIC_TOPIC}{fixed} (frames: {})",
            self.tf_topic,
            frames.join(", ")
        ))
    }

    /// The frames from `from` up to the root, `from` first; both ends of the pair walk up until
    /// their chains meet.
    fn chain_to_root(&self, from: &str) -> Vec<String> {
        let mut out = vec![from.to_owned()];
        while let Some(e) = self.edges.get(out[out.len() - 1].as_str()) {
            if out.contains(&e.parent) {
                break; // a loop in a broken tree: stop rather than spin
            }
            out.push(e.parent.clone());
        }
        out
    }

    /// The edges of a chain below the common ancestor: what composes into `common_from_frame`.
    fn edges_below(&self, chain: &[String], common: &str) -> Vec<&Edge> {
        chain
            .iter()
            .take_while(|f| **f != common)
            .filter_map(|f| self.edges.get(f.as_str()))
            .collect()
    }
}

/// A resolved frame pair: the edges from the child and from the parent up to their common
/// ancestor.
#[derive(Debug, Clone)]
pub struct TfChain<'a> {
    child_edges: Vec<&'a Edge>,
    parent_edges: Vec<&'a Edge>,
}

impl TfChain<'_> {
    /// `parent_from_child = common_from_parent⁻¹ · common_from_child` at `t`, or `None` when a
    /// dynamic edge has no sample near enough to interpolate.
    pub fn at(&self, t: f64) -> Option<Isometry3<f64>> {
        let common_from_child = common_from_frame(&self.child_edges, t)?;
        let common_from_parent = common_from_frame(&self.parent_edges, t)?;
        Some(common_from_parent.inverse() * common_from_child)
    }

    /// Parent and child are the same frame (no edge at all).
    pub fn is_identity(&self) -> bool {
        self.child_edges.is_empty() && self.parent_edges.is_empty()
    }

    /// Every edge is static: the pair does not move.
    pub fn is_static(&self) -> bool {
        self.edges().all(|e| e.is_static)
    }

    /// The stamps of the chain's first dynamic edge counted from the child (then from the
    /// parent): where the pair is sampled as a trajectory; `None` for a static chain.
    pub fn driver_stamps(&self) -> Option<&[f64]> {
        self.edges()
            .find(|e| !e.is_static)
            .map(|e| e.samples.stamps.as_slice())
    }

    fn edges(&self) -> impl Iterator<Item = &Edge> {
        self.child_edges
            .iter()
            .chain(self.parent_edges.iter())
            .copied()
    }
}

/// `common_from_frame` at `t`: the product of `parent_from_child` up the chain, or `None` when
/// a dynamic edge has no sample near enough to interpolate.
fn common_from_frame(edges: &[&Edge], t: f64) -> Option<Isometry3<f64>> {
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

/// A transform given by hand, `--fixed-tf PARENT.CHILD=X,Y,YAW_DEG` or
/// `PARENT.CHILD=X,Y,Z,ROLL_DEG,PITCH_DEG,YAW_DEG` (ROS's fixed-axis roll, pitch, yaw:
/// `R = Rz(yaw) Ry(pitch) Rx(roll)`): the pose of CHILD in PARENT, e.g. `field.map=0.4,-0.3,8`
/// for a robot's `map` frame 0.4 m along and 0.3 m across the field, turned 8° from it.
#[derive(Debug, Clone, PartialEq)]
pub struct FixedTf {
    /// The frame the pose is expressed in.
    pub parent: String,
    /// The frame placed.
    pub child: String,
    /// Maps CHILD points into PARENT.
    pub parent_from_child: Isometry3<f64>,
}

impl FixedTf {
    /// Parses the flag's value; the error names the text and what is wrong with it.
    pub fn parse(text: &str) -> Result<Self, CompareError> {
        let bad = |why: &str| {
            CompareError::Invalid(format!(
                "--fixed-tf {text:?}: {why} (expected PARENT.CHILD=X,Y,YAW_DEG or PARENT.CHILD=X,Y,Z,ROLL_DEG,PITCH_DEG,YAW_DEG, e.g. field.map=0.4,-0.3,8)"
            ))
        };
        let (pair, values) = text.split_once('=').ok_or_else(|| bad("no '='"))?;
        let (parent, child) = pair
            .trim()
            .split_once('.')
            .ok_or_else(|| bad("no '.' between PARENT and CHILD"))?;
        if parent.is_empty() || child.is_empty() {
            return Err(bad("empty frame name"));
        }
        if parent == child {
            return Err(bad("PARENT and CHILD are the same frame"));
        }
        let v: Vec<f64> = values
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad("a value is not a number"))?;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(bad("a value is not finite"));
        }
        let (xyz, rpy_deg) = match v.as_slice() {
            [x, y, yaw] => ([*x, *y, 0.0], [0.0, 0.0, *yaw]),
            [x, y, z, roll, pitch, yaw] => ([*x, *y, *z], [*roll, *pitch, *yaw]),
            _ => return Err(bad(&format!("{} values", v.len()))),
        };
        let [r, p, y] = rpy_deg.map(f64::to_radians);
        Ok(Self {
            parent: parent.to_owned(),
            child: child.to_owned(),
            parent_from_child: Isometry3::from_parts(
                Translation3::new(xyz[0], xyz[1], xyz[2]),
                UnitQuaternion::from_euler_angles(r, p, y),
            ),
        })
    }

    /// Parses every flag given; the same CHILD twice is refused (a frame has one parent).
    pub fn parse_all<S: AsRef<str>>(texts: &[S]) -> Result<Vec<Self>, CompareError> {
        let mut out: Vec<Self> = Vec::new();
        for t in texts {
            let f = Self::parse(t.as_ref())?;
            if let Some(o) = out.iter().find(|o| o.child == f.child) {
                return Err(CompareError::Invalid(format!(
                    "--fixed-tf: {} is given twice ({}.{} and {}.{}); a frame has one parent",
                    f.child, o.parent, o.child, f.parent, f.child
                )));
            }
            out.push(f);
        }
        Ok(out)
    }

    /// Adds every one to `tree`.
    pub fn add_all(fixed: &[Self], tree: &mut TfTree) -> Result<(), CompareError> {
        for f in fixed {
            tree.add_static(&f.parent, &f.child, f.parent_from_child)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn fixed_tf_parses_three_and_six_values_and_names_bad_ones() {
        let f = FixedTf::parse("field.map=0.4,-0.3,8").unwrap();
        assert_eq!((f.parent.as_str(), f.child.as_str()), ("field", "map"));
        let p = f.parent_from_child;
        assert!((p.translation.vector - Vector3::new(0.4, -0.3, 0.0)).norm() < 1e-12);
        assert!((p.rotation.euler_angles().2 - 8f64.to_radians()).abs() < 1e-12);
        let f = FixedTf::parse("a.b:1=1,2,3,10,20,30").unwrap();
        assert_eq!(f.child, "b:1");
        let (r, pi, y) = f.parent_from_child.rotation.euler_angles();
        assert!((r - 10f64.to_radians()).abs() < 1e-12);
        assert!((pi - 20f64.to_radians()).abs() < 1e-12);
        assert!((y - 30f64.to_radians()).abs() < 1e-12);
        assert_eq!(f.parent_from_child.translation.vector.z, 3.0);
        for (text, why) in [
            ("field.map", "no '='"),
            ("fieldmap=1,2,3", "no '.'"),
            (".map=1,2,3", "empty frame"),
            ("field.map=1,2", "2 values"),
            ("field.map=1,x,2", "not a number"),
            ("field.map=1,inf,2", "not finite"),
            ("map.map=1,2,3", "same frame"),
        ] {
            let e = FixedTf::parse(text).unwrap_err().to_string();
            assert!(e.contains(text) && e.contains(why), "{text}: {e}");
        }
        let e = FixedTf::parse_all(&["field.map=0,0,0", "world.map=1,1,1"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("map is given twice"), "{e}");
    }

    fn tf(t: f64, parent: &str, child: &str, x: f64) -> TransformStamped {
        crate::source::transform_stamped(t, parent, child, &Isometry3::translation(x, 0.0, 0.0))
    }

    #[test]
    fn lookups_interpolate_dynamic_edges_and_respect_the_gap() {
        let mut tree = TfTree::new("constructed");
        // map -> base at 0, 1 and 3 s (a 2 s gap), x = t
        for t in [0.0, 1.0, 3.0] {
            tree.add_transform(&tf(t, "map", "base", t), false);
        }
        tree.add_transform(&tf(0.0, "base", "camera", 0.1), true);
        tree.add_static("field", "map", Isometry3::translation(10.0, 0.0, 0.0))
            .unwrap();
        let x = |tree: &TfTree, t: f64| {
            tree.parent_from_child("field", "camera", t)
                .unwrap()
                .map(|p| p.translation.vector.x)
        };
        assert!((x(&tree, 0.5).unwrap() - 10.6).abs() < 1e-12);
        assert_eq!(x(&tree, 2.0), None, "not across the 2 s gap");
        assert_eq!(x(&tree, -0.1), None, "not extrapolated");
        let inv = tree
            .parent_from_child("camera", "field", 0.5)
            .unwrap()
            .unwrap();
        assert!((inv.translation.vector.x + 10.6).abs() < 1e-12);
        assert!(
            tree.chain("field", "camera")
                .unwrap()
                .driver_stamps()
                .is_some()
        );
        assert!(tree.chain("field", "map").unwrap().is_static());
        assert!(tree.chain("base", "base").unwrap().is_identity());
        // a second parent for map is refused, the same parent replaces
        let e = tree
            .add_static("world", "map", Isometry3::identity())
            .unwrap_err()
            .to_string();
        assert!(e.contains("already gives map the parent field"), "{e}");
        tree.add_static("field", "map", Isometry3::identity())
            .unwrap();
        assert!((x(&tree, 0.5).unwrap() - 0.6).abs() < 1e-12);
        let e = tree.chain("field", "robot_9").unwrap_err().to_string();
        assert!(
            e.contains("\"robot_9\"") && e.contains("--fixed-tf") && e.contains("constructed"),
            "{e}"
        );
    }

    #[test]
    fn fixed_tf_resolves_a_robot_bags_map_chain_and_moves_a_map_pose_topic() {
        use skytrack_bag::{BagWriter, WriterOptions};
        use skytrack_msgs::geometry_stamped::PoseStamped;
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("robot.mcap");
        let mut w = BagWriter::create(&bag, WriterOptions::default()).unwrap();
        let map_from_odom =
            Isometry3::new(Vector3::new(0.2, 0.1, 0.0), Vector3::new(0.0, 0.0, 0.1));
        let odom_from_base = |t: f64| {
            Isometry3::new(
                Vector3::new(t, 0.5 * t, 0.0),
                Vector3::new(0.0, 0.0, 0.3 * t),
            )
        };
        for i in 0..10 {
            let t = 1.0 + 0.1 * i as f64;
            let ns = (t * 1e9).round() as u64;
            let tfs = vec![
                crate::source::transform_stamped(t, "map", "odom", &map_from_odom),
                crate::source::transform_stamped(t, "odom", "base_footprint", &odom_from_base(t)),
            ];
            w.write("/tf", ns, &TFMessage { transforms: tfs }).unwrap();
            let pose = PoseStamped {
                header: skytrack_msgs::std_msgs::Header {
                    stamp: skytrack_msgs::builtin_interfaces::Time::from_nanos(ns),
                    frame_id: "map".into(),
                },
                pose: skytrack_msgs::tf::pose(&(map_from_odom * odom_from_base(t))),
            };
            w.write("/pose", ns, &pose).unwrap();
        }
        w.finish().unwrap();
        let fixed = FixedTf::parse_all(&["field.map=0.4,-0.3,8"]).unwrap();
        let field_from_map = fixed[0].parent_from_child;
        let b = bag.display().to_string();
        let read = |s: String, fixed: &[FixedTf]| {
            crate::source::Source::parse(&s).and_then(|src| src.read_with(&s, fixed))
        };
        let e = read(format!("{b}:/tf:field.base_footprint"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"field\"") && !e.contains("--fixed-tf"), "{e}");
        for src in [
            format!("{b}:/tf:field.base_footprint"),
            format!("{b}:/pose"),
        ] {
            let traj = read(src.clone(), &fixed).unwrap();
            assert_eq!(traj.len(), 10, "{src}");
            for (t, p) in traj.stamps.iter().zip(&traj.frame_from_body) {
                let want = field_from_map * map_from_odom * odom_from_base(*t);
                assert!(
                    (p.translation.vector - want.translation.vector).norm() < 1e-9,
                    "{src}"
                );
                assert!(p.rotation.angle_to(&want.rotation) < 1e-9, "{src}");
            }
        }
        // without the fixed transform the pose topic stays in map
        let traj = read(format!("{b}:/pose"), &[]).unwrap();
        let want = map_from_odom * odom_from_base(1.0);
        assert!(
            (traj.frame_from_body[0].translation.vector - want.translation.vector).norm() < 1e-9
        );
    }
}
