/// Everything that can go wrong turning messages into frames and back. Each variant names the
/// topic (or the encoding, when encoding) and the numbers that did not fit.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("topic {topic}: unknown image encoding {encoding:?} (supported: {supported})", supported = crate::SUPPORTED_ENCODINGS.join(", "))]
    UnknownEncoding { topic: String, encoding: String },

    #[error("topic {topic}: {encoding} image has zero size ({width}x{height})")]
    Empty {
        topic: String,
        encoding: String,
        width: u32,
        height: u32,
    },

    #[error(
        "topic {topic}: {encoding} image {width}x{height}: step {step} is smaller than one row \
         ({row_bytes} bytes)"
    )]
    StepTooSmall {
        topic: String,
        encoding: String,
        width: u32,
        height: u32,
        step: u32,
        row_bytes: u64,
    },

    #[error(
        "topic {topic}: {encoding} image {width}x{height} with step {step} needs {expected} data \
         bytes, message has {actual}"
    )]
    DataSize {
        topic: String,
        encoding: String,
        width: u32,
        height: u32,
        step: u32,
        expected: u64,
        actual: usize,
    },

    #[error(
        "topic {topic}: {encoding} image needs an even width (one U/V pair per two pixels), got {width}"
    )]
    OddWidth {
        topic: String,
        encoding: String,
        width: u32,
    },

    #[error(
        "topic {topic}: compressed image format {format:?} is neither jpeg nor png, and the data starts with neither signature"
    )]
    UnknownCompressedFormat { topic: String, format: String },

    #[error("topic {topic}: cannot decode {format:?} compressed image: {source}")]
    Compressed {
        topic: String,
        format: String,
        #[source]
        source: image::ImageError,
    },

    #[error("cannot compress image as {format}: {source}")]
    Compress {
        format: String,
        #[source]
        source: image::ImageError,
    },

    #[error(
        "{width}x{height} image with {channels} channel(s) and row stride {stride} needs {expected} bytes, got {actual}"
    )]
    BufferSize {
        width: u32,
        height: u32,
        channels: u8,
        stride: usize,
        expected: u64,
        actual: usize,
    },

    #[error(
        "{width}x{height} image: row stride {stride} is smaller than a row ({row_bytes} bytes)"
    )]
    StrideTooSmall {
        width: u32,
        height: u32,
        stride: usize,
        row_bytes: u64,
    },

    #[error("images have 1 (gray) or 3 (BGR) channels, got {channels}")]
    Channels { channels: u8 },

    #[error(
        "image of {width}x{height} is too large for a sensor_msgs/Image ({what} exceeds 32 bits)"
    )]
    TooLarge {
        width: u32,
        height: u32,
        what: &'static str,
    },

    #[error("cannot encode into {encoding:?}: {reason}")]
    Encode { encoding: String, reason: String },
}
