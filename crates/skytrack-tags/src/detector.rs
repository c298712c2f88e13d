//! Safe wrapper over the AprilTag 3 C detector, and the one place where its pixel convention
//! is converted to ours.

use std::ptr::NonNull;

use apriltag_sys as sys;
use nalgebra::{Matrix3, Point2};
use tracing::warn;

use crate::family::FamilyHandle;
pub use skytrack_config::DetectorConfig;

use crate::{GrayView, TagError, TagFamily};

/// One decoded tag as the detector saw it, in our pixel convention.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The detector's (only) family.
    pub family: TagFamily,
    /// Decoded id, below the family's code count.
    pub id: u32,
    /// Bit errors corrected to decode it, at most `max_hamming`.
    pub hamming: u32,
    /// The C library's decoding quality: mean distance of the bits' intensities from the
    /// decision threshold. At least `min_decision_margin`, lower ones are already dropped.
    pub decision_margin: f32,
    /// Corners in the tag frame's order (-x-y, +x-y, +x+y, -x+y): bottom-left, bottom-right,
    /// top-right, top-left of the upright bitmap. OpenCV/ROS pixels (centres at integers).
    pub corners: [Point2<f64>; 4],
    /// The tag centre in pixels, as the C library's homography places it.
    pub centre: Point2<f64>,
    /// Maps tag coordinates in [-1, 1]^2 (x right, y up) to pixels, in our convention.
    pub homography: Matrix3<f64>,
}

/// The C library puts pixel centres at +0.5 (its pixel (0,0) spans [0,1)); OpenCV and ROS put
/// them at integers. Every coordinate leaving the C library goes through here.
pub fn pixel_from_c(x: f64, y: f64) -> Point2<f64> {
    Point2::new(x - 0.5, y - 0.5)
}

/// The inverse of [`pixel_from_c`], for windows passed back to the library's coordinates.
pub fn c_from_pixel(p: &Point2<f64>) -> (f64, f64) {
    (p.x + 0.5, p.y + 0.5)
}

/// Owns a C detector and the family object registered with it.
pub struct TagDetector {
    // Field order matters: the detector must be destroyed before the family it references.
    td: DetectorHandle,
    _family: FamilyHandle,
    config: DetectorConfig,
}

struct DetectorHandle(NonNull<sys::apriltag_detector_t>);

impl Drop for DetectorHandle {
    fn drop(&mut self) {
        // SAFETY: created by apriltag_detector_create, destroyed once.
        unsafe { sys::apriltag_detector_destroy(self.0.as_ptr()) }
    }
}

// SAFETY: the C detector and its worker pool are used from one thread at a time (`&mut self`).
unsafe impl Send for TagDetector {}

/// Upper bound the C library's `int` pixel indexing tolerates.
const MAX_PIXELS: usize = (i32::MAX as usize) / 2;

impl TagDetector {
    /// Validates `config` and creates a C detector decoding its family with up to
    /// `max_hamming` bit errors.
    pub fn new(config: DetectorConfig) -> Result<Self, TagError> {
        config.validate()?;
        let family = FamilyHandle::new(config.family)?;
        // SAFETY: no preconditions; null on allocation failure.
        let td = NonNull::new(unsafe { sys::apriltag_detector_create() }).ok_or(
            TagError::NullFromC {
                call: "apriltag_detector_create",
            },
        )?;
        let td = DetectorHandle(td);
        // SAFETY: both objects are live; the family outlives the detector (field order).
        unsafe {
            sys::apriltag_detector_add_family_bits(
                td.0.as_ptr(),
                family.as_ptr(),
                config.max_hamming as i32,
            );
        }
        let mut det = Self {
            td,
            _family: family,
            config,
        };
        det.apply(det.config.quad_decimate);
        Ok(det)
    }

    /// The parameters the detector was created with.
    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    fn apply(&mut self, decimate: f32) {
        // SAFETY: live detector owned by self; plain fields read at the next detect call.
        let td = unsafe { self.td.0.as_mut() };
        td.nthreads = self.config.nthreads as i32;
        td.quad_decimate = decimate;
        td.quad_sigma = self.config.quad_sigma;
        td.refine_edges = self.config.refine_edges;
        td.decode_sharpening = self.config.decode_sharpening;
        td.debug = false;
    }

    /// Detects tags in the whole image at the configured decimation. Detections below the
    /// decision-margin threshold are dropped here; nothing else is filtered.
    pub fn detect(&mut self, image: &GrayView<'_>) -> Result<Vec<Detection>, TagError> {
        self.detect_at(image, self.config.quad_decimate, (0, 0))
    }

