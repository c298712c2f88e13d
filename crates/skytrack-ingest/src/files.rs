//! A folder or glob of image files with one calibration, as a camera that was recorded to disk.

use std::path::{Path, PathBuf};
use std::time::{Duration, UNIX_EPOCH};

use image::DynamicImage;
use skytrack_camera::CameraModel;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::{CameraInfo, Image};
use skytrack_msgs::std_msgs::Header;
use tracing::{info, warn};

use crate::{FrameSource, ImageMessage, IngestError, Next, SourceFrame};

/// Extensions taken from a folder (a glob takes whatever it matches).
const EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "pgm", "ppm", "pnm"];

/// Where the stamps of files come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FileStamps {
    /// Frame `i` is stamped `start + i / hz`.
    Rate {
        /// Frames per second; finite and above 0.
        hz: f64,
        /// Stamp of the first file (frame 0).
        start: Time,
    },
    /// Each file's modification time (a camera that saved frames as it took them).
    Mtime,
}

/// What [`ImageFiles::open`] reads and how it stamps and labels the frames.
#[derive(Debug, Clone)]
pub struct ImageFilesOptions {
    /// A folder (its image files) or a glob such as `frames/*.png`.
    pub pattern: String,
    /// ROS camera_calibration YAML for every file.
    pub calibration: PathBuf,
    /// Where each frame's stamp comes from; the stamps are also the replay timeline.
    pub stamps: FileStamps,
    /// The header frame_id of the images and CameraInfo: the camera's optical frame.
    pub frame_id: String,
    /// The image topic the frames stand for (logs, the pipeline's messages).
    pub topic: String,
}

/// Image files as a recorded camera: one frame per file in path order, each with the same
/// calibration, stamped per [`FileStamps`]; files that fail to load are skipped.
pub struct ImageFiles {
    options: ImageFilesOptions,
    files: Vec<PathBuf>,
    next: usize,
    info: CameraInfo,
    skipped: u64,
}

impl ImageFiles {
    /// Checks the rate, loads the calibration and lists the files; errors if none match.
    pub fn open(options: ImageFilesOptions) -> Result<Self, IngestError> {
        if let FileStamps::Rate { hz, .. } = options.stamps
            && !(hz.is_finite() && hz > 0.0)
        {
            return Err(IngestError::Rate(hz));
        }
        let model = CameraModel::load_calibration_file(&options.calibration)?;
        let files = list(&options.pattern)?;
        info!(
            "{} image files from {} ({}x{} calibration {})",
            files.len(),
            options.pattern,
            model.width(),
            model.height(),
            options.calibration.display()
        );
        let info = model.to_camera_info(Header {
            stamp: Time::default(),
            frame_id: options.frame_id.clone(),
        });
        Ok(Self {
            options,
            files,
            next: 0,
            info,
            skipped: 0,
        })
    }

    /// Every listed file in play order, including those not read yet and those skipped.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Files that could not be read or decoded (each logged with its reason).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    fn stamp(&self, index: usize, path: &Path) -> Result<Time, IngestError> {
        match self.options.stamps {
            FileStamps::Rate { hz, start } => {
                // Rounded to whole nanoseconds, so 20 Hz gives exactly 50 ms steps.
                let offset = (index as f64 * 1e9 / hz).round();
                let offset = if offset.is_finite() && offset < u64::MAX as f64 {
                    offset as u64
                } else {
                    u64::MAX
                };
                Ok(Time::from_nanos(start.as_nanos().saturating_add(offset)))
            }
            FileStamps::Mtime => {
                let io = |source| IngestError::Io {
                    path: path.to_path_buf(),
                    source,
                };
                let modified = std::fs::metadata(path)
                    .and_then(|m| m.modified())
                    .map_err(io)?;
                let since = modified.duration_since(UNIX_EPOCH).unwrap_or_default();
                Ok(Time::from_nanos(
                    u64::try_from(since.as_nanos()).unwrap_or(u64::MAX),
                ))
            }
        }
    }

    fn load(&self, index: usize, path: &Path) -> Result<SourceFrame, IngestError> {
        let stamp = self.stamp(index, path)?;
        let header = Header {
            stamp,
            frame_id: self.options.frame_id.clone(),
        };
        let decoded = image::ImageReader::open(path)
            .map_err(|source| IngestError::Io {
                path: path.to_path_buf(),
                source,
            })?
            .with_guessed_format()
            .map_err(|source| IngestError::Io {
                path: path.to_path_buf(),
                source,
            })?
            .decode()
            .map_err(|e| IngestError::Decode {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })?;
        let image = to_message(decoded, header.clone());
        let mut info = self.info.clone();
        info.header = header;
        Ok(SourceFrame {
            topic: self.options.topic.clone(),
            image: ImageMessage::Raw(image),
            camera_info: Some(info),
            timeline: Some(Duration::from_nanos(stamp.as_nanos())),
        })
    }
}

