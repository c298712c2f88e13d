//! Frames for the detectors, decoded from `sensor_msgs/Image` and `CompressedImage`, and the
//! inverse (encoding a rendered BGR frame into any supported encoding) for the synthetic scenes.
//!
//! Conversions follow OpenCV's `cvtColor` conventions so results agree with the ROS tools
//! (`cv_bridge` uses OpenCV): BT.601 luma with OpenCV's fixed-point weights, bilinear demosaic
//! bit-exact with `COLOR_Bayer*2BGR`, YUV 4:2:2 with OpenCV's BT.601 video-range constants.
//! ROS Bayer names give the colours of the top-left 2x2 block row by row; OpenCV's legacy names are
//! shifted by one pixel: ROS `bayer_rggb8` = `COLOR_BayerBG2BGR` (= `COLOR_BayerRGGB2BGR` in
//! OpenCV 5), `bggr8` = `BayerRG`, `gbrg8` = `BayerGR`, `grbg8` = `BayerGB` (checked against
//! OpenCV 5.1 by `tests/opencv_interop.rs`).
//!
//! Choices a consumer may need to know:
//! - Bayer borders: the outermost rows and columns repeat their inner neighbours (OpenCV's rule).
//!   Mosaics under 3 pixels wide or tall have no interior; there each colour is the mean of its
//!   samples in the clipped 3x3 neighbourhood (OpenCV returns zeros).
//! - Gray from Bayer comes straight from the mosaic (OpenCV's `Bayer2Gray` weights), gray from
//!   4:2:2 straight from Y as `(Y - 16) * 255 / 219`; neither builds a colour image first.
//! - `mono16` to 8 bits is `round(v / 257)` (full scale to full scale; `encode_image` writes
//!   `v * 257`, so 8-bit content round-trips). Sensors that fill only 10-12 bits come out dark.
//! - Alpha is dropped; 4:2:2 needs an even width.
//! - Frame-sized output buffers come from a small pool fed by dropped frames, because page-faulting
//!   a fresh 9 MiB buffer costs more than the demosaic (see docs/bench/image.md).
//! - Single-threaded: splitting a frame into row bands on rayon measured no faster on the 2-core
//!   target (about 1 ms of work per frame, and the pipeline's other stages hold the other core).
//!
//! The pixel loops are written here rather than taken from `image`/`imageproc` because those have
//! no Bayer or 4:2:2 support and their colour conversions use other weights; JPEG and PNG go
//! through `image` (zune-jpeg, faster than OpenCV's libjpeg-turbo in our bench).

#![warn(missing_docs)]

/// Defines `fn $name` whose body is compiled twice, for the baseline target and with AVX2 enabled,
/// and runs the AVX2 copy where the CPU has it: the row loops are written to be auto-vectorized,
/// and twice the vector width is most of their speed. The body's helpers are `#[inline(always)]`
/// so they are compiled into both copies.
macro_rules! multiversion {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $body:block) => {
        $(#[$meta])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($arg: $ty),*) {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn imp($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                fn avx2($($arg: $ty),*) {
                    imp($($arg),*)
                }
                if std::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU was just checked to support AVX2.
                    return unsafe { avx2($($arg),*) };
                }
            }
            imp($($arg),*)
        }
    };
}

mod bayer;
mod color;
mod compressed;
mod error;
mod frame;
mod message;
mod yuv;

pub use bayer::BayerPattern;
pub use color::{to_bgr, to_gray};
pub use compressed::{CompressedFormat, decode_compressed, encode_compressed};
pub use error::ImageError;
pub use frame::Image8;
pub use message::ImageMessage;

use skytrack_msgs::sensor_msgs::Image;

/// ROS encodings [`decode_image`] reads and [`encode_image`] writes.
pub const SUPPORTED_ENCODINGS: &[&str] = &[
    "mono8",
    "mono16",
    "rgb8",
    "bgr8",
    "rgba8",
    "bgra8",
    "bayer_rggb8",
    "bayer_bggr8",
    "bayer_gbrg8",
    "bayer_grbg8",
    "yuv422",
    "yuv422_yuy2",
    "uyvy",
    "yuyv",
    "8UC1",
    "8UC3",
    "16UC1",
];

/// What the consumer wants: gray for the tag detector, BGR for the ball model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Target {
    /// One channel, 8-bit luma.
    Gray,
    /// Three channels, 8 bits each, in OpenCV's B, G, R order.
    Bgr,
}

/// How one encoding lays out its pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    Mono8,
    Mono16,
    /// 3 or 4 bytes per pixel with blue and red at these offsets (green at 1).
    Colour {
        bpp: usize,
        b: usize,
        r: usize,
    },
    Bayer(BayerPattern),
    Yuv(yuv::Packing),
}

