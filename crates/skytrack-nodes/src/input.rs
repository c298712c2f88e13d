//! An image stage's input: image (raw and compressed) and CameraInfo readers, the newest waiting
//! image, and its pairing with the CameraInfo of the same stamp.

use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::mio1::{Interest, Registry, Token};
use ros2_client::{QosProfile, Subscription};
use skytrack_camera::CameraModel;
use skytrack_image::ImageMessage;
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use skytrack_pipeline::{CalibrationPairing, CameraSource, Pairing};
use skytrack_ros::diagnostics::Totals;
use skytrack_ros::live::subscribe;
use tracing::{debug, warn};

use crate::NodesError;
use crate::ros_node::{RosNode, Throttle, drain, more_note};

/// An image as it came off DDS.
pub(crate) type Frame = ImageMessage;

/// A frame ready to process, with the calibration of its stamp.
pub(crate) struct Ready {
    pub frame: Frame,
    pub topic: String,
    pub model: CameraModel,
}

pub(crate) struct ImageInput {
    pub image_topic: String,
    compressed_topic: Option<String>,
    pub info_topic: String,
    image: Subscription<Image>,
    compressed: Option<Subscription<CompressedImage>>,
    info: Subscription<CameraInfo>,
    camera: CameraSource,
    pairing: CalibrationPairing,
    /// The newest image not yet processed, its topic and when it arrived.
    pending: Option<(Frame, String, Instant)>,
    pub totals: Totals,
    bad_log: Throttle,
    no_info_log: Throttle,
}

impl ImageInput {
    /// `compressed_topic`: also accept `sensor_msgs/CompressedImage` there. `calibration` is a
    /// fixed model from a calibration file (CameraInfo is then ignored).
    pub fn new(
        node: &mut RosNode,
        image_topic: &str,
        compressed_topic: Option<&str>,
        info_topic: &str,
        qos: &QosProfile,
        calibration: Option<CameraModel>,
        info_wait: Duration,
    ) -> Result<Self, NodesError> {
        let image = subscribe::<Image>(&mut node.node, image_topic, qos)?;
        let compressed = match compressed_topic {
            Some(t) => Some(subscribe::<CompressedImage>(&mut node.node, t, qos)?),
            None => None,
        };
        let info = subscribe::<CameraInfo>(&mut node.node, info_topic, qos)?;
        let has_calibration_file = calibration.is_some();
        Ok(Self {
            image_topic: image_topic.to_owned(),
            compressed_topic: compressed_topic.map(str::to_owned),
            info_topic: info_topic.to_owned(),
            image,
            compressed,
            info,
            camera: match calibration {
                Some(model) => CameraSource::fixed(model),
                None => CameraSource::from_topic(info_topic),
            },
            pairing: CalibrationPairing::new(info_topic, has_calibration_file, info_wait),
            pending: None,
            totals: Totals::default(),
            bad_log: Throttle::default(),
            no_info_log: Throttle::default(),
        })
    }

    /// Tokens `first`, `first + 1`, `first + 2`.
    pub fn register(&mut self, registry: &Registry, first: usize) -> Result<(), NodesError> {
        registry
            .register(&mut self.image, Token(first), Interest::READABLE)
            .map_err(NodesError::Poll)?;
        registry
            .register(&mut self.info, Token(first + 1), Interest::READABLE)
            .map_err(NodesError::Poll)?;
        if let Some(c) = &mut self.compressed {
            registry
                .register(c, Token(first + 2), Interest::READABLE)
                .map_err(NodesError::Poll)?;
        }
        Ok(())
    }

    /// Takes everything the readers hold; of several images only the newest stays waiting.
    pub fn take(&mut self) {
        let mut bad = 0;
        for info in drain(&self.info, &self.info_topic, &mut bad, &mut self.bad_log) {
            self.totals.camera_infos += 1;
            self.pairing.info_arrived(info.header.stamp);
            self.camera.push_info(&info);
        }
        for m in drain(&self.image, &self.image_topic, &mut bad, &mut self.bad_log) {
            self.put(Frame::Raw(m), self.image_topic.clone());
        }
        if let (Some(sub), Some(topic)) = (&self.compressed, &self.compressed_topic) {
            let topic = topic.clone();
            for m in drain(sub, &topic, &mut bad, &mut self.bad_log) {
                self.put(Frame::Compressed(m), topic.clone());
            }
        }
        self.totals.bad_samples += bad;
    }

    fn put(&mut self, frame: Frame, topic: String) {
        self.totals.images += 1;
        if let Some((old, old_topic, _)) = self.pending.replace((frame, topic, Instant::now())) {
            self.totals.dropped += 1;
            debug!(
                "dropped the waiting image on {old_topic} at {} for a newer one",
                old.stamp()
            );
        }
    }

    /// The waiting image once its CameraInfo is here (or it waited `info_wait` for it). An image
    /// with no calibration at all is skipped and counted.
    pub fn ready(&mut self) -> Option<Ready> {
        let (frame, _, arrived) = self.pending.as_ref()?;
        let stamp = frame.stamp();
        let pairing = self
            .pairing
            .decide(stamp, *arrived + self.pairing.wait(), Instant::now());
        if pairing == Pairing::Wait {
            return None;
        }
        let (frame, topic, _) = self.pending.take()?;
        if pairing == Pairing::Unpaired {
            self.totals.unpaired += 1;
            self.pairing.warn_unpaired(&topic, stamp);
        }
        let Some(model) = self.camera.model_for(&topic, stamp).cloned() else {
            self.totals.skipped += 1;
            if let Some(more) = self.no_info_log.ready() {
                warn!(
                    "skipped the image on {topic} at {} s: no CameraInfo on {} before it{}",
                    stamp,
                    self.info_topic,
                    more_note(more)
                );
            }
            return None;
        };
        Some(Ready {
            frame,
            topic,
            model,
        })
    }
}

/// The fixed calibration of a config's `calibration_file`, if it names one.
pub(crate) fn calibration(
    camera: &skytrack_config::CameraConfig,
) -> Result<Option<CameraModel>, NodesError> {
    camera
        .calibration_file
        .as_ref()
        .map(|path| {
            CameraModel::load_calibration_file(path).map_err(|source| NodesError::Calibration {
                path: path.display().to_string(),
                source,
            })
        })
        .transpose()
}
