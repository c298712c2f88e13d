//! The one "image, raw or compressed" type every input path carries.

use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::{CompressedImage, Image};

use crate::{Image8, ImageError, Target, decode_compressed, decode_image};

/// An image as a camera driver publishes it: `sensor_msgs/Image` on the image topic or
/// `sensor_msgs/CompressedImage` on `<image topic>/compressed`.
#[derive(Debug, Clone, PartialEq)]
pub enum ImageMessage {
    /// From the image topic itself.
    Raw(Image),
    /// From `<image topic>/compressed` (jpeg or png).
    Compressed(CompressedImage),
}

impl ImageMessage {
    /// The header's stamp: when the driver says the image was taken.
    pub fn stamp(&self) -> Time {
        match self {
            ImageMessage::Raw(m) => m.header.stamp,
            ImageMessage::Compressed(m) => m.header.stamp,
        }
    }

    /// The header's frame: the camera's optical frame as the driver names it.
    pub fn frame_id(&self) -> &str {
        match self {
            ImageMessage::Raw(m) => &m.header.frame_id,
            ImageMessage::Compressed(m) => &m.header.frame_id,
        }
    }

    /// Decodes into `target`'s pixel layout; `topic` names the image in errors.
    pub fn decode(&self, topic: &str, target: Target) -> Result<Image8, ImageError> {
        match self {
            ImageMessage::Raw(m) => decode_image(m, topic, target),
            ImageMessage::Compressed(m) => decode_compressed(m, topic, target),
        }
    }
}
