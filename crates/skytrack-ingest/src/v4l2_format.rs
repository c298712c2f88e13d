//! V4L2 pixel formats to the image messages a ROS camera driver publishes. Kept apart from the
//! device code so it is tested on machines without a camera.

use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::{CompressedImage, Image};
use skytrack_msgs::std_msgs::Header;

use crate::{ImageMessage, IngestError};

/// The V4L2 formats skytrack takes; each maps onto an encoding the pipeline decodes without a
/// conversion here (YUYV is ROS's `yuv422_yuy2`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum V4l2Pixels {
    /// Packed 4:2:2, 2 bytes per pixel; published as `yuv422_yuy2`.
    Yuyv,
    /// One JPEG per frame (fourcc `MJPG` or `JPEG`); published as a `jpeg` CompressedImage.
    Mjpeg,
    /// 8-bit gray, 1 byte per pixel; published as `mono8`.
    Grey,
}

impl V4l2Pixels {
    /// Preferred first: GREY and YUYV cost no decode; MJPEG is what many USB cameras offer at
    /// full resolution.
    pub const PREFERENCE: [V4l2Pixels; 3] = [V4l2Pixels::Grey, V4l2Pixels::Yuyv, V4l2Pixels::Mjpeg];

    /// The format of a V4L2 fourcc; `None` for one skytrack does not take.
    pub fn from_fourcc(fourcc: [u8; 4]) -> Option<Self> {
        match &fourcc {
            b"YUYV" => Some(V4l2Pixels::Yuyv),
            b"MJPG" | b"JPEG" => Some(V4l2Pixels::Mjpeg),
            b"GREY" => Some(V4l2Pixels::Grey),
            _ => None,
        }
    }

    /// The fourcc to request from the driver (`MJPG` for [`V4l2Pixels::Mjpeg`]).
    pub fn fourcc(self) -> [u8; 4] {
        match self {
            V4l2Pixels::Yuyv => *b"YUYV",
            V4l2Pixels::Mjpeg => *b"MJPG",
            V4l2Pixels::Grey => *b"GREY",
        }
    }

    fn bytes_per_pixel(self) -> Option<u32> {
        match self {
            V4l2Pixels::Yuyv => Some(2),
            V4l2Pixels::Grey => Some(1),
            V4l2Pixels::Mjpeg => None,
        }
    }
}

/// The printable form of a fourcc, for errors.
pub(crate) fn fourcc_text(fourcc: [u8; 4]) -> String {
    fourcc
        .iter()
        .map(|&b| {
            if b.is_ascii_graphic() || b == b' ' {
                b as char
            } else {
                '?'
            }
        })
        .collect()
}

