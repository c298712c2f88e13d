//! Frame sources besides a ROS topic, for `skytrack run` on a local camera or recording:
//!
//! - [`ImageFiles`]: a folder or glob of image files (png, jpg, pgm/ppm, ...), sorted by path,
//!   with a ROS camera_calibration YAML; stamps from a configured rate or each file's mtime.
//! - [`V4l2Camera`]: a V4L2 device (USB camera) delivering YUYV, MJPEG or GREY frames.
//! - [`BagSource`]: the images and CameraInfo of a bag, at recorded speed or as fast as possible.
//!
//! Every source yields [`SourceFrame`]s: an image message as a camera driver would publish it
//! (so the pipeline decodes it exactly as it decodes DDS input) together with the CameraInfo that
//! applies to it, stamped like the image. [`Pacer`] replays a recorded timeline at its own speed
//! (or a multiple of it); live sources are never paced.
//!
//! There is no camera on the machines this is built and tested on, and they cannot load `vivid`
//! or `v4l2loopback`. [`V4l2Camera`] reaches the kernel only through [`CaptureDevice`];
//! [`RecordedDevice`] replays a session file (written by [`SessionWriter`], or recorded from a
//! real camera by [`record_session`]) through that seam, so format choice, negotiation, the
//! calibration check, conversion, stamping and the skipping of corrupt and short buffers are
//! tested by the camera's own code. The kernel side (ioctls, poll, mmap) and the JPEGs of a real
//! UVC camera (some omit the Huffman tables) are tested only where a device is present.
//!
//! V4L2 goes through `linuxvideo` (pure Rust ioctls) rather than the `v4l` crate: `v4l` generates
//! its kernel bindings with bindgen at build time, which needs libclang on every build machine,
//! and this project builds on machines without it.

#![warn(missing_docs)]

mod bag;
mod files;
#[cfg(all(target_os = "linux", feature = "v4l2"))]
mod v4l2;
mod v4l2_format;
#[cfg(all(target_os = "linux", feature = "v4l2"))]
mod v4l2_session;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use skytrack_msgs::sensor_msgs::CameraInfo;

pub use bag::{BagSource, BagSourceOptions};
pub use files::{FileStamps, ImageFiles, ImageFilesOptions};
#[cfg(all(target_os = "linux", feature = "v4l2"))]
pub use v4l2::{
    CaptureDevice, CapturedBuffer, DeviceFault, NegotiatedFormat, Polled, V4l2Camera, V4l2Options,
};
pub use v4l2_format::{V4l2Pixels, frame_from_v4l2};
#[cfg(all(target_os = "linux", feature = "v4l2"))]
pub use v4l2_session::{
    MAX_BUFFER_BYTES, RecordSummary, RecordedDevice, SESSION_MAGIC, SESSION_VERSION, SessionError,
    SessionHeader, SessionWriter, record_session, record_session_at,
};