    /// Detects at full resolution in `window`, whose top-left pixel is at `origin` in the frame;
    /// corners come back in frame pixels.
    pub fn detect_window(
        &mut self,
        window: &GrayView<'_>,
        origin: (usize, usize),
    ) -> Result<Vec<Detection>, TagError> {
        self.detect_at(window, 1.0, origin)
    }

    fn detect_at(
        &mut self,
        image: &GrayView<'_>,
        decimate: f32,
        origin: (usize, usize),
    ) -> Result<Vec<Detection>, TagError> {
        let (w, h, stride) = (image.width(), image.height(), image.stride());
        if w.max(stride).saturating_mul(h) > MAX_PIXELS {
            return Err(TagError::ImageTooLarge {
                width: w,
                height: h,
                limit: MAX_PIXELS,
            });
        }
        // Too small to hold a quad the library could fit (and its tiling assumes a few pixels).
        if (w as f32) < 8.0 * decimate || (h as f32) < 8.0 * decimate {
            return Ok(Vec::new());
        }
        self.apply(decimate);
        // At decimate 1 the library blurs or sharpens its input in place; our input is shared,
        // so give it a private copy then.
        let needs_copy = self.config.quad_sigma != 0.0 && decimate <= 1.0;
        let copy;
        let (ptr, stride) = if needs_copy {
            copy = image.to_packed();
            (copy.as_ptr(), w)
        } else {
            (image.data().as_ptr(), stride)
        };
        let mut im = sys::image_u8 {
            width: w as i32,
            height: h as i32,
            stride: stride as i32,
            // The library only reads through this pointer unless it blurs at decimate 1 (copied above).
            buf: ptr as *mut u8,
        };
        // SAFETY: `im` describes memory valid for h rows of `stride` bytes (checked by GrayView),
        // alive for the duration of the call.
        let zs = unsafe { sys::apriltag_detector_detect(self.td.0.as_ptr(), &mut im) };
        let Some(zs) = NonNull::new(zs) else {
            return Err(TagError::NullFromC {
                call: "apriltag_detector_detect",
            });
        };
        let mut out = Vec::new();
        // SAFETY: a zarray of `apriltag_detection_t*` owned by us until destroyed below.
        unsafe {
            let za = zs.as_ref();
            let n = usize::try_from(za.size).unwrap_or(0);
            let items = za.data as *const *mut sys::apriltag_detection_t;
            for i in 0..n {
                if let Some(d) = (*items.add(i)).as_ref()
                    && let Some(det) = self.convert(d, origin)
                {
                    out.push(det);
                }
            }
            sys::apriltag_detections_destroy(zs.as_ptr());
        }
        Ok(out)
    }

    fn convert(&self, d: &sys::apriltag_detection, origin: (usize, usize)) -> Option<Detection> {
        let (ox, oy) = (origin.0 as f64, origin.1 as f64);
        let id = u32::try_from(d.id).ok()?;
        if d.decision_margin < self.config.min_decision_margin {
            return None;
        }
        let shift = |p: [f64; 2]| {
            let q = pixel_from_c(p[0], p[1]);
            Point2::new(q.x + ox, q.y + oy)
        };
        let corners = [shift(d.p[0]), shift(d.p[1]), shift(d.p[2]), shift(d.p[3])];
        // SAFETY: H is a 3x3 matd owned by the detection (null-checked).
        let h_c = unsafe {
            let m = d.H.as_ref()?;
            if m.nrows != 3 || m.ncols != 3 {
                warn!(id, "AprilTag detection with a non-3x3 homography; skipped");
                return None;
            }
            let data = m.data;
            if data.is_null() {
                return None;
            }
            Matrix3::from_fn(|r, c| *data.add(r * 3 + c))
        };
        // The library's H maps (x, y) with y pointing down the bitmap; ours has y up, and the
        // pixel shift (origin minus the half-pixel) is applied on the left.
        let to_pixels = Matrix3::new(1.0, 0.0, ox - 0.5, 0.0, 1.0, oy - 0.5, 0.0, 0.0, 1.0);
        let flip_y = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0);
        Some(Detection {
            family: self.config.family,
            id,
            hamming: u32::try_from(d.hamming).unwrap_or(0),
            decision_margin: d.decision_margin,
            corners,
            centre: shift(d.c),
            homography: to_pixels * h_c * flip_y,
        })
    }
}
