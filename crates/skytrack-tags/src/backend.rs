//! The seam between the tag stage and whatever finds and decodes the tags.
//!
//! The stage, the tracker and the pose solver only need quads with ids and sub-pixel corners in
//! our pixel convention; which library finds them is chosen by `tags.detector.backend`. Today that
//! is the AprilTag 3 C library ([`TagDetector`]); a faster detector of our own plugs in here, and
//! is measured beside it before it becomes the default.

use skytrack_config::{DetectorBackend, TagsConfig};

use crate::{Detection, DetectorConfig, GrayView, TagDetector, TagError};

/// Finds and decodes tags in a gray image; corners in OpenCV/ROS pixels (centres at integers),
/// detections below the configured decision margin already dropped.
pub trait TagDetectorBackend: Send {
    /// The backend's config name (`tags.detector.backend`), for logs and benchmarks.
    fn name(&self) -> &'static str;

    /// The parameters the backend was built with (family, decimation, thresholds).
    fn config(&self) -> &DetectorConfig;

    /// The whole image, at the configured decimation.
    fn detect(&mut self, image: &GrayView<'_>) -> Result<Vec<Detection>, TagError>;

    /// `window` at full resolution; its top-left pixel is at `origin` in the frame, and corners
    /// come back in frame pixels.
    fn detect_window(
        &mut self,
        window: &GrayView<'_>,
        origin: (usize, usize),
    ) -> Result<Vec<Detection>, TagError>;
}

impl TagDetectorBackend for TagDetector {
    fn name(&self) -> &'static str {
        "apriltag3"
    }

    fn config(&self) -> &DetectorConfig {
        TagDetector::config(self)
    }

    fn detect(&mut self, image: &GrayView<'_>) -> Result<Vec<Detection>, TagError> {
        TagDetector::detect(self, image)
    }

    fn detect_window(
        &mut self,
        window: &GrayView<'_>,
        origin: (usize, usize),
    ) -> Result<Vec<Detection>, TagError> {
        TagDetector::detect_window(self, window, origin)
    }
}

/// The backend `config` names, with its parameters (each detector of the stage and the
/// tracker's scanner gets its own: the C detector is not shared between threads).
pub fn detector_backend(config: &TagsConfig) -> Result<Box<dyn TagDetectorBackend>, TagError> {
    match config.backend {
        DetectorBackend::Apriltag3 => Ok(Box::new(TagDetector::new(config.detector_config())?)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_configured_backend_is_built_with_the_configs_parameters() {
        let config: TagsConfig = serde_yaml::from_str(
            "{family: tag25h9, size: 0.1, detector: {backend: apriltag3, quad_decimate: 1.5}}",
        )
        .unwrap();
        let backend = detector_backend(&config).unwrap();
        assert_eq!(backend.name(), "apriltag3");
        assert_eq!(backend.config().quad_decimate, 1.5);
        assert_eq!(backend.config().family, config.family);
    }
}
