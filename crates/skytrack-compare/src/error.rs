use std::path::PathBuf;

/// Everything that can stop a comparison; each names the source, topic, frame or option at fault.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: {what}")]
    Tum {
        path: PathBuf,
        line: usize,
        what: String,
    },
    #[error(
        "source {0:?}: expected a TUM file, BAG:TOPIC or BAG:/tf:PARENT.CHILD (no such file or bag)"
    )]
    BadSource(String),
    #[error("bag {path}: {source}")]
    Bag {
        path: PathBuf,
        #[source]
        source: Box<skytrack_bag::BagError>,
    },
    #[error("bag {path} has no topic {topic} (topics: {topics})")]
    MissingTopic {
        path: PathBuf,
        topic: String,
        topics: String,
    },
    #[error(
        "bag {path}: topic {topic} has type {type_name}, which is not a pose or point type (PoseStamped, PoseWithCovarianceStamped, Odometry, TransformStamped, PointStamped, TFMessage)"
    )]
    WrongType {
        path: PathBuf,
        topic: String,
        type_name: String,
    },
    #[error("{source_name}: no poses (empty topic, or no valid message)")]
    Empty { source_name: String },
    #[error("{source_name}: TF cannot resolve {parent} -> {child}: {why}")]
    Unresolved {
        source_name: String,
        parent: String,
        child: String,
        why: String,
    },
    #[error(
        "no overlapping time between the truth ({truth_start:.3}..{truth_end:.3} s) and the estimate {estimate} ({estimate_start:.3}..{estimate_end:.3} s, offset {offset:+.3} s): no pose could be associated"
    )]
    NoOverlap {
        estimate: String,
        truth_start: f64,
        truth_end: f64,
        estimate_start: f64,
        estimate_end: f64,
        offset: f64,
    },
    #[error("degenerate alignment ({what}): {why}")]
    DegenerateAlignment { what: String, why: String },
    #[error(
        "pose relation {relation} needs orientations, but {source_name} carries positions only"
    )]
    NoOrientation {
        relation: &'static str,
        source_name: String,
    },
    #[error("{0}")]
    Invalid(String),
}
