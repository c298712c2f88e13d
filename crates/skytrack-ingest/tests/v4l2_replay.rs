//! V4L2 capture tested through the camera's own code path: sessions written here (or recorded
//! from a real device) are replayed by `RecordedDevice` through `V4l2Camera::with_device`, the
//! same format choice, negotiation, calibration check, conversion, stamping and skipping that
//! `V4l2Camera::open` runs on a kernel device. `real_device_capture` opens a real device where
//! one is present and says loudly that it skipped where none is.
#![cfg(all(target_os = "linux", feature = "v4l2"))]
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test stops with its message

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use skytrack_camera::{CameraModel, Distortion};
use skytrack_image::Target;
use skytrack_ingest::{
    CaptureDevice, CapturedBuffer, DeviceFault, FrameSource, ImageMessage, IngestError,
    NegotiatedFormat, Next, Polled, RecordedDevice, SessionHeader, SessionWriter, SourceFrame,
    V4l2Camera, V4l2Options, record_session,
};
use skytrack_msgs::builtin_interfaces::Time;

/// One buffer of a synthetic session: arrival stamp, the driver's error flag, the used bytes.
type Buf = (Time, bool, Vec<u8>);

fn stamp(sec: i32, nanosec: u32) -> Time {
    Time { sec, nanosec }
}

fn format(fourcc: &[u8; 4], width: u32, height: u32, bytes_per_line: u32) -> NegotiatedFormat {
    NegotiatedFormat {
        fourcc: *fourcc,
        width,
        height,
        bytes_per_line,
    }
}

/// Writes a session file `name` in `dir`.
fn session(
    dir: &Path,
    name: &str,
    negotiated: NegotiatedFormat,
    offered: &[&[u8; 4]],
    buffers: &[Buf],
) -> PathBuf {
    let path = dir.join(name);
    let header = SessionHeader {
        negotiated,
        offered: offered.iter().map(|f| **f).collect(),
    };
    let mut w = SessionWriter::create(&path, &header).unwrap();
    for (arrival, error, data) in buffers {
        w.write_buffer(*arrival, *error, data).unwrap();
    }
    assert_eq!(w.records(), buffers.len() as u64);
    w.finish().unwrap()
}

fn options(device: &Path, size: Option<(u32, u32)>, calibration: Option<PathBuf>) -> V4l2Options {
    V4l2Options {
        device: device.to_path_buf(),
        size,
        calibration,
        frame_id: "ceiling_optical".into(),
        topic: "/camera/image_raw".into(),
    }
}

/// The camera on a replayed session, through the same code as a kernel device.
fn replay(
    path: &Path,
    size: Option<(u32, u32)>,
    calibration: Option<PathBuf>,
) -> Result<V4l2Camera, IngestError> {
    let device = RecordedDevice::open(path)?;
    V4l2Camera::with_device(Box::new(device), options(path, size, calibration))
}

/// What the camera yields, in order, until the session ends: frames and the waits that stand
/// for skipped buffers.
#[derive(Debug)]
enum Got {
    Frame(Box<SourceFrame>),
    Skipped,
}

fn drain(camera: &mut V4l2Camera) -> Vec<Got> {
    let mut out = Vec::new();
    loop {
        match camera.next_frame().expect("the session replays") {
            Next::Frame(f) => out.push(Got::Frame(f)),
            Next::Waiting => out.push(Got::Skipped),
            Next::End => return out,
        }
    }
}

fn frames(got: Vec<Got>) -> Vec<SourceFrame> {
    got.into_iter()
        .map(|g| match g {
            Got::Frame(f) => *f,
            Got::Skipped => panic!("no buffer of this session is skipped"),
        })
        .collect()
}

fn raw(f: &SourceFrame) -> &skytrack_msgs::sensor_msgs::Image {
    match &f.image {
        ImageMessage::Raw(i) => i,
        other => panic!("expected a raw image, got {other:?}"),
    }
}

fn gray(img: &skytrack_msgs::sensor_msgs::Image) -> Vec<u8> {
    let g = skytrack_image::decode_image(img, "/test", Target::Gray).expect("the pipeline decodes");
    g.rows().flatten().copied().collect()
}

/// 4x2 YUYV, neutral chroma, luma per pixel from `y` (video range: 16 black, 235 white).
fn yuyv_4x2(y: [u8; 8]) -> Vec<u8> {
    y.chunks(2).flat_map(|p| [p[0], 128, p[1], 128]).collect()
}

