use skytrack_bag::BagError;

// Sources are boxed: `BagError` is large and these travel through every `Result`.

/// Everything that can go wrong reading an output bag for scoring; each names the bag and topic.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("cannot open bag {path}: {source}")]
    Open { path: String, source: Box<BagError> },
    #[error("cannot read bag {path}: {source}")]
    Read { path: String, source: Box<BagError> },
    #[error("bag {path}: topic {topic}: {source}")]
    Decode {
        path: String,
        topic: String,
        source: Box<BagError>,
    },
    #[error("bag {path} has no topic {topic} (it has: {topics})")]
    MissingTopic {
        path: String,
        topic: String,
        topics: String,
    },
    /// `what` names the topic, stamp, object, key and value.
    #[error("bag {path}: {what} is not a number in [0, 1]")]
    BadVisibility { path: String, what: String },
}
