//! The undistort stage: hands detectors an image together with the camera model that applies
//! to it.
//!
//! Two modes. `remap` builds a fixed-point bilinear look-up table once per camera model and
//! produces a rectified image (distortion-free pinhole, see [`CameraModel::rectified`]), as the
//! thesis pipeline did. `points` passes the image through untouched (an `Arc` clone, no copy)
//! with the raw model, and detectors undistort only the points they find. The remap kernel is
//! our own rather than OpenCV's so the stage stays pure Rust (no image crate offers OpenCV's
//! fixed-point bilinear remap); it reproduces `cv2.remap` with `convertMaps` fixed-point maps
//! bit for bit, with an AVX2 kernel chosen at run time ([`kernel_name`]) and a portable scalar
//! one (see `examples/bench_remap.rs` and `docs/bench/undistort.md`).

#![warn(missing_docs)]

mod remap;

use serde::Deserialize;
use skytrack_camera::CameraModel;
use skytrack_image::{Image8, ImageError};

pub use remap::{RemapTable, kernel_name};

/// Errors of the undistort stage.
#[derive(Debug, thiserror::Error)]
pub enum UndistortError {
    /// The image does not have the size of the camera model it is processed with.
    #[error("image is {width}x{height} but the camera model is {expected_width}x{expected_height}")]
    ImageSize {
        /// The image's width (px).
        width: u32,
        /// The image's height (px).
        height: u32,
        /// The raw camera model's width (px).
        expected_width: u32,
        /// The raw camera model's height (px).
        expected_height: u32,
    },
    /// A size the fixed-point table cannot hold (positions are 16-bit).
    #[error("remap table: {what} {value} is out of range (1..=65534)")]
    Size {
        /// Which size: "source width", "source height", "width" or "height".
        what: &'static str,
        /// The size (px); 0 or 65535 and above are refused.
        value: u32,
    },
    /// A float map whose arrays do not match its size.
    #[error("remap map {width}x{height} has {x} x entries and {y} y entries")]
    MapSize {
        /// The map's declared output width (px).
        width: u32,
        /// The map's declared output height (px).
        height: u32,
        /// Length of `map_x`; should be `width * height`.
        x: usize,
        /// Length of `map_y`; should be `width * height`.
        y: usize,
    },
    /// Only gray and BGR images are remapped.
    #[error("remap supports 1 or 3 channels, got {channels}")]
    Channels {
        /// The channel count asked for.
        channels: usize,
    },
    /// A pixel buffer too small for its size and stride.
    #[error("remap {what} buffer: stride {stride}, {len} bytes, needs {needed}")]
    Buffer {
        /// Which buffer: "source" or "destination".
        what: &'static str,
        /// The row stride given (bytes).
        stride: usize,
        /// The buffer's length (bytes).
        len: usize,
        /// Bytes needed at this stride; also reported when the stride is shorter than a row
        /// (width * channels).
        needed: usize,
    },
    /// The output image could not be built.
    #[error(transparent)]
    Image(#[from] ImageError),
}

/// How the stage treats images; in config `remap` (alpha 0), `points`, or
/// `{remap: {alpha: 0.5}}`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UndistortMode {
    /// Rectify every image through a look-up table; `alpha` as in OpenCV's
    /// getOptimalNewCameraMatrix (0: only valid pixels, 1: all source pixels).
    Remap {
        /// 0..=1; only deserialization checks the range.
        alpha: f64,
    },
    /// Pass images through; detectors undistort their points with the raw model.
    Points,
}

impl Default for UndistortMode {
    fn default() -> Self {
        UndistortMode::Remap { alpha: 0.0 }
    }
}

impl<'de> Deserialize<'de> for UndistortMode {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct RemapOptions {
            #[serde(default)]
            alpha: f64,
        }
        #[derive(Deserialize)]
        #[serde(rename_all = "lowercase", deny_unknown_fields)]
        enum Tagged {
            Remap(RemapOptions),
            Points,
        }
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Repr {
            Name(String),
            Tagged(Tagged),
        }
        let mode = match Repr::deserialize(deserializer)? {
            Repr::Name(name) => match name.as_str() {
                "remap" => UndistortMode::Remap { alpha: 0.0 },
                "points" => UndistortMode::Points,
                other => {
                    return Err(serde::de::Error::custom(format!(
                        "unknown undistort mode {other:?} (expected remap or points)"
                    )));
                }
            },
            Repr::Tagged(Tagged::Remap(o)) => UndistortMode::Remap { alpha: o.alpha },
            Repr::Tagged(Tagged::Points) => UndistortMode::Points,
        };
        if let UndistortMode::Remap { alpha } = mode
            && !(0.0..=1.0).contains(&alpha)
        {
            return Err(serde::de::Error::custom(format!(
                "undistort alpha must be within 0..=1, got {alpha}"
            )));
        }
        Ok(mode)
    }
}