impl Layout {
    fn of(encoding: &str) -> Option<Self> {
        Some(match encoding {
            "mono8" | "8UC1" => Layout::Mono8,
            "mono16" | "16UC1" => Layout::Mono16,
            "bgr8" | "8UC3" => Layout::Colour { bpp: 3, b: 0, r: 2 },
            "rgb8" => Layout::Colour { bpp: 3, b: 2, r: 0 },
            "bgra8" => Layout::Colour { bpp: 4, b: 0, r: 2 },
            "rgba8" => Layout::Colour { bpp: 4, b: 2, r: 0 },
            "yuv422" | "uyvy" => Layout::Yuv(yuv::Packing::Uyvy),
            "yuv422_yuy2" | "yuyv" => Layout::Yuv(yuv::Packing::Yuy2),
            other => Layout::Bayer(BayerPattern::from_encoding(other)?),
        })
    }

    fn bytes_per_pixel(self) -> usize {
        match self {
            Layout::Mono8 | Layout::Bayer(_) => 1,
            Layout::Mono16 | Layout::Yuv(_) => 2,
            Layout::Colour { bpp, .. } => bpp,
        }
    }
}

/// Decodes a raw image into the frame type `target` asks for.
///
/// `topic` only names the source in errors. `step` padding is skipped; `is_bigendian` matters for
/// `mono16` only. The data must be exactly `step * height` bytes, as the message definition says.
pub fn decode_image(msg: &Image, topic: &str, target: Target) -> Result<Image8, ImageError> {
    let layout = Layout::of(&msg.encoding).ok_or_else(|| ImageError::UnknownEncoding {
        topic: topic.to_owned(),
        encoding: msg.encoding.clone(),
    })?;
    let (w, h, step) = (msg.width, msg.height, msg.step);
    if w == 0 || h == 0 {
        return Err(ImageError::Empty {
            topic: topic.to_owned(),
            encoding: msg.encoding.clone(),
            width: w,
            height: h,
        });
    }
    let row_bytes = w as u64 * layout.bytes_per_pixel() as u64;
    if (step as u64) < row_bytes {
        return Err(ImageError::StepTooSmall {
            topic: topic.to_owned(),
            encoding: msg.encoding.clone(),
            width: w,
            height: h,
            step,
            row_bytes,
        });
    }
    let expected = step as u64 * h as u64;
    if msg.data.len() as u64 != expected {
        return Err(ImageError::DataSize {
            topic: topic.to_owned(),
            encoding: msg.encoding.clone(),
            width: w,
            height: h,
            step,
            expected,
            actual: msg.data.len(),
        });
    }
    if matches!(layout, Layout::Yuv(_)) && !w.is_multiple_of(2) {
        return Err(ImageError::OddWidth {
            topic: topic.to_owned(),
            encoding: msg.encoding.clone(),
            width: w,
        });
    }
    // From here the buffer holds `h` rows of `row_bytes` at `step`, so every slice below is in range.
    let (src, width, height, step) = (msg.data.as_slice(), w as usize, h as usize, step as usize);
    let big_endian = msg.is_bigendian != 0;
    let (channels, data) = match (layout, target) {
        (Layout::Mono8, _) => (1, color::pack_rows(src, width, height, step)),
        (Layout::Mono16, _) => (
            1,
            color::mono16_to_gray(src, width, height, step, big_endian),
        ),
        (Layout::Colour { bpp, b, r }, Target::Bgr) => {
            (3, color::bgr_from_rows(src, width, height, step, bpp, b, r))
        }
        (Layout::Colour { bpp, b, r }, Target::Gray) => (
            1,
            color::gray_from_rows(src, width, height, step, bpp, b, r),
        ),
        (Layout::Bayer(p), Target::Bgr) => (3, bayer::to_bgr(src, width, height, step, p)),
        (Layout::Bayer(p), Target::Gray) => (1, bayer::to_gray(src, width, height, step, p)),
        (Layout::Yuv(p), Target::Bgr) => (3, yuv::to_bgr(src, width, height, step, p)),
        (Layout::Yuv(p), Target::Gray) => (1, yuv::to_gray(src, width, height, step, p)),
    };
    let img = Image8::from_packed(w, h, channels, data);
    Ok(match target {
        Target::Bgr if channels == 1 => to_bgr(&img),
        _ => img,
    })
}

