//! The crate's one error type.

use thiserror::Error;

/// Everything that can go wrong in the tag stage; each variant names the offending value.
#[derive(Debug, Error)]
pub enum TagError {
    #[error(transparent)]
    UnknownFamily(#[from] skytrack_config::UnknownTagFamily),
    #[error("tag id {id} is out of range for family {family} ({count} codes)")]
    IdOutOfRange {
        family: &'static str,
        id: u32,
        count: u32,
    },
    #[error("the AprilTag C library returned null from {call}")]
    NullFromC { call: &'static str },
    #[error("image is {width}x{height} with stride {stride} but its buffer holds {len} bytes")]
    ImageBuffer {
        width: usize,
        height: usize,
        stride: usize,
        len: usize,
    },
    #[error("the tag detector needs a gray image (1 channel), got {channels} channels")]
    NotGray { channels: u8 },
    #[error("image of {width}x{height} is too large for the AprilTag C library (limit {limit})")]
    ImageTooLarge {
        width: usize,
        height: usize,
        limit: usize,
    },
    #[error("invalid tag config: {0}")]
    Config(#[from] skytrack_config::InvalidValue),
    #[error("pose of tag {id}: {reason}")]
    Pose { id: u32, reason: String },
    #[error("robot {robot}: {reason}")]
    Robot { robot: String, reason: String },
    #[error("tag tracker's whole-frame scanner: {reason}")]
    Scanner { reason: String },
}
