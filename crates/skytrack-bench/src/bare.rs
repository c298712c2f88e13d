//! The bare C library call, with nothing of ours around it: the baseline that shows the stage's
//! overhead. Only tag25h9 (the scenes' family) is wired, to keep the unsafe surface small.

use std::ptr::NonNull;

use apriltag_sys as sys;
use skytrack_tags::TagFamily;

use crate::BenchError;

/// `apriltag_detector_t` plus its tag25h9 family, configured like the C examples do.
pub struct BareDetector {
    td: NonNull<sys::apriltag_detector_t>,
    family: NonNull<sys::apriltag_family_t>,
}

impl BareDetector {
    /// A detector at `decimate` (the C library's `quad_decimate`) on `nthreads` threads;
    /// fails with [`BenchError::Scene`] for any family but tag25h9 or when C allocation fails.
    pub fn new(family: TagFamily, decimate: f32, nthreads: u32) -> Result<Self, BenchError> {
        if family != TagFamily::Tag25h9 {
            return Err(BenchError::Scene {
                scene: family.name().into(),
                reason: "the bare C baseline is wired for tag25h9 only".into(),
            });
        }
        let null = || BenchError::Scene {
            scene: family.name().into(),
            reason: "the AprilTag C library returned null".into(),
        };
        // SAFETY: no preconditions; null on allocation failure.
        let family = NonNull::new(unsafe { sys::tag25h9_create() }).ok_or_else(null)?;
        // SAFETY: as above.
        let Some(td) = NonNull::new(unsafe { sys::apriltag_detector_create() }) else {
            // SAFETY: created above, not used by any detector.
            unsafe { sys::tag25h9_destroy(family.as_ptr()) };
            return Err(null());
        };
        // SAFETY: both live; the family outlives the detector (see Drop).
        unsafe {
            sys::apriltag_detector_add_family_bits(td.as_ptr(), family.as_ptr(), 1);
            let t = &mut *td.as_ptr();
            t.quad_decimate = decimate;
            t.quad_sigma = 0.0;
            t.nthreads = nthreads as i32;
            t.refine_edges = true;
            t.decode_sharpening = 0.25;
        }
        Ok(Self { td, family })
    }

    /// `apriltag_detector_detect` on the frame's own buffer; returns the number of detections.
    pub fn detect(&mut self, data: &[u8], width: usize, height: usize, stride: usize) -> usize {
        if stride < width || data.len() < stride * height.saturating_sub(1) + width {
            return 0;
        }
        let mut im = sys::image_u8 {
            width: width as i32,
            height: height as i32,
            stride: stride as i32,
            // Only read: quad_sigma is 0, so the library never writes the input.
            buf: data.as_ptr() as *mut u8,
        };
        // SAFETY: `im` describes `data`, alive for the call; the detector is ours (&mut self).
        unsafe {
            let zs = sys::apriltag_detector_detect(self.td.as_ptr(), &mut im);
            if zs.is_null() {
                return 0;
            }
            let n = usize::try_from((*zs).size).unwrap_or(0);
            sys::apriltag_detections_destroy(zs);
            n
        }
    }
}

impl Drop for BareDetector {
    fn drop(&mut self) {
        // SAFETY: created in `new`, destroyed once, detector before its family.
        unsafe {
            sys::apriltag_detector_destroy(self.td.as_ptr());
            sys::tag25h9_destroy(self.family.as_ptr());
        }
    }
}