fn calibration(dir: &Path, w: u32, h: u32) -> PathBuf {
    let k = nalgebra::Matrix3::new(
        300.0,
        0.0,
        w as f64 / 2.0,
        0.0,
        300.0,
        h as f64 / 2.0,
        0.0,
        0.0,
        1.0,
    );
    let model = CameraModel::new(w, h, k, Distortion::PlumbBob([-0.1, 0.01, 0.0, 0.0, 0.0]));
    let path = dir.join(format!("camera_{w}x{h}.yaml"));
    std::fs::write(&path, model.to_calibration_yaml("cam")).unwrap();
    path
}

const B: u8 = 16;
const W: u8 = 235;

#[test]
fn yuyv_frames_arrive_with_their_pixels_stamps_and_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let a = yuyv_4x2([B, W, B, W, W, W, B, B]);
    let b = yuyv_4x2([W, W, W, W, B, B, B, B]);
    let (t0, t1) = (
        stamp(1_700_000_000, 123_456_789),
        stamp(1_700_000_000, 156_789_012),
    );
    let path = session(
        dir.path(),
        "yuyv.v4l2session",
        format(b"YUYV", 4, 2, 8),
        &[b"YUYV"],
        &[(t0, false, a.clone()), (t1, false, b.clone())],
    );
    let mut camera = replay(&path, None, Some(calibration(dir.path(), 4, 2))).unwrap();
    assert_eq!(camera.format(), format(b"YUYV", 4, 2, 8));
    assert_eq!(camera.describe(), format!("V4L2 {}", path.display()));
    let got = frames(drain(&mut camera));
    assert_eq!(got.len(), 2);
    for (f, (t, data, luma)) in got.iter().zip([
        (t0, &a, [0, 255, 0, 255, 255, 255, 0, 0]),
        (t1, &b, [255, 255, 255, 255, 0, 0, 0, 0]),
    ]) {
        let img = raw(f);
        assert_eq!(
            (img.encoding.as_str(), img.width, img.height, img.step),
            ("yuv422_yuy2", 4, 2, 8)
        );
        assert_eq!(&img.data, data);
        assert_eq!(gray(img), luma);
        assert_eq!(img.header.stamp, t);
        assert_eq!(img.header.frame_id, "ceiling_optical");
        assert_eq!(f.topic, "/camera/image_raw");
        assert_eq!(f.timeline, None, "a camera is a live source, never paced");
        let info = f.camera_info.as_ref().expect("calibrated");
        assert_eq!((info.width, info.height), (4, 2));
        assert_eq!(info.header.stamp, t, "CameraInfo is stamped like its image");
        assert_eq!(info.header.frame_id, "ceiling_optical");
    }
    // An ended session stays ended.
    assert_eq!(camera.next_frame().unwrap(), Next::End);
}

#[test]
fn mjpg_and_jpeg_frames_pass_through_as_the_recorded_jpeg() {
    let dir = tempfile::tempdir().unwrap();
    // A uniform mid-gray JPEG decodes exactly (only a zero DC coefficient per block).
    let mut jpeg = Vec::new();
    image::GrayImage::from_pixel(16, 8, image::Luma([128]))
        .write_to(
            &mut std::io::Cursor::new(&mut jpeg),
            image::ImageFormat::Jpeg,
        )
        .unwrap();
    for fourcc in [b"MJPG", b"JPEG"] {
        let t = stamp(42, 999_999_999);
        let path = session(
            dir.path(),
            "mjpg.v4l2session",
            format(fourcc, 16, 8, 0),
            &[fourcc],
            &[(t, false, jpeg.clone())],
        );
        let mut camera = replay(&path, None, None).unwrap();
        let got = frames(drain(&mut camera));
        assert_eq!(got.len(), 1);
        let ImageMessage::Compressed(c) = &got[0].image else {
            panic!("compressed")
        };
        assert_eq!((c.format.as_str(), &c.data), ("jpeg", &jpeg));
        assert_eq!(c.header.stamp, t);
        assert_eq!(got[0].camera_info, None, "no calibration given");
        let g = skytrack_image::decode_compressed(c, "/test", Target::Gray).unwrap();
        assert_eq!((g.width(), g.height()), (16, 8));
        assert_eq!(g.rows().flatten().copied().collect::<Vec<_>>(), [128; 128]);
    }
}