impl FrameSource for ImageFiles {
    fn describe(&self) -> String {
        format!("image files {}", self.options.pattern)
    }

    /// The next readable file; unreadable ones are logged (path and reason) and skipped.
    fn next_frame(&mut self) -> Result<Next, IngestError> {
        while let Some(path) = self.files.get(self.next).cloned() {
            let index = self.next;
            self.next += 1;
            match self.load(index, &path) {
                Ok(frame) => return Ok(Next::Frame(Box::new(frame))),
                Err(e) => {
                    self.skipped += 1;
                    warn!("skipping image file: {e}");
                }
            }
        }
        Ok(Next::End)
    }
}

/// The files of a folder or glob, sorted by path so that numbered frames play in order.
fn list(pattern: &str) -> Result<Vec<PathBuf>, IngestError> {
    let dir = Path::new(pattern);
    let mut files: Vec<PathBuf> = if dir.is_dir() {
        std::fs::read_dir(dir)
            .map_err(|source| IngestError::Io {
                path: dir.to_path_buf(),
                source,
            })?
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| {
                p.is_file()
                    && p.extension()
                        .and_then(|e| e.to_str())
                        .is_some_and(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
            })
            .collect()
    } else {
        glob::glob(pattern)
            .map_err(|e| IngestError::Pattern {
                pattern: pattern.to_string(),
                reason: e.to_string(),
            })?
            .filter_map(Result::ok)
            .filter(|p| p.is_file())
            .collect()
    };
    if files.is_empty() {
        return Err(IngestError::NoFiles {
            pattern: if dir.is_dir() {
                format!("{pattern} (a folder; taking {})", EXTENSIONS.join(", "))
            } else {
                pattern.to_string()
            },
        });
    }
    files.sort();
    Ok(files)
}

/// 8-bit gray stays `mono8`, 16-bit gray `mono16`; everything else becomes `bgr8`.
fn to_message(decoded: DynamicImage, header: Header) -> Image {
    let (width, height) = (decoded.width(), decoded.height());
    let (encoding, step, data) = match decoded {
        DynamicImage::ImageLuma8(g) => ("mono8", width, g.into_raw()),
        DynamicImage::ImageLuma16(g) => (
            "mono16",
            width * 2,
            g.into_raw().iter().flat_map(|v| v.to_le_bytes()).collect(),
        ),
        other => {
            let mut rgb = other.into_rgb8().into_raw();
            for px in rgb.chunks_exact_mut(3) {
                px.swap(0, 2);
            }
            ("bgr8", width * 3, rgb)
        }
    };
    Image {
        header,
        height,
        width,
        encoding: encoding.into(),
        is_bigendian: 0,
        step,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_becomes_bgr8_and_gray_keeps_its_depth() {
        let rgb = image::RgbImage::from_pixel(2, 1, image::Rgb([1, 2, 3]));
        let m = to_message(DynamicImage::ImageRgb8(rgb), Header::default());
        assert_eq!((m.encoding.as_str(), m.step), ("bgr8", 6));
        assert_eq!(m.data, vec![3, 2, 1, 3, 2, 1]);
        let g16 =
            image::ImageBuffer::<image::Luma<u16>, _>::from_pixel(1, 1, image::Luma([0x0102]));
        let m = to_message(DynamicImage::ImageLuma16(g16), Header::default());
        assert_eq!(
            (m.encoding.as_str(), m.step, m.is_bigendian),
            ("mono16", 2, 0)
        );
        assert_eq!(m.data, vec![0x02, 0x01]);
    }

    #[test]
    fn rate_stamps_are_exact_nanoseconds() {
        let dir = tempfile::tempdir().unwrap();
        let calib = dir.path().join("c.yaml");
        std::fs::write(
            &calib,
            CameraModel::new(
                4,
                4,
                nalgebra::Matrix3::new(2.0, 0.0, 2.0, 0.0, 2.0, 2.0, 0.0, 0.0, 1.0),
                skytrack_camera::Distortion::None,
            )
            .to_calibration_yaml("c"),
        )
        .unwrap();
        image::GrayImage::new(4, 4)
            .save(dir.path().join("a.png"))
            .unwrap();
        let src = ImageFiles::open(ImageFilesOptions {
            pattern: dir.path().display().to_string(),
            calibration: calib,
            stamps: FileStamps::Rate {
                hz: 3.0,
                start: Time {
                    sec: 10,
                    nanosec: 0,
                },
            },
            frame_id: "cam".into(),
            topic: "/camera/image_raw".into(),
        })
        .unwrap();
        let p = dir.path().join("a.png");
        assert_eq!(
            src.stamp(0, &p).unwrap(),
            Time {
                sec: 10,
                nanosec: 0
            }
        );
        assert_eq!(
            src.stamp(1, &p).unwrap(),
            Time {
                sec: 10,
                nanosec: 333_333_333
            }
        );
        assert_eq!(
            src.stamp(3, &p).unwrap(),
            Time {
                sec: 11,
                nanosec: 0
            }
        );
    }
}