/// Why a frame source could not be opened or could not deliver a frame.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    /// The folder has no file with an image extension, or the glob matched no file.
    #[error("no image files match {pattern}")]
    NoFiles {
        /// The pattern as given; for a folder, with the extensions that were looked for.
        pattern: String,
    },
    /// The glob does not parse.
    #[error("invalid image file pattern {pattern}: {reason}")]
    Pattern {
        /// The glob as given.
        pattern: String,
        /// The glob parser's message.
        reason: String,
    },
    /// A folder, an image file or its modification time could not be read.
    #[error("cannot read {path}: {source}", path = path.display())]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// An image file was read but is no image the `image` crate decodes; the file is skipped.
    #[error("cannot decode image file {path}: {reason}", path = path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        reason: String,
    },
    /// The calibration YAML is missing or invalid.
    #[error("camera calibration: {0}")]
    Calibration(#[from] skytrack_camera::CameraError),
    /// [`FileStamps::Rate`] with a rate (Hz) that is not finite and above 0.
    #[error("invalid frame rate {0}: must be a finite number above 0")]
    Rate(f64),
    /// [`Pace::recorded`] with a speed factor that is not finite and above 0.
    #[error("invalid playback speed {0}: must be a finite number above 0")]
    Speed(f64),
    /// The bag cannot be opened, or a message of it cannot be read.
    #[error("bag {path}: {source}")]
    Bag {
        /// The bag as given.
        path: String,
        /// What the bag reader found.
        source: skytrack_bag::BagError,
    },
    /// The bag has no message on the image topic nor on its `/compressed` topic, with the
    /// expected types.
    #[error(
        "bag {path} has no images on {image_topic} (sensor_msgs/msg/Image) or {compressed_topic} (sensor_msgs/msg/CompressedImage); its topics: {topics}"
    )]
    NoImages {
        /// The bag as given.
        path: String,
        /// The raw image topic looked for.
        image_topic: String,
        /// `image_topic` + `/compressed`, also looked for.
        compressed_topic: String,
        /// What the bag has instead: `name (type)`, comma separated.
        topics: String,
    },
    /// A V4L2 call failed: no such device, not a capture device, a calibration made at another
    /// size than the negotiated one, a failed poll or dequeue, or the device went away.
    #[error("V4L2 device {device}: {reason}")]
    Device {
        /// The device path.
        device: String,
        /// Which step failed and why.
        reason: String,
    },
    /// The device offers none of YUYV, MJPEG and GREY, or the driver negotiated another format.
    #[error("V4L2 device {device}: {fourcc} frames are not supported (use YUYV, MJPG or GREY)")]
    PixelFormat {
        /// The device path.
        device: String,
        /// The offending fourcc, or the comma-separated list of those offered.
        fourcc: String,
    },
    /// A dequeued buffer is shorter than its rows need (or an MJPEG buffer is empty); the
    /// frame is skipped.
    #[error(
        "V4L2 device {device}: frame of {got} bytes, but {width}x{height} {fourcc} needs {need}"
    )]
    FrameSize {
        /// The device path.
        device: String,
        /// The negotiated pixel format.
        fourcc: String,
        /// Negotiated width, px.
        width: u32,
        /// Negotiated height, px.
        height: u32,
        /// Bytes the driver delivered.
        got: usize,
        /// Bytes needed: row pitch times height (1 for MJPEG).
        need: usize,
    },
    /// A recorded V4L2 session file could not be written or replayed; names the file and, for
    /// a bad file, the byte offset and record.
    #[cfg(all(target_os = "linux", feature = "v4l2"))]
    #[error(transparent)]
    Session(#[from] SessionError),
}

pub use skytrack_image::ImageMessage;

/// One frame and the calibration that applies to it.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceFrame {
    /// The image topic it would have on ROS (for logs and the pipeline's messages).
    pub topic: String,
    /// Raw or compressed, as the camera driver delivered it; stamped with the capture time.
    pub image: ImageMessage,
    /// Stamped like the image; `None` when the source has none for it (a bag without
    /// CameraInfo before this frame): the pipeline then skips it and says why.
    pub camera_info: Option<CameraInfo>,
    /// Position on the source's own timeline (log time for a bag, the stamp for files), from
    /// which [`Pacer`] replays it; `None` for live sources, whose frames come when they come.
    pub timeline: Option<Duration>,
}

/// What a source has now.
#[derive(Debug, Clone, PartialEq)]
pub enum Next {
    /// The next frame (boxed: a frame is large next to the other variants).
    Frame(Box<SourceFrame>),
    /// A live source had no frame within its wait (about 100 ms); ask again.
    Waiting,
    /// The source ended (the last file, the end of the bag).
    End,
}

/// A stream of frames. Recordings return their next frame at once (pace them with [`Pacer`]);
/// a live camera waits for one, at most about 100 ms, so a caller can notice a stop request.
pub trait FrameSource: Send {
    /// What it reads, for logs and errors ("image files /data/*.png", "V4L2 /dev/video0").
    fn describe(&self) -> String;
    /// The next frame, [`Next::Waiting`] for a live source without one yet, or [`Next::End`].
    fn next_frame(&mut self) -> Result<Next, IngestError>;
}

