//! The crate's one error type.

use thiserror::Error;

/// Everything that can go wrong in the tag stage; each variant names the offending value.
#[derive(Debug, Error)]
pub enum TagError {
    /// A family name the AprilTag 3 C library does not ship.
    #[error(transparent)]
    UnknownFamily(#[from] skytrack_config::UnknownTagFamily),
    /// A bitmap was asked for an id the family does not have.
    #[error("tag id {id} is out of range for family {family} ({count} codes)")]
    IdOutOfRange {
        /// The family's C library name, e.g. `tag36h11`.
        family: &'static str,
        /// The id asked for.
        id: u32,
        /// The family's number of codes (valid ids are `0..count`).
        count: u32,
    },
    /// A C library call returned null (allocation failure).
    #[error("the AprilTag C library returned null from {call}")]
    NullFromC {
        /// The C function that failed.
        call: &'static str,
    },
    /// A [`crate::GrayView`]'s buffer is shorter than its rows need, or `stride < width`.
    #[error("image is {width}x{height} with stride {stride} but its buffer holds {len} bytes")]
    ImageBuffer {
        /// Columns, px.
        width: usize,
        /// Rows, px.
        height: usize,
        /// Bytes from one row to the next.
        stride: usize,
        /// Bytes the buffer holds.
        len: usize,
    },
    /// A colour image was given to the detector; convert it to gray first.
    #[error("the tag detector needs a gray image (1 channel), got {channels} channels")]
    NotGray {
        /// Channels of the image given.
        channels: u8,
    },
    /// The image is beyond what the C library's `int` pixel indexing can address.
    #[error("image of {width}x{height} is too large for the AprilTag C library (limit {limit})")]
    ImageTooLarge {
        /// Columns, px.
        width: usize,
        /// Rows, px.
        height: usize,
        /// The most `max(width, stride) * height` may be.
        limit: usize,
    },
    /// A `tags:` value (or a robot's tag pose) the detector or the stage cannot work with.
    #[error("invalid tag config: {0}")]
    Config(#[from] skytrack_config::InvalidValue),
    /// No pose could be computed for a tag (the stage reports such failures in
    /// [`crate::TagFrame::pose_failures`] instead).
    #[error("pose of tag {id}: {reason}")]
    Pose {
        /// The tag's id.
        id: u32,
        /// Why no pose was found.
        reason: String,
    },
    /// A robot the stage cannot track: empty or repeated name, no tags, an id outside the
    /// family or worn by two robots, a tag size not > 0.
    #[error("robot {robot}: {reason}")]
    Robot {
        /// The robot's configured name.
        robot: String,
        /// What is wrong, naming the key (`robots[i].tags[j].id`).
        reason: String,
    },
    /// The tracker's whole-frame scanner thread could not start or has stopped.
    #[error("tag tracker's whole-frame scanner: {reason}")]
    Scanner {
        /// What happened to the thread.
        reason: String,
    },
}