#[test]
fn grey_and_yuyv_with_padded_rows_keep_the_drivers_pitch() {
    let dir = tempfile::tempdir().unwrap();
    // GREY 6x3 with 8 bytes per line; the padding holds 99s that must not reach the pixels, and
    // the driver's buffer is 5 bytes longer than the image.
    let mut grey = Vec::new();
    for y in 0..3u8 {
        grey.extend((0..6u8).map(|x| 10 * y + x));
        grey.extend([99, 99]);
    }
    grey.extend([7; 5]);
    let t = stamp(3, 4);
    let path = session(
        dir.path(),
        "grey.v4l2session",
        format(b"GREY", 6, 3, 8),
        &[b"GREY"],
        &[(t, false, grey.clone())],
    );
    let got = frames(drain(&mut replay(&path, None, None).unwrap()));
    assert_eq!(got.len(), 1);
    let img = raw(&got[0]);
    assert_eq!(
        (img.encoding.as_str(), img.width, img.height, img.step),
        ("mono8", 6, 3, 8)
    );
    assert_eq!(img.data, grey[..24], "exactly the rows, padding included");
    assert_eq!(
        gray(img),
        [
            0, 1, 2, 3, 4, 5, 10, 11, 12, 13, 14, 15, 20, 21, 22, 23, 24, 25
        ]
    );

    // YUYV 4x2 with 12 bytes per line (8 needed).
    let mut yuyv = Vec::new();
    for row in [[B, W, W, B], [W, B, B, W]] {
        yuyv.extend(row.chunks(2).flat_map(|p| [p[0], 128, p[1], 128]));
        yuyv.extend([1, 2, 3, 4]);
    }
    let path = session(
        dir.path(),
        "yuyv_padded.v4l2session",
        format(b"YUYV", 4, 2, 12),
        &[b"YUYV"],
        &[(t, false, yuyv.clone())],
    );
    let got = frames(drain(&mut replay(&path, None, None).unwrap()));
    assert_eq!(got.len(), 1);
    let img = raw(&got[0]);
    assert_eq!((img.step, img.data.len()), (12, 24));
    assert_eq!(img.data, yuyv);
    assert_eq!(gray(img), [0, 255, 255, 0, 255, 0, 0, 255]);
}

#[test]
fn corrupt_and_short_buffers_are_skipped_and_the_next_good_one_arrives() {
    let dir = tempfile::tempdir().unwrap();
    let good = yuyv_4x2([B; 8]);
    let later = yuyv_4x2([W; 8]);
    let path = session(
        dir.path(),
        "skips.v4l2session",
        format(b"YUYV", 4, 2, 0),
        &[b"YUYV"],
        &[
            (stamp(10, 0), false, good.clone()),
            // Flagged corrupt by the driver, though full length.
            (stamp(10, 33_000_000), true, later.clone()),
            // One byte short of 4x2 YUYV.
            (stamp(10, 66_000_000), false, later[..15].to_vec()),
            // Empty.
            (stamp(10, 99_000_000), false, Vec::new()),
            (stamp(10, 132_000_000), false, later.clone()),
        ],
    );
    let got = drain(&mut replay(&path, None, None).unwrap());
    assert_eq!(got.len(), 5, "{got:?}");
    let stamps: Vec<Option<Time>> = got
        .iter()
        .map(|g| match g {
            Got::Frame(f) => Some(raw(f).header.stamp),
            Got::Skipped => None,
        })
        .collect();
    assert_eq!(
        stamps,
        [
            Some(stamp(10, 0)),
            None,
            None,
            None,
            Some(stamp(10, 132_000_000))
        ]
    );
    let Got::Frame(last) = &got[4] else {
        unreachable!()
    };
    assert_eq!(raw(last).data, later);
    assert_eq!(gray(raw(last)), [255; 8]);
}

#[test]
fn a_calibration_at_another_size_than_the_negotiated_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = session(
        dir.path(),
        "size.v4l2session",
        format(b"YUYV", 4, 2, 8),
        &[b"YUYV"],
        &[(stamp(1, 0), false, yuyv_4x2([B; 8]))],
    );
    // 8x6 was asked for and calibrated; the driver settled on 4x2.
    let e = replay(&path, Some((8, 6)), Some(calibration(dir.path(), 8, 6)))
        .err()
        .expect("size mismatch")
        .to_string();
    assert_eq!(
        e,
        format!(
            "V4L2 device {}: captures 4x2 but the calibration is for 8x6",
            path.display()
        )
    );
    // Without a calibration the changed size is taken, and seen.
    let mut camera = replay(&path, Some((8, 6)), None).unwrap();
    assert_eq!(camera.format(), format(b"YUYV", 4, 2, 8));
    let got = frames(drain(&mut camera));
    assert_eq!(got.len(), 1);
    assert_eq!((raw(&got[0]).width, raw(&got[0]).height), (4, 2));
}

