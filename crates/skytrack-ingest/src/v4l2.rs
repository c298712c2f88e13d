//! A V4L2 capture device (a USB camera): memory-mapped streaming, frames stamped on arrival.
//!
//! [`V4l2Camera`] talks to the kernel only through [`CaptureDevice`], a small seam holding what
//! it needs from a device: the formats offered, the current size, setting a format and reading
//! back the negotiated one, starting the stream and dequeuing the next buffer. The real
//! implementation is `linuxvideo`; [`crate::RecordedDevice`] replays a recorded session through
//! the same seam, so that the format choice, the size and calibration checks, the conversion
//! ([`frame_from_v4l2`]), the stamping and the skipping of corrupt or short buffers are tested by
//! the same code on machines without a camera (see `v4l2_session.rs`).

use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::time::Duration;

use linuxvideo::format::{Format, PixFormat};
use linuxvideo::stream::ReadStream;
use linuxvideo::{BufType, Device, VideoCaptureDevice};
use skytrack_camera::CameraModel;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::CameraInfo;
use skytrack_msgs::std_msgs::Header;
use tracing::{info, warn};

use crate::v4l2_format::fourcc_text;
use crate::{
    FrameSource, IngestError, Next, SessionError, SourceFrame, V4l2Pixels, frame_from_v4l2,
};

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

/// The format a driver settled on after a request: it may differ from the request in every
/// field, which is why [`V4l2Camera`] checks it rather than the request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NegotiatedFormat {
    /// The pixel format's fourcc (`YUYV`, `MJPG`, ...).
    pub fourcc: [u8; 4],
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// The driver's row pitch in bytes; 0 when it reports none (rows packed, or MJPEG).
    pub bytes_per_line: u32,
}

/// One dequeued buffer, borrowed for the duration of [`CaptureDevice::next_buffer`]'s callback
/// (a real device hands its memory-mapped buffer back to the driver right after).
#[derive(Debug, Clone, Copy)]
pub struct CapturedBuffer<'a> {
    /// The used part of the buffer (`bytesused`), which is shorter than a frame when the driver
    /// dropped data.
    pub data: &'a [u8],
    /// The driver's `V4L2_BUF_FLAG_ERROR`: the data may be corrupt.
    pub error: bool,
    /// When the buffer arrived, on the host's wall clock: the frame's stamp.
    pub arrival: Time,
}

/// What [`CaptureDevice::next_buffer`] found within its wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Polled {
    /// A buffer was passed to the callback.
    Buffer,
    /// Nothing arrived within the wait; ask again.
    Timeout,
    /// The device has no more buffers: a replayed session ended (a real device never ends, it
    /// goes away: [`DeviceFault::Gone`]).
    End,
}

/// Why a streaming device could not deliver a buffer.
#[derive(Debug, thiserror::Error)]
pub enum DeviceFault {
    /// Waiting for the device failed.
    #[error("poll: {0}")]
    Poll(std::io::Error),
    /// The device reported an error or hang-up (unplugged).
    #[error("the device went away")]
    Gone,
    /// `VIDIOC_DQBUF` failed, or the stream was not started.
    #[error("cannot dequeue a frame: {0}")]
    Dequeue(std::io::Error),
    /// A replayed session file could not be read further (truncated, garbled, unreadable): not a
    /// fault of the camera, so [`V4l2Camera`] passes it on as [`IngestError::Session`], naming
    /// the file and the byte offset.
    #[error(transparent)]
    Session(#[from] SessionError),
}

/// What [`V4l2Camera`] needs from a capture device, in the order it asks: the formats offered,
/// the current size (when no size is requested), a format request answered with the negotiated
/// format, the start of streaming, then buffers. Kept this small so that a recorded session
/// ([`crate::RecordedDevice`]) can stand in for the kernel and the camera's own logic is what
/// gets tested.
pub trait CaptureDevice: Send {
    /// The fourccs of the capture formats the device offers, in the driver's order.
    fn offered_formats(&mut self) -> Vec<[u8; 4]>;
    /// The current capture size; `None` when the device is no video capture device.
    fn current_size(&mut self) -> std::io::Result<Option<(u32, u32)>>;
    /// Requests a capture format and returns the one the driver negotiated.
    fn set_format(
        &mut self,
        fourcc: [u8; 4],
        width: u32,
        height: u32,
    ) -> std::io::Result<NegotiatedFormat>;
    /// Starts streaming at the negotiated format.
    fn start_streaming(&mut self) -> std::io::Result<()>;
    /// Waits at most `timeout` for the next buffer and passes it to `on_buffer` (at most once).
    fn next_buffer(
        &mut self,
        timeout: Duration,
        on_buffer: &mut dyn FnMut(CapturedBuffer<'_>),
    ) -> Result<Polled, DeviceFault>;
}

/// A streaming V4L2 capture device; frames are stamped with the host clock on arrival, and
/// corrupt or short ones are logged and skipped (returned as [`Next::Waiting`]).
pub struct V4l2Camera {
    device: String,
    source: Box<dyn CaptureDevice>,
    pixels: V4l2Pixels,
    width: u32,
    height: u32,
    bytes_per_line: u32,
    negotiated: NegotiatedFormat,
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
        let model = load_model(&options)?;
        let device = LinuxDevice::open(&options.device)?;
        Self::start(Box::new(device), options, model)
    }

