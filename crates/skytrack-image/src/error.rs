/// Everything that can go wrong turning messages into frames and back. Each variant names the
/// topic (or the encoding, when encoding) and the numbers that did not fit.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// A raw image's encoding is none of [`crate::SUPPORTED_ENCODINGS`].
    #[error("topic {topic}: unknown image encoding {encoding:?} (supported: {supported})", supported = crate::SUPPORTED_ENCODINGS.join(", "))]
    UnknownEncoding {
        /// Topic the message came from, as the caller named it.
        topic: String,
        /// The unsupported `encoding` string.
        encoding: String,
    },

    /// A raw or decoded compressed image has zero width or height.
    #[error("topic {topic}: {encoding} image has zero size ({width}x{height})")]
    Empty {
        /// Topic the message came from, as the caller named it.
        topic: String,
        /// The raw image's `encoding`, or the compressed image's `format` string.
        encoding: String,
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
    },

    /// A raw image's `step` is shorter than one row of pixels of its encoding.
    #[error(
        "topic {topic}: {encoding} image {width}x{height}: step {step} is smaller than one row \
         ({row_bytes} bytes)"
    )]
    StepTooSmall {
        /// Topic the message came from, as the caller named it.
        topic: String,
        /// The message's `encoding` field.
        encoding: String,
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
        /// The message's row stride (bytes).
        step: u32,
        /// Bytes one row of pixels takes in this encoding.
        row_bytes: u64,
    },

    /// A raw image's data is not exactly `step * height` bytes (too long is refused as well).
    #[error(
        "topic {topic}: {encoding} image {width}x{height} with step {step} needs {expected} data \
         bytes, message has {actual}"
    )]
    DataSize {
        /// Topic the message came from, as the caller named it.
        topic: String,
        /// The message's `encoding` field.
        encoding: String,
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
        /// The message's row stride (bytes).
        step: u32,
        /// `step * height` (bytes).
        expected: u64,
        /// Length of the message's data (bytes).
        actual: usize,
    },

    /// A 4:2:2 image (one U/V pair per two pixels) has an odd width.
    #[error(
        "topic {topic}: {encoding} image needs an even width (one U/V pair per two pixels), got {width}"
    )]
    OddWidth {
        /// Topic the message came from, as the caller named it.
        topic: String,
        /// The message's `encoding` field.
        encoding: String,
        /// Width (px).
        width: u32,
    },

    /// A compressed image's data starts with neither the JPEG nor the PNG signature and its
    /// `format` string names neither.
    #[error(
        "topic {topic}: compressed image format {format:?} is neither jpeg nor png, and the data starts with neither signature"
    )]
    UnknownCompressedFormat {
        /// Topic the message came from, as the caller named it.
        topic: String,
        /// The message's `format` string.
        format: String,
    },

    /// The `image` crate failed to decode a compressed image (corrupt or truncated data).
    #[error("topic {topic}: cannot decode {format:?} compressed image: {source}")]
    Compressed {
        /// Topic the message came from, as the caller named it.
        topic: String,
        /// The message's `format` string (the data's signature may have overridden it).
        format: String,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },

    /// The `image` crate's JPEG or PNG encoder failed.
    #[error("cannot compress image as {format}: {source}")]
    Compress {
        /// `"jpeg"` or `"png"`.
        format: String,
        /// The encoder's error.
        #[source]
        source: image::ImageError,
    },

    /// A pixel buffer handed to [`crate::Image8`] is shorter than its size and stride need.
    #[error(
        "{width}x{height} image with {channels} channel(s) and row stride {stride} needs {expected} bytes, got {actual}"
    )]
    BufferSize {
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
        /// 1 (gray) or 3 (BGR).
        channels: u8,
        /// Row stride (bytes).
        stride: usize,
        /// Fewest bytes needed: `stride * (height - 1)` plus one row (the last row needs no
        /// padding); saturates at `u64::MAX`.
        expected: u64,
        /// Length of the buffer given (bytes).
        actual: usize,
    },

    /// A row stride handed to [`crate::Image8`] is shorter than `width * channels`.
    #[error(
        "{width}x{height} image: row stride {stride} is smaller than a row ({row_bytes} bytes)"
    )]
    StrideTooSmall {
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
        /// The stride given (bytes).
        stride: usize,
        /// `width * channels` (bytes).
        row_bytes: u64,
    },

    /// An [`crate::Image8`] was asked for with a channel count other than 1 or 3.
    #[error("images have 1 (gray) or 3 (BGR) channels, got {channels}")]
    Channels {
        /// The channel count asked for.
        channels: u8,
    },

    /// A size overflows: the encoded `step` or data length exceeds `u32` (sensor_msgs/Image's
    /// field type), or the pixel count overflows `usize` in [`crate::Image8::filled`].
    #[error(
        "image of {width}x{height} is too large for a sensor_msgs/Image ({what} exceeds 32 bits)"
    )]
    TooLarge {
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
        /// Which number overflowed: `"step"`, `"data length"` or `"pixel count"`.
        what: &'static str,
    },

    /// Encoding was refused before any pixel was written: unknown encoding, odd width for
    /// 4:2:2, or a JPEG quality outside 1..=100.
    #[error("cannot encode into {encoding:?}: {reason}")]
    Encode {
        /// The encoding asked for (`"jpeg"` for a compressed JPEG).
        encoding: String,
        /// Why, in words.
        reason: String,
    },
}