/// A format request: fourcc, width, height.
type Request = ([u8; 4], u32, u32);

/// Delegates to a [`RecordedDevice`] and notes each format request, to see what the camera
/// asked for (a replay answers every request alike).
struct Spy {
    inner: RecordedDevice,
    requests: Arc<Mutex<Vec<Request>>>,
}

impl CaptureDevice for Spy {
    fn offered_formats(&mut self) -> Vec<[u8; 4]> {
        self.inner.offered_formats()
    }
    fn current_size(&mut self) -> std::io::Result<Option<(u32, u32)>> {
        self.inner.current_size()
    }
    fn set_format(
        &mut self,
        fourcc: [u8; 4],
        width: u32,
        height: u32,
    ) -> std::io::Result<NegotiatedFormat> {
        self.requests.lock().unwrap().push((fourcc, width, height));
        self.inner.set_format(fourcc, width, height)
    }
    fn start_streaming(&mut self) -> std::io::Result<()> {
        self.inner.start_streaming()
    }
    fn next_buffer(
        &mut self,
        timeout: Duration,
        on_buffer: &mut dyn FnMut(CapturedBuffer<'_>),
    ) -> Result<Polled, DeviceFault> {
        self.inner.next_buffer(timeout, on_buffer)
    }
}

/// Replays a session offering `offered` whose driver answers `negotiated`, and checks that the
/// camera asked for exactly `request` (at `size` when one is given).
fn assert_requests(
    dir: &Path,
    offered: &[&[u8; 4]],
    negotiated: &[u8; 4],
    size: Option<(u32, u32)>,
    request: Request,
) {
    let path = session(
        dir,
        "pref.v4l2session",
        format(negotiated, 4, 2, 0),
        offered,
        &[],
    );
    let requests = Arc::new(Mutex::new(Vec::new()));
    let spy = Spy {
        inner: RecordedDevice::open(&path).unwrap(),
        requests: requests.clone(),
    };
    let mut camera = V4l2Camera::with_device(Box::new(spy), options(&path, size, None)).unwrap();
    assert_eq!(*requests.lock().unwrap(), [request], "offered {offered:?}");
    assert_eq!(camera.next_frame().unwrap(), Next::End);
}

#[test]
fn the_camera_requests_grey_then_yuyv_then_mjpeg_at_the_asked_or_current_size() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert_requests(
        d,
        &[b"MJPG", b"YUYV", b"GREY"],
        b"GREY",
        None,
        (*b"GREY", 4, 2),
    );
    assert_requests(
        d,
        &[b"MJPG", b"YUYV"],
        b"YUYV",
        Some((640, 480)),
        (*b"YUYV", 640, 480),
    );
    assert_requests(d, &[b"NV12", b"MJPG"], b"MJPG", None, (*b"MJPG", 4, 2));
    // A driver calling its JPEG `JPEG` is asked for MJPG, as V4l2Pixels::fourcc says.
    assert_requests(d, &[b"JPEG"], b"JPEG", None, (*b"MJPG", 4, 2));
}

#[test]
fn a_device_offering_no_supported_format_errors_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let path = session(
        dir.path(),
        "nv12.v4l2session",
        format(b"NV12", 4, 2, 4),
        &[b"NV12", b"RGB3"],
        &[],
    );
    let e = replay(&path, None, None)
        .err()
        .expect("refused")
        .to_string();
    assert_eq!(
        e,
        format!(
            "V4L2 device {}: NV12, RGB3 frames are not supported (use YUYV, MJPG or GREY)",
            path.display()
        )
    );
    let path = session(
        dir.path(),
        "none.v4l2session",
        format(b"YUYV", 4, 2, 0),
        &[],
        &[],
    );
    let e = replay(&path, None, None)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("no capture frames are not supported"), "{e}");
    // Offered YUYV, but the driver answered the request with NV12.
    let path = session(
        dir.path(),
        "switch.v4l2session",
        format(b"NV12", 4, 2, 4),
        &[b"YUYV"],
        &[],
    );
    let e = replay(&path, None, None)
        .err()
        .expect("refused")
        .to_string();
    assert_eq!(
        e,
        format!(
            "V4L2 device {}: NV12 frames are not supported (use YUYV, MJPG or GREY)",
            path.display()
        )
    );
}