    /// Like [`V4l2Camera::open`], on a device given here rather than the kernel's
    /// `options.device` (a [`crate::RecordedDevice`]); `options.device` names it in logs and
    /// errors.
    pub fn with_device(
        device: Box<dyn CaptureDevice>,
        options: V4l2Options,
    ) -> Result<Self, IngestError> {
        let model = load_model(&options)?;
        Self::start(device, options, model)
    }

    /// Everything after opening: format choice, negotiation, calibration check, streaming.
    fn start(
        mut source: Box<dyn CaptureDevice>,
        options: V4l2Options,
        model: Option<CameraModel>,
    ) -> Result<Self, IngestError> {
        let name = options.device.display().to_string();
        let device_err = |what: &str, e: std::io::Error| device_error(&name, what, e);
        let negotiated = negotiate(source.as_mut(), options.size, &name)?;
        let (got, bytes_per_line) = (negotiated.fourcc, negotiated.bytes_per_line);
        let Some(pixels) = V4l2Pixels::from_fourcc(got) else {
            return Err(IngestError::PixelFormat {
                device: name,
                fourcc: fourcc_text(got),
            });
        };
        let (width, height) = (negotiated.width, negotiated.height);
        let info = match model {
            Some(model) => Some(camera_info_at(
                &model,
                width,
                height,
                &options.frame_id,
                &name,
            )?),
            None => None,
        };
        source
            .start_streaming()
            .map_err(|e| device_err("cannot start streaming", e))?;
        info!(
            "V4L2 {name}: {width}x{height} {} ({} bytes per line)",
            fourcc_text(got),
            bytes_per_line
        );
        Ok(Self {
            device: name,
            source,
            pixels,
            width,
            height,
            bytes_per_line,
            negotiated,
            info,
            frame_id: options.frame_id,
            topic: options.topic,
        })
    }