impl<S: FrameSource + ?Sized> FrameSource for Box<S> {
    fn describe(&self) -> String {
        (**self).describe()
    }
    fn next_frame(&mut self) -> Result<Next, IngestError> {
        (**self).next_frame()
    }
}

/// How a recorded timeline is replayed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// Each frame when its time has come, `speed` times faster than recorded.
    Recorded {
        /// Factor over recorded speed (2.0: twice as fast); finite and above 0.
        speed: f64,
    },
    /// No waiting.
    AsFastAsPossible,
}

impl Pace {
    /// [`Pace::Recorded`] at `speed`; [`IngestError::Speed`] unless it is finite and above 0.
    pub fn recorded(speed: f64) -> Result<Self, IngestError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(IngestError::Speed(speed));
        }
        Ok(Pace::Recorded { speed })
    }
}

/// Sleeps until a frame's time on its timeline has come, measured from the first frame.
#[derive(Debug)]
pub struct Pacer {
    pace: Pace,
    start: Option<(Instant, Duration)>,
}

/// Longest single sleep, so that a stop request is noticed during long gaps of a recording.
const SLEEP_SLICE: Duration = Duration::from_millis(50);

impl Pacer {
    /// A pacer whose timeline starts at the first frame it waits for.
    pub fn new(pace: Pace) -> Self {
        Self { pace, start: None }
    }

    /// How long after the first frame this one is due; zero when it is due already.
    fn due_in(&mut self, timeline: Duration, now: Instant) -> Duration {
        let Pace::Recorded { speed } = self.pace else {
            return Duration::ZERO;
        };
        let (t0, first) = *self.start.get_or_insert((now, timeline));
        // A timeline that goes back (unsorted stamps) plays that frame at once.
        let offset = timeline.saturating_sub(first).as_secs_f64() / speed;
        (t0 + Duration::from_secs_f64(offset)).saturating_duration_since(now)
    }

    /// Waits for the frame at `timeline`; `false` when `stop` was set meanwhile.
    pub fn wait(&mut self, timeline: Option<Duration>, stop: &AtomicBool) -> bool {
        let Some(timeline) = timeline else {
            return !stop.load(Ordering::Relaxed);
        };
        loop {
            if stop.load(Ordering::Relaxed) {
                return false;
            }
            let left = self.due_in(timeline, Instant::now());
            if left.is_zero() {
                return true;
            }
            std::thread::sleep(left.min(SLEEP_SLICE));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pacer_spaces_frames_by_their_timeline_over_speed() {
        let mut p = Pacer::new(Pace::recorded(2.0).unwrap());
        let t0 = Instant::now();
        assert_eq!(p.due_in(Duration::from_secs(10), t0), Duration::ZERO);
        // 1 s later on the timeline at speed 2: 0.5 s after the first frame.
        assert_eq!(
            p.due_in(Duration::from_secs(11), t0),
            Duration::from_millis(500)
        );
        assert_eq!(
            p.due_in(Duration::from_secs(11), t0 + Duration::from_millis(200)),
            Duration::from_millis(300)
        );
        // Going back on the timeline is due at once.
        assert_eq!(p.due_in(Duration::from_secs(9), t0), Duration::ZERO);
    }

    #[test]
    fn as_fast_as_possible_never_waits_and_stop_ends_a_wait() {
        let mut p = Pacer::new(Pace::AsFastAsPossible);
        let stop = AtomicBool::new(false);
        assert!(p.wait(Some(Duration::from_secs(1000)), &stop));
        let mut p = Pacer::new(Pace::recorded(1.0).unwrap());
        assert!(p.wait(Some(Duration::ZERO), &stop));
        stop.store(true, Ordering::Relaxed);
        let started = Instant::now();
        assert!(!p.wait(Some(Duration::from_secs(3600)), &stop));
        assert!(started.elapsed() < Duration::from_secs(1));
        assert!(!p.wait(None, &stop));
    }

    #[test]
    fn speeds_must_be_positive() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = Pace::recorded(bad).unwrap_err().to_string();
            assert!(e.contains(&bad.to_string()), "{e}");
        }
    }
}
