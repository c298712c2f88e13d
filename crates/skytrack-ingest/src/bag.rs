//! A bag's camera: its images (raw or compressed) with the CameraInfo recorded for them.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::Duration;

use skytrack_bag::{BagReader, MessageIter};
use skytrack_msgs::RosMessage;
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use tracing::{info, warn};

use crate::{FrameSource, ImageMessage, IngestError, Next, SourceFrame};

/// Which bag [`BagSource::open`] reads and which of its topics are the camera.
#[derive(Debug, Clone)]
pub struct BagSourceOptions {
    /// The bag (as [`BagReader::open`] takes it).
    pub path: PathBuf,
    /// Raw image topic; its `/compressed` sibling is read too, whichever the bag has.
    pub image_topic: String,
    /// CameraInfo topic; without it the frames carry no CameraInfo.
    pub info_topic: String,
}

/// A bag's images in log-time order, each with the CameraInfo of its stamp (else the newest
/// one seen before it); messages that do not decode are logged and skipped.
pub struct BagSource {
    path: String,
    image_topic: String,
    compressed_topic: String,
    info_topic: String,
    messages: MessageIter,
    /// Recent CameraInfo, newest last; an image takes the one of its stamp, else the newest.
    infos: VecDeque<CameraInfo>,
    skipped: u64,
}

const RECENT_INFOS: usize = 64;

impl BagSource {
    /// Opens the bag; [`IngestError::NoImages`] when it has no image on either topic. A missing
    /// CameraInfo topic is only warned about.
    pub fn open(options: BagSourceOptions) -> Result<Self, IngestError> {
        let path = options.path.display().to_string();
        let bag_error = |source| IngestError::Bag {
            path: path.clone(),
            source,
        };
        let reader = BagReader::open(&options.path).map_err(bag_error)?;
        let compressed_topic = skytrack_msgs::frames::topics::compressed(&options.image_topic);
        let topics = reader.topics();
        let has = |name: &str, type_name: &str| {
            topics
                .iter()
                .any(|t| t.name == name && t.type_name == type_name && t.message_count > 0)
        };
        if !has(&options.image_topic, Image::TYPE_NAME)
            && !has(&compressed_topic, CompressedImage::TYPE_NAME)
        {
            return Err(IngestError::NoImages {
                path,
                image_topic: options.image_topic,
                compressed_topic,
                topics: topics
                    .iter()
                    .map(|t| format!("{} ({})", t.name, t.type_name))
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        if !has(&options.info_topic, CameraInfo::TYPE_NAME) {
            warn!(
                "bag {path} has no CameraInfo on {}: its images cannot be processed unless the config names a calibration_file",
                options.info_topic
            );
        }
        let wanted = [
            options.image_topic.as_str(),
            compressed_topic.as_str(),
            options.info_topic.as_str(),
        ];
        let present: Vec<&str> = wanted
            .into_iter()
            .filter(|w| topics.iter().any(|t| t.name == *w))
            .collect();
        let messages = reader.messages(Some(&present)).map_err(bag_error)?;
        info!("camera from bag {path}: {}", present.join(", "));
        Ok(Self {
            path,
            image_topic: options.image_topic,
            compressed_topic,
            info_topic: options.info_topic,
            messages,
            infos: VecDeque::new(),
            skipped: 0,
        })
    }

    /// Messages that did not decode as their topic's type (each logged).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    fn info_for(&self, stamp: skytrack_msgs::builtin_interfaces::Time) -> Option<CameraInfo> {
        self.infos
            .iter()
            .rev()
            .find(|i| i.header.stamp == stamp)
            .or(self.infos.back())
            .cloned()
    }
}

impl FrameSource for BagSource {
    fn describe(&self) -> String {
        format!("bag {}", self.path)
    }

    fn next_frame(&mut self) -> Result<Next, IngestError> {
        for m in self.messages.by_ref() {
            let m = m.map_err(|source| IngestError::Bag {
                path: self.path.clone(),
                source,
            })?;
            let timeline = Some(Duration::from_nanos(m.log_time));
            let image = if m.topic == self.info_topic {
                match m.decode::<CameraInfo>() {
                    Ok(info) => {
                        if self.infos.len() == RECENT_INFOS {
                            self.infos.pop_front();
                        }
                        self.infos.push_back(info);
                    }
                    Err(e) => {
                        self.skipped += 1;
                        warn!("bag {}: skipping a CameraInfo: {e}", self.path);
                    }
                }
                continue;
            } else if m.topic == self.compressed_topic {
                m.decode::<CompressedImage>().map(ImageMessage::Compressed)
            } else {
                m.decode::<Image>().map(ImageMessage::Raw)
            };
            match image {
                Ok(image) => {
                    let camera_info = self.info_for(image.stamp());
                    let topic = match image {
                        ImageMessage::Raw(_) => self.image_topic.clone(),
                        ImageMessage::Compressed(_) => self.compressed_topic.clone(),
                    };
                    return Ok(Next::Frame(Box::new(SourceFrame {
                        topic,
                        image,
                        camera_info,
                        timeline,
                    })));
                }
                Err(e) => {
                    self.skipped += 1;
                    warn!(
                        "bag {}: skipping the image logged at {} ns: {e}",
                        self.path, m.log_time
                    );
                }
            }
        }
        Ok(Next::End)
    }
}
