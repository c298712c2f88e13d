use std::path::PathBuf;

/// Everything that can stop a comparison; each names the source, topic, frame or option at fault.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// A TUM file cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The TUM file.
        path: PathBuf,
        /// What the OS reported.
        #[source]
        source: std::io::Error,
    },
    /// A TUM line is malformed: not 8 numbers, or a non-finite value or zero quaternion.
    #[error("{path}:{line}: {what}")]
    Tum {
        /// The TUM file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with the line.
        what: String,
    },
    /// The argument is neither an existing file nor `BAG:...` with an existing bag.
    #[error(
        "source {0:?}: expected a TUM file, BAG:TOPIC or BAG:/tf:PARENT.CHILD (no such file or bag)"
    )]
    BadSource(String),
    /// Opening the bag, reading its messages or decoding one failed.
    #[error("bag {path}: {source}")]
    Bag {
        /// The bag.
        path: PathBuf,
        /// The reader's or decoder's error.
        #[source]
        source: Box<skytrack_bag::BagError>,
    },
    /// The named pose topic, or the TF topic of a frame pair, is not in the bag.
    #[error("bag {path} has no topic {topic} (topics: {topics})")]
    MissingTopic {
        /// The bag.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// The bag's topics, comma-separated (with their types for a pose topic).
        topics: String,
    },
    /// A `BAG:TOPIC` topic's message type is none that carries a pose or a point.
    #[error(
        "bag {path}: topic {topic} has type {type_name}, which is not a pose or point type (PoseStamped, PoseWithCovarianceStamped, Odometry, TransformStamped, PointStamped, TFMessage)"
    )]
    WrongType {
        /// The bag.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// Its ROS type, e.g. `sensor_msgs/msg/Image`.
        type_name: String,
    },
    /// A source yielded no valid pose at all.
    #[error("{source_name}: no poses (empty topic, or no valid message)")]
    Empty {
        /// The source argument as given.
        source_name: String,
    },
    /// The TF tree cannot give `parent_from_child`: a frame is unknown, the two have no common
    /// ancestor, they are the same frame, or the chain is all static.
    #[error("{source_name}: TF cannot resolve {parent} -> {child}: {why}")]
    Unresolved {
        /// The source argument as given.
        source_name: String,
        /// Parent frame asked for.
        parent: String,
        /// Child frame asked for.
        child: String,
        /// Which of the reasons above, with the frames or chains involved.
        why: String,
    },
    /// Association paired no pose: the two time ranges do not meet (after the offset), or
    /// every estimate stamp falls in a truth gap or beyond `t_max_diff`.
    #[error(
        "no overlapping time between the truth ({truth_start:.3}..{truth_end:.3} s) and the estimate {estimate} ({estimate_start:.3}..{estimate_end:.3} s, offset {offset:+.3} s): no pose could be associated"
    )]
    NoOverlap {
        /// Name of the estimate.
        estimate: String,
        /// First truth stamp (s; NaN when empty).
        truth_start: f64,
        /// Last truth stamp (s).
        truth_end: f64,
        /// First estimate stamp (s), without the offset.
        estimate_start: f64,
        /// Last estimate stamp (s), without the offset.
        estimate_end: f64,
        /// Time offset added to the estimate's stamps (s).
        offset: f64,
    },
    /// The paired positions do not determine the asked alignment: too few pairs, all on a
    /// line or one point, a still estimate (for scale), or a failed SVD.
    #[error("degenerate alignment ({what}): {why}")]
    DegenerateAlignment {
        /// Which fit, e.g. `Umeyama SE(3)` or `SE(2)`.
        what: String,
        /// Why it is not determined.
        why: String,
    },
    /// An orientation-based pose relation was asked of a source with positions only
    /// (PointStamped).
    #[error(
        "pose relation {relation} needs orientations, but {source_name} carries positions only"
    )]
    NoOrientation {
        /// The relation's name, e.g. `angle_deg`.
        relation: &'static str,
        /// Name of the position-only source.
        source_name: String,
    },
    /// A ball source's topic is neither a BallArray nor a PointStamped topic.
    #[error(
        "bag {path}: topic {topic} has type {type_name}, which is not a ball type (soccer_vision_3d_msgs/msg/BallArray, geometry_msgs/msg/PointStamped)"
    )]
    WrongBallType {
        /// The bag.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// Its ROS type.
        type_name: String,
    },
    /// A ball topic holds no message at all (an empty BallArray is a message: no ball seen).
    #[error("{source_name}: no ball messages (empty topic)")]
    NoBalls {
        /// The source argument as given.
        source_name: String,
    },
    /// No estimate ball message has a truth message within `t_max_diff` of its stamp.
    #[error(
        "no overlapping time between the truth {truth} ({truth_start:.3}..{truth_end:.3} s) and the estimate {estimate} ({estimate_start:.3}..{estimate_end:.3} s): no ball message has a truth message within {t_max_diff} s"
    )]
    NoBallOverlap {
        /// Name of the truth.
        truth: String,
        /// Name of the estimate.
        estimate: String,
        /// First truth stamp (s).
        truth_start: f64,
        /// Last truth stamp (s).
        truth_end: f64,
        /// First estimate stamp (s; NaN when none could be put in the field frame).
        estimate_start: f64,
        /// Last estimate stamp (s).
        estimate_end: f64,
        /// The largest stamp difference paired (s).
        t_max_diff: f64,
    },
    /// A bad option or argument (a malformed source, `--delta`, `--fail-if`, unknown pose
    /// relation), or an input nothing can be scored from; the text says which.
    #[error("{0}")]
    Invalid(String),
}
