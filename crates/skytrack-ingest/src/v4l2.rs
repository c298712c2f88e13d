//! A V4L2 capture device (a USB camera): memory-mapped streaming, frames stamped on arrival.

use std::os::fd::AsRawFd;
use std::path::PathBuf;
use std::time::Duration;

use linuxvideo::format::{Format, PixFormat};
use linuxvideo::stream::ReadStream;
use linuxvideo::{BufType, Device};
use skytrack_camera::CameraModel;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::CameraInfo;
use skytrack_msgs::std_msgs::Header;
use tracing::{info, warn};

use crate::v4l2_format::fourcc_text;
use crate::{FrameSource, IngestError, Next, SourceFrame, V4l2Pixels, frame_from_v4l2};

/// Which device [`V4l2Camera::open`] opens, at which size, and how its frames are labelled.
#[derive(Debug, Clone)]
pub struct V4l2Options {
    /// Device node, e.g. `/dev/video0`.
    pub device: PathBuf,
    /// Requested size; the driver's current one when `None`.
    pub size: Option<(u32, u32)>,
    /// Calibration of the camera at that size; without one, each frame goes out without a
    /// CameraInfo (the config's `calibration_file` must then apply).
    pub calibration: Option<PathBuf>,
    /// The header frame_id of the images and CameraInfo: the camera's optical frame.
    pub frame_id: String,
    /// The image topic the frames stand for (logs, the pipeline's messages).
    pub topic: String,
}

/// A streaming V4L2 capture device; frames are stamped with the host clock on arrival, and
/// corrupt or short ones are logged and skipped (returned as [`Next::Waiting`]).
pub struct V4l2Camera {
    device: String,
    stream: ReadStream,
    pixels: V4l2Pixels,
    width: u32,
    height: u32,
    bytes_per_line: u32,
    info: Option<CameraInfo>,
    frame_id: String,
    topic: String,
}

/// How long `next_frame` waits for the driver before it returns [`Next::Waiting`].
const WAIT: Duration = Duration::from_millis(100);

impl V4l2Camera {
    /// Picks the first format of [`V4l2Pixels::PREFERENCE`] the device offers, sets the size,
    /// checks the calibration against the negotiated size and starts streaming.
    pub fn open(options: V4l2Options) -> Result<Self, IngestError> {
        let name = options.device.display().to_string();
        let device_err = |what: &str, e: std::io::Error| device_error(&name, what, e);
        let info = match &options.calibration {
            Some(path) => Some(CameraModel::load_calibration_file(path)?),
            None => None,
        };
        let device = Device::open(&options.device).map_err(|e| device_err("cannot open", e))?;
        let pixels = preferred_pixels(&device, &name)?;
        let (width, height) = match options.size {
            Some(size) => size,
            None => current_size(&device, &name)?,
        };
        let pixel_format = linuxvideo::format::PixelFormat::from_fourcc(pixels.fourcc());
        let capture = device
            .video_capture(PixFormat::new(width, height, pixel_format))
            .map_err(|e| device_err("cannot set the capture format", e))?;
        let negotiated = capture.format();
        let (got, bytes_per_line) = (
            negotiated.pixel_format().as_fourcc(),
            negotiated.bytes_per_line(),
        );
        let Some(pixels) = V4l2Pixels::from_fourcc(got) else {
            return Err(IngestError::PixelFormat {
                device: name,
                fourcc: fourcc_text(got),
            });
        };
        let (width, height) = (negotiated.width(), negotiated.height());
        let info = match info {
            Some(model) => Some(camera_info_at(
                &model,
                width,
                height,
                &options.frame_id,
                &name,
            )?),
            None => None,
        };
        let stream = capture
            .into_stream()
            .map_err(|e| device_err("cannot start streaming", e))?;
        info!(
            "V4L2 {name}: {width}x{height} {} ({} bytes per line)",
            fourcc_text(pixels.fourcc()),
            bytes_per_line
        );
        Ok(Self {
            device: name,
            stream,
            pixels,
            width,
            height,
            bytes_per_line,
            info,
            frame_id: options.frame_id,
            topic: options.topic,
        })
    }