/// The stage: built once per camera model, then applied to every image of that camera.
#[derive(Debug, Clone)]
pub struct Undistorter {
    mode: UndistortMode,
    raw: CameraModel,
    /// The model of the images `process` returns.
    output: CameraModel,
    /// `None` when images pass through (points mode, or nothing to undistort).
    table: Option<RemapTable>,
    parallel: bool,
}

impl Undistorter {
    /// Builds the stage for images of `camera`. In remap mode this tabulates the rectification
    /// (a few tens of milliseconds for 2048x1536); a camera without distortion and with `R = I`
    /// passes through in either mode, since the table would be the identity.
    pub fn new(mode: UndistortMode, camera: &CameraModel) -> Result<Self, UndistortError> {
        let raw = camera.clone();
        let rotated = (camera.r() - nalgebra::Matrix3::identity()).abs().max() > 0.0;
        let (output, table) = match mode {
            UndistortMode::Points => (raw.clone(), None),
            UndistortMode::Remap { .. } if !camera.is_distorted() && !rotated => {
                (raw.clone(), None)
            }
            UndistortMode::Remap { alpha } => {
                let rectified = camera.rectified(alpha);
                let map = camera.rectify_map(&rectified);
                let table = RemapTable::from_map(&map, camera.width(), camera.height())?;
                tracing::debug!(
                    alpha,
                    k = ?rectified.k(),
                    kernel = kernel_name(),
                    "undistort: remap table built"
                );
                (rectified, Some(table))
            }
        };
        Ok(Self {
            mode,
            raw,
            output,
            table,
            parallel: false,
        })
    }

    /// Whether remapping runs over row bands on the rayon pool (off by default: the pipeline
    /// already runs stages in parallel).
    pub fn set_parallel(&mut self, parallel: bool) {
        self.parallel = parallel;
    }

    /// The configured mode.
    pub fn mode(&self) -> UndistortMode {
        self.mode
    }

    /// The model of the images this stage receives.
    pub fn raw_camera(&self) -> &CameraModel {
        &self.raw
    }

    /// The model of the images this stage returns.
    pub fn camera(&self) -> &CameraModel {
        &self.output
    }

    /// The look-up table, when images are remapped.
    pub fn table(&self) -> Option<&RemapTable> {
        self.table.as_ref()
    }

    /// The image for downstream detectors and the camera model that applies to it: in remap
    /// mode a new rectified image and the rectified model, otherwise the same pixels (shared,
    /// not copied) and the raw model.
    pub fn process(&self, image: &Image8) -> Result<(Image8, &CameraModel), UndistortError> {
        if image.width() != self.raw.width() || image.height() != self.raw.height() {
            return Err(UndistortError::ImageSize {
                width: image.width(),
                height: image.height(),
                expected_width: self.raw.width(),
                expected_height: self.raw.height(),
            });
        }
        let Some(table) = &self.table else {
            return Ok((image.clone(), &self.output));
        };
        let channels = usize::from(image.channels());
        let stride = table.width() as usize * channels;
        let mut out = vec![0u8; stride * table.height() as usize];
        if self.parallel {
            table.remap_parallel(image.data(), image.stride(), channels, &mut out, stride)?;
        } else {
            table.remap(image.data(), image.stride(), channels, &mut out, stride)?;
        }
        Ok((
            Image8::from_vec(table.width(), table.height(), image.channels(), out)?,
            &self.output,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Point2};
    use skytrack_camera::Distortion;

    fn camera() -> CameraModel {
        let k = Matrix3::new(580.0, 0.0, 318.0, 0.0, 581.0, 242.0, 0.0, 0.0, 1.0);
        CameraModel::new(
            640,
            480,
            k,
            Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0]),
        )
    }

