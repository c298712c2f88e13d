//! `sensor_msgs/CompressedImage` (jpeg, png) through the `image` crate. The format string of
//! `image_transport` (`"bgr8; jpeg compressed bgr8"`, or just `"jpeg"`) does not change how the
//! bytes decode, so the data's signature decides and the string is the fallback.

use std::io::Cursor;

use image::{DynamicImage, ExtendedColorType, ImageEncoder, ImageFormat};
use skytrack_msgs::sensor_msgs::CompressedImage;

use crate::{Image8, ImageError, Target, color, to_bgr, to_gray};

/// How [`encode_compressed`] compresses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompressedFormat {
    /// Lossy; `quality` 1 (smallest) to 100 (best), as `image_transport`'s `jpeg_quality`.
    Jpeg {
        /// Values outside 1..=100 make [`encode_compressed`] fail with `ImageError::Encode`.
        quality: u8,
    },
    /// Lossless.
    Png,
}

fn sniff(data: &[u8]) -> Option<ImageFormat> {
    if data.starts_with(&[0xff, 0xd8, 0xff]) {
        Some(ImageFormat::Jpeg)
    } else if data.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some(ImageFormat::Png)
    } else {
        None
    }
}

fn from_format_string(format: &str) -> Option<ImageFormat> {
    let f = format.to_ascii_lowercase();
    if f.contains("jpeg") || f.contains("jpg") {
        Some(ImageFormat::Jpeg)
    } else if f.contains("png") {
        Some(ImageFormat::Png)
    } else {
        None
    }
}

/// Decodes a jpeg or png `CompressedImage` into the frame type `target` asks for; 16-bit PNGs are
/// scaled to 8 bits, alpha is dropped. `topic` only names the source in errors.
pub fn decode_compressed(
    msg: &CompressedImage,
    topic: &str,
    target: Target,
) -> Result<Image8, ImageError> {
    let declared = from_format_string(&msg.format);
    let kind = match (sniff(&msg.data), declared) {
        (Some(found), Some(said)) if found != said => {
            tracing::warn!(topic, format = %msg.format, "compressed image data is {found:?}, not what its format says; decoding it as {found:?}");
            found
        }
        (Some(found), _) => found,
        (None, Some(said)) => said,
        (None, None) => {
            return Err(ImageError::UnknownCompressedFormat {
                topic: topic.to_owned(),
                format: msg.format.clone(),
            });
        }
    };
    let decoded = image::load_from_memory_with_format(&msg.data, kind).map_err(|source| {
        ImageError::Compressed {
            topic: topic.to_owned(),
            format: msg.format.clone(),
            source,
        }
    })?;
    let (w, h) = (decoded.width(), decoded.height());
    if w == 0 || h == 0 {
        return Err(ImageError::Empty {
            topic: topic.to_owned(),
            encoding: msg.format.clone(),
            width: w,
            height: h,
        });
    }
    let (wu, hu) = (w as usize, h as usize);
    let img = match decoded {
        DynamicImage::ImageLuma8(g) => Image8::from_packed(w, h, 1, g.into_raw()),
        DynamicImage::ImageLuma16(_)
        | DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageLumaA16(_) => {
            Image8::from_packed(w, h, 1, decoded.into_luma8().into_raw())
        }
        other => {
            let rgb = other.into_rgb8().into_raw();
            match target {
                Target::Gray => Image8::from_packed(
                    w,
                    h,
                    1,
                    color::gray_from_rows(&rgb, wu, hu, wu * 3, 3, 2, 0),
                ),
                Target::Bgr => Image8::from_packed(
                    w,
                    h,
                    3,
                    color::bgr_from_rows(&rgb, wu, hu, wu * 3, 3, 2, 0),
                ),
            }
        }
    };
    Ok(match target {
        Target::Gray => to_gray(&img),
        Target::Bgr => to_bgr(&img),
    })
}

/// Compresses a BGR (or gray) frame; `format` is set the way `image_transport` sets it
/// (`"bgr8; jpeg compressed bgr8"`), the header is left default for the caller to set.
pub fn encode_compressed(
    img: &Image8,
    format: CompressedFormat,
) -> Result<CompressedImage, ImageError> {
    let name = match format {
        CompressedFormat::Jpeg { .. } => "jpeg",
        CompressedFormat::Png => "png",
    };
    let gray = img.channels() == 1;
    let (w, h) = (img.width() as usize, img.height() as usize);
    // The encoders take RGB; gray goes as is.
    let (pixels, colour) = if gray {
        (img.clone().into_packed_vec(), ExtendedColorType::L8)
    } else {
        (
            color::bgr_from_rows(img.data(), w, h, img.stride(), 3, 2, 0),
            ExtendedColorType::Rgb8,
        )
    };
    let mut out = Vec::new();
    let err = |source| ImageError::Compress {
        format: name.to_owned(),
        source,
    };
    match format {
        CompressedFormat::Jpeg { quality } => {
            if !(1..=100).contains(&quality) {
                return Err(ImageError::Encode {
                    encoding: "jpeg".to_owned(),
                    reason: format!("quality must be 1 to 100, got {quality}"),
                });
            }
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality)
                .write_image(&pixels, img.width(), img.height(), colour)
                .map_err(err)?;
        }
        CompressedFormat::Png => {
            image::codecs::png::PngEncoder::new_with_quality(
                Cursor::new(&mut out),
                image::codecs::png::CompressionType::Fast,
                image::codecs::png::FilterType::Adaptive,
            )
            .write_image(&pixels, img.width(), img.height(), colour)
            .map_err(err)?;
        }
    }
    let enc = if gray { "mono8" } else { "bgr8" };
    Ok(CompressedImage {
        header: Default::default(),
        format: format!("{enc}; {name} compressed {enc}"),
        data: out,
    })
}