    /// Whether a frame is ready within `timeout` (poll(2) on the device).
    fn readable(&self, timeout: Duration) -> Result<bool, IngestError> {
        let mut fd = libc::pollfd {
            fd: self.stream.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = libc::c_int::try_from(timeout.as_millis()).unwrap_or(libc::c_int::MAX);
        // SAFETY: one valid pollfd for the duration of the call.
        let n = unsafe { libc::poll(&mut fd, 1, ms) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(IngestError::Device {
                device: self.device.clone(),
                reason: format!("poll: {e}"),
            });
        }
        if fd.revents & (libc::POLLERR | libc::POLLHUP) != 0 {
            return Err(IngestError::Device {
                device: self.device.clone(),
                reason: "the device went away".into(),
            });
        }
        Ok(n > 0)
    }
}

/// A device call that failed; a missing device gets a hint, as it is the usual cause.
fn device_error(device: &str, what: &str, e: std::io::Error) -> IngestError {
    IngestError::Device {
        device: device.to_owned(),
        reason: if e.kind() == std::io::ErrorKind::NotFound {
            format!("{what}: no such device (is the camera plugged in? see `ls /dev/video*`)")
        } else {
            format!("{what}: {e}")
        },
    }
}

/// The first pixel format of [`V4l2Pixels::PREFERENCE`] that the device offers; without one the
/// error lists what it does offer.
fn preferred_pixels(device: &Device, name: &str) -> Result<V4l2Pixels, IngestError> {
    let offered: Vec<[u8; 4]> = device
        .formats(BufType::VIDEO_CAPTURE)
        .filter_map(Result::ok)
        .map(|f| f.pixel_format().as_fourcc())
        .collect();
    V4l2Pixels::PREFERENCE
        .into_iter()
        .find(|p| {
            offered
                .iter()
                .any(|o| V4l2Pixels::from_fourcc(*o) == Some(*p))
        })
        .ok_or_else(|| IngestError::PixelFormat {
            device: name.to_owned(),
            fourcc: if offered.is_empty() {
                "no capture".into()
            } else {
                offered
                    .iter()
                    .map(|f| fourcc_text(*f))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
        })
}

/// The driver's current capture size, kept when no size is asked for.
fn current_size(device: &Device, name: &str) -> Result<(u32, u32), IngestError> {
    match device
        .format(BufType::VIDEO_CAPTURE)
        .map_err(|e| device_error(name, "cannot read the capture format", e))?
    {
        Format::VideoCapture(f) => Ok((f.width(), f.height())),
        _ => Err(IngestError::Device {
            device: name.to_owned(),
            reason: "not a video capture device".into(),
        }),
    }
}

/// The calibration's CameraInfo, refused unless it was made at the negotiated size: a driver may
/// have picked another size than the one asked for.
fn camera_info_at(
    model: &CameraModel,
    width: u32,
    height: u32,
    frame_id: &str,
    name: &str,
) -> Result<CameraInfo, IngestError> {
    if (model.width(), model.height()) != (width, height) {
        return Err(IngestError::Device {
            device: name.to_owned(),
            reason: format!(
                "captures {width}x{height} but the calibration is for {}x{}",
                model.width(),
                model.height()
            ),
        });
    }
    Ok(model.to_camera_info(Header {
        stamp: Time::default(),
        frame_id: frame_id.to_owned(),
    }))
}

impl FrameSource for V4l2Camera {
    fn describe(&self) -> String {
        format!("V4L2 {}", self.device)
    }

    fn next_frame(&mut self) -> Result<Next, IngestError> {
        if !self.readable(WAIT)? {
            return Ok(Next::Waiting);
        }
        let stamp = skytrack_msgs::builtin_interfaces::Time::now();
        let (pixels, width, height, bpl) =
            (self.pixels, self.width, self.height, self.bytes_per_line);
        let (device, frame_id) = (self.device.clone(), self.frame_id.clone());
        let frame = self
            .stream
            .dequeue(|buf| {
                if buf.is_error() {
                    return Ok(None);
                }
                Ok(Some(frame_from_v4l2(
                    &device, pixels, width, height, bpl, &buf, stamp, &frame_id,
                )))
            })
            .map_err(|e| IngestError::Device {
                device: self.device.clone(),
                reason: format!("cannot dequeue a frame: {e}"),
            })?;
        let image = match frame {
            None => {
                warn!(
                    "V4L2 {}: the driver flagged a frame as corrupt; skipped",
                    self.device
                );
                return Ok(Next::Waiting);
            }
            Some(Err(e)) => {
                warn!("skipping a frame: {e}");
                return Ok(Next::Waiting);
            }
            Some(Ok(image)) => image,
        };
        let camera_info = self.info.clone().map(|mut i| {
            i.header.stamp = stamp;
            i
        });
        Ok(Next::Frame(Box::new(SourceFrame {
            topic: self.topic.clone(),
            image,
            camera_info,
            timeline: None,
        })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_device_is_named_in_the_error() {
        let e = V4l2Camera::open(V4l2Options {
            device: "/dev/video-skytrack-none".into(),
            size: None,
            calibration: None,
            frame_id: "cam".into(),
            topic: "/camera/image_raw".into(),
        })
        .err()
        .expect("no such device")
        .to_string();
        assert!(
            e.contains("/dev/video-skytrack-none") && e.contains("no such device"),
            "{e}"
        );
    }

    #[test]
    fn a_file_that_is_not_a_v4l2_device_is_refused() {
        let f = tempfile::NamedTempFile::new().unwrap();
        let e = V4l2Camera::open(V4l2Options {
            device: f.path().to_path_buf(),
            size: None,
            calibration: None,
            frame_id: "cam".into(),
            topic: "/camera/image_raw".into(),
        })
        .err()
        .expect("not a device")
        .to_string();
        assert!(
            e.contains(&f.path().display().to_string()) && e.contains("cannot open"),
            "{e}"
        );
    }
}