    /// The format the driver negotiated and the camera streams at (for logs and bug reports:
    /// it may differ from the size asked for).
    pub fn format(&self) -> NegotiatedFormat {
        self.negotiated
    }
}

/// Requests the first format of [`V4l2Pixels::PREFERENCE`] that `source` offers, at `size` or
/// the device's current size, and returns what the driver made of the request (which may be
/// another format or size: the caller checks). Shared by [`V4l2Camera`] and
/// [`crate::record_session`], so that a recorded session negotiates exactly as the camera does.
pub(crate) fn negotiate(
    source: &mut dyn CaptureDevice,
    size: Option<(u32, u32)>,
    name: &str,
) -> Result<NegotiatedFormat, IngestError> {
    let pixels = preferred_pixels(source.offered_formats(), name)?;
    let (width, height) = match size {
        Some(size) => size,
        None => match source
            .current_size()
            .map_err(|e| device_error(name, "cannot read the capture format", e))?
        {
            Some(size) => size,
            None => {
                return Err(IngestError::Device {
                    device: name.to_owned(),
                    reason: "not a video capture device".into(),
                });
            }
        },
    };
    source
        .set_format(pixels.fourcc(), width, height)
        .map_err(|e| device_error(name, "cannot set the capture format", e))
}

/// The calibration of `options`, loaded before the device is touched so that a bad file is
/// reported even when the camera is unplugged.
fn load_model(options: &V4l2Options) -> Result<Option<CameraModel>, IngestError> {
    Ok(match &options.calibration {
        Some(path) => Some(CameraModel::load_calibration_file(path)?),
        None => None,
    })
}

/// A device call that failed; a missing device gets a hint, as it is the usual cause.
pub(crate) fn device_error(device: &str, what: &str, e: std::io::Error) -> IngestError {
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
fn preferred_pixels(offered: Vec<[u8; 4]>, name: &str) -> Result<V4l2Pixels, IngestError> {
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
        let Self {
            device,
            source,
            pixels,
            width,
            height,
            bytes_per_line,
            frame_id,
            ..
        } = self;
        // `None`: the driver flagged the buffer as corrupt.
        let mut frame = None;
        let mut stamp = Time::default();
        let polled = source
            .next_buffer(WAIT, &mut |buf| {
                stamp = buf.arrival;
                frame = Some((!buf.error).then(|| {
                    frame_from_v4l2(
                        device,
                        *pixels,
                        *width,
                        *height,
                        *bytes_per_line,
                        buf.data,
                        buf.arrival,
                        frame_id,
                    )
                }));
            })
            .map_err(|e| match e {
                DeviceFault::Session(e) => IngestError::Session(e),
                e => IngestError::Device {
                    device: device.clone(),
                    reason: e.to_string(),
                },
            })?;
        let image = match (polled, frame) {
            (Polled::Timeout, _) | (Polled::Buffer, None) => return Ok(Next::Waiting),
            (Polled::End, _) => return Ok(Next::End),
            (Polled::Buffer, Some(None)) => {
                warn!(
                    "V4L2 {}: the driver flagged a frame as corrupt; skipped",
                    self.device
                );
                return Ok(Next::Waiting);
            }
            (Polled::Buffer, Some(Some(Err(e)))) => {
                warn!("skipping a frame: {e}");
                return Ok(Next::Waiting);
            }
            (Polled::Buffer, Some(Some(Ok(image)))) => image,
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

/// The kernel's device through `linuxvideo`, whose types follow the V4L2 call order (a
/// `Device` becomes a `VideoCaptureDevice` once a format is set, then a `ReadStream`); this
/// keeps whichever stage it is at.
pub(crate) struct LinuxDevice {
    stage: Stage,
}

enum Stage {
    Opened(Device),
    Formatted(VideoCaptureDevice),
    Streaming(ReadStream),
    /// A format request or stream start failed and consumed the device.
    Failed,
}

/// An error for a call made at the wrong stage (the camera's own call order never does).
fn out_of_order(what: &str) -> std::io::Error {
    std::io::Error::other(format!("{what} called out of order"))
}

impl LinuxDevice {
    /// Opens the device node `path`; the error names it.
    pub(crate) fn open(path: &Path) -> Result<Self, IngestError> {
        let name = path.display().to_string();
        let device = Device::open(path).map_err(|e| device_error(&name, "cannot open", e))?;
        Ok(Self {
            stage: Stage::Opened(device),
        })
    }

    /// Whether a frame is ready within `timeout` (poll(2) on the device).
    fn readable(stream: &ReadStream, timeout: Duration) -> Result<bool, DeviceFault> {
        let mut fd = libc::pollfd {
            fd: stream.as_raw_fd(),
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
            return Err(DeviceFault::Poll(e));
        }
        if fd.revents & (libc::POLLERR | libc::POLLHUP) != 0 {
            return Err(DeviceFault::Gone);
        }
        Ok(n > 0)
    }
}

impl CaptureDevice for LinuxDevice {
    fn offered_formats(&mut self) -> Vec<[u8; 4]> {
        match &self.stage {
            Stage::Opened(device) => device
                .formats(BufType::VIDEO_CAPTURE)
                .filter_map(Result::ok)
                .map(|f| f.pixel_format().as_fourcc())
                .collect(),
            _ => Vec::new(),
        }
    }

    fn current_size(&mut self) -> std::io::Result<Option<(u32, u32)>> {
        let Stage::Opened(device) = &self.stage else {
            return Err(out_of_order("current_size"));
        };
        Ok(match device.format(BufType::VIDEO_CAPTURE)? {
            Format::VideoCapture(f) => Some((f.width(), f.height())),
            _ => None,
        })
    }

    fn set_format(
        &mut self,
        fourcc: [u8; 4],
        width: u32,
        height: u32,
    ) -> std::io::Result<NegotiatedFormat> {
        let Stage::Opened(device) = std::mem::replace(&mut self.stage, Stage::Failed) else {
            return Err(out_of_order("set_format"));
        };
        let pixel_format = linuxvideo::format::PixelFormat::from_fourcc(fourcc);
        let capture = device.video_capture(PixFormat::new(width, height, pixel_format))?;
        let f = capture.format();
        let negotiated = NegotiatedFormat {
            fourcc: f.pixel_format().as_fourcc(),
            width: f.width(),
            height: f.height(),
            bytes_per_line: f.bytes_per_line(),
        };
        self.stage = Stage::Formatted(capture);
        Ok(negotiated)
    }

    fn start_streaming(&mut self) -> std::io::Result<()> {
        let Stage::Formatted(capture) = std::mem::replace(&mut self.stage, Stage::Failed) else {
            return Err(out_of_order("start_streaming"));
        };
        self.stage = Stage::Streaming(capture.into_stream()?);
        Ok(())
    }

    fn next_buffer(
        &mut self,
        timeout: Duration,
        on_buffer: &mut dyn FnMut(CapturedBuffer<'_>),
    ) -> Result<Polled, DeviceFault> {
        let Stage::Streaming(stream) = &mut self.stage else {
            return Err(DeviceFault::Dequeue(out_of_order("next_buffer")));
        };
        if !Self::readable(stream, timeout)? {
            return Ok(Polled::Timeout);
        }
        // linuxvideo does not expose the driver's buffer timestamp; the host clock when the
        // buffer became readable is the stamp, as before the seam.
        let arrival = Time::now();
        stream
            .dequeue(|buf| {
                on_buffer(CapturedBuffer {
                    data: &buf,
                    error: buf.is_error(),
                    arrival,
                });
                Ok(())
            })
            .map_err(DeviceFault::Dequeue)?;
        Ok(Polled::Buffer)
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