/// Like [`decode_image`], taking the message so that `bgr8` to [`Target::Bgr`] and `mono8` to
/// [`Target::Gray`] keep its buffer (row padding included) instead of copying 9 MiB a frame.
pub fn decode_image_owned(msg: Image, topic: &str, target: Target) -> Result<Image8, ImageError> {
    let channels = match (Layout::of(&msg.encoding), target) {
        (Some(Layout::Colour { bpp: 3, b: 0, .. }), Target::Bgr) => 3,
        (Some(Layout::Mono8), Target::Gray) => 1,
        _ => return decode_image(&msg, topic, target),
    };
    // Validate exactly as the copying path does, then adopt the buffer.
    if msg.width == 0
        || msg.height == 0
        || (msg.step as u64) < msg.width as u64 * channels as u64
        || msg.data.len() as u64 != msg.step as u64 * msg.height as u64
    {
        return decode_image(&msg, topic, target);
    }
    Image8::from_vec_with_stride(msg.width, msg.height, channels, msg.step as usize, msg.data)
}

/// Options for [`encode_image_with`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EncodeOptions {
    /// Write `mono16` most significant byte first (and set `is_bigendian`).
    pub big_endian: bool,
    /// Bytes of padding after each row (`step = row bytes + padding`), to exercise readers.
    pub row_padding: u32,
}

/// Encodes a BGR (or gray) frame as a raw image of `encoding`, packed and little-endian; the
/// header is left default for the caller to set. Lossless except for the mosaic (Bayer keeps one
/// colour per pixel) and 4:2:2 chroma (one U/V pair per two pixels, quantized to BT.601 video range).
pub fn encode_image(bgr: &Image8, encoding: &str) -> Result<Image, ImageError> {
    encode_image_with(bgr, encoding, EncodeOptions::default())
}

/// [`encode_image`] with a byte order and row padding of the caller's choosing.
pub fn encode_image_with(
    img: &Image8,
    encoding: &str,
    options: EncodeOptions,
) -> Result<Image, ImageError> {
    let layout = Layout::of(encoding).ok_or_else(|| ImageError::Encode {
        encoding: encoding.to_owned(),
        reason: format!(
            "unknown encoding (supported: {})",
            SUPPORTED_ENCODINGS.join(", ")
        ),
    })?;
    let (w, h) = (img.width(), img.height());
    let row_bytes = w as u64 * layout.bytes_per_pixel() as u64;
    let step = u32::try_from(row_bytes + options.row_padding as u64).map_err(|_| {
        ImageError::TooLarge {
            width: w,
            height: h,
            what: "step",
        }
    })?;
    if matches!(layout, Layout::Yuv(_)) && !w.is_multiple_of(2) {
        return Err(ImageError::Encode {
            encoding: encoding.to_owned(),
            reason: format!("4:2:2 needs an even width, got {w}"),
        });
    }
    let packed: Vec<u8> = match layout {
        Layout::Mono8 => to_gray(img).into_packed_vec(),
        Layout::Mono16 => {
            let gray = to_gray(img);
            let mut out = Vec::with_capacity(w as usize * h as usize * 2);
            for row in gray.rows() {
                for &g in row {
                    let v = g as u16 * 257;
                    out.extend_from_slice(&if options.big_endian {
                        v.to_be_bytes()
                    } else {
                        v.to_le_bytes()
                    });
                }
            }
            out
        }
        Layout::Colour { bpp, b, r } => {
            let bgr = to_bgr(img);
            let mut out = vec![255u8; w as usize * h as usize * bpp];
            for (row, out_row) in bgr
                .rows()
                .zip(out.chunks_exact_mut((w as usize * bpp).max(1)))
            {
                for (px, o) in row.chunks_exact(3).zip(out_row.chunks_exact_mut(bpp)) {
                    o[b] = px[0];
                    o[1] = px[1];
                    o[r] = px[2];
                }
            }
            out
        }
        Layout::Bayer(p) => bayer::mosaic(img, p),
        Layout::Yuv(p) => yuv::from_bgr(img, p),
    };
    let mut data = packed;
    if options.row_padding > 0 {
        let rb = row_bytes as usize;
        let mut padded = vec![0u8; step as usize * h as usize];
        for (src, dst) in data
            .chunks_exact(rb.max(1))
            .zip(padded.chunks_exact_mut(step as usize))
        {
            dst[..rb].copy_from_slice(src);
        }
        data = padded;
    }
    if data.len() > u32::MAX as usize {
        return Err(ImageError::TooLarge {
            width: w,
            height: h,
            what: "data length",
        });
    }
    Ok(Image {
        header: Default::default(),
        height: h,
        width: w,
        encoding: encoding.to_owned(),
        is_bigendian: u8::from(options.big_endian && layout == Layout::Mono16),
        step,
        data,
    })
}