    #[test]
    fn mode_parses_from_config() {
        let parse = |s: &str| serde_yaml::from_str::<UndistortMode>(s);
        assert_eq!(
            parse("remap").expect("remap"),
            UndistortMode::Remap { alpha: 0.0 }
        );
        assert_eq!(parse("points").expect("points"), UndistortMode::Points);
        assert_eq!(
            parse("{remap: {alpha: 0.5}}").expect("tagged"),
            UndistortMode::Remap { alpha: 0.5 }
        );
        assert!(
            parse("rectify")
                .expect_err("unknown")
                .to_string()
                .contains("rectify")
        );
        assert!(
            parse("{remap: {alpha: 2.0}}")
                .expect_err("range")
                .to_string()
                .contains("alpha")
        );
        assert!(parse("{remap: {alpah: 0.5}}").is_err());
    }

    #[test]
    fn points_mode_shares_the_pixels() {
        let stage = Undistorter::new(UndistortMode::Points, &camera()).expect("stage");
        let image = Image8::filled(640, 480, 1, 7).expect("image");
        let (out, model) = stage.process(&image).expect("process");
        assert_eq!(out.data().as_ptr(), image.data().as_ptr());
        assert_eq!(model, &camera());
        let wrong = Image8::filled(320, 240, 1, 7).expect("image");
        assert!(
            stage
                .process(&wrong)
                .expect_err("size")
                .to_string()
                .contains("320x240")
        );
    }

    /// A bright dot at a raw pixel lands where the rectified model says it does.
    #[test]
    fn remap_moves_points_where_the_rectified_model_puts_them() {
        let raw = camera();
        let stage = Undistorter::new(UndistortMode::Remap { alpha: 0.0 }, &raw).expect("stage");
        let rectified = stage.camera().clone();
        assert!(!rectified.is_distorted());
        for c in [1u8, 3] {
            for target in [
                Point2::new(100.0, 80.0),
                Point2::new(500.0, 400.0),
                Point2::new(320.0, 240.0),
            ] {
                // draw a smooth blob around the raw position of the rectified target
                let source = raw.unrectify_point(&rectified, &target).expect("visible");
                let mut data = vec![0u8; 640 * 480 * usize::from(c)];
                for y in 0..480usize {
                    for x in 0..640usize {
                        let d2 = (x as f64 - source.x).powi(2) + (y as f64 - source.y).powi(2);
                        let v = (250.0 * (-d2 / 18.0).exp()) as u8;
                        for k in 0..usize::from(c) {
                            data[(y * 640 + x) * usize::from(c) + k] = v;
                        }
                    }
                }
                let image = Image8::from_vec(640, 480, c, data).expect("image");
                let (out, model) = stage.process(&image).expect("process");
                assert_eq!(model, &rectified);
                // intensity centroid of the output near the target
                let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
                for y in (target.y as u32 - 15)..(target.y as u32 + 15) {
                    for x in (target.x as u32 - 15)..(target.x as u32 + 15) {
                        let v = f64::from(out.pixel(x, y)[0]);
                        sx += v * f64::from(x);
                        sy += v * f64::from(y);
                        sw += v;
                    }
                }
                let centroid = Point2::new(sx / sw, sy / sw);
                assert!(
                    (centroid - target).norm() < 0.15,
                    "{c} channels: blob at {centroid}, expected {target}"
                );
                let mut parallel = stage.clone();
                parallel.set_parallel(true);
                assert_eq!(parallel.process(&image).expect("process").0, out);
            }
        }
    }

    #[test]
    fn undistorted_camera_passes_through_in_remap_mode() {
        let k = Matrix3::new(580.0, 0.0, 318.0, 0.0, 581.0, 242.0, 0.0, 0.0, 1.0);
        let pinhole = CameraModel::new(640, 480, k, Distortion::None);
        let stage = Undistorter::new(UndistortMode::Remap { alpha: 0.0 }, &pinhole).expect("stage");
        assert!(stage.table().is_none());
        let image = Image8::filled(640, 480, 3, 9).expect("image");
        let (out, model) = stage.process(&image).expect("process");
        assert_eq!(out.data().as_ptr(), image.data().as_ptr());
        assert_eq!(model, &pinhole);
        // and the table it would have built is indeed the identity
        let map = pinhole.rectify_map(&pinhole.rectified(0.0));
        assert!(
            RemapTable::from_map(&map, 640, 480)
                .expect("table")
                .is_identity()
        );
    }
}
