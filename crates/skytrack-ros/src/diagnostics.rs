//! `/diagnostics` (diagnostic_msgs/DiagnosticArray, once a second): what the node received,
//! processed, skipped and dropped, so back-pressure is visible without reading logs.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use skytrack_msgs::std_msgs::Header;

/// Counters the ingest thread bumps.
#[derive(Debug, Default)]
pub struct IngestCounters {
    /// Images received, raw and compressed, of every camera.
    pub images: AtomicU64,
    /// CameraInfo messages received, of every camera.
    pub camera_infos: AtomicU64,
    /// Samples that did not deserialize as their topic's type.
    pub bad_samples: AtomicU64,
}

/// Totals since start; a report also gets the change since the previous one.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Totals {
    /// See [`IngestCounters::images`].
    pub images: u64,
    /// See [`IngestCounters::camera_infos`].
    pub camera_infos: u64,
    /// See [`IngestCounters::bad_samples`].
    pub bad_samples: u64,
    /// Frames processed to their outputs (the live node counts each camera of a moment).
    pub processed: u64,
    /// Frames skipped with a logged reason (no calibration yet, a size mismatch, ...).
    pub skipped: u64,
    /// Frames whose processing failed; always 0 from the live node, whose runtime stops instead.
    pub failed: u64,
    /// Frames the runtime's entry dropped before processing (the oldest waiting, never the newest).
    pub dropped: u64,
    /// Images without a CameraInfo of the same stamp.
    pub unpaired: u64,
    /// Time spent on frames, summed: processing time in a stage node, entry-to-publication
    /// latency in the live node; [`report`] divides its change by `processed`'s for the mean.
    pub processing: Duration,
    /// The longest time of one frame since start, measured as for `processing`.
    pub processing_max: Duration,
}

impl Totals {
    /// These totals with the ingest counters' current values.
    pub fn with_ingest(mut self, c: &IngestCounters) -> Self {
        self.images = c.images.load(Ordering::Relaxed);
        self.camera_infos = c.camera_infos.load(Ordering::Relaxed);
        self.bad_samples = c.bad_samples.load(Ordering::Relaxed);
        self
    }
}

/// One status named `skytrack: <node>` with counters since start and rates over `period`
/// (the time since `before`): ERROR when images come without any CameraInfo; WARN when the
/// period had no images, dropped frames or images without a CameraInfo of their stamp.
pub fn report(
    stamp: Time,
    node: &str,
    image_topic: &str,
    now: &Totals,
    before: &Totals,
    period: Duration,
) -> DiagnosticArray {
    let secs = period.as_secs_f64().max(1e-9);
    let d = |a: u64, b: u64| a.saturating_sub(b);
    let processed_now = d(now.processed, before.processed);
    let mean_ms = if processed_now > 0 {
        (now.processing.saturating_sub(before.processing)).as_secs_f64() * 1e3
            / processed_now as f64
    } else {
        0.0
    };
    let (level, message) = if now.camera_infos == 0 && now.images > 0 {
        (
            DiagnosticStatus::LEVEL_ERROR,
            "images arrive but no CameraInfo".to_string(),
        )
    } else if d(now.images, before.images) == 0 {
        (
            DiagnosticStatus::LEVEL_WARN,
            format!("no images on {image_topic} in the last {:.1} s", secs),
        )
    } else if d(now.dropped, before.dropped) > 0 {
        (
            DiagnosticStatus::LEVEL_WARN,
            format!(
                "processing slower than input: dropped {} of {} frames",
                d(now.dropped, before.dropped),
                d(now.images, before.images)
            ),
        )
    } else if d(now.unpaired, before.unpaired) > 0 {
        (
            DiagnosticStatus::LEVEL_WARN,
            "images without a CameraInfo of the same stamp".to_string(),
        )
    } else {
        (DiagnosticStatus::LEVEL_OK, "ok".to_string())
    };
    let kv = |key: &str, value: String| KeyValue {
        key: key.to_string(),
        value,
    };
    let values = vec![
        kv("images received", now.images.to_string()),
        kv("camera_info received", now.camera_infos.to_string()),
        kv("frames processed", now.processed.to_string()),
        kv("frames skipped", now.skipped.to_string()),
        kv("frames failed", now.failed.to_string()),
        kv("frames dropped (back-pressure)", now.dropped.to_string()),
        kv("images without exact CameraInfo", now.unpaired.to_string()),
        kv("undecodable samples", now.bad_samples.to_string()),
        kv(
            "input rate (Hz)",
            format!("{:.2}", d(now.images, before.images) as f64 / secs),
        ),
        kv(
            "output rate (Hz)",
            format!("{:.2}", processed_now as f64 / secs),
        ),
        kv("processing mean (ms)", format!("{mean_ms:.2}")),
        kv(
            "processing max (ms)",
            format!("{:.2}", now.processing_max.as_secs_f64() * 1e3),
        ),
    ];
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level,
            name: format!("skytrack: {node}"),
            message,
            hardware_id: image_topic.to_string(),
            values,
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value<'a>(a: &'a DiagnosticArray, key: &str) -> &'a str {
        &a.status[0]
            .values
            .iter()
            .find(|kv| kv.key == key)
            .unwrap_or_else(|| panic!("no {key}"))
            .value
    }

    #[test]
    fn drops_turn_the_status_to_warn_and_are_counted() {
        let before = Totals {
            images: 10,
            camera_infos: 10,
            processed: 10,
            ..Default::default()
        };
        let now = Totals {
            images: 40,
            camera_infos: 40,
            processed: 25,
            dropped: 15,
            processing: Duration::from_millis(1500),
            ..Default::default()
        };
        let a = report(
            Time::from_nanos(5),
            "skytrack",
            "/camera/image_raw",
            &now,
            &before,
            Duration::from_secs(1),
        );
        assert_eq!(a.status[0].level, DiagnosticStatus::LEVEL_WARN);
        assert!(
            a.status[0].message.contains("dropped 15 of 30"),
            "{}",
            a.status[0].message
        );
        assert_eq!(value(&a, "frames dropped (back-pressure)"), "15");
        assert_eq!(value(&a, "input rate (Hz)"), "30.00");
        assert_eq!(value(&a, "output rate (Hz)"), "15.00");
        assert_eq!(value(&a, "processing mean (ms)"), "100.00");
        // it must encode as the ROS type
        let bytes = skytrack_msgs::encode(&a).unwrap();
        let back: DiagnosticArray = skytrack_msgs::decode(&bytes).unwrap();
        assert_eq!(back, a);
    }

    #[test]
    fn ok_when_everything_arrives_and_error_without_calibration() {
        let before = Totals::default();
        let ok = Totals {
            images: 5,
            camera_infos: 5,
            processed: 5,
            ..Default::default()
        };
        let a = report(
            Time::default(),
            "n",
            "/img",
            &ok,
            &before,
            Duration::from_secs(1),
        );
        assert_eq!(a.status[0].level, DiagnosticStatus::LEVEL_OK);
        let no_info = Totals {
            images: 5,
            ..Default::default()
        };
        let a = report(
            Time::default(),
            "n",
            "/img",
            &no_info,
            &before,
            Duration::from_secs(1),
        );
        assert_eq!(a.status[0].level, DiagnosticStatus::LEVEL_ERROR);
        let idle = report(
            Time::default(),
            "n",
            "/img",
            &ok,
            &ok,
            Duration::from_secs(1),
        );
        assert_eq!(idle.status[0].level, DiagnosticStatus::LEVEL_WARN);
        assert!(idle.status[0].message.contains("/img"));
    }
}
