use skytrack_bag::BagError;

// Sources are boxed: `BagError` is large and these travel through every `Result`.

/// Everything that can go wrong reading an output bag for scoring; each names the bag and topic.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The bag does not exist or is no MCAP/rosbag2 the reader understands.
    #[error("cannot open bag {path}: {source}")]
    Open {
        /// The bag as given.
        path: String,
        /// Why the reader refused it.
        source: Box<BagError>,
    },
    /// Iterating the bag's messages failed part way (truncated or corrupt file).
    #[error("cannot read bag {path}: {source}")]
    Read {
        /// The bag as given.
        path: String,
        /// What the reader hit.
        source: Box<BagError>,
    },
    /// A message on a scored topic does not decode as its type (TFMessage or
    /// DiagnosticArray).
    #[error("bag {path}: topic {topic}: {source}")]
    Decode {
        /// The bag as given.
        path: String,
        /// Topic of the undecodable message.
        topic: String,
        /// The CDR decoding error.
        source: Box<BagError>,
    },
    /// The ground-truth topic or the estimate topic is absent, so there is nothing to score.
    #[error("bag {path} has no topic {topic} (it has: {topics})")]
    MissingTopic {
        /// The bag as given.
        path: String,
        /// The topic looked for.
        topic: String,
        /// The bag's topics, comma-separated, to spot a misnamed one.
        topics: String,
    },
    /// A `visible_fraction` value on the visibility topic is not a number in [0, 1]: the
    /// writer and this reader disagree on the format.
    #[error("bag {path}: {what} is not a number in [0, 1]")]
    BadVisibility {
        /// The bag as given.
        path: String,
        /// Names the topic, stamp, object, key and value.
        what: String,
    },
    /// The truth file of `skytrack eval --truth` is missing or wrong.
    #[error(transparent)]
    Truth(#[from] crate::positions::TruthError),
}