#[test]
fn a_device_that_goes_away_ends_with_the_device_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gone.v4l2session");
    let header = SessionHeader {
        negotiated: format(b"GREY", 2, 2, 0),
        offered: vec![*b"GREY"],
    };
    let mut w = SessionWriter::create(&path, &header).unwrap();
    w.write_buffer(stamp(5, 0), false, &[1, 2, 3, 4]).unwrap();
    w.write_gone().unwrap();
    w.finish().unwrap();
    let mut camera = replay(&path, None, None).unwrap();
    let Next::Frame(f) = camera.next_frame().unwrap() else {
        panic!("the first buffer")
    };
    assert_eq!(raw(&f).data, [1, 2, 3, 4]);
    let want = format!("V4L2 device {}: the device went away", path.display());
    for _ in 0..2 {
        assert_eq!(camera.next_frame().unwrap_err().to_string(), want);
    }
}

/// A two-frame 4x2 YUYV session: header 32 bytes (28 + one offered fourcc), then two records
/// of 14 + 16 bytes, from bytes 32 and 62; 92 bytes in all.
fn two_frames(dir: &Path) -> PathBuf {
    let path = session(
        dir,
        "two.v4l2session",
        format(b"YUYV", 4, 2, 0),
        &[b"YUYV"],
        &[
            (stamp(1, 0), false, yuyv_4x2([B; 8])),
            (stamp(2, 0), false, yuyv_4x2([W; 8])),
        ],
    );
    assert_eq!(std::fs::metadata(&path).unwrap().len(), 92);
    path
}

fn truncate(path: &Path, len: u64) {
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .unwrap()
        .set_len(len)
        .unwrap();
}

fn patch(path: &Path, at: usize, bytes: &[u8]) {
    let mut data = std::fs::read(path).unwrap();
    data[at..at + bytes.len()].copy_from_slice(bytes);
    std::fs::write(path, data).unwrap();
}

#[test]
fn a_truncated_session_file_errors_naming_the_file_offset_and_record() {
    let dir = tempfile::tempdir().unwrap();
    let path = two_frames(dir.path());
    let p = path.display();

    // Inside record 1's data: record 0 still arrives, then the error.
    truncate(&path, 82);
    let mut camera = replay(&path, None, None).unwrap();
    assert!(matches!(camera.next_frame().unwrap(), Next::Frame(_)));
    let e = camera.next_frame().unwrap_err();
    assert!(matches!(e, IngestError::Session(_)), "{e:?}");
    assert_eq!(
        e.to_string(),
        format!(
            "V4L2 session file {p}: truncated at byte 82, inside record 1 (from byte 62) (its 16 bytes of data)"
        )
    );

    // Inside record 1's fixed part (tag, flags and one byte of its stamp).
    truncate(&path, 65);
    let mut camera = replay(&path, None, None).unwrap();
    assert!(matches!(camera.next_frame().unwrap(), Next::Frame(_)));
    assert_eq!(
        camera.next_frame().unwrap_err().to_string(),
        format!("V4L2 session file {p}: truncated at byte 65, inside record 1 (from byte 62)")
    );

    // Exactly after record 0: a session that ended.
    truncate(&path, 62);
    let got = frames(drain(&mut replay(&path, None, None).unwrap()));
    assert_eq!(got.len(), 1);

    // Inside the header: the file does not open.
    truncate(&path, 20);
    let e = replay(&path, None, None).err().expect("truncated header");
    assert_eq!(
        e.to_string(),
        format!("V4L2 session file {p}: truncated at byte 20, inside the header")
    );
    truncate(&path, 0);
    let e = replay(&path, None, None).err().expect("empty file");
    assert_eq!(
        e.to_string(),
        format!("V4L2 session file {p}: truncated at byte 0, inside the header")
    );

    let missing = dir.path().join("missing.v4l2session");
    let e = replay(&missing, None, None)
        .err()
        .expect("missing")
        .to_string();
    assert!(
        e.starts_with(&format!(
            "V4L2 session file {}: cannot open: ",
            missing.display()
        )),
        "{e}"
    );
}