/// One dequeued buffer as an image message. `bytes_per_line` is the driver's row pitch (0: none
/// reported, rows are packed); `data` is the used part of the buffer.
#[allow(clippy::too_many_arguments)]
pub fn frame_from_v4l2(
    device: &str,
    pixels: V4l2Pixels,
    width: u32,
    height: u32,
    bytes_per_line: u32,
    data: &[u8],
    stamp: Time,
    frame_id: &str,
) -> Result<ImageMessage, IngestError> {
    let header = Header {
        stamp,
        frame_id: frame_id.to_string(),
    };
    let size_error = |need: usize| IngestError::FrameSize {
        device: device.to_string(),
        fourcc: fourcc_text(pixels.fourcc()),
        width,
        height,
        got: data.len(),
        need,
    };
    let Some(bpp) = pixels.bytes_per_pixel() else {
        // A JPEG is as long as it is; an empty one is a dropped frame of the driver.
        if data.is_empty() {
            return Err(size_error(1));
        }
        return Ok(ImageMessage::Compressed(CompressedImage {
            header,
            format: "jpeg".into(),
            data: data.to_vec(),
        }));
    };
    let row = u64::from(width) * u64::from(bpp);
    let step = if bytes_per_line == 0 {
        row
    } else {
        u64::from(bytes_per_line)
    };
    let need = step.saturating_mul(u64::from(height));
    let need_usize = usize::try_from(need).unwrap_or(usize::MAX);
    if width == 0 || height == 0 || step < row || (data.len() as u64) < need {
        return Err(size_error(need_usize));
    }
    let step = u32::try_from(step).map_err(|_| size_error(need_usize))?;
    Ok(ImageMessage::Raw(Image {
        header,
        height,
        width,
        encoding: match pixels {
            V4l2Pixels::Yuyv => "yuv422_yuy2",
            _ => "mono8",
        }
        .into(),
        is_bigendian: 0,
        step,
        // Drivers may report a buffer longer than the image; the message holds exactly the rows.
        data: data[..need_usize].to_vec(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stamp() -> Time {
        Time { sec: 5, nanosec: 7 }
    }

    #[test]
    fn fourccs_round_trip_and_unknown_ones_are_refused() {
        for p in V4l2Pixels::PREFERENCE {
            assert_eq!(V4l2Pixels::from_fourcc(p.fourcc()), Some(p));
        }
        assert_eq!(V4l2Pixels::from_fourcc(*b"JPEG"), Some(V4l2Pixels::Mjpeg));
        assert_eq!(V4l2Pixels::from_fourcc(*b"NV12"), None);
        assert_eq!(fourcc_text([b'N', b'V', 1, b'2']), "NV?2");
    }

    #[test]
    fn yuyv_becomes_yuv422_yuy2_that_the_pipeline_decodes() {
        // 4x2 YUYV, neutral chroma; luma alternates black (16) and white (235), video range.
        let data: Vec<u8> = [16, 128, 235, 128].repeat(4);
        let f = frame_from_v4l2(
            "/dev/video9",
            V4l2Pixels::Yuyv,
            4,
            2,
            0,
            &data,
            stamp(),
            "cam",
        )
        .unwrap();
        let ImageMessage::Raw(img) = f else {
            panic!("raw")
        };
        assert_eq!(
            (img.encoding.as_str(), img.step, img.width, img.height),
            ("yuv422_yuy2", 8, 4, 2)
        );
        assert_eq!(img.header.stamp, stamp());
        assert_eq!(img.header.frame_id, "cam");
        // What the pipeline's decoder makes of it: the luma bytes.
        let gray =
            skytrack_image_check::decode_gray(&img).expect("the pipeline decodes yuv422_yuy2");
        assert_eq!(gray, [0, 255].repeat(4));
    }

    #[test]
    fn padded_rows_keep_the_drivers_pitch_and_extra_bytes_are_cut() {
        let mut data = vec![0u8; 8 * 3 + 100];
        data[8] = 200;
        let f = frame_from_v4l2(
            "/dev/video9",
            V4l2Pixels::Grey,
            6,
            3,
            8,
            &data,
            stamp(),
            "c",
        )
        .unwrap();
        let ImageMessage::Raw(img) = f else {
            panic!("raw")
        };
        assert_eq!((img.encoding.as_str(), img.step), ("mono8", 8));
        assert_eq!(img.data.len(), 24);
        assert_eq!(img.data[8], 200);
    }

    #[test]
    fn short_buffers_name_the_device_format_and_sizes() {
        let e = frame_from_v4l2(
            "/dev/video3",
            V4l2Pixels::Yuyv,
            640,
            480,
            0,
            &[0; 100],
            stamp(),
            "c",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("/dev/video3")
                && e.contains("YUYV")
                && e.contains("640x480")
                && e.contains("100 bytes")
                && e.contains("614400"),
            "{e}"
        );
        let e = frame_from_v4l2(
            "/dev/video3",
            V4l2Pixels::Grey,
            8,
            8,
            4,
            &[0; 64],
            stamp(),
            "c",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("GREY"), "{e}");
        let e = frame_from_v4l2("/dev/video3", V4l2Pixels::Mjpeg, 8, 8, 0, &[], stamp(), "c")
            .unwrap_err()
            .to_string();
        assert!(e.contains("MJPG"), "{e}");
    }

    #[test]
    fn mjpeg_passes_through_as_compressed_jpeg() {
        let jpeg = skytrack_image_check::tiny_jpeg();
        let f = frame_from_v4l2(
            "/dev/video0",
            V4l2Pixels::Mjpeg,
            4,
            4,
            0,
            &jpeg,
            stamp(),
            "c",
        )
        .unwrap();
        let ImageMessage::Compressed(c) = f else {
            panic!("compressed")
        };
        assert_eq!(c.format, "jpeg");
        assert_eq!(c.data, jpeg);
        let gray = skytrack_image_check::decode_compressed_gray(&c).expect("decodes");
        assert_eq!(gray.len(), 16);
    }

    /// The pipeline's own decoders, so these tests check what it will make of a frame.
    mod skytrack_image_check {
        use skytrack_image::Target;
        use skytrack_msgs::sensor_msgs::{CompressedImage, Image};

        pub fn decode_gray(img: &Image) -> Result<Vec<u8>, String> {
            let g = skytrack_image::decode_image(img, "/test", Target::Gray)
                .map_err(|e| e.to_string())?;
            Ok(g.rows().flatten().copied().collect())
        }

        pub fn decode_compressed_gray(img: &CompressedImage) -> Result<Vec<u8>, String> {
            let g = skytrack_image::decode_compressed(img, "/test", Target::Gray)
                .map_err(|e| e.to_string())?;
            Ok(g.rows().flatten().copied().collect())
        }

        pub fn tiny_jpeg() -> Vec<u8> {
            let mut out = Vec::new();
            let img =
                image::GrayImage::from_fn(4, 4, |x, y| image::Luma([(x * 40 + y * 10) as u8]));
            img.write_to(
                &mut std::io::Cursor::new(&mut out),
                image::ImageFormat::Jpeg,
            )
            .expect("jpeg encodes");
            out
        }
    }
}
