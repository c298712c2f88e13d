use std::collections::VecDeque;

use skytrack_camera::CameraModel;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::CameraInfo;
use tracing::warn;

/// Where the calibration of each image comes from: a fixed calibration file, or the CameraInfo
/// messages of the info topic, paired with images by exact stamp.
pub struct CameraSource {
    fixed: Option<CameraModel>,
    info_topic: String,
    /// Recent (stamp, model) pairs, newest last.
    recent: VecDeque<(Time, CameraModel)>,
    warned_unpaired: bool,
}

const RECENT: usize = 64;

impl CameraSource {
    /// Every image uses `model` (the config's `calibration_file`); CameraInfo is ignored.
    pub fn fixed(model: CameraModel) -> Self {
        Self {
            fixed: Some(model),
            info_topic: String::new(),
            recent: VecDeque::new(),
            warned_unpaired: false,
        }
    }

    /// Calibration from the CameraInfo messages of `info_topic` (the name is for warnings).
    pub fn from_topic(info_topic: &str) -> Self {
        Self {
            fixed: None,
            info_topic: info_topic.into(),
            recent: VecDeque::new(),
            warned_unpaired: false,
        }
    }

    /// Takes a CameraInfo message; an unusable one is reported and ignored (the previous stays).
    pub fn push_info(&mut self, info: &CameraInfo) {
        if self.fixed.is_some() {
            return;
        }
        match CameraModel::from_camera_info(info) {
            Ok(model) => {
                if self.recent.len() == RECENT {
                    self.recent.pop_front();
                }
                self.recent.push_back((info.header.stamp, model));
            }
            Err(e) => {
                warn!(topic = %self.info_topic, stamp = info.header.stamp.as_secs_f64(), "ignoring CameraInfo: {e}")
            }
        }
    }

    /// The model for an image with this stamp: the CameraInfo of the same stamp, else the newest
    /// one (with a one-time warning naming the topic and stamps), else none yet.
    pub fn model_for(&mut self, image_topic: &str, stamp: Time) -> Option<&CameraModel> {
        if let Some(model) = &self.fixed {
            return Some(model);
        }
        let exact = self.recent.iter().rposition(|(s, _)| *s == stamp);
        let index = match exact {
            Some(i) => i,
            None => {
                let newest = self.recent.len().checked_sub(1)?;
                if !self.warned_unpaired {
                    self.warned_unpaired = true;
                    warn!(
                        "image on {image_topic} at {:.9} has no CameraInfo on {} with the same stamp; using the newest one ({:.9}) (warned once)",
                        stamp.as_secs_f64(),
                        self.info_topic,
                        self.recent[newest].0.as_secs_f64()
                    );
                }
                newest
            }
        };
        Some(&self.recent[index].1)
    }
}