#[test]
fn a_garbled_session_file_errors_naming_the_file_offset_and_record() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(usize, &[u8], &str); 6] = [
        (
            0,
            b"PNG!",
            "garbled at byte 0, in the header: no session file (its first bytes are not SKYV4L2S)",
        ),
        (
            8,
            &[2, 0],
            "garbled at byte 8, in the header: version 2, this build reads version 1",
        ),
        (
            26,
            &[1, 1],
            "garbled at byte 26, in the header: 257 offered formats (at most 256)",
        ),
        (
            62,
            &[7],
            "garbled at byte 62, in record 1 (from byte 62): record tag 7 is neither 1 (buffer) nor 2 (device gone)",
        ),
        (
            63,
            &[0x81],
            "garbled at byte 63, in record 1 (from byte 62): flags 0x81 has bits other than the error flag",
        ),
        (
            72,
            &[1, 0, 0, 0x10],
            "garbled at byte 72, in record 1 (from byte 62): a buffer of 268435457 bytes (at most 268435456)",
        ),
    ];
    for (at, bytes, want) in cases {
        let path = two_frames(dir.path());
        patch(&path, at, bytes);
        let got = if at < 32 {
            replay(&path, None, None).err().expect("garbled header")
        } else {
            let mut camera = replay(&path, None, None).unwrap();
            assert!(matches!(camera.next_frame().unwrap(), Next::Frame(_)));
            camera.next_frame().unwrap_err()
        };
        assert_eq!(
            got.to_string(),
            format!("V4L2 session file {}: {want}", path.display())
        );
    }
}

#[test]
fn the_writer_refuses_what_the_format_cannot_hold() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.v4l2session");
    let header = SessionHeader {
        negotiated: format(b"GREY", 2, 2, 0),
        offered: vec![*b"GREY"],
    };
    let mut w = SessionWriter::create(&path, &header).unwrap();
    let e = w
        .write_buffer(stamp(1, 1_000_000_000), false, &[0; 4])
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!(
            "V4L2 session file {}: cannot record a stamp with 1000000000 ns past the second",
            path.display()
        )
    );
    assert_eq!(w.records(), 0);
    let many = SessionHeader {
        offered: vec![*b"GREY"; 257],
        ..header
    };
    assert!(SessionWriter::create(&path, &many).is_err());
}

#[test]
fn recording_from_a_missing_device_names_it_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.v4l2session");
    let e = record_session("/dev/video-skytrack-none", &out, 3)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/dev/video-skytrack-none") && e.contains("no such device"),
        "{e}"
    );
    assert!(!out.exists());
}

/// A real device, where this machine has one: `SKYTRACK_V4L2_DEVICE`, else `/dev/video0`. It
/// streams a few frames through `V4l2Camera::open`, then records a session and replays it.
#[test]
fn real_device_capture() {
    let device = std::env::var_os("SKYTRACK_V4L2_DEVICE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/dev/video0"));
    if !device.exists() {
        eprintln!(
            "SKIPPED: real_device_capture: no V4L2 device at {} (set SKYTRACK_V4L2_DEVICE to \
             another). Capture from a kernel device is NOT tested on this machine; `modprobe \
             vivid` (or v4l2loopback) and a re-run would test it. Replays of recorded sessions \
             through the same camera code are tested above.",
            device.display()
        );
        return;
    }
    let mut camera = V4l2Camera::open(options(&device, None, None))
        .unwrap_or_else(|e| panic!("{} exists but does not capture: {e}", device.display()));
    let f = camera.format();
    let started = Instant::now();
    let mut good = Vec::new();
    while good.len() < 5 && started.elapsed() < Duration::from_secs(10) {
        if let Next::Frame(frame) = camera.next_frame().unwrap() {
            good.push(*frame);
        }
    }
    assert_eq!(
        good.len(),
        5,
        "5 frames from {} within 10 s",
        device.display()
    );
    for frame in &good {
        match &frame.image {
            ImageMessage::Raw(img) => {
                assert_eq!((img.width, img.height), (f.width, f.height));
                assert_eq!(img.data.len(), img.step as usize * f.height as usize);
            }
            ImageMessage::Compressed(c) => assert!(!c.data.is_empty()),
        }
    }
    let uncalibrated: Vec<_> = good.iter().map(|g| g.camera_info.is_none()).collect();
    assert_eq!(uncalibrated, [true; 5], "no calibration was given");
    drop(camera);

    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("real.v4l2session");
    let summary = record_session(&device, &out, 5).unwrap();
    assert_eq!(summary.buffers, 5);
    assert_eq!(
        summary.header.negotiated, f,
        "records negotiate as the camera does"
    );
    // Every recorded buffer comes back: as a frame, or skipped as it was live.
    let got = drain(&mut replay(&out, None, None).unwrap());
    assert_eq!(got.len(), 5);
}
